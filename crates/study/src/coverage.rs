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
//! The nearest-neighbour search is exact: [`CoverageIndex`] holds the scaled training states in
//! a [`StateIndex`] (the one index of the learner's memory too: a forest of k-d trees grown task
//! by task by the logarithmic method, [`lpt_learn::state_index`]) under the Euclidean metric,
//! each point tagged with its task, so a query can be restricted to the first `k` tasks added.
//! The queries of one episode are warm started from the previous step's neighbour. The search
//! skips a box only when it is farther than the best point so far, with the box distance summed
//! like the point distance, so the result is bit for bit the brute-force minimum.
//!
//! On the paper stream (53 tasks, 149k training states, the shared 2-core machine under load)
//! growing the index takes about 60 ms and a query about 1.4 us, so the 53 tests of a method
//! (about 85k steps) add about 0.15 s of one core.

use lpt_collect::tasks::Task;
use lpt_learn::dataset::{Dataset, FeatureScaling, STATE_DIM};
use lpt_learn::policy_controller::observed_states;
use lpt_learn::state_index::{Among, Euclidean, Neighbour, StateIndex};
use lpt_sim::episode::{TraceRow, percentile};
use lpt_sim::road::Road;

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

/// Where a nearest training sample came from ([`CoverageIndex::nearest_sample`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearestSample {
    /// The task, 0-based in the order added.
    pub task: usize,
    /// Its index in the task's training set.
    pub sample: usize,
    /// Distance in scaled state space.
    pub distance: f64,
}

/// The scaled training states of the tasks added so far, for exact nearest-neighbour queries
/// (see the module docs).
#[derive(Debug, Clone)]
pub struct CoverageIndex {
    scaling: FeatureScaling,
    /// Scaled states tagged by task; cheap to clone (its trees are shared).
    index: StateIndex<Euclidean>,
    tasks: usize,
    /// The id of each task's first sample: a point's sample index is `id - firsts[task]`.
    firsts: Vec<u64>,
    /// Samples of the last task added (finite or not).
    last_len: u64,
}

impl CoverageIndex {
    /// An empty index scaling states like `scaling` (the policy's).
    pub fn new(scaling: FeatureScaling) -> Self {
        CoverageIndex {
            scaling,
            index: StateIndex::new(Euclidean),
            tasks: 0,
            firsts: Vec::new(),
            last_len: 0,
        }
    }

    /// Tasks added.
    pub fn tasks(&self) -> usize {
        self.tasks
    }

    /// Points held (finite training states of every task added).
    pub fn len(&self) -> usize {
        self.index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Add the next task's training states (non-finite ones are skipped).
    pub fn add_task(&mut self, train: &Dataset) {
        let task = u32::try_from(self.tasks).unwrap_or(u32::MAX);
        // Ids count the samples of the tasks before (the index skips non-finite states).
        let first = self.firsts.last().map_or(0, |f| f + self.last_len);
        self.firsts.push(first);
        self.last_len = train.len() as u64;
        let scaled = train.iter().map(|s| self.scaling.scale_state(&s.state));
        self.index.extend(scaled.enumerate().map(|(i, c)| (first + i as u64, task, c)));
        self.tasks += 1;
    }

    /// Add the training sets of `tasks[self.tasks()..n]` (nothing when `n <= self.tasks()`).
    pub fn extend_to(&mut self, tasks: &[Task], n: usize) {
        for t in tasks.iter().take(n).skip(self.tasks) {
            self.add_task(&t.train);
        }
    }

    /// Nearest point of the first `tasks` tasks to the scaled query `q`, starting from the
    /// bound set by `start` (a point of those tasks).
    fn nearest_scaled(
        &self,
        q: &[f64; STATE_DIM],
        tasks: usize,
        start: Option<Neighbour>,
    ) -> Option<Neighbour> {
        let among = Among { tags_below: Some(u32::try_from(tasks).unwrap_or(u32::MAX)), except: None };
        self.index.nearest(q, &among, start)
    }

    /// Distance in scaled state space from the physical state `state` to the nearest training
    /// state of the first `tasks` tasks added; `None` if there is none or `state` is not
    /// finite.
    pub fn nearest_distance(&self, state: &[f64; STATE_DIM], tasks: usize) -> Option<f64> {
        if !state.iter().all(|v| v.is_finite()) {
            return None;
        }
        self.nearest_scaled(&self.scaling.scale_state(state), tasks, None).map(|n| n.dist.sqrt())
    }

    /// The training sample nearest to the physical state `state` among the first `tasks` tasks
    /// added: its task (0-based, in the order added), its index in that task's training set and
    /// its distance in scaled state space; `None` if there is none or `state` is not finite.
    pub fn nearest_sample(&self, state: &[f64; STATE_DIM], tasks: usize) -> Option<NearestSample> {
        if !state.iter().all(|v| v.is_finite()) {
            return None;
        }
        let n = self.nearest_scaled(&self.scaling.scale_state(state), tasks, None)?;
        let task = self.firsts.partition_point(|&f| f <= n.id).checked_sub(1)?;
        Some(NearestSample { task, sample: (n.id - self.firsts[task]) as usize, distance: n.dist.sqrt() })
    }

    /// Coverage of the visited physical states `states` against the first `tasks` tasks
    /// added (see the module docs); `None` without a training state or a finite visited state.
    pub fn coverage(&self, states: &[[f64; STATE_DIM]], tasks: usize) -> Option<Coverage> {
        let mut hint = None;
        let mut d: Vec<f64> = Vec::with_capacity(states.len());
        for s in states.iter().filter(|s| s.iter().all(|v| v.is_finite())) {
            let n = self.nearest_scaled(&self.scaling.scale_state(s), tasks, hint)?;
            hint = Some(n);
            d.push(n.dist.sqrt());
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
                history: lpt_collect::history::NO_HISTORY,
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
        index.add_task(&Dataset::new(vec![Sample::new([0.0; 5], 0.0)]));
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
        let bad = Sample::new([f64::NAN, 0.0, f64::INFINITY, 0.0, 0.0], 0.0);
        index.add_task(&Dataset::new(vec![bad, Sample::new(s, 0.0)]));
        assert_eq!(index.len(), 1, "non-finite training state skipped");
        assert_eq!(index.coverage(&[], 2), None, "no step");
        assert_eq!(index.coverage(&[[f64::NAN; 5]], 2), None, "no finite step");
        let c = index.coverage(&[[f64::NAN; 5], s], 2).unwrap();
        assert_eq!((c.p95, c.steps), (0.0, 1));
        assert_eq!(index.nearest_distance(&[f64::INFINITY; 5], 2), None);
    }
}
