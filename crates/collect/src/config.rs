//! The task stream's settings (`[tasks]` of a scenario): what to drive, how it is excited and
//! relabelled, and how each task is split; their checks and the plan's size.

use lpt_base::settings::Checker;
use lpt_sim::episode::{check_profile, check_speed};
use lpt_sim::excitation::ExcitationConfig;
use lpt_sim::road::RoadConfig;
use lpt_sim::road::check_friction;
use lpt_sim::vehicle::VehicleConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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
    /// The stream's phases (`[[tasks.phases]]`), in order: each drives its runs with its own
    /// car and road friction. Absent: one phase, the scenario's car on its road, as before
    /// phases existed (its plan, files and hashes unchanged).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseConfig>,
}

/// Most phases a stream may have.
pub const MAX_PHASES: usize = 32;

/// One phase of the task stream: a car and a road friction for a stretch of tasks.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PhaseConfig {
    /// Its name in `tasks.json`, results and the Tasks pane (unique among the phases).
    pub name: String,
    /// The car of this phase. In a scenario file: a preset (`vehicle = "name"` or a table
    /// with `preset`), or a table of overrides of `[vehicle]`; absent: the scenario's car.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleConfig>,
    /// The road's relative friction during this phase (absent: the road's own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Per section, the relative friction during this phase (`{ S2 = 0.7 }`), over `friction`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub section_friction: BTreeMap<String, f64>,
    /// The phase's runs (absent: `tasks.entries`, the stream repeated on this phase's car).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entries: Option<Vec<TaskEntry>>,
    /// Where its runs go: after the earlier phases' (`after`, a switch), or mixed among the
    /// runs of the phase before it (`interleave`, two cars in turn).
    #[serde(default, skip_serializing_if = "PhaseSchedule::is_after")]
    pub schedule: PhaseSchedule,
    /// The closed-loop test this phase's adaptation is judged on (a `[[evaluation.tests]]`
    /// name; absent: the evaluation test): recovery after the switch into it, its completion
    /// over the phase (`adaptation` in `summary.json`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test: Option<String>,
    /// A phase that takes over: from this 0-based run of the plan on, the runs the earlier
    /// phases (or the stream without phases) planned are driven on this phase's car and road;
    /// it plans no runs of its own. What the workbench's `car` command adds: the plant changes
    /// for the runs not collected yet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_run: Option<usize>,
}

/// Where a phase's runs go in the stream.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PhaseSchedule {
    /// After every run of the earlier phases.
    #[default]
    After,
    /// Mixed among the runs of the phase (or the interleaved group) before it: shuffled
    /// together with the seed when `tasks.shuffle` is set, else alternating.
    Interleave,
}

impl PhaseSchedule {
    fn is_after(&self) -> bool {
        *self == PhaseSchedule::After
    }
}

impl PhaseConfig {
    /// Whether it takes over runs planned before it (`from_run`) instead of planning its own.
    pub fn takes_over(&self) -> bool {
        self.from_run.is_some()
    }

    /// The runs of this phase: its own entries or the stream's.
    pub fn entries<'a>(&'a self, stream: &'a TaskStreamConfig) -> &'a [TaskEntry] {
        self.entries.as_deref().unwrap_or(&stream.entries)
    }

    /// The road of this phase: `road` with the phase's friction (whole road, then sections).
    pub fn road(&self, road: &RoadConfig) -> RoadConfig {
        let mut road = road.clone();
        if let Some(f) = self.friction {
            road.friction = Some(f);
            for s in &mut road.sections {
                s.friction = None;
            }
        }
        for s in &mut road.sections {
            if let Some(f) = self.section_friction.get(&s.name) {
                s.friction = Some(*f);
            }
        }
        road
    }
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
        check_entries(c, &t.entries, road, "tasks.entries");
        c.check(t.phases.len() <= MAX_PHASES, "tasks.phases", &format!("at most {MAX_PHASES} phases"));
        for (i, ph) in t.phases.iter().enumerate() {
            let field = format!("tasks.phases[{i}]");
            c.check(!ph.name.is_empty(), &format!("{field}.name"), "must not be empty");
            if t.phases.iter().take(i).any(|o| o.name == ph.name) {
                c.fail(&format!("{field}.name"), &format!("duplicate phase name `{}`", ph.name));
            }
            if let Some(v) = &ph.vehicle {
                v.check(c, &format!("{field}.vehicle"));
            }
            if let Some(f) = ph.friction {
                check_friction(c, f, &format!("{field}.friction"));
            }
            for (name, f) in &ph.section_friction {
                let at = format!("{field}.section_friction.{name}");
                road.check_section(c, name, &at);
                check_friction(c, *f, &at);
            }
            if let Some(entries) = &ph.entries {
                check_entries(c, entries, road, &format!("{field}.entries"));
            }
            c.check(
                i > 0 || ph.schedule == PhaseSchedule::After,
                &format!("{field}.schedule"),
                "the first phase has nothing to interleave with",
            );
            if let Some(from) = ph.from_run {
                let later = t.phases.iter().skip(i + 1).any(|o| !o.takes_over());
                c.check(
                    !later,
                    &format!("{field}.from_run"),
                    "a phase that takes over comes after every phase that plans runs",
                );
                c.check(
                    ph.entries.is_none(),
                    &format!("{field}.entries"),
                    "a phase that takes over (from_run) plans no runs",
                );
                c.check(
                    ph.schedule == PhaseSchedule::After,
                    &format!("{field}.schedule"),
                    "a phase that takes over (from_run) is not interleaved",
                );
                let runs = self.planned_runs();
                c.check(
                    from < runs,
                    &format!("{field}.from_run"),
                    &format!("run {from}: the stream plans {runs} runs (0-based)"),
                );
            }
        }
    }

    /// The runs each planning phase adds: its `phases` that plan runs (not those that take
    /// over), or the one implicit phase when there is none.
    pub fn phase_entries(&self) -> Vec<&[TaskEntry]> {
        let planning: Vec<&[TaskEntry]> =
            self.phases.iter().filter(|p| !p.takes_over()).map(|p| p.entries(self)).collect();
        if planning.is_empty() { vec![&self.entries] } else { planning }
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

    /// Runs the task plan holds: `sum speeds x profiles x repetitions` over the entries of
    /// every phase.
    pub fn planned_runs(&self) -> usize {
        self.phase_entries().iter().flat_map(|entries| entries.iter()).fold(0usize, |acc, e| {
            acc.saturating_add(e.speeds.len().saturating_mul(e.profiles.len()).saturating_mul(e.repetitions))
        })
    }

    /// Samples the task plan makes at its reference speeds on `road`: `sum length / (speed x
    /// control period)` over the planned runs (an estimate: a run records one sample per
    /// control step).
    pub fn planned_samples(&self, road: &RoadConfig, control_period: f64) -> f64 {
        self.phase_entries()
            .iter()
            .flat_map(|entries| entries.iter())
            .map(|e| {
                let length = road.section(&e.section).map_or(0.0, |s| s.end - s.start);
                let per_profile: f64 = e.speeds.iter().map(|v| length / (v * control_period)).sum();
                per_profile * (e.profiles.len() * e.repetitions) as f64
            })
            .sum()
    }
}

/// Checks of a list of task entries at `path` (`tasks.entries`, a phase's `entries`): each
/// names a section of `road`, at least one speed and profile, each valid, and 1-1000
/// repetitions.
fn check_entries(c: &mut Checker, entries: &[TaskEntry], road: &RoadConfig, path: &str) {
    for (i, en) in entries.iter().enumerate() {
        road.check_section(c, &en.section, &format!("{path}[{i}].section"));
        c.check(!en.speeds.is_empty(), &format!("{path}[{i}].speeds"), "needs at least one speed");
        for (j, sp) in en.speeds.iter().enumerate() {
            check_speed(c, *sp, &format!("{path}[{i}].speeds[{j}]"));
        }
        c.check(!en.profiles.is_empty(), &format!("{path}[{i}].profiles"), "needs at least one profile");
        for (j, p) in en.profiles.iter().enumerate() {
            check_profile(c, p, &format!("{path}[{i}].profiles[{j}]"));
        }
        c.check(
            (1..=1000).contains(&en.repetitions),
            &format!("{path}[{i}].repetitions"),
            "must be in 1..=1000",
        );
    }
}
