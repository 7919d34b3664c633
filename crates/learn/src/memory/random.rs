//! The random selection ([`Selection::Random`], A-GEM without memory evaluation): a seeded
//! uniform subset of each task, kept balanced across tasks when the memory is full (see the
//! module docs of [`crate::memory`]).

use super::full::balanced_eviction;
use super::{
    Decision, EpisodicMemory, EvalContext, Evaluator, RejectReason, ReplaceCause, SampleSource, State,
    finite, partial_shuffle,
};

impl EpisodicMemory {
    /// The decisions of offering `data` (task `task`) under [`Selection::Random`].
    pub(super) fn update_random<S: SampleSource + ?Sized>(
        &mut self,
        task: usize,
        data: &S,
        per_task: usize,
        evaluator: &dyn Evaluator,
    ) -> Vec<Decision> {
        let n = data.n_samples();
        let mut cand: Vec<usize> = (0..n).collect();
        partial_shuffle(&mut cand, per_task, &mut self.rng);
        cand.sort_unstable();
        // Scores are for display only (a random memory decides without them); there is no
        // similarity test, so a neighbourhood of an evaluator is the sample's exact state.
        let offered: Vec<(State, f64)> = cand.iter().map(|&i| data.sample(i)).collect();
        let scores = evaluator.score_task(&offered, &EvalContext { eta: 0.0, scales: [1.0; 5] });

        let mut counts = self.task_counts();
        let mut decisions = Vec::with_capacity(cand.len());
        for (c, &i) in cand.iter().enumerate() {
            let (state, action) = offered[c];
            if !finite(&state, action) {
                decisions.push(Decision::Rejected { task, sample: i, reason: RejectReason::NonFinite });
                continue;
            }
            let eval = scores[c];
            if self.entries.len() < self.config.capacity {
                let e = self.make_entry(task, i, state, action, data.history(i), eval);
                decisions.push(Decision::Inserted { entry: e.reference() });
                self.entries.push(e);
                *counts.entry(task).or_insert(0) += 1;
                continue;
            }
            // Full: balance.
            match balanced_eviction(&self.entries, &counts, task, &mut self.rng) {
                Some((pos, vt)) => {
                    let evicted = self.entries.remove(pos).reference();
                    let e = self.make_entry(task, i, state, action, data.history(i), eval);
                    decisions.push(Decision::Replaced {
                        entry: e.reference(),
                        cause: ReplaceCause::Balance,
                        evicted: vec![evicted],
                    });
                    self.entries.push(e);
                    *counts.get_mut(&vt).expect("victim present") -= 1;
                    *counts.entry(task).or_insert(0) += 1;
                }
                None => {
                    decisions.push(Decision::Rejected { task, sample: i, reason: RejectReason::QuotaReached })
                }
            }
        }
        decisions
    }
}

#[cfg(test)]
mod tests {
    use crate::memory::fixtures::*;

    #[test]
    fn random_memory_per_task_quota() {
        let mut m = random(100, 20, 7);
        for t in 0..3 {
            let before = m.len();
            m.offer_task(t, &synthetic_task(t as u64, 50));
            check_counts(&m, before);
        }
        assert_eq!(m.composition(), vec![(0, 20), (1, 20), (2, 20)]);
        for t in 0..3 {
            let idx = m.entries_of_task(t);
            let mut samples: Vec<usize> = idx.iter().map(|&i| m.entry(i).sample).collect();
            samples.dedup();
            assert_eq!(samples.len(), 20, "distinct, ascending samples");
            assert!(samples.iter().all(|&s| s < 50));
            let data = synthetic_task(t as u64, 50);
            for &i in &idx {
                let e = m.entry(i);
                assert_eq!((e.state, e.action), data[e.sample]);
            }
        }
        // A task shorter than per_task offers all of it.
        m.offer_task(3, &synthetic_task(3, 5));
        assert_eq!(m.last_update().unwrap().counts.offered, 5);
        assert_eq!(m.entries_of_task(3).len(), 5);
    }

    #[test]
    fn random_memory_capacity_is_balanced() {
        let mut m = random(30, 20, 11);
        m.offer_task(0, &synthetic_task(0, 50));
        assert_eq!(m.composition(), vec![(0, 20)]);
        m.offer_task(1, &synthetic_task(1, 50));
        check_counts(&m, 20);
        assert_eq!(m.composition(), vec![(0, 15), (1, 15)]);
        let c = m.last_update().unwrap().counts;
        assert_eq!((c.inserted, c.replaced, c.rejected, c.evicted), (10, 5, 5, 5));
        m.offer_task(2, &synthetic_task(2, 50));
        check_counts(&m, 30);
        assert_eq!(m.composition(), vec![(0, 10), (1, 10), (2, 10)]);
        assert_eq!(m.len(), 30);
        for t in 3..7 {
            m.offer_task(t, &synthetic_task(t as u64, 50));
            assert!(m.len() <= 30);
            let comp = m.composition();
            let max = comp.iter().map(|c| c.1).max().unwrap();
            let min = comp.iter().map(|c| c.1).min().unwrap();
            assert!(max - min <= 1, "{comp:?}");
        }
    }

    #[test]
    fn random_memory_is_seeded() {
        let run = |seed| {
            let mut m = random(40, 15, seed);
            for t in 0..4 {
                m.offer_task(t, &synthetic_task(t as u64, 60));
            }
            m.entries().to_vec()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
    }
}
