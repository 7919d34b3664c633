//! A continual learner: one policy trained task after task by one [`Method`].
//!
//! Learning a task is a job of `epochs * ceil(n_train / batch_size)` minibatch steps, advanced
//! in bounded slices by [`Learner::advance`], so a UI can interleave it with drawing; the
//! result does not depend on how the work was sliced. Each step (see [`super::strategy`]):
//!
//! 1. draw the next minibatch from the task's shuffled training set (for `joint`: from every
//!    task seen so far); for `replay` append a random memory batch;
//! 2. g = d/dtheta of the MSE of eq. 6 on scaled data;
//! 3. `agem`, `agem-me`: g_ref on a random memory batch; if g . g_ref < 0,
//!    g <- g - (g . g_ref / g_ref . g_ref) g_ref (eq. 4);
//!    `gem`: z = argmin ||z - g||^2 s.t. z . g_t >= 0 for one gradient per memory task;
//!    `ewc`: g <- g + lambda F (theta - theta*);
//! 4. one Adam step.
//!
//! After the last step the memory is updated with the task's training data (random subset of
//! `memory_per_task`, or memory evaluation with eta for `agem-me`), and EWC stores its
//! diagonal Fisher and anchor.
//!
//! # Divergence
//!
//! Before step 4 the step is checked: it *diverges* when its minibatch loss is not finite or
//! exceeds `learner.divergence_factor` (default 10^6) times the task's reference loss, or when
//! the gradient about to be applied (after projection or penalty) has a non-finite entry. The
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
use super::check::{Checked, ensure};
use super::dataset::{Policy, Sample};
use super::memory::{EpisodicMemory, MemoryConfig, MemoryOffer, SampleSource, Selection, State};
use super::mlp::Workspace;
use super::projection::{agem_project, gem_project};
use super::strategy::Method;
use super::tasks::Task;
use crate::scenario::LearnerConfig;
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
}

impl SampleSource for Vec<Sample> {
    fn n_samples(&self) -> usize {
        self.len()
    }
    fn sample(&self, i: usize) -> (State, f64) {
        (self[i].state, self[i].action)
    }
}

/// Whether every entry is finite: x * 0 is (+-)0 for a finite x and NaN otherwise, summed in
/// eight independent lanes so the loop vectorises (with AVX2 where the CPU has it).
fn all_finite(v: &[f64]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::learn::mlp::has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { all_finite_avx2(v) };
    }
    all_finite_impl(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn all_finite_avx2(v: &[f64]) -> bool {
    all_finite_impl(v)
}

#[inline(always)]
fn all_finite_impl(v: &[f64]) -> bool {
    let mut lanes = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let rest: f64 = chunks.remainder().iter().map(|x| x * 0.0).sum();
    for c in chunks {
        for (l, x) in lanes.iter_mut().zip(c) {
            *l += x * 0.0;
        }
    }
    lanes.iter().sum::<f64>() + rest == 0.0
}

/// Ridge added to GEM's dual QP for numerical safety.
const GEM_RIDGE: f64 = 1e-6;
/// Training samples used to estimate EWC's diagonal Fisher per task.
const EWC_FISHER_SAMPLES: usize = 512;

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
    /// The gradient to apply has a NaN or infinite entry.
    NonFiniteGradient,
}

impl std::fmt::Display for DivergenceCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DivergenceCause::NonFiniteLoss => write!(f, "non-finite loss"),
            DivergenceCause::LossAboveBound { bound } => write!(f, "loss above {bound:e}"),
            DivergenceCause::NonFiniteGradient => write!(f, "non-finite gradient"),
        }
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "task {} step {}: {} (loss {:e})", self.task + 1, self.step, self.cause, self.loss)
    }
}

/// EWC state: summed diagonal Fisher and the parameters after the last task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct EwcAnchor {
    fisher: Vec<f64>,
    anchor: Vec<f64>,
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

/// Reusable buffers (not saved).
#[derive(Debug, Clone, Default)]
struct Scratch {
    ws: Workspace,
    samples: Vec<Sample>,
    inputs: Vec<f64>,
    targets: Vec<f64>,
    g: Vec<f64>,
    g_ref: Vec<f64>,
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
        let policy = Policy::from_config(cfg, &mut crate::seed::rng(seed, "policy-init", 0));
        let selection = match method {
            Method::AgemMe => Some(Selection::Evaluated {
                eta: cfg.eta,
                scales: cfg.feature_scales,
                full: cfg.memory_full,
                offer: MemoryOffer { order: cfg.memory_offer, quota: cfg.memory_offer_quota },
            }),
            m if m.uses_memory() => Some(Selection::Random { per_task: cfg.memory_per_task }),
            _ => None,
        };
        let memory = selection.map(|selection| {
            let mc = MemoryConfig {
                capacity: cfg.memory_capacity,
                selection,
                eval: cfg.memory_eval,
                seed: crate::seed::derive(seed, &format!("memory:{}", method.name()), 0),
            };
            EpisodicMemory::new(mc).expect("learner config validated by the scenario")
        });
        let n = policy.mlp.n_params();
        Learner {
            method,
            cfg: cfg.clone(),
            adam: Adam::with_lr(n, cfg.learning_rate),
            policy,
            rng: crate::seed::rng(seed, &format!("learner:{}", method.name()), 0),
            memory,
            ewc: None,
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
    /// naming the field under `path`. Weights, moments and scores are not looked at.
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
            }
            (None, None) => {}
            (m, _) => {
                let what = if m.is_some() { "a memory, for a method without one" } else { "no memory" };
                return Err((at("memory"), format!("{what} (method `{}`)", self.method.name())));
            }
        }
        let want_ewc = self.method == Method::Ewc && !self.offered_tasks().is_empty();
        ensure(self.ewc.is_some() == want_ewc, || {
            (at("ewc"), format!("EWC state {}expected here", if want_ewc { "" } else { "not " }))
        })?;
        if let Some(e) = &self.ewc {
            for (name, v) in [("fisher", &e.fisher), ("anchor", &e.anchor)] {
                ensure(v.len() == n, || {
                    (
                        at(&format!("ewc.{name}")),
                        format!("{} values for a network of {n} parameters", v.len()),
                    )
                })?;
            }
        }
        Ok(())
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
        let first = if self.method == Method::Joint { 0 } else { index };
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

    /// Append memory entries at `positions` to `scratch.samples`.
    fn push_memory_samples(&mut self, positions: &[usize]) {
        let mem = self.memory.as_ref().expect("memory method");
        for &p in positions {
            let e = mem.entry(p);
            self.scratch.samples.push(Sample { state: e.state, action: e.action });
        }
    }

    /// Loss and gradient (into `out`) of the MSE on `scratch.samples`, scaled units.
    fn gradient_of_scratch(&mut self, out_is_ref: bool) -> f64 {
        let sc = &mut self.scratch;
        self.policy.scaling.pack_all(&sc.samples, &mut sc.inputs, &mut sc.targets);
        let n = self.policy.mlp.n_params();
        let out = if out_is_ref { &mut sc.g_ref } else { &mut sc.g };
        out.resize(n, 0.0);
        self.policy.mlp.loss_and_grad_with(&mut sc.ws, &sc.inputs, &sc.targets, out)
    }

    /// Loss of the first `n_first` samples of `scratch.samples`, their gradient into `g` and
    /// the gradient of the rest into `g_ref` (bit for bit two [`Self::gradient_of_scratch`]).
    fn gradient_pair_of_scratch(&mut self, n_first: usize) -> f64 {
        let sc = &mut self.scratch;
        self.policy.scaling.pack_all(&sc.samples, &mut sc.inputs, &mut sc.targets);
        let n = self.policy.mlp.n_params();
        sc.g.resize(n, 0.0);
        sc.g_ref.resize(n, 0.0);
        let mlp = &self.policy.mlp;
        mlp.loss_and_grad_pair_with(&mut sc.ws, &sc.inputs, &sc.targets, n_first, &mut sc.g, &mut sc.g_ref).0
    }

    /// One step; `Some` (and nothing applied) when it diverges.
    fn train_step(&mut self, tasks: &[Task]) -> Option<Divergence> {
        self.next_batch(tasks);
        let mem_len = self.memory.as_ref().map_or(0, |m| m.len());
        if self.method == Method::Replay && mem_len > 0 {
            let pos = self.memory.as_ref().unwrap().sample_batch(self.cfg.memory_batch, &mut self.rng);
            self.push_memory_samples(&pos);
        }
        let agem = matches!(self.method, Method::Agem | Method::AgemMe) && mem_len > 0;
        let loss = if agem {
            // g and g_ref in one pass: the task batch followed by a random memory batch.
            let n_task = self.scratch.samples.len();
            let pos = self.memory.as_ref().unwrap().sample_batch(self.cfg.memory_batch, &mut self.rng);
            self.push_memory_samples(&pos);
            let loss = self.gradient_pair_of_scratch(n_task);
            if agem_project(&mut self.scratch.g, &self.scratch.g_ref) {
                self.stats.projections += 1;
            }
            loss
        } else {
            self.gradient_of_scratch(false)
        };
        match self.method {
            Method::Gem if mem_len > 0 => self.gem_step(),
            Method::Ewc => {
                if let Some(e) = &self.ewc {
                    let theta = self.policy.mlp.params();
                    let lambda = self.cfg.ewc_lambda;
                    for (((g, f), a), t) in self.scratch.g.iter_mut().zip(&e.fisher).zip(&e.anchor).zip(theta)
                    {
                        *g += lambda * f * (t - a);
                    }
                }
            }
            _ => {}
        }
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
        let cause = if !loss.is_finite() {
            DivergenceCause::NonFiniteLoss
        } else if loss > bound {
            DivergenceCause::LossAboveBound { bound }
        } else if !all_finite(&self.scratch.g) {
            DivergenceCause::NonFiniteGradient
        } else {
            job.first_loss.get_or_insert(loss);
            return None;
        };
        Some(Divergence { task: job.task, step, loss, cause })
    }

    /// GEM: one gradient per memory task on `max(memory_batch / n_tasks, 8)` of its entries.
    fn gem_step(&mut self) {
        let mem_tasks = self.memory.as_ref().unwrap().tasks();
        let per_task = (self.cfg.memory_batch / mem_tasks.len().max(1)).max(8);
        let mut grads = Vec::with_capacity(mem_tasks.len());
        for t in mem_tasks {
            let pos = self.memory.as_ref().unwrap().sample_task_batch(t, per_task, &mut self.rng);
            self.scratch.samples.clear();
            self.push_memory_samples(&pos);
            self.gradient_of_scratch(true);
            grads.push(self.scratch.g_ref.clone());
        }
        if let Ok(z) = gem_project(&self.scratch.g, &grads, self.cfg.gem_margin, GEM_RIDGE) {
            if z != self.scratch.g {
                self.stats.projections += 1;
            }
            self.scratch.g = z;
        }
    }

    /// End of a task whose learning diverged: it counts as learned, nothing else changes.
    fn abandon_task(&mut self) {
        if self.job.take().is_some() {
            self.learned += 1;
        }
    }

    /// End of a task: memory update, EWC Fisher and anchor.
    fn finish_task(&mut self, tasks: &[Task]) {
        let Some(job) = self.job.take() else { return };
        let task = &tasks[job.task];
        if let Some(mem) = &mut self.memory {
            mem.offer_task(task.index, task.train.samples.as_slice());
        }
        if self.method == Method::Ewc {
            self.accumulate_fisher(task);
        }
        self.learned += 1;
    }

    /// Diagonal empirical Fisher F_i = mean_n (d l_n / d theta_i)^2 over evenly spaced training
    /// samples, l_n the squared error of sample n (scaled units); summed over tasks.
    fn accumulate_fisher(&mut self, task: &Task) {
        let n = self.policy.mlp.n_params();
        let data = &task.train.samples;
        let stride = (data.len() / EWC_FISHER_SAMPLES).max(1);
        let mut fisher = vec![0.0; n];
        let mut count = 0usize;
        for s in data.iter().step_by(stride) {
            self.scratch.samples.clear();
            self.scratch.samples.push(*s);
            self.gradient_of_scratch(true);
            for (f, g) in fisher.iter_mut().zip(&self.scratch.g_ref) {
                *f += g * g;
            }
            count += 1;
        }
        for f in &mut fisher {
            *f /= count.max(1) as f64;
        }
        let anchor = self.policy.mlp.params().to_vec();
        match &mut self.ewc {
            Some(e) => {
                for (a, f) in e.fisher.iter_mut().zip(&fisher) {
                    *a += f;
                }
                e.anchor = anchor;
            }
            None => self.ewc = Some(EwcAnchor { fisher, anchor }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::dataset::Dataset;
    use crate::learn::tasks::RunSpec;
    use crate::scenario::Scenario;

    /// `n` small synthetic tasks (steering proportional to the lateral preview, a different
    /// gain per task), 256 training and 64 test samples each.
    fn tasks(n: usize) -> Vec<Task> {
        let data = |k: usize, i: usize, len: usize| -> Dataset {
            let samples = (0..len)
                .map(|j| {
                    let y = ((i + j) as f64 * 0.37).sin() * 0.4;
                    let state = [2.0, y, 5.0 + k as f64, 0.1 * y, 0.2 * y];
                    Sample { state, action: (0.2 + 0.1 * k as f64) * y }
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
                },
                train: data(k, 0, 256),
                test: data(k, 1000, 64),
            })
            .collect()
    }

    fn config() -> LearnerConfig {
        LearnerConfig { epochs: 3, batch_size: 32, memory_per_task: 50, ..Scenario::quick().learner }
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
        for method in Method::ALL {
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

    const DEFAULT_FACTOR: f64 = crate::scenario::DEFAULT_DIVERGENCE_FACTOR;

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
        // Every position (lanes and remainder), every kind of non-finite value.
        let ok: Vec<f64> = (0..19).map(|i| [0.0, -1e308, f64::MIN_POSITIVE, 1e308][i % 4]).collect();
        assert!(all_finite(&ok) && all_finite_impl(&ok) && all_finite(&[]));
        for i in 0..ok.len() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut v = ok.clone();
                v[i] = bad;
                assert!(!all_finite(&v) && !all_finite_impl(&v), "{i} {bad}");
            }
        }
    }
}

/// The checks of a learner restored from a save (`Learner::check_restored`).
#[cfg(test)]
mod restore_tests {
    use super::*;
    use crate::learn::dataset::Dataset;
    use crate::learn::tasks::RunSpec;

    fn tasks(n: usize) -> Vec<Task> {
        (0..n)
            .map(|index| {
                let samples = |k: usize| -> Dataset {
                    (0..k)
                        .map(|i| Sample { state: [(i + index) as f64 * 0.1; 5], action: 0.01 * i as f64 })
                        .collect()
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
                };
                Task { index, run, train: samples(40), test: samples(10) }
            })
            .collect()
    }

    fn config() -> LearnerConfig {
        LearnerConfig {
            hidden: vec![4],
            epochs: 1,
            batch_size: 16,
            ..crate::scenario::Scenario::quick().learner
        }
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
            bad.policy.mlp.params_mut().fill(f64::NAN);
            assert_eq!(bad.check_restored(&fresh, &tasks, "l"), Ok(()), "a diverged policy is a policy");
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
