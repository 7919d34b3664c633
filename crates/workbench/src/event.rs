//! What the workbench reports: one [`Event`] per finished piece of work, printed as one text
//! line (`Display`) or one JSON object (`serde`, tagged by `"event"`) by headless runs, and
//! shown in the TUI's log. No event carries a wall-clock figure, so logs of identical runs are
//! identical.

use lpt_sim::episode::EpisodeMetrics;
use serde::{Deserialize, Serialize};
use std::fmt;

/// One method's numbers at an evaluation point (after a learned task, or on `evaluate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodEvaluation {
    pub method: String,
    /// Tasks learned when evaluated.
    pub learned: usize,
    /// Average test MSE `B` over the learned tasks (rad^2); `None` before any task is learned.
    #[serde(rename = "B")]
    pub b: Option<f64>,
    /// Backward transfer (positive = forgetting); `None` before two tasks are learned.
    pub bwt: Option<f64>,
    /// Forgetting (>= 0); `None` before two tasks are learned.
    pub forgetting: Option<f64>,
    /// Closed-loop test on the scenario's evaluation episode.
    pub completed: bool,
    pub failure: Option<String>,
    pub max_abs_ey: f64,
    pub mean_abs_ey: f64,
    pub rms_ey: f64,
    /// Entries in the episodic memory (0 without one).
    pub memory_size: usize,
}

impl MethodEvaluation {
    pub fn new(
        method: &str,
        learned: usize,
        b: Option<f64>,
        bwt: Option<f64>,
        forgetting: Option<f64>,
        test: &EpisodeMetrics,
        memory_size: usize,
    ) -> Self {
        MethodEvaluation {
            method: method.to_string(),
            learned,
            b,
            bwt,
            forgetting,
            completed: test.completed,
            failure: test.failure.clone(),
            max_abs_ey: test.max_abs_ey,
            mean_abs_ey: test.mean_abs_ey,
            rms_ey: test.rms_ey,
            memory_size,
        }
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.4e}"))
}

impl fmt::Display for MethodEvaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} B={} bwt={} forgetting={} closed-loop={} max_abs_ey={:.4} mean_abs_ey={:.4} rms_ey={:.4} memory={}",
            self.method,
            opt(self.b),
            opt(self.bwt),
            opt(self.forgetting),
            match &self.failure {
                None => "completed".to_string(),
                Some(f) => format!("failed({f})"),
            },
            self.max_abs_ey,
            self.mean_abs_ey,
            self.rms_ey,
            self.memory_size
        )
    }
}

/// Something the workbench did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum Event {
    /// A planned run was driven with MPC.
    Collected {
        /// Run id (position in the stream).
        run: usize,
        /// Runs planned in all.
        planned: usize,
        label: String,
        kept: bool,
        /// Task index when kept.
        task: Option<usize>,
        /// Training + test samples of the kept task.
        samples: usize,
        reason: Option<String>,
    },
    /// Every method learned a task and was evaluated.
    Learned {
        task: usize,
        tasks: usize,
        label: String,
        methods: Vec<MethodEvaluation>,
    },
    /// A method's learning of a task diverged (see [`lpt_learn::learner`], "Divergence"):
    /// the diverging step was not applied, the method keeps its last good weights and goes on
    /// with the next task (the task counts as learned and is evaluated as usual).
    LearningDiverged {
        method: String,
        /// The task (0-based).
        task: usize,
        /// The step within the task that diverged (0-based).
        step: usize,
        /// Its minibatch loss, scaled units (NaN and infinities are `null` in JSON).
        loss: f64,
        /// `non-finite loss`, `loss above BOUND` or `non-finite gradient`.
        cause: String,
    },
    /// After a learned task, a method's episodic memory holds an `|a|` distribution that
    /// departs from its data's ([`lpt_learn::memory::diagnostics`]: KS statistic above
    /// `DEPARTS_KS`). Reported the first time per method.
    MemoryDeparts {
        method: String,
        /// The task (0-based).
        task: usize,
        /// The one-sided KS statistic of `|a|` (memory holding smaller steering than the data).
        ks: f64,
        /// The two-sided KS statistic of `|a|` (`learner.memory_warning = "either"` warns on it).
        #[serde(default)]
        ks_two_sided: f64,
        /// Median `|a|` in memory and in the data, rad.
        memory_median: f64,
        data_median: f64,
    },
    /// `evaluate`.
    Evaluate {
        learned: usize,
        tasks: usize,
        methods: Vec<MethodEvaluation>,
    },
    MethodSelected {
        method: String,
    },
    ControllerSelected {
        controller: String,
    },
    EpisodeStarted {
        section: String,
        speed: f64,
        controller: String,
    },
    /// A `tick` finished (the episode may have ended during it).
    Ticked {
        steps: usize,
        total_steps: usize,
        t: f64,
        s: f64,
        e_y: f64,
    },
    /// The current episode ended (completed or failed).
    EpisodeEnded {
        controller: String,
        metrics: EpisodeMetrics,
    },
    /// `stop` interrupted work.
    Stopped {
        what: String,
    },
    Saved {
        path: String,
        bytes: u64,
    },
    Loaded {
        path: String,
        tasks: usize,
        learned: usize,
    },
    AssertPassed {
        expr: String,
        value: Option<f64>,
    },
    /// The autopsy of the episode just driven ([`lpt_study::autopsy`]).
    Autopsy {
        method: String,
        /// The policy after this task (1-based) drove.
        task: usize,
        verdict: String,
        because: String,
        /// Arc length and time of the critical step.
        s: f64,
        t: f64,
    },
    /// A command that had nothing to do.
    Note {
        message: String,
    },
    /// Work that failed after it started.
    Failed {
        message: String,
    },
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::Collected { run, planned, label, kept, task, samples, reason } => {
                write!(f, "collect run {}/{planned} {label}: ", run + 1)?;
                match (kept, task) {
                    (true, Some(t)) => write!(f, "task {} ({samples} samples)", t + 1),
                    _ => write!(f, "dropped ({})", reason.as_deref().unwrap_or("?")),
                }
            }
            Event::Learned { task, tasks, label, methods } => {
                write!(f, "learn task {}/{tasks} {label}:", task + 1)?;
                for (i, m) in methods.iter().enumerate() {
                    write!(f, "{} {m}", if i == 0 { "" } else { ";" })?;
                }
                Ok(())
            }
            Event::LearningDiverged { method, task, step, loss, cause } => write!(
                f,
                "learn task {} {method}: diverged at step {step} ({cause}, loss {loss:e}); \
                 kept the last good weights, going on",
                task + 1
            ),
            Event::MemoryDeparts { method, task, ks, ks_two_sided, memory_median, data_median } => write!(
                f,
                "warning: learn task {} {method}: the memory's |a| departs from the data's \
                 (one-sided KS D = {ks:.2}, two-sided {ks_two_sided:.2}; median |a| {memory_median:.4} rad in memory, {data_median:.4} rad in the data)",
                task + 1
            ),
            Event::Evaluate { learned, tasks, methods } => {
                write!(f, "evaluate learned={learned}/{tasks}:")?;
                for (i, m) in methods.iter().enumerate() {
                    write!(f, "{} {m}", if i == 0 { "" } else { ";" })?;
                }
                Ok(())
            }
            Event::MethodSelected { method } => write!(f, "method {method}"),
            Event::ControllerSelected { controller } => write!(f, "controller {controller}"),
            Event::EpisodeStarted { section, speed, controller } => {
                write!(f, "episode {section} at {speed} m/s with {controller}")
            }
            Event::Ticked { steps, total_steps, t, s, e_y } => {
                write!(f, "tick {steps}: step {total_steps} t={t:.2} s s={s:.2} m e_y={e_y:.4} m")
            }
            Event::EpisodeEnded { controller, metrics: m } => {
                match &m.failure {
                    None => write!(f, "episode completed with {controller}")?,
                    Some(r) => write!(f, "episode failed with {controller} ({r})")?,
                }
                write!(
                    f,
                    ": steps={} distance={:.1} m max_abs_ey={:.4} mean_abs_ey={:.4} rms_ey={:.4}",
                    m.steps, m.distance, m.max_abs_ey, m.mean_abs_ey, m.rms_ey
                )
            }
            Event::Stopped { what } => write!(f, "stopped {what}"),
            Event::Saved { path, bytes } => write!(f, "saved {path} ({bytes} bytes)"),
            Event::Loaded { path, tasks, learned } => {
                write!(f, "loaded {path} ({tasks} tasks, {learned} learned)")
            }
            Event::AssertPassed { expr, value } => match value {
                Some(v) => write!(f, "assert {expr}: ok ({v:?})"),
                None => write!(f, "assert {expr}: ok"),
            },
            Event::Autopsy { method, task, verdict, because, s, t } => write!(
                f,
                "autopsy {method} after task {task}: {verdict} (critical step at t={t:.2} s s={s:.1} m): {because}"
            ),
            Event::Note { message } => write!(f, "{message}"),
            Event::Failed { message } => write!(f, "failed: {message}"),
        }
    }
}
