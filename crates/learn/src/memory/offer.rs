//! Which of a task's samples the evaluated memory is offered, and in what order.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::partial_shuffle;

/// The order of the offered samples (`learner.memory_offer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OfferOrder {
    /// In the task's data order, i.e. along the driven run: the rule of every result before
    /// the validated rules. A memory that fills mid-task has then seen only the run's beginning.
    #[default]
    Stream,
    /// A seeded permutation (the memory's RNG): every part of the run is as likely to come
    /// first.
    Shuffled,
}

impl OfferOrder {
    /// The name users type.
    pub fn name(self) -> &'static str {
        match self {
            OfferOrder::Stream => "stream",
            OfferOrder::Shuffled => "shuffled",
        }
    }
}

/// What an evaluated update offers: the order and how many samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct MemoryOffer {
    pub order: OfferOrder,
    /// At most this many samples per task (`learner.memory_offer_quota`): a seeded uniform
    /// subset; `None`: all of them.
    #[serde(default)]
    pub quota: Option<usize>,
}

impl MemoryOffer {
    /// The indices of the samples of a task of `n` to offer, in offering order. `Stream`
    /// without a quota draws nothing from `rng`; a quota draws a subset (kept in ascending
    /// order for `Stream`).
    pub fn indices<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..n).collect();
        match (self.order, self.quota) {
            (OfferOrder::Stream, None) => {}
            (OfferOrder::Stream, Some(q)) => {
                partial_shuffle(&mut idx, q, rng);
                idx.sort_unstable();
            }
            (OfferOrder::Shuffled, q) => partial_shuffle(&mut idx, q.unwrap_or(n), rng),
        }
        idx
    }

    /// How many of a task's `n` samples are offered.
    pub fn count(&self, n: usize) -> usize {
        self.quota.map_or(n, |q| q.min(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn orders_and_quotas() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let all = MemoryOffer::default();
        assert_eq!(all.indices(5, &mut rng), vec![0, 1, 2, 3, 4]);
        let untouched = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(rng, untouched, "the stream order draws nothing");
        let q = MemoryOffer { order: OfferOrder::Stream, quota: Some(3) };
        let v = q.indices(10, &mut rng);
        assert_eq!(v.len(), 3);
        assert!(v.windows(2).all(|w| w[0] < w[1]), "{v:?}");
        let s = MemoryOffer { order: OfferOrder::Shuffled, quota: None };
        let mut v = s.indices(50, &mut rng);
        assert_ne!(v, (0..50).collect::<Vec<_>>());
        v.sort_unstable();
        assert_eq!(v, (0..50).collect::<Vec<_>>(), "a permutation");
        assert_eq!(
            MemoryOffer { order: OfferOrder::Shuffled, quota: Some(80) }.indices(50, &mut rng).len(),
            50
        );
        assert_eq!(q.count(2), 2);
        assert_eq!(all.count(7), 7);
    }
}
