//! One exact nearest-neighbour index over 5-D states: the evaluated memory's neighbourhood
//! test (eq. 8/10), the `label-deviation` EVAL's neighbourhoods, the `coverage` full rule's
//! nearest entries, and the coverage statistic of a closed-loop test all ask it.
//!
//! # Distance
//!
//! A [`Metric`] is a sum of one non-negative term per coordinate, added in coordinate order:
//!
//! ```text
//! Euclidean:      d(a, b) = sum_k (a_k - b_k)^2                   (states scaled by the caller)
//! Standardised:   d(a, b) = sum_k w_k (a_k - b_k)^2,  w_k = 1 / scale_k^2
//! ```
//!
//! The distance from a query `q` to a box `[lo, hi]` is the same sum over the gaps
//! `t_k = lo_k - q_k` (`q_k < lo_k`), `q_k - hi_k` (`q_k > hi_k`) or 0. For any point `p` in
//! the box each gap is at most `|q_k - p_k|` as computed (floating-point subtraction is
//! monotone and `fl(a - b) = -fl(b - a)`), and squaring, weighting and adding non-negative
//! terms are monotone too, so the box distance is a lower bound of `d(q, p)` *as computed*. A
//! search that skips a box only when that bound exceeds what it looks for therefore finds
//! exactly what a scan of every point finds, to the bit.
//!
//! # Structure
//!
//! A forest of static k-d trees (median splits on the widest coordinate, leaves of at most
//! [`LEAF`] points, a tight bounding box per node) grown by the logarithmic method: points
//! added together become a tree, merged (rebuilt) with the previous tree while that is not
//! larger, so there are O(log n) trees and each point is rebuilt O(log n) times. Points added
//! one by one wait in a list of fewer than [`LEAF`] that every query scans, and become a tree
//! together. A removed
//! point is marked dead where it lies (the boxes stay valid bounds); a tree more than half
//! dead is rebuilt from its live points. Trees are shared ([`Arc`]), so cloning an index is
//! cheap and a clone's first change copies only the tree it touches.
//!
//! Each point carries an id (the caller's: a memory entry's id, a sample's index) and a tag
//! (the task it came from), so a query can be limited to the first tasks added. Ties in a
//! nearest query go to the lowest id.
//!
//! Only finite states are held (a NaN has no place in a box): [`StateIndex::extend`] skips the
//! others, so no query finds them. Queries are finite states.

use std::sync::Arc;

/// A state: `[x_ref, y_ref, vx, vy, r]`, in whatever units the index's metric expects.
pub type State = [f64; 5];

/// Most points in a k-d tree leaf.
pub const LEAF: usize = 32;

/// How far apart two states are (see the module docs): a sum of one term per coordinate
/// difference, added in coordinate order. The index is generic over it, so each metric's
/// distance compiles to its own straight-line code.
pub trait Metric: Copy + std::fmt::Debug + Send + Sync {
    /// The term of coordinate `k` for the difference `t` (non-negative, non-decreasing in `|t|`).
    fn term(&self, k: usize, t: f64) -> f64;

    /// `d(a, b)`.
    #[inline]
    fn dist(&self, a: &State, b: &State) -> f64 {
        let mut d = 0.0;
        for k in 0..5 {
            d += self.term(k, a[k] - b[k]);
        }
        d
    }

    /// The lower bound of `d(q, p)` over the points `p` of the box `b` (module docs).
    #[inline]
    fn to_box(&self, q: &State, b: &Bounds) -> f64 {
        let mut d = 0.0;
        for k in 0..5 {
            let t = if q[k] < b[0][k] {
                b[0][k] - q[k]
            } else if q[k] > b[1][k] {
                q[k] - b[1][k]
            } else {
                0.0
            };
            d += self.term(k, t);
        }
        d
    }
}

/// `sum_k (a_k - b_k)^2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Euclidean;

impl Metric for Euclidean {
    #[inline]
    fn term(&self, _: usize, t: f64) -> f64 {
        t * t
    }
}

/// `sum_k w_k (a_k - b_k)^2` with `w_k = 1 / scale_k^2`, each term computed as `(w_k t) t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Standardised {
    w: State,
}

impl Standardised {
    /// The metric of `scales`.
    pub fn new(scales: &State) -> Self {
        Standardised { w: std::array::from_fn(|k| 1.0 / (scales[k] * scales[k])) }
    }
}

impl Metric for Standardised {
    #[inline]
    fn term(&self, k: usize, t: f64) -> f64 {
        self.w[k] * t * t
    }
}

/// A point of the index.
#[derive(Debug, Clone, Copy)]
struct Point {
    state: State,
    id: u64,
    tag: u32,
    live: bool,
}

/// The bounding box `[lo, hi]` of some points.
pub type Bounds = [State; 2];

/// The nearest point a query found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// `d(q, state)` in the index's metric (squared for both metrics).
    pub dist: f64,
    pub id: u64,
    pub state: State,
}

/// Which points a nearest query may return.
#[derive(Debug, Clone, Copy, Default)]
pub struct Among {
    /// Only points whose tag is below this (the first tasks added).
    pub tags_below: Option<u32>,
    /// Never the point with this id (the query's own entry).
    pub except: Option<u64>,
}

impl Among {
    /// Every point.
    pub const ALL: Among = Among { tags_below: None, except: None };

    fn admits(&self, p: &Point) -> bool {
        p.live && self.tags_below.is_none_or(|t| p.tag < t) && self.except != Some(p.id)
    }
}

/// A static k-d tree: points reordered in place, nodes in heap order (node `i` has children
/// `2i + 1`, `2i + 2`), each the range halving its parent's (`mid = lo + len / 2`, split at
/// the median of the widest coordinate) down to at most [`LEAF`] points, each with the tight
/// bounding box of its points.
#[derive(Debug, Clone)]
struct Tree {
    pts: Vec<Point>,
    boxes: Vec<Bounds>,
    dead: usize,
}

/// Split levels of a range of `n` points.
fn depth(n: usize) -> u32 {
    if n <= LEAF { 0 } else { 1 + depth(n - n / 2) }
}

/// Whether `q` lies in the box `b` (its faces included).
fn inside(q: &State, b: &Bounds) -> bool {
    (0..5).all(|k| b[0][k] <= q[k] && q[k] <= b[1][k])
}

impl Tree {
    fn new(mut pts: Vec<Point>) -> Tree {
        let empty = [[f64::INFINITY; 5], [f64::NEG_INFINITY; 5]];
        let mut boxes = vec![empty; (2usize << depth(pts.len())) - 1];
        Self::build(&mut pts, &mut boxes, 0);
        Tree { pts, boxes, dead: 0 }
    }

    fn build(pts: &mut [Point], boxes: &mut [Bounds], node: usize) {
        let [lo, hi] = &mut boxes[node];
        for p in pts.iter() {
            for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(p.state) {
                *l = l.min(v);
                *h = h.max(v);
            }
        }
        let (lo, hi) = (*lo, *hi);
        if pts.len() <= LEAF {
            return;
        }
        let dim = (0..5).fold(0, |d, i| if hi[i] - lo[i] > hi[d] - lo[d] { i } else { d });
        let mid = pts.len() / 2;
        pts.select_nth_unstable_by(mid, |a, b| a.state[dim].total_cmp(&b.state[dim]));
        let (l, r) = pts.split_at_mut(mid);
        Self::build(l, boxes, 2 * node + 1);
        Self::build(r, boxes, 2 * node + 2);
    }

    fn live(&self) -> usize {
        self.pts.len() - self.dead
    }

    /// Show `visit` every admitted point of the subtree `node` over `pts[lo..hi]` whose box
    /// distance is at most `radius` and whose distance is at most `radius`.
    #[allow(clippy::too_many_arguments)]
    fn within<M: Metric, F: FnMut(u64, &State)>(
        &self,
        m: &M,
        q: &State,
        radius: f64,
        visit: &mut F,
        node: usize,
        lo: usize,
        hi: usize,
    ) {
        if m.to_box(q, &self.boxes[node]) > radius {
            return;
        }
        if hi - lo <= LEAF {
            for p in &self.pts[lo..hi] {
                if p.live && m.dist(q, &p.state) <= radius {
                    visit(p.id, &p.state);
                }
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        self.within(m, q, radius, visit, 2 * node + 1, lo, mid);
        self.within(m, q, radius, visit, 2 * node + 2, mid, hi);
    }

    /// Lowers `best` to an admitted point of the subtree `node` over `pts[lo..hi]` that is
    /// closer, or as close with a lower id. A subtree is skipped only when its box is farther
    /// than `best`, so then none of its points could win.
    #[allow(clippy::too_many_arguments)]
    fn nearest<M: Metric>(
        &self,
        m: &M,
        q: &State,
        among: &Among,
        best: &mut Option<Neighbour>,
        node: usize,
        lo: usize,
        hi: usize,
    ) {
        if hi - lo <= LEAF {
            for p in self.pts[lo..hi].iter().filter(|p| among.admits(p)) {
                let d = m.dist(q, &p.state);
                if best.is_none_or(|b| d < b.dist || (d == b.dist && p.id < b.id)) {
                    *best = Some(Neighbour { dist: d, id: p.id, state: p.state });
                }
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let (l, r) = (2 * node + 1, 2 * node + 2);
        let (dl, dr) = (m.to_box(q, &self.boxes[l]), m.to_box(q, &self.boxes[r]));
        // The nearer child first: its points tighten `best` for the other.
        let (near, far) = if dl <= dr {
            ((l, lo, mid, dl), (r, mid, hi, dr))
        } else {
            ((r, mid, hi, dr), (l, lo, mid, dl))
        };
        for (n, a, b, d) in [near, far] {
            if best.is_none_or(|b| d <= b.dist) {
                self.nearest(m, q, among, best, n, a, b);
            }
        }
    }

    /// Index in `pts` of the live point `id` at `state`, if the subtree `node` over
    /// `pts[lo..hi]` holds it.
    fn find(&self, id: u64, state: &State, node: usize, lo: usize, hi: usize) -> Option<usize> {
        if !inside(state, &self.boxes[node]) {
            return None;
        }
        if hi - lo <= LEAF {
            return (lo..hi).find(|&i| self.pts[i].live && self.pts[i].id == id);
        }
        let mid = lo + (hi - lo) / 2;
        self.find(id, state, 2 * node + 1, lo, mid).or_else(|| self.find(id, state, 2 * node + 2, mid, hi))
    }
}

/// The index (see the module docs).
#[derive(Debug, Clone)]
pub struct StateIndex<M: Metric> {
    metric: M,
    /// Largest first.
    trees: Vec<Arc<Tree>>,
    /// Points not yet in a tree (fewer than [`LEAF`]), all live.
    pending: Vec<Point>,
    live: usize,
}

impl<M: Metric> StateIndex<M> {
    /// An empty index measuring distance by `metric`.
    pub fn new(metric: M) -> Self {
        StateIndex { metric, trees: Vec::new(), pending: Vec::new(), live: 0 }
    }

    /// The index's metric.
    pub fn metric(&self) -> &M {
        &self.metric
    }

    /// Points held (added and not removed).
    pub fn len(&self) -> usize {
        self.live
    }

    pub fn is_empty(&self) -> bool {
        self.live == 0
    }

    /// Add one point.
    pub fn insert(&mut self, id: u64, tag: u32, state: &State) {
        if state.iter().all(|v| v.is_finite()) {
            self.pending.push(Point { state: *state, id, tag, live: true });
            self.live += 1;
            if self.pending.len() >= LEAF {
                let pts = std::mem::take(&mut self.pending);
                self.plant(pts);
            }
        }
    }

    /// Add points `(id, tag, state)` together (one new tree, merged by the logarithmic method);
    /// those with a non-finite state are skipped.
    pub fn extend(&mut self, points: impl IntoIterator<Item = (u64, u32, State)>) {
        let pts: Vec<Point> = points
            .into_iter()
            .filter(|(_, _, s)| s.iter().all(|v| v.is_finite()))
            .map(|(id, tag, state)| Point { state, id, tag, live: true })
            .collect();
        self.live += pts.len();
        self.plant(pts);
    }

    /// Make `pts` (live) a tree, merged with the smaller trees by the logarithmic method.
    fn plant(&mut self, mut pts: Vec<Point>) {
        while let Some(last) = self.trees.last() {
            if last.live() > pts.len() {
                break;
            }
            let last = self.trees.pop().expect("last exists");
            let mut t: Vec<Point> = Arc::unwrap_or_clone(last).pts.into_iter().filter(|p| p.live).collect();
            t.append(&mut pts);
            pts = t;
        }
        if !pts.is_empty() {
            self.trees.push(Arc::new(Tree::new(pts)));
        }
    }

    /// Rebuild the points held as one tree (without the removed ones), when they are spread
    /// over several trees or the pending list, or a tree keeps removed points: the same answers
    /// to every query (ties go by id, not by layout), from one descent instead of several.
    pub fn compact(&mut self) {
        let dead = self.trees.iter().any(|t| t.dead > 0);
        if self.trees.len() + usize::from(!self.pending.is_empty()) <= 1 && !dead {
            return;
        }
        let mut pts: Vec<Point> = std::mem::take(&mut self.pending);
        for t in std::mem::take(&mut self.trees) {
            pts.extend(t.pts.iter().copied().filter(|p| p.live));
        }
        if !pts.is_empty() {
            self.trees.push(Arc::new(Tree::new(pts)));
        }
    }

    /// Remove the point `id` added at `state`; false if the index does not hold it.
    pub fn remove(&mut self, id: u64, state: &State) -> bool {
        if let Some(i) = self.pending.iter().position(|p| p.id == id && p.state == *state) {
            self.pending.swap_remove(i);
            self.live -= 1;
            return true;
        }
        let Some((t, i)) = self
            .trees
            .iter()
            .enumerate()
            .find_map(|(t, tree)| tree.find(id, state, 0, 0, tree.pts.len()).map(|i| (t, i)))
        else {
            return false;
        };
        let tree = Arc::make_mut(&mut self.trees[t]);
        tree.pts[i].live = false;
        tree.dead += 1;
        self.live -= 1;
        if tree.dead * 2 > tree.pts.len() {
            let pts: Vec<Point> = tree.pts.iter().copied().filter(|p| p.live).collect();
            if pts.is_empty() {
                self.trees.remove(t);
            } else {
                *tree = Tree::new(pts);
                // Keep the trees largest first.
                self.trees.sort_by_key(|t| std::cmp::Reverse(t.live()));
            }
        }
        true
    }

    /// Show `visit` the id and state of every point `p` with `d(q, p) <= radius`, in no
    /// particular order.
    pub fn within(&self, q: &State, radius: f64, mut visit: impl FnMut(u64, &State)) {
        for p in &self.pending {
            if self.metric.dist(q, &p.state) <= radius {
                visit(p.id, &p.state);
            }
        }
        for t in &self.trees {
            t.within(&self.metric, q, radius, &mut visit, 0, 0, t.pts.len());
        }
    }

    /// The nearest point to `q` among `among` (ties: the lowest id), searching from the bound
    /// `start` sets (a point of those admitted, e.g. the previous query's answer); `None` if
    /// no point is admitted.
    pub fn nearest(&self, q: &State, among: &Among, start: Option<Neighbour>) -> Option<Neighbour> {
        let mut best = start.map(|n| Neighbour { dist: self.metric.dist(q, &n.state), ..n });
        for p in self.pending.iter().filter(|p| among.admits(p)) {
            let d = self.metric.dist(q, &p.state);
            if best.is_none_or(|b| d < b.dist || (d == b.dist && p.id < b.id)) {
                best = Some(Neighbour { dist: d, id: p.id, state: p.state });
            }
        }
        for t in &self.trees {
            if best.is_none_or(|b| self.metric.to_box(q, &t.boxes[0]) <= b.dist) {
                t.nearest(&self.metric, q, among, &mut best, 0, 0, t.pts.len());
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Clustered random states, some repeated exactly (ties).
    fn states(rng: &mut ChaCha8Rng, n: usize, scales: &State) -> Vec<State> {
        let mut v: Vec<State> = Vec::with_capacity(n);
        for i in 0..n {
            if i > 0 && rng.random_range(0..10) == 0 {
                let j = rng.random_range(0..i);
                v.push(v[j]);
            } else {
                v.push(std::array::from_fn(|k| {
                    scales[k] * (rng.random_range(-3..3) as f64 * 0.1 + rng.random_range(-0.05..0.05))
                }));
            }
        }
        v
    }

    /// Brute force over `(id, tag, state)`, written out independently.
    fn brute_nearest<M: Metric>(
        pts: &[(u64, u32, State)],
        m: &M,
        q: &State,
        among: &Among,
    ) -> Option<(f64, u64)> {
        let mut best: Option<(f64, u64)> = None;
        for &(id, tag, s) in pts {
            if among.tags_below.is_some_and(|t| tag >= t) || among.except == Some(id) {
                continue;
            }
            let d = m.dist(q, &s);
            if best.is_none_or(|(bd, bid)| d < bd || (d == bd && id < bid)) {
                best = Some((d, id));
            }
        }
        best
    }

    #[test]
    fn the_metrics_are_their_sums() {
        let (a, b) = ([1.0, 2.0, 3.0, 4.0, 5.0], [0.5, 2.5, 1.0, 4.0, 7.0]);
        assert_eq!(Euclidean.dist(&a, &b), 0.25 + 0.25 + 4.0 + 0.0 + 4.0);
        let m = Standardised::new(&[0.5, 1.0, 2.0, 1.0, 4.0]);
        assert_eq!(m.dist(&a, &b), 4.0 * 0.25 + 0.25 + 0.25 * 4.0 + 0.0 + 4.0 / 16.0);
    }

    /// Random inserts, removals, compactions and queries against brute force: the same nearest
    /// (distance and id, ties to the lowest id) and the same set within a radius, for both
    /// metrics.
    #[test]
    fn queries_equal_brute_force_exactly_through_inserts_and_removals() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..12 {
            let scales: State = std::array::from_fn(|_| rng.random_range(0.1..10.0));
            if case % 2 == 0 {
                check_against_brute_force(&mut rng, case, &scales, Standardised::new(&scales));
            } else {
                check_against_brute_force(&mut rng, case, &scales, Euclidean);
            }
        }
    }

    fn check_against_brute_force<M: Metric>(rng: &mut ChaCha8Rng, case: usize, scales: &State, metric: M) {
        {
            let mut index = StateIndex::new(metric);
            let mut held: Vec<(u64, u32, State)> = Vec::new();
            let pool = states(rng, 600, scales);
            let mut next_id = 0u64;
            for round in 0..40 {
                // Add a batch (sometimes one point), remove a few, query.
                let n = if round % 3 == 0 { 1 } else { rng.random_range(1..40) };
                let batch: Vec<(u64, u32, State)> = (0..n)
                    .map(|_| {
                        next_id += 1;
                        (next_id * 3, round as u32, pool[rng.random_range(0..pool.len())])
                    })
                    .collect();
                index.extend(batch.iter().copied());
                held.extend(batch);
                for _ in 0..rng.random_range(0..8usize).min(held.len()) {
                    let (id, _, s) = held.swap_remove(rng.random_range(0..held.len()));
                    assert!(index.remove(id, &s), "case {case}: {id} held");
                    assert!(!index.remove(id, &s), "case {case}: {id} removed twice");
                }
                assert_eq!(index.len(), held.len());
                // Sometimes as one tree again: the same answers from another layout.
                if round % 5 == 4 {
                    index.compact();
                    assert_eq!(index.len(), held.len());
                    assert!(index.trees.len() <= 1 && index.pending.is_empty());
                    assert!(index.trees.iter().all(|t| t.dead == 0));
                }
                for _ in 0..10 {
                    let q = if rng.random_range(0..2) == 0 {
                        pool[rng.random_range(0..pool.len())]
                    } else {
                        std::array::from_fn(|k| scales[k] * rng.random_range(-1.0..1.0))
                    };
                    let among = Among {
                        tags_below: (rng.random_range(0..3) == 0).then(|| rng.random_range(0..=round as u32)),
                        except: held.first().filter(|_| rng.random_range(0..2) == 0).map(|p| p.0),
                    };
                    let got = index.nearest(&q, &among, None).map(|n| (n.dist, n.id));
                    assert_eq!(got, brute_nearest(&held, &metric, &q, &among), "case {case} round {round}");
                    // Started from any admitted point, the answer is the same.
                    if let Some(&(id, _, state)) = held
                        .iter()
                        .find(|p| among.tags_below.is_none_or(|t| p.1 < t) && among.except != Some(p.0))
                    {
                        let start = Neighbour { dist: f64::NAN, id, state };
                        assert_eq!(index.nearest(&q, &among, Some(start)).map(|n| (n.dist, n.id)), got);
                    }
                    let radius = [0.0, 1e-4, 0.01, 0.3][rng.random_range(0..4)];
                    let mut found = Vec::new();
                    index.within(&q, radius, |id, _| found.push(id));
                    found.sort_unstable();
                    let mut want: Vec<u64> =
                        held.iter().filter(|p| metric.dist(&q, &p.2) <= radius).map(|p| p.0).collect();
                    want.sort_unstable();
                    assert_eq!(found, want, "case {case} round {round} radius {radius}");
                }
            }
        }
    }

    #[test]
    fn an_empty_or_emptied_index_finds_nothing() {
        let mut index = StateIndex::new(Euclidean);
        assert_eq!(index.nearest(&[0.0; 5], &Among::ALL, None), None);
        index.insert(3, 0, &[f64::NAN, 0.0, 0.0, 0.0, 0.0]);
        assert!(index.is_empty(), "a non-finite state is not held");
        assert!(!index.remove(3, &[f64::NAN, 0.0, 0.0, 0.0, 0.0]));
        index.insert(7, 0, &[1.0; 5]);
        let only = Among { except: Some(7), ..Among::ALL };
        assert_eq!(index.nearest(&[0.0; 5], &only, None), None);
        assert_eq!(index.nearest(&[0.0; 5], &Among::ALL, None).map(|n| (n.dist, n.id)), Some((5.0, 7)));
        assert!(!index.remove(7, &[2.0; 5]), "another state is another point");
        assert!(index.remove(7, &[1.0; 5]));
        assert!(index.is_empty() && index.trees.is_empty() && index.pending.is_empty());
        let mut found = 0;
        index.within(&[1.0; 5], 1.0, |_, _| found += 1);
        assert_eq!(found, 0);
    }

    /// The logarithmic method: one point at a time keeps O(log n) trees, largest first.
    #[test]
    fn the_forest_stays_logarithmic() {
        let mut index = StateIndex::new(Euclidean);
        for i in 0..1000u64 {
            index.insert(i, 0, &[i as f64, 0.0, 0.0, 0.0, 0.0]);
        }
        assert!(index.trees.len() <= 10, "{} trees", index.trees.len());
        assert!(index.trees.windows(2).all(|w| w[0].live() >= w[1].live()));
        assert!(index.pending.len() < LEAF);
        assert_eq!(index.trees.iter().map(|t| t.live()).sum::<usize>() + index.pending.len(), 1000);
    }
}
