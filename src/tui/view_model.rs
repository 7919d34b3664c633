//! What the TUI shows: plain domain data, borrowed where it is large (road, traces, memory)
//! and owned where it is a small summary. The application glue fills a [`ViewModel`] from the
//! workbench for every frame; the render functions never see the workbench itself.

use lpt_collect::tasks::{RunRecord, Task, TaskStream};
use lpt_learn::memory::EpisodicMemory;
use lpt_learn::memory::diagnostics::MemoryDiagnostics;
use lpt_sim::episode::TraceRow;
use lpt_sim::road::Road;
use lpt_study::experiment::MethodResult;

/// Pose of the vehicle (and its arc length along the road).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    /// Heading, rad.
    pub psi: f64,
    /// Arc length of the nearest road point, m.
    pub s: f64,
}

impl Pose {
    /// The pose of a trace row.
    pub fn of_row(r: &TraceRow) -> Pose {
        Pose { x: r.x, y: r.y, psi: r.psi, s: r.s }
    }
}

/// Another controller's trace of the same episode (drawn over the active one).
#[derive(Clone, Copy, Debug)]
pub struct Overlay<'a> {
    /// Controller name (`pp`, `mpc`).
    pub name: &'a str,
    pub trace: &'a [TraceRow],
}

/// Where a run of the stream stands.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskStatus {
    /// Planned, not driven yet.
    Planned,
    /// Driven and dropped, with the reason.
    Dropped(String),
    /// Kept as a task, not learned yet by the selected method.
    Kept,
    /// Learned by the selected method.
    Learned,
}

impl TaskStatus {
    /// One word for the tasks table.
    pub fn word(&self) -> &'static str {
        match self {
            TaskStatus::Planned => "planned",
            TaskStatus::Dropped(_) => "dropped",
            TaskStatus::Kept => "kept",
            TaskStatus::Learned => "learned",
        }
    }
}

/// One run of the stream as the Tasks pane lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskRow {
    /// Run id (position in the stream).
    pub run: usize,
    /// Task index among kept runs.
    pub task: Option<usize>,
    /// `S2@6 sine:1:60`.
    pub label: String,
    pub status: TaskStatus,
    /// Training / test samples (0 until collected).
    pub train: usize,
    pub test: usize,
    /// Its phase of a phased stream: index and car (`[vehicle]`, a preset, the fields changed).
    pub phase: Option<(usize, String)>,
}

impl TaskRow {
    /// A planned, not yet driven run.
    pub fn planned(run: usize, label: String) -> TaskRow {
        TaskRow { run, task: None, label, status: TaskStatus::Planned, train: 0, test: 0, phase: None }
    }

    /// The phase of a run as a row shows it.
    pub fn phase_of(spec: &lpt_collect::tasks::RunSpec) -> Option<(usize, String)> {
        spec.phase.as_ref().map(|p| (p.index, p.car.clone()))
    }

    /// A driven run; `learned` is the number of tasks the selected method has learned.
    pub fn of_record(rec: &RunRecord, tasks: &[Task], learned: usize) -> TaskRow {
        let label = rec.spec.label();
        let task = rec.task.and_then(|i| tasks.get(i));
        let status = match (rec.kept, rec.task) {
            (false, _) => TaskStatus::Dropped(rec.reason.clone().unwrap_or_default()),
            (true, Some(i)) if i < learned => TaskStatus::Learned,
            (true, _) => TaskStatus::Kept,
        };
        TaskRow {
            run: rec.spec.id,
            task: rec.task,
            label,
            status,
            train: task.map_or(0, |t| t.train.len()),
            test: task.map_or(0, |t| t.test.len()),
            phase: TaskRow::phase_of(&rec.spec),
        }
    }

    /// Every run of a collected stream.
    pub fn of_stream(stream: &TaskStream, learned: usize) -> Vec<TaskRow> {
        stream.runs.iter().map(|r| TaskRow::of_record(r, &stream.tasks, learned)).collect()
    }
}

/// One method's learning curve: `B_k` after each learned task and the closed-loop test.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MethodSeries {
    /// Method name (`agem-me`).
    pub name: String,
    /// `B_k` (average test MSE over tasks 0..=k, rad^2), one per learned task.
    pub b: Vec<f64>,
    /// Closed-loop max |e_y| (m) of the evaluation episode after each learned task.
    pub max_abs_ey: Vec<f64>,
    /// Whether that closed-loop episode completed.
    pub completed: Vec<bool>,
}

impl MethodSeries {
    /// The series of a method's results.
    pub fn of_result(r: &MethodResult) -> MethodSeries {
        MethodSeries {
            name: r.method.name().to_string(),
            b: (0..r.b.len()).map(|k| r.b.average_mse(k)).collect(),
            max_abs_ey: r.closed_loop.iter().map(|c| c.metrics.max_abs_ey).collect(),
            completed: r.closed_loop.iter().map(|c| c.metrics.completed).collect(),
        }
    }
}

/// One further test's drive, as the Tasks pane lists it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FurtherTest {
    pub name: String,
    /// The 1-based task after which it was driven.
    pub after_task: usize,
    pub completed: bool,
    pub max_abs_ey: f64,
    pub failure: Option<String>,
}

impl FurtherTest {
    /// The further tests of `r` after its last learned task (`names` in the scenario's order).
    pub fn last_of(r: &MethodResult, names: &[String]) -> Vec<FurtherTest> {
        let Some(last) = r.tests.last() else { return Vec::new() };
        names
            .iter()
            .zip(last)
            .map(|(name, c)| FurtherTest {
                name: name.clone(),
                after_task: c.task + 1,
                completed: c.metrics.completed,
                max_abs_ey: c.metrics.max_abs_ey,
                failure: c.metrics.failure.clone(),
            })
            .collect()
    }
}

/// The current episode's visited states as a policy sees them, for the Memory scatter.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeStates {
    /// Per control step: `[x_ref, y_ref, vx, vy, r]` (physical units, as the memory holds
    /// them) and the steering command (rad).
    pub points: Vec<([f64; 5], f64)>,
    /// Coverage p95 ([`lpt_study::coverage`]) when a learned policy drives the episode.
    pub coverage: Option<f64>,
    /// A learned policy drives the episode (else a baseline).
    pub policy: bool,
    /// The episode's controller.
    pub controller: String,
}

/// A job in progress (collecting, learning, evaluating).
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// `learning task 4 (agem-me)`.
    pub label: String,
    /// Done fraction in [0, 1], if known.
    pub progress: Option<f64>,
    /// Wall-clock time since the job started, and the estimate of what is left (from the
    /// progress so far), whole seconds.
    pub elapsed_s: Option<u64>,
    pub remaining_s: Option<u64>,
}

impl Job {
    /// A job without timing (tests, the demo).
    pub fn new(label: impl Into<String>, progress: Option<f64>) -> Job {
        Job { label: label.into(), progress, elapsed_s: None, remaining_s: None }
    }
}

/// The first row of the Tasks table that keeps the current run (the next task to learn, else
/// the first planned run) in the middle of `visible` rows.
pub fn follow_first(runs: &[TaskRow], visible: usize) -> usize {
    let current = runs
        .iter()
        .position(|r| r.status == TaskStatus::Kept)
        .or_else(|| runs.iter().position(|r| r.status == TaskStatus::Planned))
        .unwrap_or(runs.len().saturating_sub(1));
    current.saturating_sub(visible / 2).min(runs.len().saturating_sub(visible))
}

/// Everything one frame shows. `Default` is a fresh, empty workbench.
#[derive(Clone, Debug, Default)]
pub struct ViewModel<'a> {
    // --- status ---
    pub scenario: String,
    /// Selected method.
    pub method: String,
    /// Active controller of the current episode.
    pub controller: String,
    /// The controller the next episode will use (`c` cycles it); empty: the same as
    /// [`controller`](Self::controller).
    pub selected_controller: String,
    /// Where the current episode drives, `S1@10` (none without an episode).
    pub episode_where: Option<String>,
    /// The plant and the MPC when they are not the scenario's car and the true model:
    /// `car mass=2600.0, friction 0.75 | MPC nominal` (the next run collected, else the last).
    pub plant: Option<String>,
    /// Tasks the selected method has learned ("task k of N": k = learned).
    pub tasks_learned: usize,
    /// Tasks in the stream (N).
    pub tasks_total: usize,
    /// Simulated time of the current episode, s.
    pub sim_time: f64,
    /// The episode is playing (ticking on its own).
    pub playing: bool,
    /// What is running.
    pub job: Option<Job>,
    /// Last message (result of the last command, or an error).
    pub message: String,
    // --- road and episode ---
    pub road: Option<&'a Road>,
    /// Arc-length range of the current episode's section (chart x range), m.
    pub section_range: Option<[f64; 2]>,
    /// Trace of the current episode (active controller).
    pub trace: &'a [TraceRow],
    /// Baseline traces of the same episode (PP, MPC) when present.
    pub overlays: Vec<Overlay<'a>>,
    /// The vehicle now (defaults to the last trace row).
    pub vehicle: Option<Pose>,
    /// The preview point now (defaults to the last trace row's).
    pub preview: Option<(f64, f64)>,
    // --- learning ---
    /// The stream, one row per run.
    pub runs: Vec<TaskRow>,
    /// Learning curves, one per method.
    pub methods: Vec<MethodSeries>,
    /// The selected method's further tests (`[[evaluation.tests]]`) after its last learned
    /// task: name, completed, max |e_y| (m), failure; empty without any.
    pub further_tests: Vec<FurtherTest>,
    /// Episodic memory of the selected method (none for methods without memory).
    pub memory: Option<&'a EpisodicMemory>,
    /// What that memory holds against its data after the last test (none before one).
    pub memory_diagnostics: Option<&'a MemoryDiagnostics>,
    /// The current episode's states, overlaid on the memory scatter (empty without one).
    pub episode_states: EpisodeStates,
    /// Every method's numbers after its last learned task (the Results overlay).
    pub results: Vec<super::results::ResultRow>,
    /// The autopsy of the current episode (`a`) and the method whose policy drove it.
    pub autopsy: Option<(&'a str, &'a lpt_study::autopsy::Autopsy)>,
}

impl ViewModel<'_> {
    /// The vehicle pose: explicit, else the last trace row.
    pub fn vehicle_pose(&self) -> Option<Pose> {
        self.vehicle.or_else(|| self.trace.last().map(Pose::of_row))
    }

    /// The preview point: explicit, else the last trace row's.
    pub fn preview_point(&self) -> Option<(f64, f64)> {
        self.preview.or_else(|| self.trace.last().map(|r| (r.preview_x, r.preview_y)))
    }

    /// Index of the selected method in [`methods`](Self::methods).
    pub fn selected_method(&self) -> Option<usize> {
        self.methods.iter().position(|m| m.name == self.method)
    }
}
