//! Coverage: how far the states a policy visits in closed loop lie from the experience it
//! learned from ("why a policy fails").
//!
//! # Definition
//!
//! Let `sigma = learner.feature_scales` (the fixed scaling of the policy's input, see
//! [`FeatureScaling`]) and let
//!
//! ```text
//! D_k = { x / sigma : (x, a) in train_j, j = 0..=k }
//! ```
//!
//! be the scaled training states of the tasks learned so far (tasks 0..=k, their `train`
//! datasets; division is per component). An episode of N control steps gives the policy's
//! observed states `s_1 .. s_N`, each `[x_ref, y_ref, vx, vy, r]` exactly as the network is fed
//! ([`observed_state`](lpt_learn::policy_controller::observed_state)). At each step
//!
//! ```text
//! d_t = min_{y in D_k} || s_t / sigma - y ||_2        (Euclidean, scaled state space)
//! ```
//!
//! and
//!
//! ```text
//! coverage     = P95(d_1 .. d_N)   nearest rank: the ceil(0.95 N)-th smallest d_t
//! coverage_max = max_t d_t
//! ```
//!
//! ([`lpt_sim::episode::percentile`]). Dimensionless, in units of the feature scales: 0 means
//! every visited state (but the worst 5 %) is a training state; 1 means a state one feature
//! scale (e.g. 0.5 m/s of lateral velocity) away from anything learned. Non-finite states are
//! skipped, training and visited alike (an episode never feeds one to its controller). With
//! no training state or no step coverage is undefined: [`Coverage`] is `None`, `null` in JSON.
//!
//! # Index
//!
//! The nearest-neighbour search is exact: [`CoverageIndex`] is a forest of static k-d trees
//! (median splits on the widest dimension, leaves of at most [`LEAF`] points, a tight bounding
//! box per node) grown task by task with the logarithmic method: a new task's points become a
//! tree, merged (rebuilt) with the previous tree while that is not larger, so there are
//! O(log T) trees and each point is rebuilt O(log T) times. Each point remembers its task, so
//! a query can be restricted to the first `k` tasks added. A query visits the trees largest
//! first with one shared bound, warm started from the previous step's neighbour, and enters a
//! node only when its box is strictly closer than the best point so far. Distances are
//! computed by one function (`dist2`, the box distance summed the same way) and compared
//! exactly, so the result is bit for bit the brute-force minimum.
//!
//! On the paper stream (53 tasks, 149k training states, the shared 2-core machine under load)
//! growing the index takes about 60 ms and a query about 1.4 us, so the 53 tests of a method
//! (about 85k steps) add about 0.15 s of one core.

use lpt_collect::tasks::Task;
use lpt_learn::dataset::{Dataset, FeatureScaling, STATE_DIM};
use lpt_learn::policy_controller::observed_states;
use lpt_sim::episode::{TraceRow, percentile};
use lpt_sim::road::Road;

/// Most points in a k-d tree leaf.
pub const LEAF: usize = 32;

/// The coverage of one episode (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    /// 95th percentile (nearest rank) of the per-step nearest-neighbour distance.
    pub p95: f64,
    /// Largest per-step nearest-neighbour distance.
    pub max: f64,
    /// Steps measured (finite observed states).
    pub steps: usize,
}

/// A scaled training state and the task (order of addition) it came from.
#[derive(Debug, Clone, Copy)]
struct Point {
    c: [f64; STATE_DIM],
    task: u32,
}

/// Squared Euclidean distance, summed over the components in order.
#[inline]
fn dist2(a: &[f64; STATE_DIM], b: &[f64; STATE_DIM]) -> f64 {
    let mut d = 0.0;
    for i in 0..STATE_DIM {
        let t = a[i] - b[i];
        d += t * t;
    }
    d
}

/// The bounding box `[lo, hi]` of some points.
type Bounds = [[f64; STATE_DIM]; 2];

/// Squared distance from `q` to the box `b` (0 inside), summed like [`dist2`]: for any point
/// `p` in the box each term is at most `p`'s (rounding is monotone, and `fl(a - b) =
/// -fl(b - a)`), so `box_dist2(q, b) <= dist2(q, p)` exactly as computed.
#[inline]
fn box_dist2(q: &[f64; STATE_DIM], b: &Bounds) -> f64 {
    let mut d = 0.0;
    for i in 0..STATE_DIM {
        let t = if q[i] < b[0][i] {
            b[0][i] - q[i]
        } else if q[i] > b[1][i] {
            q[i] - b[1][i]
        } else {
            0.0
        };
        d += t * t;
    }
    d
}

/// A static k-d tree: points reordered in place, nodes in heap order (node `i` has children
/// `2i + 1`, `2i + 2`), each the range halving its parent's (`mid = lo + len / 2`, split at
/// the median of the widest dimension) down to at most [`LEAF`] points, each with the tight
/// bounding box of its points.
#[derive(Debug, Clone)]
struct Tree {
    pts: Vec<Point>,
    boxes: Vec<Bounds>,
}

/// Split levels of a range of `n` points.
fn depth(n: usize) -> u32 {
    if n <= LEAF { 0 } else { 1 + depth(n - n / 2) }
}

impl Tree {
    fn new(mut pts: Vec<Point>) -> Tree {
        let empty = [[f64::INFINITY; STATE_DIM], [f64::NEG_INFINITY; STATE_DIM]];
        let mut boxes = vec![empty; (2usize << depth(pts.len())) - 1];
        Self::build(&mut pts, &mut boxes, 0);
        Tree { pts, boxes }
    }

    fn build(pts: &mut [Point], boxes: &mut [Bounds], node: usize) {
        let [lo, hi] = &mut boxes[node];
        for p in pts.iter() {
            for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(p.c) {
                *l = l.min(v);
                *h = h.max(v);
            }
        }
        let (lo, hi) = (*lo, *hi);
        if pts.len() <= LEAF {
            return;
        }
        let dim = (0..STATE_DIM).fold(0, |d, i| if hi[i] - lo[i] > hi[d] - lo[d] { i } else { d });
        let mid = pts.len() / 2;
        pts.select_nth_unstable_by(mid, |a, b| a.c[dim].total_cmp(&b.c[dim]));
        let (l, r) = pts.split_at_mut(mid);
        Self::build(l, boxes, 2 * node + 1);
        Self::build(r, boxes, 2 * node + 2);
    }

    /// Lowers `best` (squared distance, nearest point) to the nearest point of a task
    /// `< tasks` in the subtree `node` over `pts[lo..hi]` if it is strictly closer. A subtree
    /// is skipped only when its box is no closer than `best` ([`box_dist2`]), so then none of
    /// its points could be strictly closer.
    fn search(
        &self,
        q: &[f64; STATE_DIM],
        tasks: u32,
        best: &mut (f64, [f64; STATE_DIM]),
        node: usize,
        lo: usize,
        hi: usize,
    ) {
        if hi - lo <= LEAF {
            for p in &self.pts[lo..hi] {
                if p.task < tasks {
                    let d = dist2(q, &p.c);
                    if d < best.0 {
                        *best = (d, p.c);
                    }
                }
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let (l, r) = (2 * node + 1, 2 * node + 2);
        let (dl, dr) = (box_dist2(q, &self.boxes[l]), box_dist2(q, &self.boxes[r]));
        // The nearer child first: its points tighten `best` for the other.
        let (near, far) = if dl <= dr {
            ((l, lo, mid, dl), (r, mid, hi, dr))
        } else {
            ((r, mid, hi, dr), (l, lo, mid, dl))
        };
        for (n, a, b, d) in [near, far] {
            if d < best.0 {
                self.search(q, tasks, best, n, a, b);
            }
        }
    }

    /// [`search`](Self::search) from the root, if the whole tree's box is closer than `best`.
    fn search_root(&self, q: &[f64; STATE_DIM], tasks: u32, best: &mut (f64, [f64; STATE_DIM])) {
        if box_dist2(q, &self.boxes[0]) < best.0 {
            self.search(q, tasks, best, 0, 0, self.pts.len());
        }
    }
}

/// The scaled training states of the tasks added so far, for exact nearest-neighbour queries
/// (see the module docs).
#[derive(Debug, Clone)]
pub struct CoverageIndex {
    scaling: FeatureScaling,
    /// Largest first; shared, so a clone of the index is cheap (a tree is never changed, only
    /// replaced by a merged one).
    trees: Vec<std::sync::Arc<Tree>>,
    tasks: usize,
    points: usize,
}

impl CoverageIndex {
    /// An empty index scaling states like `scaling` (the policy's).
    pub fn new(scaling: FeatureScaling) -> Self {
        CoverageIndex { scaling, trees: Vec::new(), tasks: 0, points: 0 }
    }

    /// Tasks added.
    pub fn tasks(&self) -> usize {
        self.tasks
    }

    /// Points held (finite training states of every task added).
    pub fn len(&self) -> usize {
        self.points
    }

    pub fn is_empty(&self) -> bool {
        self.points == 0
    }

    /// Add the next task's training states (non-finite ones are skipped).
    pub fn add_task(&mut self, train: &Dataset) {
        let task = u32::try_from(self.tasks).unwrap_or(u32::MAX);
        let mut pts: Vec<Point> = train
            .iter()
            .filter(|s| s.state.iter().all(|v| v.is_finite()))
            .map(|s| Point { c: self.scaling.scale_state(&s.state), task })
            .collect();
        self.tasks += 1;
        self.points += pts.len();
        while let Some(last) = self.trees.last() {
            if last.pts.len() > pts.len() {
                break;
            }
            let last = self.trees.pop().expect("last exists");
            let mut t = std::sync::Arc::unwrap_or_clone(last).pts;
            t.append(&mut pts);
            pts = t;
        }
        if !pts.is_empty() {
            self.trees.push(std::sync::Arc::new(Tree::new(pts)));
        }
    }

    /// Add the training sets of `tasks[self.tasks()..n]` (nothing when `n <= self.tasks()`).
    pub fn extend_to(&mut self, tasks: &[Task], n: usize) {
        for t in tasks.iter().take(n).skip(self.tasks) {
            self.add_task(&t.train);
        }
    }

    /// Nearest point (squared distance, scaled point) of the first `tasks` tasks to the scaled
    /// query `q`, starting from the bound set by `hint` (a point of those tasks).
    fn nearest_scaled(
        &self,
        q: &[f64; STATE_DIM],
        tasks: usize,
        hint: Option<[f64; STATE_DIM]>,
    ) -> Option<(f64, [f64; STATE_DIM])> {
        let tasks = u32::try_from(tasks).unwrap_or(u32::MAX);
        let mut best = hint.map_or((f64::INFINITY, [f64::NAN; STATE_DIM]), |h| (dist2(q, &h), h));
        for t in &self.trees {
            t.search_root(q, tasks, &mut best);
        }
        best.0.is_finite().then_some(best)
    }

    /// Distance in scaled state space from the physical state `state` to the nearest training
    /// state of the first `tasks` tasks added; `None` if there is none or `state` is not
    /// finite.
    pub fn nearest_distance(&self, state: &[f64; STATE_DIM], tasks: usize) -> Option<f64> {
        if !state.iter().all(|v| v.is_finite()) {
            return None;
        }
        self.nearest_scaled(&self.scaling.scale_state(state), tasks, None).map(|(d2, _)| d2.sqrt())
    }

    /// Coverage of the visited physical states `states` against the first `tasks` tasks
    /// added (see the module docs); `None` without a training state or a finite visited state.
    pub fn coverage(&self, states: &[[f64; STATE_DIM]], tasks: usize) -> Option<Coverage> {
        let mut hint = None;
        let mut d: Vec<f64> = Vec::with_capacity(states.len());
        for s in states.iter().filter(|s| s.iter().all(|v| v.is_finite())) {
            let (d2, p) = self.nearest_scaled(&self.scaling.scale_state(s), tasks, hint)?;
            hint = Some(p);
            d.push(d2.sqrt());
        }
        if d.is_empty() {
            return None;
        }
        d.sort_unstable_by(f64::total_cmp);
        Some(Coverage { p95: percentile(&d, 0.95), max: d[d.len() - 1], steps: d.len() })
    }

    /// Coverage of an episode's trace, the observed states computed as the policy controller
    /// does with preview distance `lookahead` on `road`.
    pub fn trace_coverage(
        &self,
        road: &Road,
        lookahead: f64,
        trace: &[TraceRow],
        tasks: usize,
    ) -> Option<Coverage> {
        self.coverage(&observed_states(road, lookahead, trace), tasks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_learn::dataset::Sample;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const SCALES: [f64; 5] = [2.0, 0.5, 10.0, 0.5, 0.5];

    fn scaling() -> FeatureScaling {
        FeatureScaling::new(SCALES, 0.2)
    }

    fn random_task(rng: &mut ChaCha8Rng, n: usize, centre: f64) -> Dataset {
        (0..n)
            .map(|_| Sample {
                state: std::array::from_fn(|i| SCALES[i] * (centre + rng.random::<f64>() - 0.5)),
                action: 0.0,
            })
            .collect()
    }

    /// Brute force, written out independently: the same arithmetic in the same order.
    fn brute(tasks: &[Dataset], k: usize, q: &[f64; 5]) -> Option<f64> {
        let mut best = f64::INFINITY;
        for t in &tasks[..k] {
            for s in t.iter() {
                let mut d = 0.0;
                for i in 0..5 {
                    let e = q[i] / SCALES[i] - s.state[i] / SCALES[i];
                    d += e * e;
                }
                best = best.min(d);
            }
        }
        best.is_finite().then(|| best.sqrt())
    }

    #[test]
    fn nearest_equals_brute_force_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Sizes exercise merges (equal sizes), leaves, an empty task and duplicates.
        let sizes = [300, 300, 17, 1, 0, 1000, 16, 2500, 300];
        let mut tasks: Vec<Dataset> =
            sizes.iter().enumerate().map(|(k, &n)| random_task(&mut rng, n, 0.3 * k as f64)).collect();
        let dup = tasks[0].samples[5];
        tasks[8].push(dup);
        let mut index = CoverageIndex::new(scaling());
        for (k, t) in tasks.iter().enumerate() {
            index.add_task(t);
            assert_eq!(index.tasks(), k + 1);
            assert!(index.trees.windows(2).all(|w| w[0].pts.len() > w[1].pts.len()), "sizes decrease");
            let queries: Vec<[f64; 5]> = (0..200)
                .map(|_| std::array::from_fn(|i| SCALES[i] * 4.0 * (rng.random::<f64>() - 0.3)))
                .collect();
            for q in &queries {
                // Every prefix of the tasks added, the whole index and beyond.
                for j in 0..=k + 2 {
                    let want = brute(&tasks, j.min(k + 1), q);
                    let got = index.nearest_distance(q, j);
                    assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "k {k} prefix {j}");
                }
            }
            // The warm-started sequence gives the same distances.
            let cov = index.coverage(&queries, k + 1);
            let mut d: Vec<f64> = queries.iter().filter_map(|q| brute(&tasks, k + 1, q)).collect();
            d.sort_by(f64::total_cmp);
            let want = (!d.is_empty()).then(|| (percentile(&d, 0.95), d[d.len() - 1]));
            assert_eq!(cov.map(|c| (c.p95, c.max)), want, "k {k}");
        }
        assert_eq!(index.len(), sizes.iter().sum::<usize>() + 1);
    }

    #[test]
    fn a_training_state_has_distance_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let tasks: Vec<Dataset> = (0..3).map(|k| random_task(&mut rng, 700, k as f64)).collect();
        let mut index = CoverageIndex::new(scaling());
        for t in &tasks {
            index.add_task(t);
        }
        for t in &tasks {
            for s in t.iter().step_by(7) {
                assert_eq!(index.nearest_distance(&s.state, 3), Some(0.0));
            }
        }
        let visited: Vec<[f64; 5]> = tasks[1].iter().map(|s| s.state).collect();
        let c = index.coverage(&visited, 3).unwrap();
        assert_eq!((c.p95, c.max, c.steps), (0.0, 0.0, 700));
        // Only task 0 known: task 1's states are away from it.
        assert!(index.coverage(&visited, 1).unwrap().p95 > 0.0);
    }

    #[test]
    fn coverage_is_the_nearest_rank_p95() {
        // One training state at the origin; visited states at scaled distance 1..=40 along x_ref.
        let mut index = CoverageIndex::new(scaling());
        index.add_task(&Dataset::new(vec![Sample { state: [0.0; 5], action: 0.0 }]));
        let visited: Vec<[f64; 5]> = (1..=40).rev().map(|i| [2.0 * i as f64, 0.0, 0.0, 0.0, 0.0]).collect();
        let c = index.coverage(&visited, 1).unwrap();
        // ceil(0.95 * 40) = 38th smallest.
        assert_eq!((c.p95, c.max, c.steps), (38.0, 40.0, 40));
        let one = index.coverage(&visited[..1], 1).unwrap();
        assert_eq!((one.p95, one.max), (40.0, 40.0));
        // 20 steps: the 19th smallest.
        assert_eq!(index.coverage(&visited[20..], 1).unwrap().p95, 19.0);
    }

    #[test]
    fn undefined_cases_are_none_and_nothing_panics() {
        let mut index = CoverageIndex::new(scaling());
        let s = [1.0, 0.1, 10.0, 0.0, 0.1];
        assert_eq!(index.coverage(&[s], 0), None, "no training state");
        assert_eq!(index.nearest_distance(&s, 5), None);
        index.add_task(&Dataset::default());
        assert_eq!(index.coverage(&[s], 1), None, "empty task");
        let bad = Sample { state: [f64::NAN, 0.0, f64::INFINITY, 0.0, 0.0], action: 0.0 };
        index.add_task(&Dataset::new(vec![bad, Sample { state: s, action: 0.0 }]));
        assert_eq!(index.len(), 1, "non-finite training state skipped");
        assert_eq!(index.coverage(&[], 2), None, "no step");
        assert_eq!(index.coverage(&[[f64::NAN; 5]], 2), None, "no finite step");
        let c = index.coverage(&[[f64::NAN; 5], s], 2).unwrap();
        assert_eq!((c.p95, c.steps), (0.0, 1));
        assert_eq!(index.nearest_distance(&[f64::INFINITY; 5], 2), None);
    }
}
