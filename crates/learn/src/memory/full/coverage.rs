//! Coverage-keeping eviction: a full memory gives up its densest spot for a farther sample.

use super::{FullContext, FullDecision, FullRule, Novel};
use crate::memory::{Entry, RejectReason, ReplaceCause, State};
use crate::state_index::{Among, Metric, Neighbour, Standardised, StateIndex};
use std::collections::BTreeSet;

/// Let `d(x)` be the standardised squared distance from the novel sample to its nearest entry
/// and `(p, q)` the closest pair of entries, `d_pq` apart. If `d(x) > d_pq`, the one of `p`,
/// `q` with the higher EVAL (ties: the older) is evicted ([`ReplaceCause::Coverage`]); else
/// the sample is rejected ([`RejectReason::Crowded`]). Each eviction raises (or keeps) the
/// smallest spacing of the memory: a greedy max-min selection, so the memory covers the state
/// space the experience reached, cornering as much as straight driving. Nearest entries are
/// the index's (ties: the oldest).
#[derive(Clone, Copy, Debug, Default)]
pub struct Coverage;

impl FullRule for Coverage {
    fn needs_density(&self) -> bool {
        true
    }

    fn decide(&self, ctx: &mut FullContext<'_>, novel: &Novel) -> FullDecision {
        let density = ctx.density.expect("the coverage rule asked for the density");
        let entries = ctx.entries;
        let nearest = ctx.index.nearest(&novel.state, &Among::ALL, None);
        match (density.closest(entries), nearest) {
            (Some((p, d_pq)), Some(x)) if x.dist > d_pq => {
                let q = density.neighbour_position(entries, p);
                let (older, newer) = if entries[p].id < entries[q].id { (p, q) } else { (q, p) };
                let position = if entries[newer].eval > entries[older].eval { newer } else { older };
                FullDecision::Evict { position, cause: ReplaceCause::Coverage }
            }
            _ => FullDecision::Reject(RejectReason::Crowded {
                nearest: nearest.map(|x| entries[position(entries, x.id)].reference()),
            }),
        }
    }
}

/// `out[i] = d(s_i, x)` for the states `s_i` in `columns` (`columns[k][i]`), each the sum of
/// the metric's terms `w_k (s_ik - x_k)^2` added in coordinate order from 0, as
/// [`Metric::dist`] adds them: the same bits, several entries per instruction where the CPU
/// has AVX2 (no fused multiply-add either way).
fn distances(columns: &[Vec<f64>; 5], x: &State, metric: &Standardised, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::mlp::has_avx2() {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { distances_avx2(columns, x, metric, out) };
    }
    distances_portable(columns, x, metric, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn distances_avx2(columns: &[Vec<f64>; 5], x: &State, metric: &Standardised, out: &mut [f64]) {
    distances_portable(columns, x, metric, out)
}

#[inline(always)]
fn distances_portable(columns: &[Vec<f64>; 5], x: &State, metric: &Standardised, out: &mut [f64]) {
    let n = out.len();
    let [c0, c1, c2, c3, c4] = columns;
    let (c0, c1, c2, c3, c4) = (&c0[..n], &c1[..n], &c2[..n], &c3[..n], &c4[..n]);
    for i in 0..n {
        let mut d = 0.0;
        d += metric.term(0, c0[i] - x[0]);
        d += metric.term(1, c1[i] - x[1]);
        d += metric.term(2, c2[i] - x[2]);
        d += metric.term(3, c3[i] - x[3]);
        d += metric.term(4, c4[i] - x[4]);
        out[i] = d;
    }
}

/// Position of the entry with `id` (entries are in ascending id order).
fn position(entries: &[Entry], id: u64) -> usize {
    entries.binary_search_by_key(&id, |e| e.id).expect("the index holds only present ids")
}

/// The nearest neighbour of every entry, kept up to date while an update inserts and evicts:
/// `nn[i] = (squared distance, id)` of entry `i`'s nearest other entry (ties: the oldest),
/// `(inf, u64::MAX)` for a lone entry; and the finite distances ordered with their entry's id,
/// so the closest pair is the first of them, not a scan. Transient: built when a full memory
/// first needs it within an update, never saved.
#[derive(Clone, Debug, Default)]
pub struct Density {
    nn: Vec<(f64, u64)>,
    /// `(distance's bits, entry id)` of every finite `nn` entry: a squared distance is +0 or
    /// positive, so its bits order as its value, and among equal distances the older entry
    /// (the smaller id, the earlier position) comes first.
    order: BTreeSet<(u64, u64)>,
    /// The entries' states by coordinate (`columns[k][i]` = coordinate k of entry i), so the
    /// distances of every entry to a new one are computed a coordinate at a time, in the
    /// metric's order of terms, several entries per instruction.
    columns: [Vec<f64>; 5],
    /// Scratch for those distances.
    scratch: Vec<f64>,
}

impl Density {
    /// The table of `entries`, indexed by `index` (one nearest query per entry).
    pub(crate) fn new(entries: &[Entry], index: &StateIndex<Standardised>) -> Self {
        let nn: Vec<(f64, u64)> = entries.iter().map(|e| Self::neighbour_of(e, index)).collect();
        let order = entries.iter().zip(&nn).filter_map(|(e, n)| Self::key(e.id, n.0)).collect();
        let columns = std::array::from_fn(|k| entries.iter().map(|e| e.state[k]).collect());
        Density { nn, order, columns, scratch: Vec::new() }
    }

    fn neighbour_of(e: &Entry, index: &StateIndex<Standardised>) -> (f64, u64) {
        index
            .nearest(&e.state, &Among { except: Some(e.id), ..Among::ALL }, None)
            .map_or((f64::INFINITY, u64::MAX), |n| (n.dist, n.id))
    }

    fn key(id: u64, d: f64) -> Option<(u64, u64)> {
        d.is_finite().then_some((d.to_bits(), id))
    }

    /// Entry `id` at position `i` gets the nearest neighbour `to`.
    fn set(&mut self, i: usize, id: u64, to: (f64, u64)) {
        if let Some(k) = Self::key(id, self.nn[i].0) {
            self.order.remove(&k);
        }
        if let Some(k) = Self::key(id, to.0) {
            self.order.insert(k);
        }
        self.nn[i] = to;
    }

    /// `(position, squared distance)` of the entry whose nearest neighbour is closest (one end
    /// of the closest pair; ties: the first), `None` with fewer than two entries.
    pub fn closest(&self, entries: &[Entry]) -> Option<(usize, f64)> {
        self.order.first().map(|&(bits, id)| (position(entries, id), f64::from_bits(bits)))
    }

    /// Position of the nearest neighbour of the entry at `p`.
    pub fn neighbour_position(&self, entries: &[Entry], p: usize) -> usize {
        position(entries, self.nn[p].1)
    }

    /// `entries` just got a new last entry (the newest id), already in `index`.
    ///
    /// Every older entry strictly closer to it than to its own neighbour takes it as its
    /// neighbour (on a tie the older neighbour stays). The distances are
    /// `d_i = sum_k w_k (s_ik - x_k)^2` with the terms added in coordinate order from 0, as
    /// [`Metric::dist`] adds them, so each is the metric's to the bit; the new entry's own
    /// neighbour is the first of their minima (entries are in id order: ties to the oldest, as
    /// the index's nearest query breaks them), so it needs no query of the index.
    #[expect(
        clippy::needless_range_loop,
        reason = "the loop reads the table, an entry only where it changes"
    )]
    pub(crate) fn pushed(&mut self, entries: &[Entry], index: &StateIndex<Standardised>) {
        let new = &entries[entries.len() - 1];
        let old = entries.len() - 1;
        let metric = *index.metric();
        self.scratch.clear();
        self.scratch.resize(old, 0.0);
        distances(&self.columns, &new.state, &metric, &mut self.scratch);
        // The distances and the table alone are read; an entry only where it changes.
        let mut own = (f64::INFINITY, usize::MAX);
        for i in 0..old {
            let d = self.scratch[i];
            if d < self.nn[i].0 {
                self.set(i, entries[i].id, (d, new.id));
            }
            if d < own.0 {
                own = (d, i);
            }
        }
        let own = if own.1 < old { (own.0, entries[own.1].id) } else { (f64::INFINITY, u64::MAX) };
        for (column, v) in self.columns.iter_mut().zip(new.state) {
            column.push(v);
        }
        debug_assert_eq!(own, Self::neighbour_of(new, index), "the scan finds the index's neighbour");
        self.nn.push(own);
        if let Some(k) = Self::key(new.id, own.0) {
            self.order.insert(k);
        }
    }

    /// The entry at `position`, id `id`, was just removed from `entries` and `index`: the
    /// entries that had it as their neighbour get their next nearest.
    #[expect(
        clippy::needless_range_loop,
        reason = "the loop reads the table, an entry only where it changes"
    )]
    pub(crate) fn removed(
        &mut self,
        entries: &[Entry],
        position: usize,
        id: u64,
        index: &StateIndex<Standardised>,
    ) {
        let (d, its) = self.nn.remove(position);
        for column in &mut self.columns {
            column.remove(position);
        }
        if let Some(k) = Self::key(id, d) {
            self.order.remove(&k);
        }
        // The table alone is scanned (16 bytes an entry, not the entries' hundred). An entry
        // that lost its neighbour searches from the removed entry's own neighbour, near both
        // (a bound to prune by; the answer is the index's nearest all the same, ties by id).
        let near = entries.binary_search_by_key(&its, |e| e.id).ok().map(|p| &entries[p]);
        for i in 0..self.nn.len() {
            if self.nn[i].1 == id {
                let e = &entries[i];
                let start = near.filter(|n| n.id != e.id).map(|n| Neighbour {
                    dist: f64::INFINITY,
                    id: n.id,
                    state: n.state,
                });
                let to = index
                    .nearest(&e.state, &Among { except: Some(e.id), ..Among::ALL }, start)
                    .map_or((f64::INFINITY, u64::MAX), |n| (n.dist, n.id));
                debug_assert_eq!(
                    to,
                    Self::neighbour_of(e, index),
                    "the seeded search is the index's nearest"
                );
                self.set(i, e.id, to);
            }
        }
    }

    /// The closest pair as first written: a scan of the table, ties to the first position.
    #[cfg(test)]
    fn closest_by_scan(&self) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (p, &(d, _)) in self.nn.iter().enumerate() {
            if d.is_finite() && best.is_none_or(|(_, b)| d < b) {
                best = Some((p, d));
            }
        }
        best
    }

    /// The table (and its order) equals one found by scanning every pair under `metric`, and
    /// the closest pair the scan's (for tests).
    #[cfg(test)]
    pub(crate) fn is_fresh(&self, entries: &[Entry], metric: &Standardised) -> bool {
        let scanned = entries.iter().map(|a| {
            let mut best = (f64::INFINITY, u64::MAX);
            for b in entries.iter().filter(|b| b.id != a.id) {
                let d = metric.dist(&a.state, &b.state);
                if d < best.0 {
                    best = (d, b.id);
                }
            }
            best
        });
        let order: BTreeSet<(u64, u64)> =
            entries.iter().zip(&self.nn).filter_map(|(e, n)| Self::key(e.id, n.0)).collect();
        let columns: [Vec<f64>; 5] = std::array::from_fn(|k| entries.iter().map(|e| e.state[k]).collect());
        self.nn.len() == entries.len()
            && columns == self.columns
            && scanned.zip(&self.nn).all(|(a, b)| a.0.to_bits() == b.0.to_bits() && a.1 == b.1)
            && order == self.order
            && self.closest(entries) == self.closest_by_scan()
    }
}

#[cfg(test)]
mod tests {
    use crate::memory::{
        Decision, EpisodicMemory, Eval, MemoryConfig, MemoryFull, MemoryOffer, NeighbourSearch, OfferOrder,
        ReplaceCause, Selection, State,
    };
    use crate::state_index::{Euclidean, Metric, Standardised, StateIndex};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn min_spacing(m: &EpisodicMemory) -> f64 {
        let e = m.entries();
        let mut d = f64::INFINITY;
        for i in 0..e.len() {
            for j in i + 1..e.len() {
                d = d.min(Euclidean.dist(&e[i].state, &e[j].state));
            }
        }
        d
    }

    /// Random clustered tasks through a small full memory: every coverage eviction keeps the
    /// memory's smallest spacing from falling (the sample lies farther out than the closest
    /// pair, one of which leaves), the table the rule reads equals a fresh one after every
    /// update (checked through the scan and indexed searches giving one log), and the log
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
        let (mut indexed, mut scan) =
            (EpisodicMemory::new(config(4)).unwrap(), EpisodicMemory::new(config(4)).unwrap());
        let mut coverage_evictions = 0;
        for (k, t) in tasks.iter().enumerate() {
            let before = min_spacing(&indexed);
            let full_before = indexed.len() == indexed.capacity();
            let u = indexed.offer_task_searching(k, t, &Eval::SteeringEffort, NeighbourSearch::Index).clone();
            scan.offer_task_searching(k, t, &Eval::SteeringEffort, NeighbourSearch::Scan);
            assert_eq!(indexed.entries(), scan.entries(), "task {k}");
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
                assert!(min_spacing(&indexed) >= before, "task {k}: {before} -> {}", min_spacing(&indexed));
            }
            let mut index = StateIndex::new(Standardised::new(&[1.0; 5]));
            index.extend(indexed.entries().iter().map(|e| (e.id, 0, e.state)));
            let density = super::Density::new(indexed.entries(), &index);
            assert!(density.is_fresh(indexed.entries(), index.metric()));
        }
        assert!(coverage_evictions > 0, "the rule was exercised");
        let lens = vec![400; 6];
        assert_eq!(indexed.validate(&lens, &(0..6).collect::<Vec<_>>(), "m"), Ok(()));
    }

    /// The column distances are the metric's, to the bit, on the vector and the portable path.
    #[test]
    fn column_distances_are_the_metrics() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let metric = Standardised::new(&[0.5, 2.0, 7.0, 0.3, 1.0]);
        let states: Vec<State> =
            (0..37).map(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0))).collect();
        let columns: [Vec<f64>; 5] = std::array::from_fn(|k| states.iter().map(|s| s[k]).collect());
        let x: State = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let (mut a, mut b) = (vec![0.0; 37], vec![0.0; 37]);
        super::distances(&columns, &x, &metric, &mut a);
        super::distances_portable(&columns, &x, &metric, &mut b);
        for (i, s) in states.iter().enumerate() {
            assert_eq!(a[i].to_bits(), metric.dist(s, &x).to_bits(), "{i}");
            assert_eq!(b[i].to_bits(), a[i].to_bits(), "{i}");
        }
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
        let mut entries = m.entries().to_vec();
        let mut index = StateIndex::new(Standardised::new(&[1.0; 5]));
        index.extend(entries.iter().map(|e| (e.id, 0, e.state)));
        let mut d = super::Density::new(&entries, &index);
        for step in 0..30 {
            if step % 3 == 2 {
                let mut e = entries[0].clone();
                e.id = 1000 + step;
                // Every third new entry repeats an old state: ties go to the oldest.
                e.state = if step % 9 == 8 {
                    entries[rng.random_range(0..entries.len())].state
                } else {
                    std::array::from_fn(|_| rng.random_range(0.0..1.0))
                };
                index.insert(e.id, 0, &e.state);
                entries.push(e);
                d.pushed(&entries, &index);
            } else {
                let p = rng.random_range(0..entries.len());
                let e = entries.remove(p);
                index.remove(e.id, &e.state);
                d.removed(&entries, p, e.id, &index);
            }
            assert!(d.is_fresh(&entries, index.metric()), "step {step}");
        }
    }
}
