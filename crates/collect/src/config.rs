//! The task stream's settings (`[tasks]` of a scenario): what to drive, how it is excited and
//! relabelled, and how each task is split; their checks and the plan's size.

use lpt_base::settings::Checker;
use lpt_sim::episode::{check_profile, check_speed};
use lpt_sim::excitation::ExcitationConfig;
use lpt_sim::road::RoadConfig;
use serde::{Deserialize, Serialize};

/// Runs the task plan holds (paper: 54).
pub const MAX_PLANNED_RUNS: usize = 10_000;

/// Samples the plan makes at its reference speeds (paper: about 1.7 x 10^5): 48 bytes each in memory
/// and in a save, so a workbench of them stays within a save's decoding budget.
pub const MAX_PLANNED_SAMPLES: usize = 2_000_000;

/// How driving experience becomes tasks.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskStreamConfig {
    /// Hindsight preview distance along the driven path, m (paper: 2 m).
    pub lookahead: f64,
    /// Fraction of each task's samples held out for testing.
    pub test_fraction: f64,
    /// Number of contiguous test blocks the held-out fraction is split into.
    pub test_blocks: usize,
    /// Shuffle the task order with the seed (otherwise as listed).
    pub shuffle: bool,
    /// Largest random initial lateral offset of a run, m (repetitions differ by it).
    pub initial_offset: f64,
    /// Excitation of the experience beyond the initial lateral offset (optional; all off when
    /// absent, which is the paper's strict protocol).
    #[serde(default)]
    pub excitation: ExcitationConfig,
    /// What to drive: every (section, speed, profile, repetition) combination is one run.
    pub entries: Vec<TaskEntry>,
}

/// A group of runs of the task stream.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    pub section: String,
    /// Reference speeds, m/s.
    pub speeds: Vec<f64>,
    /// Speed profiles, see [`lpt_sim::episode::SpeedProfile`].
    pub profiles: Vec<String>,
    /// Runs per (speed, profile), each with its own seeded initial offset.
    pub repetitions: usize,
}

impl TaskStreamConfig {
    /// Range checks under `[tasks]`: every entry's section must be one of `road`'s, and the
    /// excitation's noise must be slower than the Nyquist frequency of `control_period`.
    pub fn check(&self, c: &mut Checker, road: &RoadConfig, control_period: f64) {
        let t = self;
        c.range(t.lookahead, 0.1, 50.0, "tasks.lookahead");
        c.range(t.test_fraction, 0.01, 0.9, "tasks.test_fraction");
        c.check((1..=100).contains(&t.test_blocks), "tasks.test_blocks", "must be in 1..=100");
        c.range(t.initial_offset, 0.0, 5.0, "tasks.initial_offset");
        t.excitation.check(c, control_period);
        for (i, en) in t.entries.iter().enumerate() {
            road.check_section(c, &en.section, &format!("tasks.entries[{i}].section"));
            c.check(!en.speeds.is_empty(), &format!("tasks.entries[{i}].speeds"), "needs at least one speed");
            for (j, sp) in en.speeds.iter().enumerate() {
                check_speed(c, *sp, &format!("tasks.entries[{i}].speeds[{j}]"));
            }
            c.check(
                !en.profiles.is_empty(),
                &format!("tasks.entries[{i}].profiles"),
                "needs at least one profile",
            );
            for (j, p) in en.profiles.iter().enumerate() {
                check_profile(c, p, &format!("tasks.entries[{i}].profiles[{j}]"));
            }
            c.check(
                (1..=1000).contains(&en.repetitions),
                &format!("tasks.entries[{i}].repetitions"),
                "must be in 1..=1000",
            );
        }
    }

    /// The bounds on the plan's size ([`MAX_PLANNED_RUNS`], [`MAX_PLANNED_SAMPLES`]) on a road
    /// with these sections, driven at this control period.
    pub fn check_size(&self, c: &mut Checker, road: &RoadConfig, control_period: f64) {
        let runs = self.planned_runs();
        c.check(
            runs <= MAX_PLANNED_RUNS,
            "tasks.entries",
            &format!("{runs} planned runs, at most {MAX_PLANNED_RUNS}"),
        );
        let samples = self.planned_samples(road, control_period);
        c.check(
            samples <= MAX_PLANNED_SAMPLES as f64,
            "tasks.entries",
            &format!(
                "about {samples:.0} samples planned (each run's section length / (speed x control period)), \
                 at most {MAX_PLANNED_SAMPLES}"
            ),
        );
    }

    /// Runs the task plan holds: `sum speeds x profiles x repetitions` over the entries.
    pub fn planned_runs(&self) -> usize {
        self.entries.iter().fold(0usize, |acc, e| {
            acc.saturating_add(e.speeds.len().saturating_mul(e.profiles.len()).saturating_mul(e.repetitions))
        })
    }

    /// Samples the task plan makes at its reference speeds on `road`: `sum length / (speed x
    /// control period)` over the planned runs (an estimate: a run records one sample per
    /// control step).
    pub fn planned_samples(&self, road: &RoadConfig, control_period: f64) -> f64 {
        self.entries
            .iter()
            .map(|e| {
                let length = road.section(&e.section).map_or(0.0, |s| s.end - s.start);
                let per_profile: f64 = e.speeds.iter().map(|v| length / (v * control_period)).sum();
                per_profile * (e.profiles.len() * e.repetitions) as f64
            })
            .sum()
    }
}
