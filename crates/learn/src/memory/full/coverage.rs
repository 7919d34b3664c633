//! Coverage-keeping eviction: a full memory gives up its densest spot for a farther sample.

use super::{FullContext, FullDecision, FullRule, Novel};
use crate::memory::{Entry, RejectReason, ReplaceCause, State, sq_dist_weighted};

/// Let `d(x)` be the standardised squared distance from the novel sample to its nearest entry
/// and `(p, q)` the closest pair of entries, `d_pq` apart. If `d(x) > d_pq`, the one of `p`,
/// `q` with the higher EVAL (ties: the older) is evicted ([`ReplaceCause::Coverage`]); else
/// the sample is rejected ([`RejectReason::Crowded`]). Each eviction raises (or keeps) the
/// smallest spacing of the memory: a greedy max-min selection, so the memory covers the state
/// space the experience reached, cornering as much as straight driving.
#[derive(Clone, Copy, Debug, Default)]
pub struct Coverage;

impl FullRule for Coverage {
    fn needs_density(&self) -> bool {
        true
    }

    fn decide(&self, ctx: &mut FullContext<'_>, novel: &Novel) -> FullDecision {
        let density = ctx.density.expect("the coverage rule asked for the density");
        let entries = ctx.entries;
        let nearest = nearest(entries, &novel.state, ctx.weights, None);
        match (density.closest(), nearest) {
            (Some((p, d_pq)), Some((_, d_x))) if d_x > d_pq => {
                let q = density.neighbour_position(entries, p);
                let (older, newer) = if entries[p].id < entries[q].id { (p, q) } else { (q, p) };
                let position = if entries[newer].eval > entries[older].eval { newer } else { older };
                FullDecision::Evict { position, cause: ReplaceCause::Coverage }
            }
            _ => FullDecision::Reject(RejectReason::Crowded {
                nearest: nearest.map(|(p, _)| entries[p].reference()),
            }),
        }
    }
}

/// `(position, squared distance)` of the entry nearest to `state` (ties: the first), skipping
/// position `skip`; `None` without such an entry.
fn nearest(entries: &[Entry], state: &State, w: &State, skip: Option<usize>) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (p, e) in entries.iter().enumerate() {
        if Some(p) == skip {
            continue;
        }
        let d = sq_dist_weighted(state, &e.state, w);
        if best.is_none_or(|(_, b)| d < b) {
            best = Some((p, d));
        }
    }
    best
}

/// The nearest neighbour of every entry, kept up to date while an update inserts and evicts:
/// `nn[i] = (squared distance, id)` of entry `i`'s nearest other entry (ties: the first in
/// position order), `(inf, u64::MAX)` for a lone entry. Transient: built when a full memory
/// first needs it within an update, never saved.
#[derive(Clone, Debug, Default)]
pub struct Density {
    nn: Vec<(f64, u64)>,
    weights: State,
}

impl Density {
    /// The table of `entries` (O(n^2) distances).
    pub(crate) fn new(entries: &[Entry], weights: &State) -> Self {
        let nn = (0..entries.len()).map(|i| Self::neighbour_of(entries, i, weights)).collect();
        Density { nn, weights: *weights }
    }

    fn neighbour_of(entries: &[Entry], i: usize, w: &State) -> (f64, u64) {
        nearest(entries, &entries[i].state, w, Some(i))
            .map_or((f64::INFINITY, u64::MAX), |(p, d)| (d, entries[p].id))
    }

    /// `(position, squared distance)` of the entry whose nearest neighbour is closest (one end
    /// of the closest pair; ties: the first), `None` with fewer than two entries.
    pub fn closest(&self) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (p, &(d, _)) in self.nn.iter().enumerate() {
            if d.is_finite() && best.is_none_or(|(_, b)| d < b) {
                best = Some((p, d));
            }
        }
        best
    }

    /// Position of the nearest neighbour of the entry at `p`.
    pub fn neighbour_position(&self, entries: &[Entry], p: usize) -> usize {
        let id = self.nn[p].1;
        entries.iter().position(|e| e.id == id).expect("the neighbour is an entry")
    }

    /// `entries` just got a new last entry.
    pub(crate) fn pushed(&mut self, entries: &[Entry]) {
        let new = entries.len() - 1;
        let (s, id) = (entries[new].state, entries[new].id);
        for (i, e) in entries[..new].iter().enumerate() {
            let d = sq_dist_weighted(&e.state, &s, &self.weights);
            if d < self.nn[i].0 {
                self.nn[i] = (d, id);
            }
        }
        self.nn.push(Self::neighbour_of(entries, new, &self.weights));
    }

    /// The entry at `position`, id `id`, was just removed from `entries`.
    pub(crate) fn removed(&mut self, entries: &[Entry], position: usize, id: u64) {
        self.nn.remove(position);
        for i in 0..entries.len() {
            if self.nn[i].1 == id {
                self.nn[i] = Self::neighbour_of(entries, i, &self.weights);
            }
        }
    }

    /// The table equals one built afresh (for tests).
    #[cfg(test)]
    pub(crate) fn is_fresh(&self, entries: &[Entry]) -> bool {
        let fresh = Density::new(entries, &self.weights);
        fresh.nn.iter().zip(&self.nn).all(|(a, b)| a.0.to_bits() == b.0.to_bits())
            && fresh.nn.len() == self.nn.len()
    }
}

#[cfg(test)]
mod tests {
    use crate::memory::{
        Decision, EpisodicMemory, Eval, MemoryConfig, MemoryFull, MemoryOffer, NeighbourSearch, OfferOrder,
        ReplaceCause, Selection, State, sq_dist_weighted,
    };
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn min_spacing(m: &EpisodicMemory) -> f64 {
        let e = m.entries();
        let w = [1.0; 5];
        let mut d = f64::INFINITY;
        for i in 0..e.len() {
            for j in i + 1..e.len() {
                d = d.min(sq_dist_weighted(&e[i].state, &e[j].state, &w));
            }
        }
        d
    }

    /// Random clustered tasks through a small full memory: every coverage eviction keeps the
    /// memory's smallest spacing from falling (the sample lies farther out than the closest
    /// pair, one of which leaves), the table the rule reads equals a fresh one after every
    /// update (checked through the scan and grid searches giving one log), and the log
    /// validates.
    #[test]
    fn coverage_evictions_never_shrink_the_spacing() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let tasks: Vec<Vec<(State, f64)>> = (0..6)
            .map(|k| {
                (0..400)
                    .map(|_| {
                        let c = k as f64 * 0.3;
                        let s: State = std::array::from_fn(|_| c + rng.random_range(-0.5..0.5));
                        (s, rng.random_range(-0.2..0.2))
                    })
                    .collect()
            })
            .collect();
        let config = |search_seed| MemoryConfig {
            capacity: 60,
            selection: Selection::Evaluated {
                eta: 0.01,
                scales: [1.0; 5],
                full: MemoryFull::Coverage,
                offer: MemoryOffer { order: OfferOrder::Shuffled, quota: None },
            },
            eval: Eval::SteeringEffort,
            seed: search_seed,
        };
        let (mut grid, mut scan) =
            (EpisodicMemory::new(config(4)).unwrap(), EpisodicMemory::new(config(4)).unwrap());
        let mut coverage_evictions = 0;
        for (k, t) in tasks.iter().enumerate() {
            let before = min_spacing(&grid);
            let full_before = grid.len() == grid.capacity();
            let u = grid.offer_task_searching(k, t, &Eval::SteeringEffort, NeighbourSearch::Grid).clone();
            scan.offer_task_searching(k, t, &Eval::SteeringEffort, NeighbourSearch::Scan);
            assert_eq!(grid.entries(), scan.entries(), "task {k}");
            let n = u
                .decisions
                .iter()
                .filter(|d| matches!(d, Decision::Replaced { cause: ReplaceCause::Coverage, .. }))
                .count();
            coverage_evictions += n;
            let similar = u
                .decisions
                .iter()
                .any(|d| matches!(d, Decision::Replaced { cause: ReplaceCause::Similar, .. }));
            if full_before && !similar {
                assert!(min_spacing(&grid) >= before, "task {k}: {before} -> {}", min_spacing(&grid));
            }
            let density = super::Density::new(grid.entries(), &[1.0; 5]);
            assert!(density.is_fresh(grid.entries()));
        }
        assert!(coverage_evictions > 0, "the rule was exercised");
        let lens = vec![400; 6];
        assert_eq!(grid.validate(&lens, &(0..6).collect::<Vec<_>>(), "m"), Ok(()));
    }

    /// The table kept through pushes and removals equals one built afresh.
    #[test]
    fn the_density_table_follows_pushes_and_removals() {
        let mut m = EpisodicMemory::new(MemoryConfig {
            capacity: 100,
            selection: Selection::evaluated(0.0, [1.0; 5]),
            eval: Eval::Zero,
            seed: 0,
        })
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let data: Vec<(State, f64)> =
            (0..40).map(|_| (std::array::from_fn(|_| rng.random_range(0.0..1.0)), 0.0)).collect();
        m.offer_task(0, &data);
        let w = [1.0; 5];
        let mut entries = m.entries().to_vec();
        let mut d = super::Density::new(&entries, &w);
        for step in 0..30 {
            if step % 3 == 2 {
                let mut e = entries[0].clone();
                e.id = 1000 + step;
                e.state = std::array::from_fn(|_| rng.random_range(0.0..1.0));
                entries.push(e);
                d.pushed(&entries);
            } else {
                let p = rng.random_range(0..entries.len());
                let id = entries.remove(p).id;
                d.removed(&entries, p, id);
            }
            assert!(d.is_fresh(&entries), "step {step}");
        }
    }
}
