//! The workbench: the whole experiment as a state machine over a [`World`].
//!
//! State: the planned runs and how many are collected, the kept tasks, one [`Learner`] per
//! method of the scenario's `learner.methods` (all trained on the same stream) with its
//! [`MethodResult`], how many tasks are learned, the current episode (spec, controller,
//! [`Episode`]), the selected method and controller, and an event log.
//!
//! A [`Command`] is the only way to change it. [`Workbench::apply`] validates a command and
//! either does it at once (selections, asserts, save, load, starting an episode) or starts a
//! job (collecting runs, learning tasks, evaluating, driving the episode) that
//! [`Workbench::advance`] moves forward in bounded slices, so a UI frame is never held up;
//! [`Workbench::run_until_idle`] finishes it for headless use. A budget unit is one training
//! minibatch step, one control step of an episode, or the test error of one task. Results do
//! not depend on how the work was sliced.
//!
//! While a job runs only `method`, `controller` and `stop` are accepted; anything else is
//! refused as [`WorkbenchError::Busy`].
//!
//! `learn N` learns the next N tasks with every method; after each task every method is
//! evaluated exactly as `lpt experiment` does ([`crate::learn::experiment::record`]): the b row
//! (test MSE on every collected task) and the closed-loop test episode of the scenario.

pub mod assert;
pub mod command;
pub mod event;
pub mod export;
pub mod save;

pub use assert::{Assertion, Metric, Op};
pub use command::{Command, Count, ScriptError, parse_script};
pub use event::{Event, MethodEvaluation};
pub use save::{EpisodeSnapshot, Snapshot};

use crate::control::Controller;
use crate::episode::{Episode, EpisodeMetrics, EpisodeSpec, TraceRow};
use crate::learn::dataset::Policy;
use crate::learn::experiment::{ClosedLoopRecord, MethodResult, policy_controller};
use crate::learn::learner::Learner;
use crate::learn::memory::EpisodicMemory;
use crate::learn::metrics;
use crate::learn::policy_controller::PolicyController;
use crate::learn::strategy::Method;
use crate::learn::tasks::{RunRecord, RunSpec, Task, TaskStream, episode_samples, plan, run_episode_spec};
use crate::road::Road;
use crate::scenario::Scenario;
use crate::world::World;
use std::path::Path;
use std::sync::Arc;

/// Why a command was refused or failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorkbenchError {
    /// Work is running; only `method`, `controller` and `stop` are accepted.
    #[error("busy: {0} (wait, or `stop` it)")]
    Busy(String),
    /// The command does not apply to the current state.
    #[error("{0}")]
    Invalid(String),
    /// An assertion did not hold.
    #[error("assertion failed: {0}")]
    AssertFailed(String),
    /// A save could not be written.
    #[error("save failed: {0}")]
    Save(String),
    /// A save could not be loaded (the workbench is unchanged).
    #[error("load refused: {0}")]
    Load(String),
    /// Running work failed.
    #[error("{0}")]
    Failed(String),
}

type Result<T> = std::result::Result<T, WorkbenchError>;

fn invalid(msg: impl Into<String>) -> WorkbenchError {
    WorkbenchError::Invalid(msg.into())
}

/// Status of a planned run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    Planned,
    /// Being driven now.
    Collecting,
    /// Kept as task `task` with this many samples (train + test).
    Kept {
        task: usize,
        samples: usize,
    },
    Dropped {
        reason: String,
    },
}

/// Status of a collected task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskStatus {
    Collected,
    /// Being learned (or evaluated after learning) now.
    Learning,
    Learned,
}

/// What is running, for a status bar: a label and progress `done / total` in the label's units.
#[derive(Debug, Clone, PartialEq)]
pub struct Activity {
    pub label: String,
    pub done: usize,
    pub total: usize,
}

/// The episode being driven, with its controller.
struct CurrentEpisode {
    controller_name: String,
    /// The policy of a method controller, as it was when the episode started (saved).
    policy: Option<Policy>,
    controller: Box<dyn Controller>,
    episode: Episode,
    /// Calls of `Episode::step` made (the last one may have ended it).
    steps: usize,
}

impl CurrentEpisode {
    /// One control step; `true` when the episode has ended (before or by this step).
    fn step(&mut self) -> bool {
        if self.episode.is_done() {
            return true;
        }
        self.steps += 1;
        self.episode.step(self.controller.as_mut())
    }
}

/// A closed-loop test of one learner's policy in progress.
struct TestRun {
    row: Vec<f64>,
    episode: Episode,
    controller: PolicyController,
}

enum LearnPhase {
    /// Learner `i` is training on the task.
    Train(usize),
    /// Learner `i` is being evaluated.
    Test(usize, Option<Box<TestRun>>),
}

struct CollectRun {
    spec: RunSpec,
    episode: Episode,
    mpc: Box<dyn Controller>,
}

enum Job {
    Collect {
        done: usize,
        total: usize,
        current: Option<Box<CollectRun>>,
        stop: bool,
    },
    Learn {
        done: usize,
        total: usize,
        task: usize,
        phase: LearnPhase,
        stop: bool,
    },
    Evaluate {
        next: usize,
        current: Option<Box<TestRun>>,
        evals: Vec<MethodEvaluation>,
    },
    /// Drive the current episode `remaining` more steps (`None`: to its end).
    Drive {
        remaining: Option<usize>,
        done: usize,
    },
}

/// A baseline driven on the current episode's spec, for display (not part of the state).
pub struct Overlay {
    pub controller: String,
    episode: Episode,
    driver: Box<dyn Controller>,
}

impl Overlay {
    pub fn trace(&self) -> &[TraceRow] {
        self.episode.trace()
    }
    pub fn is_done(&self) -> bool {
        self.episode.is_done()
    }
}

/// The experiment as a state machine. See the module docs.
pub struct Workbench {
    world: World,
    plan: Vec<RunSpec>,
    stream: TaskStream,
    learners: Vec<Learner>,
    results: Vec<MethodResult>,
    last_test: Vec<Option<EpisodeMetrics>>,
    evaluation: Option<Vec<MethodEvaluation>>,
    learned: usize,
    selected: usize,
    controller: String,
    episode: Option<CurrentEpisode>,
    job: Option<Job>,
    job_error: Option<String>,
    events: Vec<Event>,
    overlays_enabled: bool,
    overlays: Vec<Overlay>,
}

/// Budget of one `advance` call in [`Workbench::run_until_idle`].
const IDLE_SLICE: usize = 1 << 16;

impl Workbench {
    /// A fresh workbench: nothing collected, one untrained learner per method of the
    /// scenario's `learner.methods` (seeded by the scenario's seed, as `lpt experiment`).
    pub fn new(world: World) -> std::result::Result<Self, String> {
        let methods = Method::parse_list(&world.scenario.learner.methods.join(","))
            .map_err(|e| format!("field `learner.methods`: {e}"))?;
        let seed = world.scenario.seed;
        let learners: Vec<Learner> =
            methods.iter().map(|&m| Learner::new(m, &world.scenario.learner, seed)).collect();
        let results = methods.iter().map(|&m| MethodResult::new(m)).collect();
        Ok(Workbench {
            plan: plan(&world),
            stream: TaskStream::new(),
            last_test: vec![None; learners.len()],
            learners,
            results,
            evaluation: None,
            learned: 0,
            selected: 0,
            controller: "mpc".into(),
            episode: None,
            job: None,
            job_error: None,
            events: Vec::new(),
            overlays_enabled: false,
            overlays: Vec::new(),
            world,
        })
    }

    /// A fresh workbench on a scenario.
    pub fn from_scenario(scenario: Scenario) -> std::result::Result<Self, String> {
        Self::new(World::new(scenario)?)
    }

    // ----------------------------------------------------------------------------------------
    // Commands

    /// Validate a command and do it, or start its job (see the module docs).
    pub fn apply(&mut self, cmd: Command) -> Result<()> {
        if self.job.is_some() {
            let allowed = matches!(cmd, Command::Method(_) | Command::Controller(_) | Command::Stop);
            if !allowed {
                return Err(WorkbenchError::Busy(self.activity().map(|a| a.label).unwrap_or_default()));
            }
        }
        match cmd {
            Command::Collect(count) => self.start_collect(count),
            Command::Learn(count) => self.start_learn(count),
            Command::Evaluate => {
                self.job = Some(Job::Evaluate { next: 0, current: None, evals: Vec::new() });
                Ok(())
            }
            Command::Method(name) => {
                let m = Method::parse(&name).map_err(invalid)?;
                self.selected = self.method_index(m)?;
                self.events.push(Event::MethodSelected { method: name });
                Ok(())
            }
            Command::Controller(name) => {
                self.check_controller(&name)?;
                self.controller = name.clone();
                self.events.push(Event::ControllerSelected { controller: name });
                Ok(())
            }
            Command::Episode { section, speed, controller } => {
                let name = controller.unwrap_or_else(|| self.controller.clone());
                self.check_controller(&name)?;
                let spec = EpisodeSpec::constant(&section, speed);
                let (controller, policy) = self.make_controller(&name, None)?;
                let ep = self.start_episode(spec, name.clone(), controller, policy)?;
                self.episode = Some(ep);
                self.events.push(Event::EpisodeStarted { section, speed, controller: name });
                Ok(())
            }
            Command::Tick(n) => self.start_drive(Some(n)),
            Command::Run => self.start_drive(None),
            Command::Stop => {
                self.stop();
                Ok(())
            }
            Command::Save(name) => self.save(&name),
            Command::Load(name) => self.load(&name),
            Command::Assert(a) => {
                let (expr, value) = self.check(&a)?;
                self.events.push(Event::AssertPassed { expr, value });
                Ok(())
            }
        }
    }

    /// `apply` then [`run_until_idle`](Self::run_until_idle).
    pub fn execute(&mut self, cmd: Command) -> Result<()> {
        self.apply(cmd)?;
        self.run_until_idle()
    }

    /// Advance running work by up to `budget` units (at least one unit of progress is made when
    /// work is running). Also drives display overlays with budget left over. Returns `true`
    /// when no job is running.
    pub fn advance(&mut self, budget: usize) -> bool {
        let mut left = budget.max(1);
        while left > 0 {
            let Some(job) = self.job.take() else { break };
            let (job, used) = self.step_job(job, left);
            self.job = job;
            left = left.saturating_sub(used);
        }
        if self.job.is_none() && self.overlays_enabled {
            self.advance_overlays(left);
        }
        self.job.is_none()
    }

    /// Advance in small slices until `max` has passed or the work is done (for a UI frame: budget
    /// units differ in cost, e.g. an MPC control step against a training step). The wall clock
    /// only decides where the work pauses, never what it computes. Returns `true` when idle.
    pub fn advance_for(&mut self, max: std::time::Duration) -> bool {
        let t0 = std::time::Instant::now();
        loop {
            let idle = self.advance(16);
            if idle || t0.elapsed() >= max {
                return idle;
            }
        }
    }

    /// Finish running work. Errors if the work failed.
    pub fn run_until_idle(&mut self) -> Result<()> {
        while !self.advance(IDLE_SLICE) {}
        match self.job_error.take() {
            Some(e) => Err(WorkbenchError::Failed(e)),
            None => Ok(()),
        }
    }

    /// Compute PP and MPC runs of each new episode's spec for display (`overlays()`), in
    /// budget left over by jobs. Off by default (headless runs do not need them).
    pub fn set_overlays(&mut self, on: bool) {
        self.overlays_enabled = on;
        if on {
            self.reset_overlays();
        } else {
            self.overlays.clear();
        }
    }

    // ----------------------------------------------------------------------------------------
    // Getters

    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn scenario(&self) -> &Scenario {
        &self.world.scenario
    }
    pub fn road(&self) -> &Arc<Road> {
        &self.world.road
    }
    /// Every planned run, in stream order.
    pub fn plan(&self) -> &[RunSpec] {
        &self.plan
    }
    /// Records of the runs collected so far (a prefix of the plan).
    pub fn runs(&self) -> &[RunRecord] {
        &self.stream.runs
    }
    /// Every planned run with its status.
    pub fn run_statuses(&self) -> Vec<(&RunSpec, RunStatus)> {
        let collecting = match &self.job {
            Some(Job::Collect { current: Some(c), .. }) => Some(c.spec.id),
            _ => None,
        };
        self.plan
            .iter()
            .map(|spec| {
                let status = match self.stream.runs.get(spec.id) {
                    Some(r) if r.kept => {
                        let task = r.task.unwrap_or(0);
                        let t = &self.stream.tasks[task];
                        RunStatus::Kept { task, samples: t.train.len() + t.test.len() }
                    }
                    Some(r) => RunStatus::Dropped { reason: r.reason.clone().unwrap_or_default() },
                    None if collecting == Some(spec.id) => RunStatus::Collecting,
                    None => RunStatus::Planned,
                };
                (spec, status)
            })
            .collect()
    }
    /// Tasks kept so far.
    pub fn tasks(&self) -> &[Task] {
        &self.stream.tasks
    }
    pub fn task_status(&self, k: usize) -> TaskStatus {
        if k < self.learned {
            TaskStatus::Learned
        } else if matches!(&self.job, Some(Job::Learn { task, .. }) if *task == k) {
            TaskStatus::Learning
        } else {
            TaskStatus::Collected
        }
    }
    /// Tasks learned by every method.
    pub fn learned(&self) -> usize {
        self.learned
    }
    /// The methods, in the scenario's order.
    pub fn methods(&self) -> Vec<Method> {
        self.learners.iter().map(|l| l.method).collect()
    }
    pub fn learners(&self) -> &[Learner] {
        &self.learners
    }
    /// Per method (same order as `methods()`).
    pub fn results(&self) -> &[MethodResult] {
        &self.results
    }
    pub fn result(&self, method: Method) -> Option<&MethodResult> {
        self.results.iter().find(|r| r.method == method)
    }
    pub fn selected_method(&self) -> Method {
        self.learners[self.selected].method
    }
    pub fn selected_index(&self) -> usize {
        self.selected
    }
    pub fn selected_learner(&self) -> &Learner {
        &self.learners[self.selected]
    }
    pub fn selected_result(&self) -> &MethodResult {
        &self.results[self.selected]
    }
    /// B_k after each learned task, for method index `i`.
    pub fn b_curve(&self, i: usize) -> Vec<f64> {
        let b = &self.results[i].b;
        (0..b.len()).map(|k| b.average_mse(k)).collect()
    }
    /// Closed-loop tests after each learned task for method index `i`: (task, completed,
    /// max |e_y|).
    pub fn closed_loop_max_ey(&self, i: usize) -> Vec<(usize, bool, f64)> {
        self.results[i]
            .closed_loop
            .iter()
            .map(|c| (c.task, c.metrics.completed, c.metrics.max_abs_ey))
            .collect()
    }
    /// The last closed-loop test of method index `i`.
    pub fn last_test(&self, i: usize) -> Option<&EpisodeMetrics> {
        self.last_test[i].as_ref()
    }
    /// The last `evaluate`.
    pub fn evaluation(&self) -> Option<&[MethodEvaluation]> {
        self.evaluation.as_deref()
    }
    /// Episodic memory of the selected method (`None` for methods without one).
    pub fn memory(&self) -> Option<&EpisodicMemory> {
        self.selected_learner().memory.as_ref()
    }
    pub fn memory_of(&self, method: Method) -> Option<&EpisodicMemory> {
        self.learners.iter().find(|l| l.method == method)?.memory.as_ref()
    }
    /// The selected controller (for the next episode).
    pub fn controller(&self) -> &str {
        &self.controller
    }
    /// Every controller name `controller` accepts: `pp`, `mpc`, then the methods.
    pub fn controller_names(&self) -> Vec<String> {
        let mut v: Vec<String> = crate::world::BASELINES.iter().map(|s| s.to_string()).collect();
        v.extend(self.learners.iter().map(|l| l.method.name().to_string()));
        v
    }
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref().map(|e| &e.episode)
    }
    /// Controller of the current episode.
    pub fn episode_controller(&self) -> Option<&str> {
        self.episode.as_ref().map(|e| e.controller_name.as_str())
    }
    pub fn episode_trace(&self) -> &[TraceRow] {
        self.episode().map_or(&[], |e| e.trace())
    }
    /// Control steps taken by the current episode.
    pub fn episode_steps(&self) -> usize {
        self.episode.as_ref().map_or(0, |e| e.steps)
    }
    /// Simulated time of the current episode, s (0 without one).
    pub fn sim_time(&self) -> f64 {
        self.episode().map_or(0.0, |e| e.time())
    }
    /// Baseline runs of the current episode's spec (see [`set_overlays`](Self::set_overlays)).
    pub fn overlays(&self) -> &[Overlay] {
        &self.overlays
    }
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }
    /// What is running, with its progress.
    pub fn activity(&self) -> Option<Activity> {
        let n_tasks = self.stream.tasks.len();
        Some(match self.job.as_ref()? {
            Job::Collect { done, total, current, .. } => {
                let run = self.stream.runs.len();
                let what = current.as_ref().map_or(String::new(), |c| {
                    format!(
                        " {}@{} {} t={:.1} s",
                        c.spec.section,
                        c.spec.speed,
                        c.spec.profile,
                        c.episode.time()
                    )
                });
                Activity {
                    label: format!("collecting run {}/{}{what}", run + 1, self.plan.len()),
                    done: *done,
                    total: *total,
                }
            }
            Job::Learn { done, total, task, phase, .. } => {
                let what = match phase {
                    LearnPhase::Train(i) => {
                        let l = &self.learners[*i];
                        let (s, t) = l.progress().unwrap_or((0, 0));
                        format!("{} step {s}/{t}", l.method.name())
                    }
                    LearnPhase::Test(i, _) => format!("testing {}", self.learners[*i].method.name()),
                };
                Activity {
                    label: format!("learning task {}/{n_tasks}: {what}", task + 1),
                    done: *done,
                    total: *total,
                }
            }
            Job::Evaluate { next, .. } => Activity {
                label: format!("evaluating {}", self.learners.get(*next).map_or("", |l| l.method.name())),
                done: *next,
                total: self.learners.len(),
            },
            Job::Drive { remaining, done } => Activity {
                label: format!("driving episode (step {})", self.episode_steps()),
                done: *done,
                total: remaining.map_or(0, |r| r + done),
            },
        })
    }
    /// Every event so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    // ----------------------------------------------------------------------------------------
    // Snapshots

    /// The state as saved (requires no running job for an exact snapshot; running work is not
    /// part of it).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            scenario: self.world.scenario.clone(),
            stream: self.stream.clone(),
            learners: self.learners.clone(),
            results: self.results.clone(),
            last_test: self.last_test.clone(),
            evaluation: self.evaluation.clone(),
            learned: self.learned,
            method: self.selected_method(),
            controller: self.controller.clone(),
            episode: self.episode.as_ref().map(|e| EpisodeSnapshot {
                spec: e.episode.spec.clone(),
                controller: e.controller_name.clone(),
                policy: e.policy.clone(),
                steps: e.steps,
            }),
        }
    }

    /// The snapshot's JSON payload (what a save holds after its header).
    pub fn snapshot_json(&self) -> Vec<u8> {
        save::payload(&self.snapshot())
    }

    /// Rebuild a workbench from a snapshot, re-simulating the current episode to its step.
    pub fn from_snapshot(s: Snapshot) -> std::result::Result<Self, String> {
        let world = World::new(s.scenario.clone())?;
        let mut wb = Workbench::new(world)?;
        let n = wb.learners.len();
        if s.learners.len() != n || s.results.len() != n || s.last_test.len() != n {
            return Err(format!(
                "the snapshot holds {} learners for {n} methods in its scenario",
                s.learners.len()
            ));
        }
        for (i, (l, r)) in s.learners.iter().zip(&s.results).enumerate() {
            let want = wb.learners[i].method;
            if l.method != want || r.method != want {
                return Err(format!(
                    "learner {i} is `{}`, the scenario says `{}`",
                    l.method.name(),
                    want.name()
                ));
            }
            if l.learned != s.learned || r.b.len() != s.learned || l.busy() {
                return Err(format!(
                    "learner `{}` is inconsistent with {} learned tasks",
                    want.name(),
                    s.learned
                ));
            }
        }
        if s.stream.runs.len() > wb.plan.len()
            || s.stream.runs.iter().zip(&wb.plan).any(|(r, p)| &r.spec != p)
            || s.learned > s.stream.tasks.len()
        {
            return Err("the collected runs do not match the scenario's plan".into());
        }
        wb.selected = wb.method_index(s.method).map_err(|e| e.to_string())?;
        wb.check_controller(&s.controller).map_err(|e| e.to_string())?;
        wb.stream = s.stream;
        wb.learners = s.learners;
        wb.results = s.results;
        wb.last_test = s.last_test;
        wb.evaluation = s.evaluation;
        wb.learned = s.learned;
        wb.controller = s.controller;
        if let Some(e) = s.episode {
            wb.check_controller(&e.controller).map_err(|e| e.to_string())?;
            let (controller, policy) =
                wb.make_controller(&e.controller, e.policy).map_err(|e| e.to_string())?;
            let mut cur =
                wb.start_episode(e.spec, e.controller, controller, policy).map_err(|e| e.to_string())?;
            while cur.steps < e.steps {
                if cur.episode.is_done() {
                    return Err(format!("the episode ended before its saved step {}", e.steps));
                }
                cur.step();
            }
            wb.episode = Some(cur);
        }
        Ok(wb)
    }

    fn save(&mut self, name: &str) -> Result<()> {
        let path = save::resolve(name);
        let bytes = save::encode(&self.snapshot_json());
        save::write_atomic(&path, &bytes).map_err(WorkbenchError::Save)?;
        self.events.push(Event::Saved { path: path.display().to_string(), bytes: bytes.len() as u64 });
        Ok(())
    }

    fn load(&mut self, name: &str) -> Result<()> {
        let path = save::resolve(name);
        let loaded = Self::load_file(&path).map_err(WorkbenchError::Load)?;
        let events = std::mem::take(&mut self.events);
        let overlays = self.overlays_enabled;
        *self = loaded;
        self.events = events;
        self.set_overlays(overlays);
        self.events.push(Event::Loaded {
            path: path.display().to_string(),
            tasks: self.stream.tasks.len(),
            learned: self.learned,
        });
        Ok(())
    }

    /// Read a save file into a new workbench. Errors name the file.
    pub fn load_file(path: &Path) -> std::result::Result<Self, String> {
        let snap = save::read(path)?;
        Self::from_snapshot(snap).map_err(|e| format!("{}: {e}", path.display()))
    }

    // ----------------------------------------------------------------------------------------
    // Internals

    fn method_index(&self, m: Method) -> Result<usize> {
        self.learners.iter().position(|l| l.method == m).ok_or_else(|| {
            let names: Vec<&str> = self.learners.iter().map(|l| l.method.name()).collect();
            invalid(format!(
                "method `{}` is not among this scenario's learner.methods ({})",
                m.name(),
                names.join(", ")
            ))
        })
    }

    fn check_controller(&self, name: &str) -> Result<()> {
        if crate::world::BASELINES.contains(&name) {
            return Ok(());
        }
        match Method::parse(name) {
            Ok(m) => self.method_index(m).map(|_| ()),
            Err(_) => Err(invalid(format!(
                "unknown controller `{name}` (expected one of {})",
                self.controller_names().join(", ")
            ))),
        }
    }

    /// A controller by name; a method's controller uses `policy` when given (a saved episode),
    /// else the method's current policy.
    fn make_controller(
        &self,
        name: &str,
        policy: Option<Policy>,
    ) -> Result<(Box<dyn Controller>, Option<Policy>)> {
        if crate::world::BASELINES.contains(&name) {
            return Ok((self.world.baseline(name).map_err(invalid)?, None));
        }
        let m = Method::parse(name).map_err(invalid)?;
        let learner = &self.learners[self.method_index(m)?];
        let mut c = policy_controller(&self.world, learner);
        if let Some(p) = policy {
            c.policy = p;
        }
        let p = c.policy.clone();
        Ok((Box::new(c), Some(p)))
    }

    fn start_episode(
        &mut self,
        spec: EpisodeSpec,
        name: String,
        mut controller: Box<dyn Controller>,
        policy: Option<Policy>,
    ) -> Result<CurrentEpisode> {
        let episode = self.world.episode(spec).map_err(|e| invalid(format!("episode: {e}")))?;
        controller.reset();
        let cur = CurrentEpisode { controller_name: name, policy, controller, episode, steps: 0 };
        self.overlays.clear();
        if self.overlays_enabled {
            self.overlays = self.make_overlays(&cur.episode.spec);
        }
        Ok(cur)
    }

    fn make_overlays(&self, spec: &EpisodeSpec) -> Vec<Overlay> {
        crate::world::BASELINES
            .iter()
            .filter_map(|name| {
                let mut driver = self.world.baseline(name).ok()?;
                driver.reset();
                let episode = self.world.episode(spec.clone()).ok()?;
                Some(Overlay { controller: name.to_string(), episode, driver })
            })
            .collect()
    }

    fn reset_overlays(&mut self) {
        self.overlays = match &self.episode {
            Some(e) => self.make_overlays(&e.episode.spec),
            None => Vec::new(),
        };
    }

    fn advance_overlays(&mut self, mut budget: usize) {
        for o in &mut self.overlays {
            while budget > 0 && !o.episode.is_done() {
                o.episode.step(o.driver.as_mut());
                budget -= 1;
            }
        }
    }

    fn start_collect(&mut self, count: Count) -> Result<()> {
        let left = self.plan.len() - self.stream.runs.len();
        let total = match count {
            Count::All if left == 0 => {
                self.events.push(Event::Note {
                    message: format!(
                        "collect: nothing left ({} of {} runs collected)",
                        self.plan.len(),
                        self.plan.len()
                    ),
                });
                return Ok(());
            }
            Count::All => left,
            Count::N(n) if n > left => {
                return Err(invalid(format!(
                    "collect {n}: only {left} of {} planned runs are left to collect",
                    self.plan.len()
                )));
            }
            Count::N(n) => n,
        };
        self.job = Some(Job::Collect { done: 0, total, current: None, stop: false });
        Ok(())
    }

    fn start_learn(&mut self, count: Count) -> Result<()> {
        let n_tasks = self.stream.tasks.len();
        let left = n_tasks - self.learned;
        let total = match count {
            _ if n_tasks == 0 => return Err(invalid("learn: no task collected yet (run `collect` first)")),
            Count::All if left == 0 => {
                self.events.push(Event::Note {
                    message: format!("learn: nothing left (all {n_tasks} collected tasks learned)"),
                });
                return Ok(());
            }
            Count::All => left,
            Count::N(n) if n > left => {
                return Err(invalid(format!(
                    "learn {n}: only {left} collected task(s) not learned yet (collect more first)"
                )));
            }
            Count::N(n) => n,
        };
        self.job =
            Some(Job::Learn { done: 0, total, task: self.learned, phase: LearnPhase::Train(0), stop: false });
        Ok(())
    }

    fn start_drive(&mut self, steps: Option<usize>) -> Result<()> {
        let Some(e) = &self.episode else {
            return Err(invalid("no episode (start one with `episode SECTION SPEED [CONTROLLER]`)"));
        };
        if e.episode.is_done() {
            self.events.push(Event::Note { message: "episode already ended".into() });
            return Ok(());
        }
        self.job = Some(Job::Drive { remaining: steps, done: 0 });
        Ok(())
    }

    fn stop(&mut self) {
        match self.job.take() {
            None => self.events.push(Event::Note { message: "stop: nothing is running".into() }),
            Some(Job::Drive { done, .. }) => {
                self.events.push(Event::Stopped { what: format!("episode after {done} steps") });
                self.push_tick(done);
            }
            Some(Job::Evaluate { .. }) => self.events.push(Event::Stopped { what: "evaluate".into() }),
            Some(Job::Collect { done, total, current, .. }) => {
                self.job = Some(Job::Collect { done, total, current, stop: true });
            }
            Some(Job::Learn { done, total, task, phase, .. }) => {
                self.job = Some(Job::Learn { done, total, task, phase, stop: true });
            }
        }
    }

    fn push_tick(&mut self, steps: usize) {
        if let Some(e) = &self.episode {
            let last = e.episode.trace().last();
            self.events.push(Event::Ticked {
                steps,
                total_steps: e.steps,
                t: e.episode.time(),
                s: last.map_or(f64::NAN, |r| r.s),
                e_y: last.map_or(0.0, |r| r.e_y),
            });
        }
    }

    /// Evaluation numbers of learner `i` for a test row and closed-loop metrics.
    fn method_evaluation(&self, i: usize, row: Option<&[f64]>, test: &EpisodeMetrics) -> MethodEvaluation {
        let k = self.learned;
        let mut rows: Vec<Vec<f64>> = self.results[i].b.rows().to_vec();
        if let (Some(row), true) = (row, k > 0) {
            rows[k - 1] = row.to_vec();
        }
        let (b, bwt, f) = if k > 0 {
            (
                Some(metrics::average_mse(&rows, k - 1)),
                metrics::backward_transfer(&rows, k - 1),
                metrics::forgetting(&rows, k - 1),
            )
        } else {
            (None, None, None)
        };
        let l = &self.learners[i];
        MethodEvaluation::new(l.method.name(), k, b, bwt, f, test, l.memory.as_ref().map_or(0, |m| m.len()))
    }

    /// Start the closed-loop test (and b row) of learner `i`. Costs one unit per task.
    fn begin_test(&self, i: usize) -> std::result::Result<(Box<TestRun>, usize), String> {
        let l = &self.learners[i];
        let row: Vec<f64> = self.stream.tasks.iter().map(|t| l.policy.mse(&t.test)).collect();
        let controller = policy_controller(&self.world, l);
        let episode = self.world.episode(self.world.evaluation_spec())?;
        Ok((Box::new(TestRun { row, episode, controller }), self.stream.tasks.len().max(1)))
    }

    /// Step a test; returns units used.
    fn step_test(t: &mut TestRun, budget: usize) -> usize {
        let mut used = 0;
        while used < budget && !t.episode.is_done() {
            t.episode.step(&mut t.controller);
            used += 1;
        }
        used.max(1)
    }

    fn fail_job(&mut self, message: String) -> (Option<Job>, usize) {
        self.events.push(Event::Failed { message: message.clone() });
        self.job_error = Some(message);
        (None, 1)
    }

    /// Advance a job by up to `budget` units; returns the job if unfinished and the units used.
    fn step_job(&mut self, job: Job, budget: usize) -> (Option<Job>, usize) {
        match job {
            Job::Drive { remaining, mut done } => {
                let Some(e) = self.episode.as_mut() else { return (None, 1) };
                let want = remaining.map_or(budget, |r| r.min(budget));
                let mut used = 0;
                let mut ended = e.episode.is_done();
                while used < want && !ended {
                    ended = e.step();
                    used += 1;
                }
                done += used;
                let remaining = remaining.map(|r| r - used);
                if ended || remaining == Some(0) {
                    if remaining.is_some() {
                        self.push_tick(done);
                    }
                    if ended {
                        let e = self.episode.as_ref().expect("episode");
                        self.events.push(Event::EpisodeEnded {
                            controller: e.controller_name.clone(),
                            metrics: e.episode.metrics(),
                        });
                    }
                    (None, used.max(1))
                } else {
                    (Some(Job::Drive { remaining, done }), used.max(1))
                }
            }
            Job::Collect { mut done, total, current, stop } => {
                let mut run = match current {
                    Some(r) => r,
                    None => {
                        if done >= total || stop {
                            if stop && done < total {
                                self.events
                                    .push(Event::Stopped { what: format!("collect after {done} runs") });
                            }
                            return (None, 0);
                        }
                        let spec = self.plan[self.stream.runs.len()].clone();
                        match self.world.episode(run_episode_spec(&spec)) {
                            Ok(episode) => {
                                let mut mpc = match self.world.baseline("mpc") {
                                    Ok(m) => m,
                                    Err(e) => return self.fail_job(e),
                                };
                                mpc.reset();
                                Box::new(CollectRun { spec, episode, mpc })
                            }
                            Err(e) => {
                                self.finish_run(spec, Err(e));
                                done += 1;
                                return (Some(Job::Collect { done, total, current: None, stop }), 1);
                            }
                        }
                    }
                };
                let mut used = 0;
                while used < budget && !run.episode.is_done() {
                    run.episode.step(run.mpc.as_mut());
                    used += 1;
                }
                if run.episode.is_done() {
                    let result = episode_samples(&self.world, &run.episode);
                    self.finish_run(run.spec, result);
                    done += 1;
                    (Some(Job::Collect { done, total, current: None, stop }), used.max(1))
                } else {
                    (Some(Job::Collect { done, total, current: Some(run), stop }), used.max(1))
                }
            }
            Job::Learn { done, total, task, phase, stop } => match phase {
                LearnPhase::Train(i) => {
                    let l = &mut self.learners[i];
                    if !l.busy() && l.learned == task {
                        l.begin_task(&self.stream.tasks, task);
                    }
                    let before = l.stats.steps;
                    let finished = l.advance(&self.stream.tasks, budget);
                    let used = ((l.stats.steps - before) as usize).max(1);
                    let next = if finished {
                        if i + 1 < self.learners.len() {
                            LearnPhase::Train(i + 1)
                        } else {
                            LearnPhase::Test(0, None)
                        }
                    } else {
                        LearnPhase::Train(i)
                    };
                    (Some(Job::Learn { done, total, task, phase: next, stop }), used)
                }
                LearnPhase::Test(i, None) => match self.begin_test(i) {
                    Ok((t, used)) => (
                        Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i, Some(t)), stop }),
                        used,
                    ),
                    Err(e) => self.fail_job(e),
                },
                LearnPhase::Test(i, Some(mut t)) => {
                    let used = Self::step_test(&mut t, budget);
                    if !t.episode.is_done() {
                        return (
                            Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i, Some(t)), stop }),
                            used,
                        );
                    }
                    // As `experiment::record`.
                    let metrics = t.episode.metrics();
                    let l = &self.learners[i];
                    let r = &mut self.results[i];
                    r.b.push_row(t.row);
                    r.closed_loop.push(ClosedLoopRecord {
                        task: l.learned.saturating_sub(1),
                        metrics: metrics.clone(),
                    });
                    r.memory_size.push(l.memory.as_ref().map_or(0, |m| m.len()));
                    r.stats = l.stats.clone();
                    self.last_test[i] = Some(metrics);
                    if i + 1 < self.learners.len() {
                        return (
                            Some(Job::Learn {
                                done,
                                total,
                                task,
                                phase: LearnPhase::Test(i + 1, None),
                                stop,
                            }),
                            used,
                        );
                    }
                    self.learned = task + 1;
                    let methods = (0..self.learners.len())
                        .map(|j| {
                            let m = self.last_test[j].clone().expect("just tested");
                            self.method_evaluation(j, None, &m)
                        })
                        .collect();
                    self.events.push(Event::Learned {
                        task,
                        tasks: self.stream.tasks.len(),
                        label: self.stream.tasks[task].label(),
                        methods,
                    });
                    let done = done + 1;
                    if done >= total || stop {
                        if stop && done < total {
                            self.events.push(Event::Stopped { what: format!("learn after {done} tasks") });
                        }
                        (None, used)
                    } else {
                        (
                            Some(Job::Learn {
                                done,
                                total,
                                task: task + 1,
                                phase: LearnPhase::Train(0),
                                stop,
                            }),
                            used,
                        )
                    }
                }
            },
            Job::Evaluate { next, current, mut evals } => match current {
                None => {
                    if next >= self.learners.len() {
                        self.events.push(Event::Evaluate {
                            learned: self.learned,
                            tasks: self.stream.tasks.len(),
                            methods: evals.clone(),
                        });
                        self.evaluation = Some(evals);
                        return (None, 0);
                    }
                    match self.begin_test(next) {
                        Ok((t, used)) => (Some(Job::Evaluate { next, current: Some(t), evals }), used),
                        Err(e) => self.fail_job(e),
                    }
                }
                Some(mut t) => {
                    let used = Self::step_test(&mut t, budget);
                    if !t.episode.is_done() {
                        return (Some(Job::Evaluate { next, current: Some(t), evals }), used);
                    }
                    let metrics = t.episode.metrics();
                    evals.push(self.method_evaluation(next, Some(&t.row), &metrics));
                    self.last_test[next] = Some(metrics);
                    (Some(Job::Evaluate { next: next + 1, current: None, evals }), used)
                }
            },
        }
    }

    fn finish_run(
        &mut self,
        spec: RunSpec,
        result: std::result::Result<Vec<crate::learn::dataset::Sample>, String>,
    ) {
        let label = format!("{}@{} {}", spec.section, spec.speed, spec.profile);
        let run = spec.id;
        self.stream.push_run(&self.world, spec, result);
        let rec = self.stream.runs.last().expect("just pushed");
        let samples =
            rec.task.map_or(0, |t| self.stream.tasks[t].train.len() + self.stream.tasks[t].test.len());
        self.events.push(Event::Collected {
            run,
            planned: self.plan.len(),
            label,
            kept: rec.kept,
            task: rec.task,
            samples,
            reason: rec.reason.clone(),
        });
    }

    // ----------------------------------------------------------------------------------------
    // Assertions

    /// The value of a metric; `method` `None` = the selected method (and, for tracking metrics,
    /// the current episode when there is one).
    pub fn metric(&self, method: Option<&str>, metric: Metric) -> std::result::Result<f64, String> {
        let i = match method {
            Some(name) => self.method_index(Method::parse(name)?).map_err(|e| e.to_string())?,
            None => self.selected,
        };
        let mname = self.learners[i].method.name();
        let k = self.learned;
        let b = &self.results[i].b;
        let undefined = |what: &str| format!("{mname}.{} is undefined {what}", metric.name());
        Ok(match metric {
            Metric::B if k == 0 => return Err(undefined("before any task is learned")),
            Metric::B => b.average_mse(k - 1),
            Metric::Bwt | Metric::Forgetting if k < 2 => {
                return Err(undefined("before two tasks are learned"));
            }
            Metric::Bwt => b.backward_transfer(k - 1).expect("k >= 1"),
            Metric::Forgetting => b.forgetting(k - 1).expect("k >= 1"),
            Metric::Tasks => self.stream.tasks.len() as f64,
            Metric::Runs => self.stream.runs.len() as f64,
            Metric::Learned => k as f64,
            Metric::MemorySize => self.learners[i].memory.as_ref().map_or(0, |m| m.len()) as f64,
            Metric::Steps => self.episode_steps() as f64,
            Metric::MaxAbsEy | Metric::MeanAbsEy | Metric::RmsEy => {
                let m = self.tracking_metrics(method)?;
                match metric {
                    Metric::MaxAbsEy => m.max_abs_ey,
                    Metric::MeanAbsEy => m.mean_abs_ey,
                    _ => m.rms_ey,
                }
            }
        })
    }

    /// The closed-loop run `completed` and the tracking metrics refer to.
    fn tracking_metrics(&self, method: Option<&str>) -> std::result::Result<EpisodeMetrics, String> {
        if method.is_none()
            && let Some(e) = &self.episode
        {
            return Ok(e.episode.metrics());
        }
        let i = match method {
            Some(name) => self.method_index(Method::parse(name)?).map_err(|e| e.to_string())?,
            None => self.selected,
        };
        self.last_test[i].clone().ok_or_else(|| {
            format!(
                "no episode and no closed-loop test of `{}` yet (start an `episode`, or `learn` / `evaluate`)",
                self.learners[i].method.name()
            )
        })
    }

    /// Check an assertion: `Ok((text, value))` when it holds.
    fn check(&self, a: &Assertion) -> Result<(String, Option<f64>)> {
        let text = a.to_string();
        match a {
            Assertion::Completed { negate, method } => {
                let m = self
                    .tracking_metrics(method.as_deref())
                    .map_err(|e| WorkbenchError::AssertFailed(format!("{text}: {e}")))?;
                if m.completed != *negate {
                    Ok((text, None))
                } else {
                    let why = m.failure.clone().unwrap_or_else(|| "completed".into());
                    Err(WorkbenchError::AssertFailed(format!(
                        "{text}: the run {}",
                        if *negate { "completed".into() } else { format!("did not complete ({why})") }
                    )))
                }
            }
            Assertion::Compare { method, metric, op, value } => {
                let v = self
                    .metric(method.as_deref(), *metric)
                    .map_err(|e| WorkbenchError::AssertFailed(format!("{text}: {e}")))?;
                if op.holds(v, *value) {
                    Ok((text, Some(v)))
                } else {
                    let name = assert::operand_name(method.as_deref(), *metric);
                    Err(WorkbenchError::AssertFailed(format!("{text}: {name} = {v:?}")))
                }
            }
            Assertion::Relate { method, metric, op, other_method, other } => {
                let fail = |e: String| WorkbenchError::AssertFailed(format!("{text}: {e}"));
                let v = self.metric(method.as_deref(), *metric).map_err(fail)?;
                let w = self.metric(other_method.as_deref(), *other).map_err(fail)?;
                if op.holds(v, w) {
                    Ok((text, Some(v)))
                } else {
                    Err(WorkbenchError::AssertFailed(format!(
                        "{text}: {} = {v:?}, {} = {w:?}",
                        assert::operand_name(method.as_deref(), *metric),
                        assert::operand_name(other_method.as_deref(), *other)
                    )))
                }
            }
        }
    }
}
