//! A continual learner: one policy trained task after task by one [`Method`].
//!
//! Learning a task is a job of `epochs * ceil(n_train / batch_size)` minibatch steps, advanced
//! in bounded slices by [`Learner::advance`], so a UI can interleave it with drawing; the
//! result does not depend on how the work was sliced. Each step (the method's part is its
//! [`Strategy`], one file per method in [`super::strategies`]):
//!
//! 1. draw the next minibatch from the task's shuffled pool ([`Strategy::pool`]: the task's
//!    training set; for `joint` every task seen so far);
//! 2. the loss and the gradient to apply ([`Strategy::gradient`]): g = d/dtheta of the MSE of
//!    eq. 6 on scaled data, for `replay` on the minibatch joined with a random memory batch;
//!    `agem`, `agem-me`: g_ref on a random memory batch; if g . g_ref < 0,
//!    g <- g - (g . g_ref / g_ref . g_ref) g_ref (eq. 4);
//!    `gem`: z = argmin ||z - g||^2 s.t. z . g_t >= 0 for one gradient per memory task;
//!    `ewc`: g <- g + lambda F (theta - theta*);
//! 3. one Adam step.
//!
//! After the last step the memory ([`Strategy::memory`]) is updated with the task's training
//! data (random subset of `memory_per_task`, or memory evaluation with eta for `agem-me`), and
//! then [`Strategy::after_task`] runs (EWC stores its diagonal Fisher and anchor).
//!
//! [`Strategy`]: super::strategies::Strategy
//! [`Strategy::pool`]: super::strategies::Strategy::pool
//! [`Strategy::gradient`]: super::strategies::Strategy::gradient
//! [`Strategy::memory`]: super::strategies::Strategy::memory
//! [`Strategy::after_task`]: super::strategies::Strategy::after_task
//!
//! # Divergence
//!
//! Before step 3 the step is checked: it *diverges* when its minibatch loss is not finite or
//! exceeds `learner.divergence_factor` (default 10^6) times the task's reference loss, or when
//! the gradient about to be applied (after projection or penalty) has a non-finite entry or
//! one whose square overflows (|g| above about 1.3e154: Adam's `v` would be infinite). The
//! reference loss is max(1, loss of the task's first step); before the first step it is 1 (in
//! scaled units 1 is the loss of predicting 0 for actions of one `action_scale`). A diverging
//! step is not applied, so the weights and the Adam state stay those of the last good step
//! (finite weights and a finite gradient give a finite Adam update). Learning of that task
//! ends there: it counts as learned (every method stays at the same task), but its data does
//! not enter the memory (nor `joint`'s pool of later tasks) and EWC takes no Fisher from it
//! (a task that made the loss diverge may hold bad data). The step is recorded in
//! [`LearnerStats::diverged`]; the learner goes on with the next task. Whether a run should
//! stop on it is the caller's choice (the workbench reports it as an event and a script can
//! `assert diverged == 0`). The check costs one vectorised pass over the gradient per step
//! (measured: about 0.5 us for the paper's 4609 parameters, under 0.5 % of a 64-sample step).

use super::adam::Adam;
use super::dataset::{Policy, Sample};
use super::memory::{EpisodicMemory, History, MemoryConfig, MemoryOffer, SampleSource, Selection, State};
use super::mlp::Workspace;
use super::strategies::{Context, EwcAnchor, MemoryKind, Pool};
use super::strategy::Method;
use crate::config::LearnerConfig;
use lpt_base::check::{Checked, ensure};
use lpt_collect::tasks::Task;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

impl SampleSource for [Sample] {
    fn n_samples(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (State, f64) {
        (self[i].state, self[i].action)
    }
    fn history(&self, i: usize) -> History {
        self[i].history
    }
}

impl SampleSource for Vec<Sample> {
    fn n_samples(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (State, f64) {
        (self[i].state, self[i].action)
    }
    fn history(&self, i: usize) -> History {
        self[i].history
    }
}

/// Whether every entry is finite: x * 0 is (+-)0 for a finite x and NaN otherwise, summed in
/// eight independent lanes so the loop vectorises (with AVX2 where the CPU has it).
fn all_finite(v: &[f64]) -> bool {
    finite_check::<false>(v)
}

/// Whether every entry's square is finite (so is the entry): what Adam's second moment needs,
/// `v = b2 v + (1 - b2) g^2`; `(x x) 0` is NaN once `x x` overflows.
fn all_squares_finite(v: &[f64]) -> bool {
    finite_check::<true>(v)
}

fn finite_check<const SQUARE: bool>(v: &[f64]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::mlp::has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { finite_check_avx2::<SQUARE>(v) };
    }
    finite_check_impl::<SQUARE>(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn finite_check_avx2<const SQUARE: bool>(v: &[f64]) -> bool {
    finite_check_impl::<SQUARE>(v)
}

#[inline(always)]
fn finite_check_impl<const SQUARE: bool>(v: &[f64]) -> bool {
    let zero = |x: f64| if SQUARE { x * x * 0.0 } else { x * 0.0 };
    let mut lanes = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let rest: f64 = chunks.remainder().iter().map(|&x| zero(x)).sum();
    for c in chunks {
        for (l, &x) in lanes.iter_mut().zip(c) {
            *l += zero(x);
        }
    }
    lanes.iter().sum::<f64>() + rest == 0.0
}

/// Counters of what the strategy did (deterministic; part of saves and reports).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LearnerStats {
    /// Minibatch steps taken.
    pub steps: u64,
    /// Steps whose gradient was projected (A-GEM / GEM).
    pub projections: u64,
    /// Training samples processed (current-task samples; memory batches not counted).
    pub samples: u64,
    /// Training loss (scaled units) of the last step applied.
    pub last_loss: f64,
    /// The steps that diverged (see the module docs), one per task whose learning they ended,
    /// in order. Empty (and not serialised) when learning never diverged.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub diverged: Vec<Divergence>,
}

/// A training step that diverged and ended the learning of its task (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// The task being learned (0-based).
    pub task: usize,
    /// The step within the task (0-based); the steps before it were applied.
    pub step: usize,
    /// The step's minibatch loss, scaled units (may be NaN or infinite).
    pub loss: f64,
    pub cause: DivergenceCause,
}

/// Why a step diverged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceCause {
    /// The minibatch loss is NaN or infinite.
    NonFiniteLoss,
    /// The loss exceeds `bound` = divergence_factor x the task's reference loss.
    LossAboveBound { bound: f64 },
    /// The gradient to apply has a NaN or infinite entry, or one whose square overflows
    /// (Adam's second moment would become infinite).
    NonFiniteGradient,
    /// The weights before the step are not finite (no step of this learner writes such
    /// weights; the state was damaged from outside): the task ends here with this error
    /// instead of training on, or keeping, weights that are not a policy.
    NonFiniteWeights,
}

impl std::fmt::Display for DivergenceCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DivergenceCause::NonFiniteLoss => write!(f, "non-finite loss"),
            DivergenceCause::LossAboveBound { bound } => write!(f, "loss above {bound:e}"),
            DivergenceCause::NonFiniteGradient => write!(f, "non-finite gradient"),
            DivergenceCause::NonFiniteWeights => write!(f, "non-finite weights before the step"),
        }
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "task {} step {}: {} (loss {:e})", self.task + 1, self.step, self.cause, self.loss)
    }
}

/// The job of learning one task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TrainJob {
    task: usize,
    /// (task, sample) pairs minibatches are drawn from, shuffled per pass.
    pool: Vec<(u32, u32)>,
    cursor: usize,
    steps_done: usize,
    steps_total: usize,
    /// Loss of the task's first step (the reference of the divergence check).
    #[serde(default)]
    first_loss: Option<f64>,
}

/// Reusable buffers (not saved); the strategies see them through their [`Context`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    pub(crate) ws: Workspace,
    /// The step's samples: the minibatch, then whatever a strategy appends.
    pub(crate) samples: Vec<Sample>,
    pub(crate) inputs: Vec<f64>,
    pub(crate) targets: Vec<f64>,
    /// The gradient to apply.
    pub(crate) g: Vec<f64>,
    /// A second gradient (A-GEM's reference, GEM's per-task ones, EWC's per-sample ones).
    pub(crate) g_ref: Vec<f64>,
}

/// The configuration of the memory a method keeps (`None` for [`MemoryKind::None`]), seeded
/// by `seed`: the one place a [`MemoryConfig`] is built.
fn memory_config(kind: MemoryKind, cfg: &LearnerConfig, seed: u64) -> Option<MemoryConfig> {
    let selection = match kind {
        MemoryKind::None => return None,
        MemoryKind::Random => Selection::Random { per_task: cfg.memory_per_task },
        MemoryKind::Evaluated => Selection::Evaluated {
            eta: cfg.eta,
            scales: cfg.feature_scales,
            full: cfg.memory_full,
            offer: MemoryOffer { order: cfg.memory_offer, quota: cfg.memory_offer_quota },
        },
    };
    Some(MemoryConfig { capacity: cfg.memory_capacity, selection, eval: cfg.memory_eval, seed })
}

/// One policy, its optimiser, its memory and its strategy state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Learner {
    pub method: Method,
    pub cfg: LearnerConfig,
    pub policy: Policy,
    pub adam: Adam,
    rng: ChaCha8Rng,
    pub memory: Option<EpisodicMemory>,
    ewc: Option<EwcAnchor>,
    /// The method's own state across tasks ([`Context::state_mut`]); none for the built-in
    /// methods, so their saves are as they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    state: Option<serde_json::Value>,
    /// Tasks learned so far.
    pub learned: usize,
    job: Option<TrainJob>,
    pub stats: LearnerStats,
    #[serde(skip)]
    scratch: Scratch,
}

impl Learner {
    /// A fresh learner. Every method starts from the same initial network (seeded by `seed`
    /// alone); minibatch order and memory sampling are seeded per method.
    pub fn new(method: Method, cfg: &LearnerConfig, seed: u64) -> Self {
        let policy = Policy::from_config(cfg, &mut lpt_base::seed::rng(seed, "policy-init", 0));
        let memory_seed = lpt_base::seed::derive(seed, &format!("memory:{}", method.name()), 0);
        let memory = memory_config(method.strategy().memory(), cfg, memory_seed)
            .map(|mc| EpisodicMemory::new(mc).expect("learner config validated by the scenario"));
        let n = policy.mlp.n_params();
        Learner {
            method,
            cfg: cfg.clone(),
            adam: Adam::with_lr(n, cfg.learning_rate),
            policy,
            rng: lpt_base::seed::rng(seed, &format!("learner:{}", method.name()), 0),
            memory,
            ewc: None,
            state: None,
            learned: 0,
            job: None,
            stats: LearnerStats::default(),
            scratch: Scratch::default(),
        }
    }

    /// `Ok` when this restored learner is one that `fresh` (the learner the scenario makes for
    /// the same method) could have become by learning `learned_tasks` and resting between
    /// tasks: the same method and configuration, no task in progress, as many tasks learned,
    /// a policy of the configuration's shape, the optimiser over its parameters with one step
    /// per training step, a memory of the same configuration consistent with those tasks
    /// ([`EpisodicMemory::validate`]) exactly when the method keeps one, and EWC state (over
    /// the parameters) exactly when the method is EWC and has learned a task. Else the refusal
    /// naming the field under `path`. Of the values, the invariants every run keeps are
    /// checked (finite weights, Adam's moments bounded and `v >= 0`); scores are data.
    pub fn check_restored(&self, fresh: &Learner, learned_tasks: &[Task], path: &str) -> Checked {
        let at = |field: &str| format!("{path}.{field}");
        ensure(self.method == fresh.method, || {
            (
                at("method"),
                format!("`{}`, the scenario's method here is `{}`", self.method.name(), fresh.method.name()),
            )
        })?;
        ensure(self.cfg == fresh.cfg, || (at("cfg"), "differs from the scenario's learner section".into()))?;
        ensure(self.job.is_none(), || {
            (at("job"), "a task in progress (saves are taken between tasks)".into())
        })?;
        let learned = learned_tasks.len();
        ensure(self.learned == learned, || {
            (at("learned"), format!("{} tasks learned, the workbench has learned {learned}", self.learned))
        })?;
        lpt_base::check::check_rng(&self.rng, &fresh.rng, &at("rng"))?;
        self.policy.check_against(&self.cfg, &at("policy"))?;
        let n = self.policy.mlp.n_params();
        self.adam.check_against(n, &fresh.adam.config, self.stats.steps, &at("adam"))?;
        match (&self.memory, &fresh.memory) {
            (Some(m), Some(f)) => {
                ensure(m.config() == f.config(), || {
                    (
                        at("memory.config"),
                        format!("{:?}, the scenario's learner gives {:?}", m.config(), f.config()),
                    )
                })?;
                let lens: Vec<usize> = learned_tasks.iter().map(|t| t.train.len()).collect();
                m.validate(&lens, &self.offered_tasks(), &at("memory"))?;
                let train: Vec<&[Sample]> =
                    learned_tasks.iter().map(|t| t.train.samples.as_slice()).collect();
                m.check_entries_match(&train, &at("memory"))?;
            }
            (None, None) => {}
            (m, _) => {
                let what = if m.is_some() { "a memory, for a method without one" } else { "no memory" };
                return Err((at("memory"), format!("{what} (method `{}`)", self.method.name())));
            }
        }
        let want_ewc = self.method.strategy().keeps_state(self.offered_tasks().len());
        ensure(self.ewc.is_some() == want_ewc, || {
            (at("ewc"), format!("EWC state {}expected here", if want_ewc { "" } else { "not " }))
        })?;
        if let Some(e) = &self.ewc {
            e.check_against(n, &at("ewc"))?;
        }
        let offered = self.offered_tasks().len();
        self.method.strategy().check_state(self.state.as_ref(), offered).map_err(|why| (at("state"), why))
    }

    /// What of the learner the strategy's hooks see.
    fn context(&mut self) -> Context<'_> {
        Context {
            cfg: &self.cfg,
            policy: &self.policy,
            memory: self.memory.as_ref(),
            rng: &mut self.rng,
            stats: &mut self.stats,
            ewc: &mut self.ewc,
            scratch: &mut self.scratch,
            settings: self.cfg.method_settings.get(self.method.name()),
            state: &mut self.state,
        }
    }

    /// The learned tasks whose learning ended normally (not at a diverging step), in order:
    /// those offered to the memory and to EWC's Fisher.
    pub fn offered_tasks(&self) -> Vec<usize> {
        (0..self.learned).filter(|&k| !self.diverged_on(k)).collect()
    }

    /// Whether the learning of task `k` ended at a diverging step.
    fn diverged_on(&self, k: usize) -> bool {
        self.stats.diverged.iter().any(|d| d.task == k)
    }

    /// Is a task being learned?
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// (steps done, steps total) of the current job.
    pub fn progress(&self) -> Option<(usize, usize)> {
        self.job.as_ref().map(|j| (j.steps_done, j.steps_total))
    }

    /// Start learning `tasks[index]` (tasks before it, except those whose learning diverged,
    /// are available to `joint`).
    pub fn begin_task(&mut self, tasks: &[Task], index: usize) {
        let first = match self.method.strategy().pool() {
            Pool::CurrentTask => index,
            Pool::TasksSoFar => 0,
        };
        let diverged = |t: &Task| t.index != index && self.diverged_on(t.index);
        let mut pool: Vec<(u32, u32)> = tasks[first..=index]
            .iter()
            .filter(|t| !diverged(t))
            .flat_map(|t| (0..t.train.len()).map(move |i| (t.index as u32, i as u32)))
            .collect();
        pool.shuffle(&mut self.rng);
        let n = tasks[index].train.len();
        let steps_total = self.cfg.epochs * n.div_ceil(self.cfg.batch_size);
        self.job =
            Some(TrainJob { task: index, pool, cursor: 0, steps_done: 0, steps_total, first_loss: None });
    }

    /// Take up to `budget` steps of the current job; finishes the task (memory, EWC) after its
    /// last step, or ends it at a diverging step (see the module docs). Returns `true` when no
    /// job is left.
    pub fn advance(&mut self, tasks: &[Task], budget: usize) -> bool {
        for _ in 0..budget {
            let Some(job) = &self.job else { return true };
            if job.steps_done >= job.steps_total {
                self.finish_task(tasks);
                return true;
            }
            if let Some(d) = self.train_step(tasks) {
                self.stats.diverged.push(d);
                self.abandon_task();
                return true;
            }
        }
        if self.job.as_ref().is_some_and(|j| j.steps_done >= j.steps_total) {
            self.finish_task(tasks);
        }
        self.job.is_none()
    }

    /// A fresh learner that has learned `tasks[0..k]`, in order: deterministic, so it is the
    /// learner any run of this method and seed had after task k.
    pub fn after_tasks(method: Method, cfg: &LearnerConfig, seed: u64, tasks: &[Task], k: usize) -> Self {
        let mut learner = Learner::new(method, cfg, seed);
        for i in 0..k {
            learner.learn_task(tasks, i);
        }
        learner
    }

    /// Learn `tasks[index]` to the end.
    pub fn learn_task(&mut self, tasks: &[Task], index: usize) {
        self.begin_task(tasks, index);
        while !self.advance(tasks, usize::MAX) {}
    }

    /// Gather the next minibatch of the job into `scratch.samples`.
    fn next_batch(&mut self, tasks: &[Task]) {
        let job = self.job.as_mut().expect("a job is running");
        let b = self.cfg.batch_size.min(job.pool.len());
        if job.cursor + b > job.pool.len() {
            job.pool.shuffle(&mut self.rng);
            job.cursor = 0;
        }
        self.scratch.samples.clear();
        for &(t, i) in &job.pool[job.cursor..job.cursor + b] {
            self.scratch.samples.push(tasks[t as usize].train.samples[i as usize]);
        }
        job.cursor += b;
        job.steps_done += 1;
        self.stats.samples += b as u64;
    }

    /// One step; `Some` (and nothing applied) when it diverges.
    fn train_step(&mut self, tasks: &[Task]) -> Option<Divergence> {
        self.next_batch(tasks);
        let loss = self.method.strategy().gradient(&mut self.context());
        if let Some(d) = self.divergence(loss) {
            return Some(d);
        }
        self.stats.last_loss = loss;
        self.adam.step(self.policy.mlp.params_mut(), &self.scratch.g);
        self.stats.steps += 1;
        None
    }

    /// The divergence check of the step just computed (loss `loss`, gradient `scratch.g`); on
    /// the task's first step it also fixes the reference loss. See the module docs.
    fn divergence(&mut self, loss: f64) -> Option<Divergence> {
        let job = self.job.as_mut().expect("a job is running");
        let step = job.steps_done - 1;
        let bound = self.cfg.divergence_factor * job.first_loss.unwrap_or(1.0).max(1.0);
        let cause = if !all_finite(self.policy.mlp.params()) {
            DivergenceCause::NonFiniteWeights
        } else if !loss.is_finite() {
            DivergenceCause::NonFiniteLoss
        } else if loss > bound {
            DivergenceCause::LossAboveBound { bound }
        } else if !all_squares_finite(&self.scratch.g) {
            DivergenceCause::NonFiniteGradient
        } else {
            job.first_loss.get_or_insert(loss);
            return None;
        };
        Some(Divergence { task: job.task, step, loss, cause })
    }

    /// End of a task whose learning diverged: it counts as learned, nothing else changes.
    fn abandon_task(&mut self) {
        if self.job.take().is_some() {
            self.learned += 1;
        }
    }

    /// End of a task: memory update, then the strategy's `after_task` (EWC's Fisher, anchor).
    fn finish_task(&mut self, tasks: &[Task]) {
        let Some(job) = self.job.take() else { return };
        let task = &tasks[job.task];
        if let Some(mem) = &mut self.memory {
            mem.offer_task(task.index, task.train.samples.as_slice());
        }
        self.method.strategy().after_task(&mut self.context(), task);
        self.learned += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Dataset;
    use lpt_collect::tasks::RunSpec;

    /// `n` small synthetic tasks (steering proportional to the lateral preview, a different
    /// gain per task), 256 training and 64 test samples each.
    fn tasks(n: usize) -> Vec<Task> {
        let data = |k: usize, i: usize, len: usize| -> Dataset {
            let samples = (0..len)
                .map(|j| {
                    let y = ((i + j) as f64 * 0.37).sin() * 0.4;
                    let state = [2.0, y, 5.0 + k as f64, 0.1 * y, 0.2 * y];
                    Sample::new(state, (0.2 + 0.1 * k as f64) * y)
                })
                .collect();
            Dataset::new(samples)
        };
        (0..n)
            .map(|k| Task {
                index: k,
                run: RunSpec {
                    id: k,
                    section: "S2".into(),
                    speed: 5.0,
                    profile: "constant".into(),
                    repetition: 0,
                    initial_offset: 0.0,
                    initial_heading: 0.0,
                    disturbance: None,
                    phase: None,
                },
                train: data(k, 0, 256),
                test: data(k, 1000, 64),
            })
            .collect()
    }

    fn config() -> LearnerConfig {
        LearnerConfig { epochs: 3, batch_size: 32, memory_per_task: 50, ..crate::testing::quick() }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// A NaN in task 1's training data ends that task at the first step whose batch holds it,
    /// with the weights and the Adam state of the step before (equal, bit for bit, to a clean
    /// learner stopped there), keeps task 1 out of the memory, and the learner goes on with
    /// task 2. For every method.
    #[test]
    fn a_nan_sample_ends_the_task_with_the_last_good_weights() {
        let clean = tasks(3);
        let mut poisoned = clean.clone();
        poisoned[1].train.samples[100].action = f64::NAN;
        for method in Method::BUILT_IN {
            let mut l = Learner::new(method, &config(), 11);
            l.learn_task(&poisoned, 0);
            let mut reference = l.clone();
            l.learn_task(&poisoned, 1);
            assert_eq!(l.learned, 2, "{method:?}");
            assert_eq!(l.stats.diverged.len(), 1, "{method:?}");
            let d = l.stats.diverged[0].clone();
            assert_eq!((d.task, d.cause), (1, DivergenceCause::NonFiniteLoss), "{method:?}");
            assert!(d.loss.is_nan());
            let total = config().epochs * 256usize.div_ceil(32);
            assert!(d.step < total, "{method:?}: before the end ({})", d.step);
            reference.begin_task(&clean, 1);
            assert!(!reference.advance(&clean, d.step));
            assert_eq!(bits(l.policy.mlp.params()), bits(reference.policy.mlp.params()), "{method:?}");
            assert_eq!(l.adam, reference.adam, "{method:?}");
            if let Some(mem) = &l.memory {
                assert_eq!(mem.tasks(), vec![0], "{method:?}: task 1 stays out of the memory");
            }
            // Task 2 is learned to its end (`joint` without task 1 in its pool).
            let steps = l.stats.steps;
            l.learn_task(&poisoned, 2);
            assert_eq!((l.learned, l.stats.diverged.len()), (3, 1), "{method:?}");
            assert_eq!(l.stats.steps, steps + total as u64, "{method:?}");
            assert!(l.policy.mlp.params().iter().all(|p| p.is_finite()), "{method:?}");
        }
    }

    /// A finite but huge loss is caught by the bound `divergence_factor x max(1, first loss)`;
    /// a larger factor lets the same step through.
    #[test]
    fn an_exploding_loss_is_caught_by_the_bound() {
        let mut data = tasks(1);
        // Finite in f32 too (scaled and squared, about 1e20; 1e100 would overflow f32 to an
        // infinite loss, a NonFiniteLoss divergence).
        data[0].train.samples[100].action = 1e10;
        let mut l = Learner::new(Method::Naive, &config(), 11);
        l.learn_task(&data, 0);
        let d = l.stats.diverged[0].clone();
        let DivergenceCause::LossAboveBound { bound } = d.cause else { panic!("{d:?}") };
        assert!(bound >= DEFAULT_FACTOR && d.loss > bound && d.loss.is_finite(), "{d:?}");
        assert!(d.to_string().contains("loss above 1e6"), "{d}");
        let cfg = LearnerConfig { divergence_factor: 1e300, ..config() };
        let mut l = Learner::new(Method::Naive, &cfg, 11);
        l.learn_task(&data, 0);
        assert!(l.stats.diverged.iter().all(|e| e.step != d.step), "{:?}", l.stats.diverged);
    }

    const DEFAULT_FACTOR: f64 = crate::config::DEFAULT_DIVERGENCE_FACTOR;

    /// The check itself: a NaN gradient entry with a finite loss diverges; the first good step
    /// fixes the reference (max(1, its loss)).
    #[test]
    fn the_check_covers_the_gradient_and_fixes_the_reference() {
        let data = tasks(1);
        let mut l = Learner::new(Method::Naive, &config(), 11);
        l.begin_task(&data, 0);
        l.job.as_mut().unwrap().steps_done = 1;
        l.scratch.g = vec![0.0; l.policy.mlp.n_params()];
        assert_eq!(l.divergence(5.0), None);
        assert_eq!(l.job.as_ref().unwrap().first_loss, Some(5.0));
        let over = l.divergence(5.0 * DEFAULT_FACTOR * 1.01).unwrap();
        assert_eq!(over.cause, DivergenceCause::LossAboveBound { bound: 5.0 * DEFAULT_FACTOR });
        assert_eq!(l.divergence(5.0 * DEFAULT_FACTOR), None, "the bound itself is allowed");
        l.scratch.g[17] = f64::NAN;
        let d = l.divergence(0.5).unwrap();
        assert_eq!((d.step, d.cause), (0, DivergenceCause::NonFiniteGradient));
        l.scratch.g[17] = f64::NEG_INFINITY;
        assert_eq!(l.divergence(0.5).unwrap().cause, DivergenceCause::NonFiniteGradient);
        // Weights that are not finite before the step (a damaged state) end the task first.
        l.policy.mlp.params_mut()[3] = f64::NAN;
        let d = l.divergence(0.5).unwrap();
        assert_eq!(d.cause, DivergenceCause::NonFiniteWeights);
        assert!(d.to_string().contains("non-finite weights before the step"), "{d}");
        // Every position (lanes and remainder), every kind of non-finite value.
        let ok: Vec<f64> = (0..19).map(|i| [0.0, -1e308, f64::MIN_POSITIVE, 1e308][i % 4]).collect();
        assert!(all_finite(&ok) && finite_check_impl::<false>(&ok) && all_finite(&[]));
        for i in 0..ok.len() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut v = ok.clone();
                v[i] = bad;
                assert!(!all_finite(&v) && !finite_check_impl::<false>(&v), "{i} {bad}");
                assert!(!all_squares_finite(&v) && !finite_check_impl::<true>(&v), "{i} {bad}");
            }
        }
        // Squares: 1e154 squares to 1e308, 1.4e154 overflows; a gradient entry like that
        // diverges (Adam's second moment would be infinite).
        let small: Vec<f64> = (0..19).map(|i| [0.0, -1e154, f64::MIN_POSITIVE, 1e154][i % 4]).collect();
        assert!(all_squares_finite(&small) && !all_squares_finite(&ok));
        for i in 0..small.len() {
            let mut v = small.clone();
            v[i] = -1.4e154;
            assert!(all_finite(&v) && !all_squares_finite(&v), "{i}");
        }
        l.policy.mlp.params_mut()[3] = 0.0;
        l.scratch.g = vec![0.0; l.policy.mlp.n_params()];
        l.scratch.g[5] = 2e154;
        assert_eq!(l.divergence(0.5).unwrap().cause, DivergenceCause::NonFiniteGradient);
    }
}

/// The checks of a learner restored from a save (`Learner::check_restored`).
#[cfg(test)]
mod restore_tests {
    use super::*;
    use crate::dataset::Dataset;
    use lpt_collect::tasks::RunSpec;

    fn tasks(n: usize) -> Vec<Task> {
        (0..n)
            .map(|index| {
                let samples = |k: usize| -> Dataset {
                    (0..k).map(|i| Sample::new([(i + index) as f64 * 0.1; 5], 0.01 * i as f64)).collect()
                };
                let run = RunSpec {
                    id: index,
                    section: "S2".into(),
                    speed: 6.0,
                    profile: "constant".into(),
                    repetition: 0,
                    initial_offset: 0.0,
                    initial_heading: 0.0,
                    disturbance: None,
                    phase: None,
                };
                Task { index, run, train: samples(40), test: samples(10) }
            })
            .collect()
    }

    fn config() -> LearnerConfig {
        LearnerConfig { hidden: vec![4], epochs: 1, batch_size: 16, ..crate::testing::quick() }
    }

    #[test]
    fn check_restored_names_the_field() {
        let cfg = config();
        let tasks = tasks(2);
        for method in [Method::AgemMe, Method::Ewc] {
            let fresh = Learner::new(method, &cfg, 1);
            let mut l = fresh.clone();
            assert_eq!(l.check_restored(&fresh, &[], "l"), Ok(()));
            l.learn_task(&tasks, 0);
            l.learn_task(&tasks, 1);
            assert_eq!(l.check_restored(&fresh, &tasks, "l"), Ok(()));
            let refusal = |l: &Learner| l.check_restored(&fresh, &tasks, "l").unwrap_err().0;
            assert_eq!(l.check_restored(&fresh, &tasks[..1], "l").unwrap_err().0, "l.learned");
            let other = Learner::new(Method::Agem, &cfg, 1);
            assert_eq!(l.check_restored(&other, &tasks, "l").unwrap_err().0, "l.method");
            let mut bad = l.clone();
            bad.cfg.epochs += 1;
            assert_eq!(refusal(&bad), "l.cfg");
            let mut bad = l.clone();
            bad.begin_task(&tasks, 1);
            assert_eq!(refusal(&bad), "l.job");
            let mut bad = l.clone();
            bad.stats.steps += 1;
            assert_eq!(refusal(&bad), "l.adam.t");
            let mut bad = l.clone();
            bad.policy = Policy::from_config(&LearnerConfig { hidden: vec![5], ..cfg.clone() }, &mut bad.rng);
            assert_eq!(refusal(&bad), "l.policy.mlp.sizes");
            let mut bad = l.clone();
            bad.policy.mlp.params_mut()[7] = f64::NAN;
            assert_eq!(refusal(&bad), "l.policy.mlp.params[7]", "learning never keeps non-finite weights");
            let mut bad = l.clone();
            match method {
                Method::AgemMe => {
                    bad.memory = None;
                    assert_eq!(refusal(&bad), "l.memory");
                    let mut bad = l.clone();
                    bad.memory.as_mut().unwrap().offer_task(1, tasks[1].train.samples.as_slice());
                    assert_eq!(refusal(&bad), "l.memory.updates");
                }
                _ => {
                    bad.ewc.as_mut().unwrap().fisher.pop();
                    assert_eq!(refusal(&bad), "l.ewc.fisher");
                    bad.ewc = None;
                    assert_eq!(refusal(&bad), "l.ewc");
                }
            }
        }
    }
}
