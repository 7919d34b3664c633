//! The episodic memory of the continual learner, with a log of every decision it takes.
//!
//! A sample of driving experience is a state `s = [x_ref, y_ref, vx, vy, r]` and an action `a`
//! (commanded steering, rad). The memory holds [`Entry`]s: such a sample plus the task it came
//! from, its index in that task's training data, its EVAL score and a stable id (ids are never
//! reused; entries are kept in id order, i.e. insertion order).
//!
//! Two selection rules ([`Selection`]), both applied once per learned task by
//! [`EpisodicMemory::offer_task`]:
//!
//! * [`Selection::Random`]: A-GEM without memory evaluation ("LL-no-ME"; also what `replay` and
//!   `gem` use). A seeded, uniformly random subset of `per_task` samples of the task's training
//!   data is offered (in ascending sample order). While the memory has room every offered
//!   sample enters. When it is full the memory is kept *balanced*: let `m` be the task other than
//!   the offered one with the most entries (ties: the lowest task id); if the offered task
//!   already holds at least as many entries as `m`, the sample is rejected
//!   ([`RejectReason::QuotaReached`]); otherwise a uniformly random entry of `m` is evicted
//!   ([`ReplaceCause::Balance`]). So after each task the per-task counts differ by at most one
//!   (when every task offered enough samples), i.e. each holds about `capacity / tasks`.
//!
//! * [`Selection::Evaluated`]: memory evaluation ("LL-ME", paper eq. 8-11). The samples of the
//!   new task are taken one by one, in order, and compared with the memory as it is at that
//!   moment (which includes samples of the same task inserted just before). With the
//!   standardised squared distance (`scales` fixed at construction)
//!
//!   ```text
//!   sim(s_k, s_j) = || s_k / scales - s_j / scales ||_2^2
//!   ```
//!
//!   - eq. 8: if `sim(s_k, s_j) > eta` for every entry `j`, the sample is novel and enters;
//!   - eq. 10: otherwise `S_k = {(s_k, a_k)} U {(s_j, a_j) in M : sim(s_k, s_j) <= eta}`;
//!   - eq. 9: `(s_o, a_o) = argmin_{S_k} EVAL(s, a)` stays and every other member of `S_k` leaves
//!     the memory. If the winner is the new sample, it enters and all its similar entries are
//!     evicted ([`Decision::Replaced`], cause [`ReplaceCause::Similar`]); if the winner is an old
//!     entry, the new sample is rejected ([`RejectReason::Dominated`]) and the other similar old
//!     entries are evicted in favour of the winner (listed in `collapsed`).
//!   - eq. 11: `EVAL(s, a) = ||a||_2^2` ([`Eval::SteeringEffort`], minimal steering effort).
//!
//!   Rules where the paper is silent, each a setting of [`Selection::Evaluated`]: ties in EVAL
//!   keep the incumbent (the new sample must be *strictly* better to win; among old entries
//!   the oldest, lowest id, wins). Which samples of a task are offered and in what order is
//!   [`MemoryOffer`] ([`offer`]: the data order by default, or shuffled, optionally a quota). What
//!   a novel sample does when the memory is full is [`MemoryFull`] ([`full`]: evict the
//!   highest-EVAL entry, keep tasks balanced, or keep the memory spread over the state space).
//!   EVAL is [`Eval`] ([`eval`]). A consequence of eq. 8-10: any two entries inserted by
//!   evaluated updates are always more than `eta` apart. [`diagnostics`] compares what a memory
//!   holds with its data.
//!
//! Every offered sample gets exactly one [`Decision`]; an [`Update`] groups the decisions of one
//! task with its [`Counts`], so `inserted + replaced + rejected == offered`. Samples with a
//! non-finite state or action are rejected ([`RejectReason::NonFinite`]).
//!
//! EVAL is pluggable: [`Eval`] is the serialisable choice stored in the configuration, and any
//! [`Evaluator`] (it scores a whole task's samples at once) can be passed to
//! [`EpisodicMemory::offer_task_with`] (entries keep the score they were given when they
//! entered; mixing evaluators in one memory is the caller's decision).
//!
//! Cost of an evaluated update: finding the similar entries of each offered sample is one
//! linear scan of the memory ([`NeighbourSearch::Scan`], O(samples x entries), about 4 million
//! distance evaluations for 2,000 x 2,000), or, by default, a query of the entries'
//! [`StateIndex`](crate::state_index::StateIndex) ([`NeighbourSearch::Index`]), which gives the
//! same set to the bit; evictions shift the entries after them. No per-sample allocation
//! beyond the log.
//!
//! One concern per file: this one holds the memory, its entries and its configuration; `random`
//! and `evaluated` the two selection rules, [`full`] what a full memory does, [`offer`] and
//! [`eval`] the offer and the EVAL, `log` the decision log, `validate` the checks of a
//! restored memory, [`diagnostics`] what the memory holds against its data.

use std::collections::BTreeMap;

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub mod diagnostics;
pub mod eval;
mod evaluated;
pub mod full;
mod log;
pub mod offer;
mod random;
mod validate;

pub use eval::{Eval, EvalContext, Evaluator, PointEval};
pub use evaluated::NeighbourSearch;
pub use full::MemoryFull;
pub use log::{Counts, Decision, RejectReason, ReplaceCause, Update};
pub use offer::{MemoryOffer, OfferOrder};

use evaluated::EvaluatedRules;

pub use lpt_collect::history::{History, NO_HISTORY};

/// A state of driving experience: `[x_ref, y_ref, vx, vy, r]`.
pub type State = [f64; 5];

/// Anything that can hand out the samples of one task by index.
///
/// Implemented for slices and vectors of `(state, action)` pairs and for a pair of parallel
/// slices `(&[State], &[f64])` (the shorter length counts).
pub trait SampleSource {
    /// Number of samples.
    fn n_samples(&self) -> usize;
    /// Sample `i` (`i < n_samples()`).
    fn sample(&self, i: usize) -> (State, f64);
    /// Sample `i`'s history (none unless the source holds it).
    fn history(&self, i: usize) -> History {
        let _ = i;
        NO_HISTORY
    }
}

impl SampleSource for [(State, f64)] {
    fn n_samples(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (State, f64) {
        self[i]
    }
}

impl SampleSource for Vec<(State, f64)> {
    fn n_samples(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (State, f64) {
        self[i]
    }
}

impl SampleSource for (&[State], &[f64]) {
    fn n_samples(&self) -> usize {
        self.0.len().min(self.1.len())
    }
    fn sample(&self, i: usize) -> (State, f64) {
        (self.0[i], self.1[i])
    }
}

/// Identifies a memory entry (or a sample that became one): id, source task, sample index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EntryRef {
    /// Stable entry id (never reused).
    pub id: u64,
    /// Task the sample came from.
    pub task: usize,
    /// Index of the sample in that task's training data.
    pub sample: usize,
}

/// One sample held by the episodic memory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Stable entry id (never reused).
    pub id: u64,
    /// Task the sample came from.
    pub task: usize,
    /// Index of the sample in that task's training data.
    pub sample: usize,
    /// `[x_ref, y_ref, vx, vy, r]`.
    pub state: State,
    /// Commanded steering (rad).
    pub action: f64,
    /// EVAL score given when the sample entered.
    pub eval: f64,
    /// The sample's history (`learner.inputs`; absent and zero for the paper's inputs). Not part
    /// of the state the memory compares: similarity is over the five features.
    #[serde(default, skip_serializing_if = "lpt_collect::history::is_no_history")]
    pub history: History,
}

impl Entry {
    /// The identifying part of the entry.
    pub fn reference(&self) -> EntryRef {
        EntryRef { id: self.id, task: self.task, sample: self.sample }
    }
}

/// How the memory selects samples of a learned task.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Selection {
    /// A-GEM "LL-no-ME": a seeded uniform random subset of `per_task` samples per task, balanced
    /// per-task quotas when full (see the module docs).
    Random {
        /// Samples offered per task.
        per_task: usize,
    },
    /// A-GEM "LL-ME": memory evaluation, eq. 8-10 (see the module docs).
    Evaluated {
        /// Similarity threshold on the standardised squared distance.
        eta: f64,
        /// Standardisation: `s / scales` componentwise (all > 0).
        scales: State,
        /// What a novel sample does when the memory is full (`learner.memory_full`; absent in
        /// saves before the validated rules, which used `highest-eval`).
        #[serde(default)]
        full: MemoryFull,
        /// Which samples of a task are offered, in what order (`learner.memory_offer`,
        /// `learner.memory_offer_quota`; absent in earlier saves: the stream, all of it).
        #[serde(default)]
        offer: MemoryOffer,
    },
}

impl Selection {
    /// The evaluated selection with eta and scales, and the earlier rules
    /// (`highest-eval`, the whole task in stream order).
    pub fn evaluated(eta: f64, scales: State) -> Self {
        Selection::Evaluated { eta, scales, full: MemoryFull::default(), offer: MemoryOffer::default() }
    }
}

/// Configuration of an [`EpisodicMemory`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemoryConfig {
    /// Maximum number of entries.
    pub capacity: usize,
    /// Selection rule.
    pub selection: Selection,
    /// EVAL used by [`EpisodicMemory::offer_task`] (random memories also score their entries,
    /// for display).
    pub eval: Eval,
    /// Seed of the memory's own RNG (random subsets and evictions).
    pub seed: u64,
}

/// Invalid memory configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MemoryError {
    /// `eta` must be finite and >= 0.
    #[error("memory: eta must be finite and >= 0, got {0}")]
    BadEta(f64),
    /// Every scale must be finite and > 0.
    #[error("memory: scales must be finite and > 0, got {0:?}")]
    BadScales(State),
}

/// Episodic memory with a decision log. See the module docs for the rules.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodicMemory {
    config: MemoryConfig,
    entries: Vec<Entry>,
    next_id: u64,
    rng: ChaCha8Rng,
    updates: Vec<Update>,
    #[serde(skip)]
    kept: evaluated::KeptIndexes,
}

impl EpisodicMemory {
    /// An empty memory. Validates `eta` and `scales` of an evaluated selection.
    pub fn new(config: MemoryConfig) -> Result<Self, MemoryError> {
        if let Selection::Evaluated { eta, scales, .. } = config.selection {
            if !(eta.is_finite() && eta >= 0.0) {
                return Err(MemoryError::BadEta(eta));
            }
            if scales.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(MemoryError::BadScales(scales));
            }
        }
        Ok(Self {
            config,
            entries: Vec::new(),
            next_id: 0,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            updates: Vec::new(),
            kept: Default::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MemoryConfig {
        &self.config
    }

    /// Maximum number of entries.
    pub fn capacity(&self) -> usize {
        self.config.capacity
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// No entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// All entries, in id (insertion) order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Entry at position `i` of [`entries`](Self::entries) (positions are what the batch
    /// samplers return; they change when entries are evicted, ids do not).
    pub fn entry(&self, i: usize) -> &Entry {
        &self.entries[i]
    }

    /// Every update so far, oldest first.
    pub fn updates(&self) -> &[Update] {
        &self.updates
    }

    /// The update of the last offered task.
    pub fn last_update(&self) -> Option<&Update> {
        self.updates.last()
    }

    /// Counts summed over every update that offered `task`.
    pub fn counts_for_task(&self, task: usize) -> Counts {
        let mut c = Counts::default();
        for u in self.updates.iter().filter(|u| u.task == task) {
            c.merge(&u.counts);
        }
        c
    }

    /// Tasks with at least one entry, ascending.
    pub fn tasks(&self) -> Vec<usize> {
        self.composition().into_iter().map(|(t, _)| t).collect()
    }

    /// `(task, number of entries)` for every task present, ascending by task.
    pub fn composition(&self) -> Vec<(usize, usize)> {
        self.task_counts().into_iter().collect()
    }

    /// Positions (into [`entries`](Self::entries)) of the entries of `task`, ascending.
    pub fn entries_of_task(&self, task: usize) -> Vec<usize> {
        self.entries.iter().enumerate().filter(|(_, e)| e.task == task).map(|(i, _)| i).collect()
    }

    /// A minibatch of positions into [`entries`](Self::entries), drawn uniformly *without*
    /// replacement (partial Fisher-Yates); if `n >= len()` every entry is returned once, in
    /// random order. Empty memory or `n == 0`: empty.
    pub fn sample_batch<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.entries.len()).collect();
        partial_shuffle(&mut idx, n, rng);
        idx
    }

    /// Like [`sample_batch`](Self::sample_batch), restricted to the entries of `task` (for GEM's
    /// per-task memory gradients).
    pub fn sample_task_batch<R: Rng + ?Sized>(&self, task: usize, n: usize, rng: &mut R) -> Vec<usize> {
        let mut idx = self.entries_of_task(task);
        partial_shuffle(&mut idx, n, rng);
        idx
    }

    /// Offer the training data of a learned task, scored with the configured [`Eval`].
    /// Returns the update (also kept in [`updates`](Self::updates)).
    pub fn offer_task<S: SampleSource + ?Sized>(&mut self, task: usize, data: &S) -> &Update {
        let eval = self.config.eval;
        self.offer_task_with(task, data, &eval)
    }

    /// Offer the training data of a learned task, scored with any [`Evaluator`].
    pub fn offer_task_with<S: SampleSource + ?Sized>(
        &mut self,
        task: usize,
        data: &S,
        evaluator: &dyn Evaluator,
    ) -> &Update {
        self.offer_task_searching(task, data, evaluator, NeighbourSearch::Index)
    }

    /// [`offer_task_with`](Self::offer_task_with) finding the similar entries of eq. 8/10 by
    /// `search` (the same decisions, bit for bit, either way).
    pub fn offer_task_searching<S: SampleSource + ?Sized>(
        &mut self,
        task: usize,
        data: &S,
        evaluator: &dyn Evaluator,
        search: NeighbourSearch,
    ) -> &Update {
        let available = data.n_samples();
        let decisions = match self.config.selection {
            Selection::Random { per_task } => self.update_random(task, data, per_task, evaluator),
            Selection::Evaluated { eta, scales, full, offer } => {
                let rules = EvaluatedRules { eta, scales, full, offer };
                self.update_evaluated(task, data, &rules, evaluator, search)
            }
        };
        let mut counts = Counts::default();
        for d in &decisions {
            counts.add(d);
        }
        self.updates.push(Update { task, available, counts, decisions, len_after: self.entries.len() });
        self.updates.last().expect("just pushed")
    }

    fn task_counts(&self) -> BTreeMap<usize, usize> {
        task_counts(&self.entries)
    }

    fn make_entry(
        &mut self,
        task: usize,
        sample: usize,
        state: State,
        action: f64,
        history: History,
        eval: f64,
    ) -> Entry {
        let id = self.next_id;
        self.next_id += 1;
        Entry { id, task, sample, state, action, eval, history }
    }
}

/// Entries per task, ascending by task.
pub(crate) fn task_counts(entries: &[Entry]) -> BTreeMap<usize, usize> {
    let mut m = BTreeMap::new();
    for e in entries {
        *m.entry(e.task).or_insert(0) += 1;
    }
    m
}

pub(crate) fn finite(state: &State, action: f64) -> bool {
    action.is_finite() && state.iter().all(|x| x.is_finite())
}

/// Shuffle the first `min(n, len)` positions of `v` uniformly (partial Fisher-Yates) and
/// truncate to them.
pub(crate) fn partial_shuffle<R: Rng + ?Sized>(v: &mut Vec<usize>, n: usize, rng: &mut R) {
    let len = v.len();
    let k = n.min(len);
    for i in 0..k {
        let j = rng.random_range(i..len);
        v.swap(i, j);
    }
    v.truncate(k);
}

#[cfg(test)]
mod fixtures;

#[cfg(test)]
mod tests {
    use super::fixtures::*;
    use super::*;

    #[test]
    fn non_finite_samples_are_rejected() {
        let data = vec![(at(0.0), f64::NAN), ([f64::INFINITY, 0.0, 0.0, 0.0, 0.0], 0.1), (at(3.0), 0.1)];
        for mut m in [evaluated(10, 0.1), random(10, 10, 0)] {
            m.offer_task(0, &data);
            assert_eq!(m.len(), 1);
            let c = m.last_update().unwrap().counts;
            assert_eq!((c.offered, c.inserted, c.rejected), (3, 1, 2));
        }
    }

    #[test]
    fn sample_batch_without_replacement() {
        let mut m = random(100, 30, 3);
        m.offer_task(0, &synthetic_task(0, 30));
        m.offer_task(1, &synthetic_task(1, 30));
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let b = m.sample_batch(16, &mut rng);
        assert_eq!(b.len(), 16);
        let mut s = b.clone();
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), 16);
        assert!(s.iter().all(|&i| i < m.len()));
        let mut all = m.sample_batch(1000, &mut rng);
        all.sort_unstable();
        assert_eq!(all, (0..60).collect::<Vec<_>>());
        let tb = m.sample_task_batch(1, 10, &mut rng);
        assert_eq!(tb.len(), 10);
        assert!(tb.iter().all(|&i| m.entry(i).task == 1));
        assert_eq!(m.tasks(), vec![0, 1]);
        assert!(m.sample_batch(5, &mut rng).iter().all(|&i| i < 60));
        // Uniformity, roughly: every entry gets drawn over many batches.
        let mut hits = vec![0usize; 60];
        for _ in 0..200 {
            for i in m.sample_batch(8, &mut rng) {
                hits[i] += 1;
            }
        }
        assert!(hits.iter().all(|&h| h > 5), "{hits:?}");
    }

    #[test]
    fn parallel_slices_and_custom_evaluator() {
        struct Abs;
        impl PointEval for Abs {
            fn eval(&self, _s: &State, a: f64) -> f64 {
                a.abs()
            }
        }
        let states = [at(0.0), at(0.01)];
        let actions = [-0.5, 0.2];
        let mut m = evaluated(10, 0.5);
        m.offer_task_with(0, &(&states[..], &actions[..]), &Abs);
        assert_eq!(m.len(), 1);
        assert_eq!(m.entries()[0].eval, 0.2);
        assert_eq!(m.entries()[0].sample, 1);
    }

    #[test]
    fn serde_round_trip_continues_identically() {
        let mut m = random(25, 10, 5);
        m.offer_task(0, &synthetic_task(0, 40));
        m.offer_task(1, &synthetic_task(1, 40));
        let json = serde_json::to_string(&m).unwrap();
        let mut back: EpisodicMemory = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        m.offer_task(2, &synthetic_task(2, 40));
        back.offer_task(2, &synthetic_task(2, 40));
        assert_eq!(m.entries(), back.entries());
        assert_eq!(m.updates(), back.updates());
    }

    #[test]
    fn bad_config_is_refused() {
        let mk = |eta, scales| {
            EpisodicMemory::new(MemoryConfig {
                capacity: 1,
                selection: Selection::evaluated(eta, scales),
                eval: Eval::Zero,
                seed: 0,
            })
        };
        assert!(matches!(mk(-1.0, ONES), Err(MemoryError::BadEta(_))));
        assert!(matches!(mk(f64::NAN, ONES), Err(MemoryError::BadEta(_))));
        assert!(matches!(mk(1.0, [1.0, 0.0, 1.0, 1.0, 1.0]), Err(MemoryError::BadScales(_))));
        assert!(mk(0.0, ONES).is_ok());
    }
}
