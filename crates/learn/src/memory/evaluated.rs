//! The evaluated selection ([`Selection::Evaluated`], memory evaluation, eq. 8-10): each
//! offered sample against the entries within `eta` of it, found by a scan or the entries'
//! [`StateIndex`], and the full rule when a novel sample meets a full memory (see the module
//! docs of [`crate::memory`]).

use super::full::{Density, FullContext, FullDecision, Novel};
use super::{
    Decision, Entry, EntryRef, EpisodicMemory, EvalContext, Evaluator, MemoryFull, MemoryOffer, RejectReason,
    ReplaceCause, SampleSource, State, finite,
};
use crate::state_index::{Metric, Standardised, StateIndex};

/// How an evaluated update finds the entries similar to an offered sample (eq. 8/10).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NeighbourSearch {
    /// Test every entry: `O(entries)` per sample; the reference.
    Scan,
    /// Ask the entries' [`StateIndex`] for those within `eta` (exact), then sort them into
    /// position order: the scan's result, to the bit, at a fraction of its cost.
    Index,
}

impl EpisodicMemory {
    /// The decisions of offering `data` (task `task`) under [`Selection::Evaluated`]'s `rules`.
    pub(super) fn update_evaluated<S: SampleSource + ?Sized>(
        &mut self,
        task: usize,
        data: &S,
        rules: &EvaluatedRules,
        evaluator: &dyn Evaluator,
        search: NeighbourSearch,
    ) -> Vec<Decision> {
        let (eta, scales) = (rules.eta, &rules.scales);
        let metric = Standardised::new(scales);
        let n = data.n_samples();
        let order = rules.offer.indices(n, &mut self.rng);
        let all: Vec<(State, f64)> = (0..n).map(|i| data.sample(i)).collect();
        let scores = evaluator.score_task(&all, &EvalContext { eta, scales: *scales });
        let full_rule = rules.full.rule();
        let mut idx = self.kept.take_for(&self.entries, &metric).unwrap_or_else(|| {
            let mut index = StateIndex::new(metric);
            index.extend(self.entries.iter().map(|e| (e.id, 0, e.state)));
            Indexes { index, density: None }
        });
        // One tree for the update's queries (a kept forest has gathered trees and removed points).
        idx.index.compact();
        let mut decisions = Vec::with_capacity(order.len());
        let mut similar: Vec<usize> = Vec::new();
        for &i in &order {
            let (state, action) = all[i];
            let eval = scores.get(i).copied().unwrap_or(f64::NAN);
            if !finite(&state, action) || !eval.is_finite() {
                decisions.push(Decision::Rejected { task, sample: i, reason: RejectReason::NonFinite });
                continue;
            }
            // Eq. 8 / 10: similar entries (standardised squared distance <= eta), ascending.
            similar.clear();
            match search {
                NeighbourSearch::Index => {
                    idx.index.within(&state, eta, |id, _| similar.push(self.position_of(id)));
                    similar.sort_unstable();
                }
                NeighbourSearch::Scan => similar.extend(
                    (0..self.entries.len()).filter(|&p| metric.dist(&state, &self.entries[p].state) <= eta),
                ),
            }

            if similar.is_empty() {
                // Eq. 8: novel.
                if self.entries.len() < self.config.capacity {
                    let e = self.make_entry(task, i, state, action, data.history(i), eval);
                    decisions.push(Decision::Inserted { entry: e.reference() });
                    self.push_indexed(e, &mut idx);
                    continue;
                }
                // Full: the configured rule (`learner.memory_full`).
                if full_rule.needs_density() && idx.density.is_none() {
                    idx.density = Some(Density::new(&self.entries, &idx.index));
                }
                let mut ctx = FullContext {
                    entries: &self.entries,
                    rng: &mut self.rng,
                    density: idx.density.as_ref(),
                    index: &idx.index,
                };
                match full_rule.decide(&mut ctx, &Novel { task, state, eval }) {
                    FullDecision::Evict { position, cause } => {
                        let evicted = self.remove_indexed(position, &mut idx);
                        let e = self.make_entry(task, i, state, action, data.history(i), eval);
                        decisions.push(Decision::Replaced {
                            entry: e.reference(),
                            cause,
                            evicted: vec![evicted],
                        });
                        self.push_indexed(e, &mut idx);
                    }
                    FullDecision::Reject(reason) => {
                        decisions.push(Decision::Rejected { task, sample: i, reason })
                    }
                }
                continue;
            }

            // Eq. 9: the best old member of S_k (lowest EVAL; ties: oldest = first position).
            let best = similar
                .iter()
                .copied()
                .fold(similar[0], |b, p| if self.entries[p].eval < self.entries[b].eval { p } else { b });
            if eval < self.entries[best].eval {
                // The new sample wins: every similar entry leaves.
                let evicted = self.remove_positions(&similar, None, &mut idx);
                let e = self.make_entry(task, i, state, action, data.history(i), eval);
                decisions.push(Decision::Replaced {
                    entry: e.reference(),
                    cause: ReplaceCause::Similar,
                    evicted,
                });
                self.push_indexed(e, &mut idx);
            } else {
                let by = self.entries[best].reference();
                let collapsed = self.remove_positions(&similar, Some(best), &mut idx);
                decisions.push(Decision::Rejected {
                    task,
                    sample: i,
                    reason: RejectReason::Dominated { by, collapsed },
                });
            }
        }
        self.kept.keep(&self.entries, idx);
        decisions
    }

    /// Append `e` (its id above every other) and record it in the indexes.
    fn push_indexed(&mut self, e: Entry, idx: &mut Indexes) {
        idx.index.insert(e.id, 0, &e.state);
        self.entries.push(e);
        if let Some(d) = &mut idx.density {
            d.pushed(&self.entries, &idx.index);
        }
    }

    /// Remove the entry at position `p`, also from the indexes.
    fn remove_indexed(&mut self, p: usize, idx: &mut Indexes) -> EntryRef {
        let e = self.entries.remove(p);
        idx.index.remove(e.id, &e.state);
        if let Some(d) = &mut idx.density {
            d.removed(&self.entries, p, e.id, &idx.index);
        }
        e.reference()
    }

    /// Position of the entry with `id`: a binary search, since entries are in ascending id
    /// order (a scan if a restored memory broke that order).
    ///
    /// # Panics
    /// If no entry has that id (the index holds only present ids).
    fn position_of(&self, id: u64) -> usize {
        self.entries.binary_search_by_key(&id, |e| e.id).unwrap_or_else(|_| {
            self.entries.iter().position(|e| e.id == id).expect("the index holds only present ids")
        })
    }

    /// Remove the entries at the ascending `positions`, except `keep` (also from the indexes):
    /// one shift of the tail per entry for a few (or whenever the density table is kept), one
    /// O(len) pass for more.
    fn remove_positions(
        &mut self,
        positions: &[usize],
        keep: Option<usize>,
        idx: &mut Indexes,
    ) -> Vec<EntryRef> {
        let mut removed = Vec::with_capacity(positions.len());
        let leaving = positions.iter().filter(|&&p| Some(p) != keep).count();
        if leaving == 0 {
            return removed;
        }
        if leaving <= FEW_REMOVALS || idx.density.is_some() {
            // A shift of the tail per removal (the usual case: one similar entry) beats a
            // visit of every entry.
            for &p in positions.iter().rev().filter(|&&p| Some(p) != keep) {
                removed.push(self.remove_indexed(p, idx));
            }
            removed.reverse();
            return removed;
        }
        let mut next = 0; // index into positions
        let mut pos = 0; // position of the entry being visited
        let index = &mut idx.index;
        self.entries.retain(|e| {
            let here = pos;
            pos += 1;
            if next < positions.len() && positions[next] == here {
                next += 1;
                if Some(here) != keep {
                    removed.push(e.reference());
                    index.remove(e.id, &e.state);
                    return false;
                }
            }
            true
        });
        removed
    }
}

/// The rules of an evaluated update (the fields of [`Selection::Evaluated`]).
pub(super) struct EvaluatedRules {
    pub(super) eta: f64,
    pub(super) scales: State,
    pub(super) full: MemoryFull,
    pub(super) offer: MemoryOffer,
}

/// What an evaluated update keeps beside the entries: their index (eq. 8/10's search, the full
/// rules' nearest entries) and, once a full rule needs it, the nearest-neighbour table.
#[derive(Clone, Debug)]
pub(super) struct Indexes {
    index: StateIndex<Standardised>,
    density: Option<Density>,
}

/// The last evaluated update's [`Indexes`], kept for the next update: a full memory then starts
/// from its table instead of one nearest query per entry. Used only for exactly the entries
/// (ids and states, to the bit) and the metric it was left with, so a memory changed in
/// between (restored, edited) builds afresh; both give the same decisions, since every query
/// is exact with ties to the lowest id. Transient: never saved, not compared.
#[derive(Clone, Debug, Default)]
pub(super) struct KeptIndexes(Option<(Vec<Fingerprint>, Indexes)>);

/// An entry's id and its state's bits.
type Fingerprint = (u64, [u64; 5]);

impl KeptIndexes {
    fn fingerprint(entries: &[Entry]) -> impl Iterator<Item = Fingerprint> + '_ {
        entries.iter().map(|e| (e.id, e.state.map(f64::to_bits)))
    }

    /// The kept indexes, if they are of `entries` under `metric`.
    fn take_for(&mut self, entries: &[Entry], metric: &Standardised) -> Option<Indexes> {
        let (of, idx) = self.0.take()?;
        let same = of.len() == entries.len() && of.iter().copied().eq(Self::fingerprint(entries));
        (same && idx.index.metric() == metric).then_some(idx)
    }

    fn keep(&mut self, entries: &[Entry], idx: Indexes) {
        self.0 = Some((Self::fingerprint(entries).collect(), idx));
    }
}

/// Up to this many evictions at once are done by [`Vec::remove`], more by one pass.
const FEW_REMOVALS: usize = 4;

#[cfg(test)]
mod tests {
    use crate::memory::fixtures::*;
    use crate::memory::*;
    use crate::state_index::{Metric, Standardised};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A full coverage memory that keeps its indexes from one update to the next decides as one
    /// that builds them afresh every time; the kept table is used (it exists after the memory
    /// fills) and refused for entries that changed in between.
    #[test]
    fn kept_indexes_decide_as_fresh_ones() {
        let config = MemoryConfig {
            capacity: 80,
            selection: Selection::Evaluated {
                eta: 0.02,
                scales: ONES,
                full: MemoryFull::Coverage,
                offer: MemoryOffer { order: OfferOrder::Shuffled, quota: None },
            },
            eval: Eval::SteeringEffort,
            seed: 3,
        };
        let (mut kept, mut fresh) =
            (EpisodicMemory::new(config).unwrap(), EpisodicMemory::new(config).unwrap());
        let mut used = 0;
        for k in 0..8 {
            let data = synthetic_task(k as u64, 300);
            if kept.kept.0.as_ref().is_some_and(|(_, i)| i.density.is_some()) {
                used += 1;
            }
            fresh.kept = Default::default();
            let a = kept.offer_task(k, &data).clone();
            let b = fresh.offer_task(k, &data).clone();
            assert_eq!(a, b, "task {k}");
            assert_eq!(kept.entries(), fresh.entries(), "task {k}");
        }
        assert!(used >= 4, "the kept table was used in {used} updates");
        let metric = Standardised::new(&ONES);
        let mut moved = kept.entries().to_vec();
        moved[5].state[0] += 1e-9;
        assert!(kept.kept.clone().take_for(kept.entries(), &metric).is_some());
        assert!(kept.kept.clone().take_for(&moved, &metric).is_none(), "a moved entry");
        assert!(kept.kept.clone().take_for(&moved[1..], &metric).is_none(), "one fewer");
        let entries = kept.entries().to_vec();
        assert!(kept.kept.take_for(&entries, &Standardised::new(&[2.0; 5])).is_none(), "another metric");
    }

    #[test]
    fn far_samples_are_inserted() {
        let mut m = evaluated(10, 1.0);
        // Neighbours are 1.01 apart: squared distance 1.0201 > eta = 1, so all three are novel.
        let data = vec![(at(0.0), 0.1), (at(1.01), 0.2), (at(2.02), 0.3)];
        m.offer_task(0, &data);
        assert_eq!(m.len(), 3);
        let u = m.last_update().unwrap();
        assert!(u.decisions.iter().all(|d| matches!(d, Decision::Inserted { .. })));
        assert_eq!(u.counts.inserted, 3);
        check_counts(&m, 0);

        // With scale 2 on x the same points are within eta = 1 of each other: standardisation
        // is applied.
        let mut m2 = EpisodicMemory::new(MemoryConfig {
            capacity: 10,
            selection: Selection::evaluated(1.0, [2.0, 1.0, 1.0, 1.0, 1.0]),
            eval: Eval::SteeringEffort,
            seed: 0,
        })
        .unwrap();
        m2.offer_task(0, &data);
        assert_eq!(m2.len(), 2, "0.0 and 1.01 are similar after scaling; 2.02 is not similar to 0.0");
    }

    #[test]
    fn close_new_better_replaces() {
        let mut m = evaluated(10, 0.5);
        m.offer_task(0, &vec![(at(0.0), 0.2)]);
        let old = m.entries()[0].reference();
        m.offer_task(1, &vec![(at(0.1), -0.1)]);
        assert_eq!(m.len(), 1);
        assert_eq!(m.entries()[0].task, 1);
        assert_eq!(m.entries()[0].action, -0.1);
        let u = m.last_update().unwrap();
        match &u.decisions[0] {
            Decision::Replaced { entry, cause, evicted } => {
                assert_eq!((entry.task, entry.sample), (1, 0));
                assert_eq!(*cause, ReplaceCause::Similar);
                assert_eq!(evicted, &vec![old]);
            }
            d => panic!("expected Replaced, got {d:?}"),
        }
        assert_eq!(u.counts, Counts { offered: 1, inserted: 0, replaced: 1, rejected: 0, evicted: 1 });
        let ev = u.decisions[0].evictions();
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0].0.task, 1);
        assert_eq!(ev[0].1, old);
        check_counts(&m, 1);
    }

    #[test]
    fn close_old_better_rejects() {
        let mut m = evaluated(10, 0.5);
        m.offer_task(0, &vec![(at(0.0), 0.1)]);
        let old = m.entries()[0].clone();
        m.offer_task(1, &vec![(at(0.1), 0.3)]);
        assert_eq!(m.entries(), std::slice::from_ref(&old));
        let u = m.last_update().unwrap();
        assert_eq!(
            u.decisions[0],
            Decision::Rejected {
                task: 1,
                sample: 0,
                reason: RejectReason::Dominated { by: old.reference(), collapsed: vec![] },
            }
        );
        assert_eq!(u.counts.rejected, 1);
        check_counts(&m, 1);

        // A tie keeps the incumbent.
        m.offer_task(2, &vec![(at(0.05), -0.1)]);
        assert_eq!(m.entries(), &[old]);
    }

    #[test]
    fn similar_entries_collapse_into_best() {
        // Two entries at -0.8 and +0.8 (2.56 apart > eta = 1), one far away at 10.
        let base = vec![(at(-0.8), 0.05), (at(0.8), 0.3), (at(10.0), 0.5)];

        // (a) New sample at 0 (0.64 from both) is the best: it evicts both.
        let mut m = evaluated(10, 1.0);
        m.offer_task(0, &base);
        assert_eq!(m.len(), 3);
        let refs: Vec<EntryRef> = m.entries().iter().map(Entry::reference).collect();
        m.offer_task(1, &vec![(at(0.0), 0.01)]);
        assert_eq!(m.len(), 2);
        assert_eq!(m.entries()[0].reference(), refs[2]);
        assert_eq!(m.entries()[1].task, 1);
        match &m.last_update().unwrap().decisions[0] {
            Decision::Replaced { evicted, cause: ReplaceCause::Similar, .. } => {
                assert_eq!(evicted, &vec![refs[0], refs[1]]);
            }
            d => panic!("expected Replaced, got {d:?}"),
        }
        check_counts(&m, 3);

        // (b) The entry at -0.8 is the best: the new one is rejected, +0.8 collapses into it.
        let mut m = evaluated(10, 1.0);
        m.offer_task(0, &base);
        m.offer_task(1, &vec![(at(0.0), 0.2)]);
        assert_eq!(m.len(), 2);
        assert_eq!(m.entries()[0].reference(), refs[0]);
        assert_eq!(m.entries()[1].reference(), refs[2]);
        let d = &m.last_update().unwrap().decisions[0];
        assert_eq!(
            d,
            &Decision::Rejected {
                task: 1,
                sample: 0,
                reason: RejectReason::Dominated { by: refs[0], collapsed: vec![refs[1]] },
            }
        );
        assert_eq!(d.evictions(), vec![(refs[0], refs[1])]);
        let c = m.last_update().unwrap().counts;
        assert_eq!((c.rejected, c.evicted), (1, 1));
        check_counts(&m, 3);
    }

    #[test]
    fn evaluated_capacity_rule() {
        let mut m = evaluated(3, 0.1);
        // Far apart samples with EVAL 0.09, 0.16, 0.04.
        m.offer_task(0, &vec![(at(0.0), 0.3), (at(5.0), 0.4), (at(10.0), 0.2)]);
        assert_eq!(m.len(), 3);
        // Novel, EVAL 0.25 >= highest 0.16: rejected (Full). Novel, EVAL 0.01: replaces the 0.4.
        m.offer_task(1, &vec![(at(15.0), 0.5), (at(20.0), 0.1)]);
        assert_eq!(m.len(), 3);
        let u = m.last_update().unwrap();
        match &u.decisions[0] {
            Decision::Rejected { reason: RejectReason::Full { highest: Some(h) }, .. } => {
                assert_eq!((h.task, h.sample), (0, 1));
            }
            d => panic!("expected Full, got {d:?}"),
        }
        match &u.decisions[1] {
            Decision::Replaced { cause: ReplaceCause::Capacity, evicted, .. } => {
                assert_eq!((evicted[0].task, evicted[0].sample), (0, 1));
            }
            d => panic!("expected Capacity replacement, got {d:?}"),
        }
        let actions: Vec<f64> = m.entries().iter().map(|e| e.action).collect();
        assert_eq!(actions, vec![0.3, 0.2, 0.1]);
        check_counts(&m, 3);

        // Capacity 0: everything rejected.
        let mut z = evaluated(0, 0.1);
        z.offer_task(0, &vec![(at(0.0), 0.3)]);
        assert!(z.is_empty());
        assert!(matches!(
            z.last_update().unwrap().decisions[0],
            Decision::Rejected { reason: RejectReason::Full { highest: None }, .. }
        ));
    }

    #[test]
    fn evaluated_invariants_on_a_stream() {
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let eta = 0.05;
        let mut m = EpisodicMemory::new(MemoryConfig {
            capacity: 150,
            selection: Selection::evaluated(eta, scales),
            eval: Eval::SteeringEffort,
            seed: 0,
        })
        .unwrap();
        let metric = Standardised::new(&scales);
        for t in 0..6 {
            let before = m.len();
            let data = synthetic_task(100 + t as u64, 400);
            m.offer_task(t, &data);
            check_counts(&m, before);
            assert_eq!(m.last_update().unwrap().counts.offered, 400);
            // Any two entries are more than eta apart; ids strictly increasing.
            let e = m.entries();
            for a in 0..e.len() {
                for b in a + 1..e.len() {
                    assert!(metric.dist(&e[a].state, &e[b].state) > eta);
                }
                if a > 0 {
                    assert!(e[a - 1].id < e[a].id);
                }
                assert_eq!(e[a].eval, e[a].action * e[a].action);
            }
        }
        assert_eq!(m.len(), 150, "the stream is dense enough to fill the memory");
        let sum: usize = m.composition().iter().map(|(_, c)| c).sum();
        assert_eq!(sum, m.len());
        let last = m.counts_for_task(5);
        assert_eq!(last, m.last_update().unwrap().counts);
        assert!(last.replaced > 0 && last.rejected > 0);
    }

    /// A stream of tasks whose states sit on a coarse lattice plus small noise, so that many
    /// samples fall within `eta` of each other (and on cell borders), with actions from a few
    /// values, so that EVAL ties happen.
    fn clustered_task(rng: &mut ChaCha8Rng, scales: &State, n: usize) -> Vec<(State, f64)> {
        (0..n)
            .map(|_| {
                let s = std::array::from_fn(|k| {
                    scales[k] * (rng.random_range(-4..4) as f64 * 0.05 + rng.random_range(-0.03..0.03))
                });
                (s, [0.0, 0.1, -0.1, 0.2][rng.random_range(0..4)])
            })
            .collect()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// The index search gives the scan's memory and decision log, bit for bit: on dense
        /// clustered streams, with ties in EVAL, a full memory and every threshold kind.
        #[test]
        fn index_search_equals_the_scan(seed in 0u64..1_000_000, eta_pick in 0usize..6, capacity in 1usize..400) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let eta = [0.0, 1e-9, 1e-4, 1e-3, 0.02, 3.0][eta_pick];
            let scales: State = std::array::from_fn(|_| rng.random_range(0.05..20.0));
            let config = MemoryConfig { capacity, selection: Selection::evaluated(eta, scales), eval: Eval::SteeringEffort, seed };
            let mut indexed = EpisodicMemory::new(config).unwrap();
            let mut scan = indexed.clone();
            for t in 0..4 {
                let data = clustered_task(&mut rng, &scales, 300);
                indexed.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Index);
                scan.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Scan);
                proptest::prop_assert_eq!(indexed.entries(), scan.entries());
                proptest::prop_assert_eq!(indexed.updates(), scan.updates());
            }
        }
    }

    #[test]
    fn index_search_equals_the_scan_on_spread_data() {
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let config = MemoryConfig {
            capacity: 700,
            selection: Selection::evaluated(0.01, scales),
            eval: Eval::SteeringEffort,
            seed: 0,
        };
        let mut indexed = EpisodicMemory::new(config).unwrap();
        let mut scan = indexed.clone();
        for t in 0..5 {
            let data = synthetic_task(200 + t as u64, 1500);
            indexed.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Index);
            scan.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Scan);
        }
        assert_eq!(indexed.entries(), scan.entries());
        assert_eq!(indexed.updates(), scan.updates());
        // Every kind of decision was taken (so every path of the update met the index).
        let (first, last) = (indexed.counts_for_task(0), indexed.counts_for_task(4));
        assert!(first.inserted > 0 && last.replaced > 0 && last.rejected > 0, "{first:?} {last:?}");
        assert_eq!(indexed.len(), 700);
    }

    /// `memory_full = "balanced"` in an evaluated memory: once full, each task's share stays
    /// within one entry of the others' (every task offers plenty of novel samples), the
    /// evictions are `Balance` ones, and the log validates.
    #[test]
    fn evaluated_balanced_rule_keeps_tasks_level() {
        let mut m = EpisodicMemory::new(MemoryConfig {
            capacity: 90,
            selection: Selection::Evaluated {
                eta: 1e-6,
                scales: ONES,
                full: MemoryFull::Balanced,
                offer: MemoryOffer { order: OfferOrder::Shuffled, quota: Some(200) },
            },
            eval: Eval::SteeringEffort,
            seed: 3,
        })
        .unwrap();
        for k in 0..5 {
            let data = synthetic_task(k as u64 + 40, 500);
            m.offer_task(k, &data);
            let u = m.last_update().unwrap();
            assert_eq!(u.counts.offered, 200, "the quota");
            let counts: Vec<usize> = m.composition().iter().map(|(_, c)| *c).collect();
            if k >= 2 {
                assert_eq!(m.len(), 90);
                let (lo, hi) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
                assert!(hi - lo <= 1, "task {k}: {counts:?}");
                assert!(
                    u.decisions
                        .iter()
                        .any(|d| matches!(d, Decision::Replaced { cause: ReplaceCause::Balance, .. }))
                );
                assert!(
                    !u.decisions
                        .iter()
                        .any(|d| matches!(d, Decision::Replaced { cause: ReplaceCause::Capacity, .. }))
                );
            }
        }
        assert_eq!(m.validate(&[500; 5], &[0, 1, 2, 3, 4], "m"), Ok(()));
        let mut bad = m.clone();
        bad.updates[1].decisions.pop();
        assert_eq!(bad.validate(&[500; 5], &[0, 1, 2, 3, 4], "m").unwrap_err().0, "m.updates[1].decisions");
    }
}
