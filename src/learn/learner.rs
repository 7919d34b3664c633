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

use super::adam::Adam;
use super::check::{Checked, ensure};
use super::dataset::{Policy, Sample};
use super::memory::{EpisodicMemory, Eval, MemoryConfig, SampleSource, Selection, State};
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
    /// Training loss (scaled units) of the last step.
    pub last_loss: f64,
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
            Method::AgemMe => Some(Selection::Evaluated { eta: cfg.eta, scales: cfg.feature_scales }),
            m if m.uses_memory() => Some(Selection::Random { per_task: cfg.memory_per_task }),
            _ => None,
        };
        let memory = selection.map(|selection| {
            let mc = MemoryConfig {
                capacity: cfg.memory_capacity,
                selection,
                eval: Eval::SteeringEffort,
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
                m.validate(&lens, &at("memory"))?;
            }
            (None, None) => {}
            (m, _) => {
                let what = if m.is_some() { "a memory, for a method without one" } else { "no memory" };
                return Err((at("memory"), format!("{what} (method `{}`)", self.method.name())));
            }
        }
        let want_ewc = self.method == Method::Ewc && learned > 0;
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

    /// Is a task being learned?
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// (steps done, steps total) of the current job.
    pub fn progress(&self) -> Option<(usize, usize)> {
        self.job.as_ref().map(|j| (j.steps_done, j.steps_total))
    }

    /// Start learning `tasks[index]` (tasks before it are available to `joint`).
    pub fn begin_task(&mut self, tasks: &[Task], index: usize) {
        let first = if self.method == Method::Joint { 0 } else { index };
        let mut pool: Vec<(u32, u32)> = tasks[first..=index]
            .iter()
            .flat_map(|t| (0..t.train.len()).map(move |i| (t.index as u32, i as u32)))
            .collect();
        pool.shuffle(&mut self.rng);
        let n = tasks[index].train.len();
        let steps_total = self.cfg.epochs * n.div_ceil(self.cfg.batch_size);
        self.job = Some(TrainJob { task: index, pool, cursor: 0, steps_done: 0, steps_total });
    }

    /// Take up to `budget` steps of the current job; finishes the task (memory, EWC) after its
    /// last step. Returns `true` when no job is left.
    pub fn advance(&mut self, tasks: &[Task], budget: usize) -> bool {
        for _ in 0..budget {
            let Some(job) = &self.job else { return true };
            if job.steps_done >= job.steps_total {
                self.finish_task(tasks);
                return true;
            }
            self.train_step(tasks);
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

    fn train_step(&mut self, tasks: &[Task]) {
        self.next_batch(tasks);
        let mem_len = self.memory.as_ref().map_or(0, |m| m.len());
        if self.method == Method::Replay && mem_len > 0 {
            let pos = self.memory.as_ref().unwrap().sample_batch(self.cfg.memory_batch, &mut self.rng);
            self.push_memory_samples(&pos);
        }
        let agem = matches!(self.method, Method::Agem | Method::AgemMe) && mem_len > 0;
        if agem {
            // g and g_ref in one pass: the task batch followed by a random memory batch.
            let n_task = self.scratch.samples.len();
            let pos = self.memory.as_ref().unwrap().sample_batch(self.cfg.memory_batch, &mut self.rng);
            self.push_memory_samples(&pos);
            self.stats.last_loss = self.gradient_pair_of_scratch(n_task);
            if agem_project(&mut self.scratch.g, &self.scratch.g_ref) {
                self.stats.projections += 1;
            }
        } else {
            self.stats.last_loss = self.gradient_of_scratch(false);
        }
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
        self.adam.step(self.policy.mlp.params_mut(), &self.scratch.g);
        self.stats.steps += 1;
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
