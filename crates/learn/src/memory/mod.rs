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
//! distance evaluations for 2,000 x 2,000), or, by default, a look into the 3 x 3 cells of a
//! grid around it ([`NeighbourSearch::Grid`], module [`neighbour_grid`](super::neighbour_grid)),
//! which gives the same set to the bit; evictions shift the entries after them. No per-sample
//! allocation beyond the log.

use std::collections::BTreeMap;

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::neighbour_grid::NeighbourGrid;
use lpt_base::check::{Checked, ensure};

pub mod diagnostics;
pub mod eval;
pub mod full;
pub mod offer;

pub use eval::{Eval, EvalContext, Evaluator, PointEval};
pub use full::MemoryFull;
pub use offer::{MemoryOffer, OfferOrder};

use full::{Density, FullContext, FullDecision, Novel, balanced_eviction};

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

/// Why an evicting insertion happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplaceCause {
    /// Eq. 9: the new sample has the lowest EVAL in `S_k`; its similar entries leave.
    Similar,
    /// Novel sample, memory full: it displaced the entry with the highest EVAL.
    Capacity,
    /// Memory full: it displaced a random entry of the most-represented task (the random
    /// memory, and the evaluated one under `memory_full = "balanced"`).
    Balance,
    /// Evaluated memory full (`memory_full = "coverage"`): it lies farther from the memory
    /// than the closest pair of entries, one of which it displaced.
    Coverage,
}

/// Why an offered sample did not enter the memory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum RejectReason {
    /// Eq. 9: an old similar entry (`by`) has an EVAL lower than or equal to the sample's. The
    /// other similar entries of `S_k` (`collapsed`) were evicted in favour of `by`.
    Dominated {
        /// The surviving entry.
        by: EntryRef,
        /// Entries evicted because `by` was better (may be empty).
        collapsed: Vec<EntryRef>,
    },
    /// Novel sample, memory full, and its EVAL is not lower than the highest EVAL in memory
    /// (`highest`; `None` when the capacity is 0).
    Full {
        /// The entry with the highest EVAL.
        highest: Option<EntryRef>,
    },
    /// Memory full (random, or evaluated under `memory_full = "balanced"`) and the sample's
    /// task already holds at least as many entries as any other task.
    QuotaReached,
    /// Evaluated memory full (`memory_full = "coverage"`) and the sample lies no farther from
    /// its nearest entry (`nearest`; `None` when the capacity is 0) than the closest pair of
    /// entries from each other.
    Crowded {
        /// The entry nearest to the sample.
        nearest: Option<EntryRef>,
    },
    /// Non-finite state or action.
    NonFinite,
}

/// What happened to one offered sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "decision")]
pub enum Decision {
    /// The sample entered without evicting anything.
    Inserted {
        /// The new entry.
        entry: EntryRef,
    },
    /// The sample entered and evicted `evicted` (the sample is the evictor).
    Replaced {
        /// The new entry (the evictor).
        entry: EntryRef,
        /// Why it could evict.
        cause: ReplaceCause,
        /// Entries it evicted (at least one).
        evicted: Vec<EntryRef>,
    },
    /// The sample did not enter.
    Rejected {
        /// Task of the sample.
        task: usize,
        /// Index of the sample in the task's training data.
        sample: usize,
        /// Why, or by whom.
        reason: RejectReason,
    },
}

impl Decision {
    /// Task of the offered sample.
    pub fn task(&self) -> usize {
        match self {
            Decision::Inserted { entry } | Decision::Replaced { entry, .. } => entry.task,
            Decision::Rejected { task, .. } => *task,
        }
    }

    /// Index of the offered sample in its task's training data.
    pub fn sample(&self) -> usize {
        match self {
            Decision::Inserted { entry } | Decision::Replaced { entry, .. } => entry.sample,
            Decision::Rejected { sample, .. } => *sample,
        }
    }

    /// Every eviction this decision caused, as `(evictor, evicted)`. The evictor is the new
    /// entry for [`Decision::Replaced`] and the surviving old entry for a dominated rejection.
    pub fn evictions(&self) -> Vec<(EntryRef, EntryRef)> {
        match self {
            Decision::Replaced { entry, evicted, .. } => evicted.iter().map(|e| (*entry, *e)).collect(),
            Decision::Rejected { reason: RejectReason::Dominated { by, collapsed }, .. } => {
                collapsed.iter().map(|e| (*by, *e)).collect()
            }
            _ => Vec::new(),
        }
    }

    /// Every entry the decision names: the new entry, the entries it evicted, the dominating
    /// or highest entry and the collapsed ones.
    fn refs(&self) -> Vec<&EntryRef> {
        match self {
            Decision::Inserted { entry } => vec![entry],
            Decision::Replaced { entry, evicted, .. } => std::iter::once(entry).chain(evicted).collect(),
            Decision::Rejected { reason: RejectReason::Dominated { by, collapsed }, .. } => {
                std::iter::once(by).chain(collapsed).collect()
            }
            Decision::Rejected { reason: RejectReason::Full { highest }, .. } => highest.iter().collect(),
            Decision::Rejected { reason: RejectReason::Crowded { nearest }, .. } => nearest.iter().collect(),
            Decision::Rejected { .. } => Vec::new(),
        }
    }

    /// Whether the decision was taken by a full memory's rule (a capacity, balance or coverage
    /// eviction; a full, quota or crowded rejection).
    pub fn met_a_full_memory(&self) -> bool {
        matches!(
            self,
            Decision::Replaced {
                cause: ReplaceCause::Capacity | ReplaceCause::Balance | ReplaceCause::Coverage,
                ..
            } | Decision::Rejected {
                reason: RejectReason::Full { .. } | RejectReason::QuotaReached | RejectReason::Crowded { .. },
                ..
            }
        )
    }

    pub(crate) fn n_evicted(&self) -> usize {
        match self {
            Decision::Replaced { evicted, .. } => evicted.len(),
            Decision::Rejected { reason: RejectReason::Dominated { collapsed, .. }, .. } => collapsed.len(),
            _ => 0,
        }
    }
}

/// Counts of one update (or summed over updates).
///
/// `inserted + replaced + rejected == offered`; `evicted` counts entries that left the memory
/// (a replacing sample may evict several; a dominated rejection may collapse others).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// Samples offered to the memory (all of the task's data for evaluated memory, the random
    /// subset for random memory).
    pub offered: usize,
    /// Offered samples that entered without evicting.
    pub inserted: usize,
    /// Offered samples that entered by evicting at least one entry.
    pub replaced: usize,
    /// Offered samples that did not enter.
    pub rejected: usize,
    /// Entries evicted.
    pub evicted: usize,
}

impl Counts {
    fn add(&mut self, d: &Decision) {
        self.offered += 1;
        match d {
            Decision::Inserted { .. } => self.inserted += 1,
            Decision::Replaced { .. } => self.replaced += 1,
            Decision::Rejected { .. } => self.rejected += 1,
        }
        self.evicted += d.n_evicted();
    }

    fn merge(&mut self, o: &Counts) {
        self.offered += o.offered;
        self.inserted += o.inserted;
        self.replaced += o.replaced;
        self.rejected += o.rejected;
        self.evicted += o.evicted;
    }
}

/// The memory update after one learned task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Update {
    /// The task offered.
    pub task: usize,
    /// Number of samples in the task's data.
    pub available: usize,
    /// Summary of `decisions`.
    pub counts: Counts,
    /// One decision per offered sample, in the order they were taken.
    pub decisions: Vec<Decision>,
    /// Memory size after the update.
    pub len_after: usize,
}

/// How an evaluated update finds the entries similar to an offered sample (eq. 8/10).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NeighbourSearch {
    /// Test every entry: `O(entries)` per sample; the reference.
    Scan,
    /// Test only the entries that a [grid](super::neighbour_grid) of cells `sqrt(eta)` wide
    /// places near the sample (a superset of the similar ones), then sort them into position
    /// order: the scan's result, to the bit, at a fraction of its cost.
    Grid,
}

/// Episodic memory with a decision log. See the module docs for the rules.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodicMemory {
    config: MemoryConfig,
    entries: Vec<Entry>,
    next_id: u64,
    rng: ChaCha8Rng,
    updates: Vec<Update>,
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
        self.offer_task_searching(task, data, evaluator, NeighbourSearch::Grid)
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

    /// `Ok` when the memory is consistent with the tasks offered to it, `offered[k]` for the
    /// `k`-th update (one per offered task: the learned ones whose learning did not diverge),
    /// `train_lens[t]` the number of training samples of learned task `t`: at most `capacity` entries with ascending ids below the next id, every entry and
    /// every entry named in the decision log pointing at an offered task's sample, one update
    /// per task with as many decisions as the selection offers, counts that sum the
    /// decisions, sizes within the capacity, the last update's size the memory's and the next
    /// id the number of entries the log made. Else the
    /// refusal naming the field under `path`. Stored states, actions and scores are data and
    /// are not looked at.
    pub fn validate(&self, train_lens: &[usize], offered: &[usize], path: &str) -> Checked {
        lpt_base::check::check_rng(
            &self.rng,
            &ChaCha8Rng::seed_from_u64(self.config.seed),
            &format!("{path}.rng"),
        )?;
        let cap = self.config.capacity;
        let n = self.entries.len();
        ensure(n <= cap, || {
            (format!("{path}.entries"), format!("{n} entries in a memory of capacity {cap}"))
        })?;
        let mut last_id = None;
        for (i, e) in self.entries.iter().enumerate() {
            let at = format!("{path}.entries[{i}]");
            ensure(last_id.is_none_or(|l| e.id > l), || {
                (format!("{at}.id"), format!("id {} after id {last_id:?} (ids ascend)", e.id))
            })?;
            last_id = Some(e.id);
            self.check_ref(&e.reference(), train_lens, &at)?;
        }
        let tasks = offered.len();
        ensure(self.updates.len() == tasks, || {
            (format!("{path}.updates"), format!("{} updates for {tasks} offered tasks", self.updates.len()))
        })?;
        for ((i, u), &k) in self.updates.iter().enumerate().zip(offered) {
            let at = format!("{path}.updates[{i}]");
            let len = train_lens.get(k).copied();
            ensure(u.task == k && len.is_some(), || {
                (format!("{at}.task"), format!("task {}, the update of task {k}", u.task))
            })?;
            ensure(Some(u.available) == len, || {
                (format!("{at}.available"), format!("{} samples, task {k} has {len:?}", u.available))
            })?;
            let offered = match self.config.selection {
                Selection::Random { per_task } => per_task.min(u.available),
                Selection::Evaluated { offer, .. } => offer.count(u.available),
            };
            ensure(u.decisions.len() == offered, || {
                (
                    format!("{at}.decisions"),
                    format!("{} decisions for {offered} offered samples", u.decisions.len()),
                )
            })?;
            let mut counts = Counts::default();
            for (j, d) in u.decisions.iter().enumerate() {
                let at = format!("{at}.decisions[{j}]");
                ensure(d.task() == k && d.sample() < u.available, || {
                    (
                        at.clone(),
                        format!("sample {} of task {}, not one of task {k}'s samples", d.sample(), d.task()),
                    )
                })?;
                for r in d.refs() {
                    self.check_ref(r, train_lens.get(..=k).unwrap_or(train_lens), &at)?;
                }
                counts.add(d);
            }
            ensure(u.counts == counts, || {
                (format!("{at}.counts"), format!("{:?}, the decisions give {counts:?}", u.counts))
            })?;
            ensure(u.len_after <= cap, || {
                (format!("{at}.len_after"), format!("{} entries in a memory of capacity {cap}", u.len_after))
            })?;
        }
        let after = self.updates.last().map_or(0, |u| u.len_after);
        ensure(after == n, || {
            (format!("{path}.entries"), format!("{n} entries, the last update left {after}"))
        })?;
        // Every entry ever made took the next id: one per inserting or replacing decision.
        let made: usize = self.updates.iter().map(|u| u.counts.inserted + u.counts.replaced).sum();
        ensure(self.next_id == made as u64, || {
            (format!("{path}.next_id"), format!("{}, the decision log made {made} entries", self.next_id))
        })
    }

    /// Every entry holds the state and action of the training sample it names, bit for bit
    /// (`train[k]` = task k's training samples; run after [`validate`](Self::validate), which
    /// checks that the names are in range), and an EVAL score >= 0 (not NaN). The entry's
    /// copy is what the memory trains on and the export writes: one that differs from its
    /// sample would attribute data to the wrong sample.
    pub fn check_entries_match<S: SampleSource + ?Sized>(&self, train: &[&S], path: &str) -> Checked {
        for (i, e) in self.entries.iter().enumerate() {
            let at = format!("{path}.entries[{i}]");
            let named = train.get(e.task).filter(|t| e.sample < t.n_samples()).map(|t| t.sample(e.sample));
            let Some((state, action)) = named else {
                return Err((
                    format!("{at}.sample"),
                    format!("sample {} of task {}: not held", e.sample, e.task),
                ));
            };
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
            ensure(e.state.iter().zip(&state).all(|(a, b)| same(*a, *b)), || {
                (
                    format!("{at}.state"),
                    format!("{:?}, sample {} of task {} is {state:?}", e.state, e.sample, e.task),
                )
            })?;
            ensure(same(e.action, action), || {
                (
                    format!("{at}.action"),
                    format!("{:?}, sample {} of task {} has {action:?}", e.action, e.sample, e.task),
                )
            })?;
            // A score is a square, or 0: >= 0, and +inf when the square overflows.
            ensure(e.eval >= 0.0, || (format!("{at}.eval"), format!("{:e}: an EVAL score is >= 0", e.eval)))?;
        }
        Ok(())
    }

    /// An entry reference (at `path`) names an id already given and a training sample of one
    /// of the tasks of `train_lens`.
    fn check_ref(&self, r: &EntryRef, train_lens: &[usize], path: &str) -> Checked {
        ensure(r.id < self.next_id, || {
            (format!("{path}.id"), format!("id {} not given yet (next id {})", r.id, self.next_id))
        })?;
        ensure(r.task < train_lens.len() && r.sample < train_lens[r.task], || {
            (
                format!("{path}.sample"),
                format!(
                    "sample {} of task {}: not a training sample of the {} tasks offered",
                    r.sample,
                    r.task,
                    train_lens.len()
                ),
            )
        })
    }

    fn task_counts(&self) -> BTreeMap<usize, usize> {
        task_counts(&self.entries)
    }

    fn make_entry(&mut self, task: usize, sample: usize, state: State, action: f64, eval: f64) -> Entry {
        let id = self.next_id;
        self.next_id += 1;
        Entry { id, task, sample, state, action, eval }
    }

    fn update_random<S: SampleSource + ?Sized>(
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
                let e = self.make_entry(task, i, state, action, eval);
                decisions.push(Decision::Inserted { entry: e.reference() });
                self.entries.push(e);
                *counts.entry(task).or_insert(0) += 1;
                continue;
            }
            // Full: balance.
            match balanced_eviction(&self.entries, &counts, task, &mut self.rng) {
                Some((pos, vt)) => {
                    let evicted = self.entries.remove(pos).reference();
                    let e = self.make_entry(task, i, state, action, eval);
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

    fn update_evaluated<S: SampleSource + ?Sized>(
        &mut self,
        task: usize,
        data: &S,
        rules: &EvaluatedRules,
        evaluator: &dyn Evaluator,
        search: NeighbourSearch,
    ) -> Vec<Decision> {
        let (eta, scales) = (rules.eta, &rules.scales);
        let w = standardising_weights(scales);
        let n = data.n_samples();
        let order = rules.offer.indices(n, &mut self.rng);
        let all: Vec<(State, f64)> = (0..n).map(|i| data.sample(i)).collect();
        let scores = evaluator.score_task(&all, &EvalContext { eta, scales: *scales });
        let full_rule = rules.full.rule();
        let mut idx = Indexes {
            grid: (search == NeighbourSearch::Grid).then(|| {
                let queried = order.iter().map(|&i| &all[i]).filter(|(s, a)| finite(s, *a)).map(|(s, _)| s);
                let mut g =
                    NeighbourGrid::new(eta, scales, self.entries.iter().map(|e| &e.state).chain(queried));
                for e in &self.entries {
                    g.insert(e.id, &e.state);
                }
                g
            }),
            density: None,
        };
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
            let within = |s: &State| sq_dist_weighted(&state, s, &w) <= eta;
            match &idx.grid {
                Some(g) => {
                    g.candidates(&state, |id, s| {
                        if within(s) {
                            similar.push(self.position_of(id));
                        }
                    });
                    similar.sort_unstable();
                    similar.dedup();
                }
                None => similar.extend((0..self.entries.len()).filter(|&p| within(&self.entries[p].state))),
            }

            if similar.is_empty() {
                // Eq. 8: novel.
                if self.entries.len() < self.config.capacity {
                    let e = self.make_entry(task, i, state, action, eval);
                    decisions.push(Decision::Inserted { entry: e.reference() });
                    self.push_indexed(e, &mut idx);
                    continue;
                }
                // Full: the configured rule (`learner.memory_full`).
                if full_rule.needs_density() && idx.density.is_none() {
                    idx.density = Some(Density::new(&self.entries, &w));
                }
                let mut ctx = FullContext {
                    entries: &self.entries,
                    rng: &mut self.rng,
                    density: idx.density.as_ref(),
                    weights: &w,
                };
                match full_rule.decide(&mut ctx, &Novel { task, state, eval }) {
                    FullDecision::Evict { position, cause } => {
                        let evicted = self.remove_indexed(position, &mut idx);
                        let e = self.make_entry(task, i, state, action, eval);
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
                let e = self.make_entry(task, i, state, action, eval);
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
        decisions
    }

    /// Append `e` (its id above every other) and record it in the indexes.
    fn push_indexed(&mut self, e: Entry, idx: &mut Indexes) {
        if let Some(g) = &mut idx.grid {
            g.insert(e.id, &e.state);
        }
        self.entries.push(e);
        if let Some(d) = &mut idx.density {
            d.pushed(&self.entries);
        }
    }

    /// Remove the entry at position `p`, also from the indexes.
    fn remove_indexed(&mut self, p: usize, idx: &mut Indexes) -> EntryRef {
        let e = self.entries.remove(p);
        if let Some(g) = &mut idx.grid {
            g.remove(e.id, &e.state);
        }
        if let Some(d) = &mut idx.density {
            d.removed(&self.entries, p, e.id);
        }
        e.reference()
    }

    /// Position of the entry with `id`: a binary search, since entries are in ascending id
    /// order (a scan if a restored memory broke that order).
    ///
    /// # Panics
    /// If no entry has that id (the grid holds only present ids).
    fn position_of(&self, id: u64) -> usize {
        self.entries.binary_search_by_key(&id, |e| e.id).unwrap_or_else(|_| {
            self.entries.iter().position(|e| e.id == id).expect("the grid holds only present ids")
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
        let grid = &mut idx.grid;
        self.entries.retain(|e| {
            let here = pos;
            pos += 1;
            if next < positions.len() && positions[next] == here {
                next += 1;
                if Some(here) != keep {
                    removed.push(e.reference());
                    if let Some(g) = grid.as_mut() {
                        g.remove(e.id, &e.state);
                    }
                    return false;
                }
            }
            true
        });
        removed
    }
}

/// The rules of an evaluated update (the fields of [`Selection::Evaluated`]).
struct EvaluatedRules {
    eta: f64,
    scales: State,
    full: MemoryFull,
    offer: MemoryOffer,
}

/// What an evaluated update keeps beside the entries: the grid of eq. 8/10's search and, once
/// a full rule needs it, the nearest-neighbour table.
struct Indexes {
    grid: Option<NeighbourGrid>,
    density: Option<Density>,
}

/// Up to this many evictions at once are done by [`Vec::remove`], more by one pass.
const FEW_REMOVALS: usize = 4;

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

/// `w_k = 1 / scale_k^2`, the weights of [`sq_dist_weighted`].
pub(crate) fn standardising_weights(scales: &State) -> State {
    std::array::from_fn(|k| 1.0 / (scales[k] * scales[k]))
}

/// `sum_k w_k (a_k - b_k)^2`, with `w_k = 1 / scale_k^2`: the standardised squared distance.
#[inline]
pub(crate) fn sq_dist_weighted(a: &State, b: &State, w: &State) -> f64 {
    let mut d = 0.0;
    for k in 0..5 {
        let x = a[k] - b[k];
        d += w[k] * x * x;
    }
    d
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
mod tests {
    use super::*;

    const ONES: State = [1.0; 5];

    fn evaluated(capacity: usize, eta: f64) -> EpisodicMemory {
        EpisodicMemory::new(MemoryConfig {
            capacity,
            selection: Selection::evaluated(eta, ONES),
            eval: Eval::SteeringEffort,
            seed: 0,
        })
        .unwrap()
    }

    fn random(capacity: usize, per_task: usize, seed: u64) -> EpisodicMemory {
        EpisodicMemory::new(MemoryConfig {
            capacity,
            selection: Selection::Random { per_task },
            eval: Eval::SteeringEffort,
            seed,
        })
        .unwrap()
    }

    fn at(x: f64) -> State {
        [x, 0.0, 0.0, 0.0, 0.0]
    }

    /// Checks the bookkeeping of the last update against the memory size before it.
    fn check_counts(m: &EpisodicMemory, len_before: usize) {
        let u = m.last_update().unwrap();
        let c = u.counts;
        assert_eq!(c.inserted + c.replaced + c.rejected, c.offered);
        assert_eq!(u.decisions.len(), c.offered);
        let ev: usize = u.decisions.iter().map(|d| d.evictions().len()).sum();
        assert_eq!(ev, c.evicted);
        assert_eq!(len_before + c.inserted + c.replaced - c.evicted, m.len());
        assert_eq!(u.len_after, m.len());
        assert!(m.len() <= m.capacity());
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

    /// Deterministic pseudo-random driving-like data.
    fn synthetic_task(seed: u64, n: usize) -> Vec<(State, f64)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let s = [
                    rng.random::<f64>() * 2.0,
                    rng.random::<f64>() - 0.5,
                    3.0 + 12.0 * rng.random::<f64>(),
                    0.2 * rng.random::<f64>() - 0.1,
                    rng.random::<f64>() - 0.5,
                ];
                (s, 0.6 * rng.random::<f64>() - 0.3)
            })
            .collect()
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
        let w: State = std::array::from_fn(|k| 1.0 / (scales[k] * scales[k]));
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
                    assert!(sq_dist_weighted(&e[a].state, &e[b].state, &w) > eta);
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
        /// The grid search gives the scan's memory and decision log, bit for bit: on dense
        /// clustered streams, with ties in EVAL, a full memory and every threshold kind.
        #[test]
        fn grid_search_equals_the_scan(seed in 0u64..1_000_000, eta_pick in 0usize..6, capacity in 1usize..400) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let eta = [0.0, 1e-9, 1e-4, 1e-3, 0.02, 3.0][eta_pick];
            let scales: State = std::array::from_fn(|_| rng.random_range(0.05..20.0));
            let config = MemoryConfig { capacity, selection: Selection::evaluated(eta, scales), eval: Eval::SteeringEffort, seed };
            let mut grid = EpisodicMemory::new(config).unwrap();
            let mut scan = grid.clone();
            for t in 0..4 {
                let data = clustered_task(&mut rng, &scales, 300);
                grid.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Grid);
                scan.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Scan);
                proptest::prop_assert_eq!(grid.entries(), scan.entries());
                proptest::prop_assert_eq!(grid.updates(), scan.updates());
            }
        }
    }

    #[test]
    fn grid_search_equals_the_scan_on_spread_data() {
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let config = MemoryConfig {
            capacity: 700,
            selection: Selection::evaluated(0.01, scales),
            eval: Eval::SteeringEffort,
            seed: 0,
        };
        let mut grid = EpisodicMemory::new(config).unwrap();
        let mut scan = grid.clone();
        for t in 0..5 {
            let data = synthetic_task(200 + t as u64, 1500);
            grid.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Grid);
            scan.offer_task_searching(t, &data, &Eval::SteeringEffort, NeighbourSearch::Scan);
        }
        assert_eq!(grid.entries(), scan.entries());
        assert_eq!(grid.updates(), scan.updates());
        // Every kind of decision was taken (so every path of the update met the grid).
        let (first, last) = (grid.counts_for_task(0), grid.counts_for_task(4));
        assert!(first.inserted > 0 && last.replaced > 0 && last.rejected > 0, "{first:?} {last:?}");
        assert_eq!(grid.len(), 700);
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

    #[test]
    fn validate_accepts_what_updates_make_and_names_what_is_wrong() {
        let data: Vec<(State, f64)> = (0..30).map(|i| (at(i as f64), 0.01 * i as f64)).collect();
        let mut ev = evaluated(8, 0.5);
        let mut rnd = random(8, 5, 3);
        for m in [&mut ev, &mut rnd] {
            m.offer_task(0, &data);
            m.offer_task(1, &data[..20]);
            assert_eq!(m.validate(&[30, 20], &[0, 1], "m"), Ok(()));
        }
        let refusal = |m: &EpisodicMemory, lens: &[usize]| {
            let offered: Vec<usize> = (0..lens.len()).collect();
            m.validate(lens, &offered, "m").unwrap_err().0
        };
        // Tasks offered: one update per task, each of the task's size.
        assert_eq!(refusal(&ev, &[30]), "m.updates");
        assert_eq!(refusal(&ev, &[30, 21]), "m.updates[1].available");
        assert_eq!(refusal(&rnd, &[30, 20, 5]), "m.updates");
        let mut m = ev.clone();
        m.config.capacity = 2;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries");
        let mut m = ev.clone();
        m.entries[1].id = m.entries[0].id;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[1].id");
        let mut m = ev.clone();
        m.entries[0].task = 2;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].sample");
        let mut m = ev.clone();
        m.entries[0].sample = 30;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].sample");
        let mut m = ev.clone();
        m.next_id = 0;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].id");
        let mut m = ev.clone();
        m.next_id = u64::MAX;
        assert_eq!(refusal(&m, &[30, 20]), "m.next_id");
        let mut m = ev.clone();
        m.updates[1].counts.inserted += 1;
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[1].counts");
        let mut m = ev.clone();
        m.updates[0].decisions.pop();
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[0].decisions");
        let mut m = rnd.clone();
        m.updates[1].decisions[0] =
            Decision::Rejected { task: 0, sample: 0, reason: RejectReason::QuotaReached };
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[1].decisions[0]");
        let mut m = ev.clone();
        m.updates[1].len_after -= 1;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries");
        // The structure alone: a changed state is caught by `check_entries_match`.
        let mut m = ev.clone();
        m.entries[0].state[0] = f64::NAN;
        assert_eq!(m.validate(&[30, 20], &[0, 1], "m"), Ok(()));
        let train: [&[(State, f64)]; 2] = [&data, &data[..20]];
        for mem in [&ev, &rnd] {
            assert_eq!(mem.check_entries_match(&train, "m"), Ok(()));
        }
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[0].state");
        let mut m = ev.clone();
        m.entries[2].action += 1e-12;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[2].action");
        let mut m = ev.clone();
        m.entries[1].eval = -1.0;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[1].eval");
        let mut m = ev.clone();
        m.entries[0].sample = 999;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[0].sample");
    }
}
