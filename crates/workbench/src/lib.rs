//! The workbench: the whole experiment as a state machine over a [`World`].
//!
//! State: the planned runs and how many are collected, the kept tasks, one [`Learner`] per
//! method of the scenario's `learner.methods` (all trained on the same stream) with its
//! [`MethodResult`], how many tasks are learned, the current episode (spec, controller,
//! [`Episode`](lpt_sim::episode::Episode)), the selected method and controller, and an event log.
//!
//! A [`Command`] is the only way to change it. [`Workbench::apply`] validates a command and
//! either does it at once (selections, asserts, save, load, starting an episode) or starts a
//! job (collecting runs, learning tasks, evaluating, driving the episode) that
//! [`Workbench::advance`] moves forward in bounded slices, so a UI frame is never held up;
//! [`Workbench::run_until_idle`] finishes it for headless use. A budget unit is one training
//! minibatch step, one control step of an episode, or the test error of one task. Results do
//! not depend on how the work was sliced.
//!
//! `collect` drives its runs in the background on the worker pool (rayon, as `lpt collect`)
//! and commits them to the stream strictly in plan order, so the stream and the events are
//! those of serial collection bit for bit, whatever the timing and the thread count; `stop`
//! keeps the runs finished in plan order and cancels the rest (details in `jobs`).
//!
//! While a job runs only `method`, `controller` and `stop` are accepted; anything else is
//! refused as [`WorkbenchError::Busy`].
//!
//! `learn N` learns the next N tasks with every method; after each task every method is
//! evaluated exactly as `lpt experiment` does ([`lpt_study::experiment::record`]): the b row
//! (test MSE on every collected task) and the closed-loop test episode of the scenario with its
//! coverage.
//!
//! # Faults
//!
//! A method whose training loss diverges on a task (NaN, infinite, or beyond
//! `learner.divergence_factor` times its reference; [`lpt_learn::learner`], "Divergence")
//! keeps its last good weights and stops learning that task; the workbench reports
//! [`Event::LearningDiverged`] and goes on (the task counts as learned and is evaluated). A
//! script that must stop on it says so with `assert diverged == 0` (per method:
//! `assert METHOD.diverged == 0`), which fails with the count. A closed-loop test whose policy
//! outputs NaN, or whose plant state becomes non-finite, is a failed test with its reason
//! (`non-finite steering command`, `non-finite state`), never an error of the job. NaN metrics
//! (e.g. the test MSE of a task with NaN samples) are saved and loaded bit for bit.
//!
//! # Layout
//!
//! This file holds the state ([`Workbench`]), its construction, [`Workbench::apply`] and the
//! `advance` loop. The rest is split by concept, each an `impl Workbench` block next to its
//! types: `jobs` (the job types and how each is stepped; `collect_pool` the background workers
//! of a collect job), `current_episode` (the hand-driven
//! episode and choosing its controller), `overlay` (baseline runs for display), `queries`
//! (read-only getters for a UI), `checks` (metric values and `assert`), `snapshot` (snapshot,
//! save and load, over the file format in [`save`]). The command language is in [`command`]
//! and [`assert`](mod@assert), the event log in [`event`], CSV export in [`export`], running a
//! script headless in [`script`].

pub mod assert;
mod autopsy;
mod checks;
mod collect_pool;
pub mod command;
mod current_episode;
pub mod event;
pub mod export;
mod jobs;
mod overlay;
mod plant;
mod queries;
pub mod save;
pub mod script;
mod snapshot;

pub use assert::{Assertion, Metric, Op};
pub use command::{Command, Count, ScriptError, parse_script};
pub use event::{Event, MethodEvaluation};
pub use overlay::Overlay;
pub use queries::{Activity, RunStatus, TaskStatus};
pub use save::{EpisodeSnapshot, Snapshot};
pub use script::{Script, ScriptFailure};

use current_episode::CurrentEpisode;
use jobs::Job;
use lpt_collect::tasks::{RunSpec, TaskStream, plan};
use lpt_learn::dataset::FeatureScaling;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::{EpisodeMetrics, EpisodeSpec};
use lpt_study::coverage::CoverageIndex;
use lpt_study::experiment::MethodResult;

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
    /// `collect` drives its runs on the worker pool (else one at a time in the slices).
    parallel_collect: bool,
    /// The training states of the tasks learned (derived, not saved: rebuilt on load).
    coverage: CoverageIndex,
    /// The autopsy of the current episode, once `autopsy` has run (not saved).
    autopsy: Option<(String, lpt_study::autopsy::Autopsy)>,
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
            parallel_collect: true,
            coverage: CoverageIndex::new(FeatureScaling::from_config(&world.scenario.learner)),
            autopsy: None,
            world,
        })
    }

    /// A fresh workbench on a scenario.
    pub fn from_scenario(scenario: Scenario) -> std::result::Result<Self, String> {
        Self::new(World::new(scenario)?)
    }

    // ----------------------------------------------------------------------------------------
    // Commands

    /// Is `cmd` accepted while a job runs (`method`, `controller`, `stop`)? Anything else is
    /// refused as [`WorkbenchError::Busy`] until the job ends.
    pub fn accepts_while_busy(cmd: &Command) -> bool {
        matches!(cmd, Command::Method(_) | Command::Controller(_) | Command::Stop)
    }

    /// Validate a command and do it, or start its job (see the module docs).
    pub fn apply(&mut self, cmd: Command) -> Result<()> {
        if self.job.is_some() && !Self::accepts_while_busy(&cmd) {
            return Err(WorkbenchError::Busy(self.activity().map(|a| a.label).unwrap_or_default()));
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
            Command::Car { car, friction } => self.switch_plant(&car, friction),
            Command::Save(name) => self.save(&name),
            Command::Export { method, path } => self.export_policy(&method, &path),
            Command::Autopsy => {
                self.job = Some(Job::Autopsy(self.start_autopsy()?));
                Ok(())
            }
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

    /// Whether `collect` drives its runs on the worker pool (the default) or one at a time in
    /// the `advance` slices; the stream and the events are the same either way. Takes effect at
    /// the next `collect`.
    pub fn set_parallel_collect(&mut self, on: bool) {
        self.parallel_collect = on;
    }

    /// See [`set_parallel_collect`](Self::set_parallel_collect).
    pub fn parallel_collect(&self) -> bool {
        self.parallel_collect
    }

    /// Advance running work by up to `budget` units (at least one unit of progress is made when
    /// work is running). Also drives display overlays with budget left over. Returns `true`
    /// when no job is running. A collect job on the pool waits here for the runs it commits
    /// (a run counts its control steps), so what a call does never depends on timing.
    pub fn advance(&mut self, budget: usize) -> bool {
        self.advance_within(budget, None)
    }

    /// `advance`, with waiting for background work bounded by `deadline`.
    fn advance_within(&mut self, budget: usize, deadline: Option<std::time::Instant>) -> bool {
        let mut left = budget.max(1);
        while left > 0 {
            let Some(job) = self.job.take() else { break };
            let (job, used) = self.step_job(job, left, deadline);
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
    /// only decides where the work pauses, never what it computes. While the pool collects,
    /// this sleeps on its results (committing each as it arrives in plan order) rather than
    /// spinning, leaving the cores to the workers. Returns `true` when idle.
    pub fn advance_for(&mut self, max: std::time::Duration) -> bool {
        let deadline = std::time::Instant::now() + max;
        loop {
            let idle = self.advance_within(16, Some(deadline));
            if idle || std::time::Instant::now() >= deadline {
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
}
