//! Scenario files: every setting of an experiment in one TOML document.
//!
//! A scenario is loaded with [`Scenario::from_toml_str`] (or [`Scenario::load`]). Unknown keys
//! are rejected, every value is range-checked, and every error names the file, the
//! `line:column` and the dotted field path (for example `vehicle.tyre.mu`). The schema is
//! documented field by field in `scenarios/README.md`.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (issue 9's CI
//! gate); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use serde::{Deserialize, Serialize};

use crate::learn::memory::{Eval, MemoryFull, OfferOrder};
use crate::learn::real::Precision;
use std::path::Path;

/// The built-in default scenario (`scenarios/paper.toml`), embedded so `lpt` works anywhere.
pub const PAPER_TOML: &str = include_str!("../scenarios/paper.toml");
/// The paper's experiment under its strict protocol (`scenarios/paper-strict.toml`): no
/// excitation beyond the initial lateral offsets.
pub const PAPER_STRICT_TOML: &str = include_str!("../scenarios/paper-strict.toml");
/// The small scenario used by fast tests (`scenarios/quick.toml`).
pub const QUICK_TOML: &str = include_str!("../scenarios/quick.toml");

/// The evaluated memory's rules of every result before issue 16, written out.
pub const HIGHEST_EVAL_RULES: &str =
    "memory_full = \"highest-eval\"\nmemory_offer = \"stream\"\nmemory_eval = \"steering-effort\"\n";

/// The names of the built-in scenarios, in [`built_in`]'s order.
pub const BUILT_IN_NAMES: [&str; 5] =
    ["paper", "paper-strict", "paper-highest-eval", "paper-strict-highest-eval", "quick"];

/// A built-in scenario by name: its TOML and where it comes from (for error messages).
/// `paper-highest-eval` and `paper-strict-highest-eval` are `paper` and `paper-strict` with the
/// evaluated memory's rules of every result before issue 16 ([`HIGHEST_EVAL_RULES`]), so that
/// verdict stays reproducible.
pub fn built_in(name: &str) -> Option<(std::borrow::Cow<'static, str>, &'static str)> {
    Some(match name {
        "paper" => (PAPER_TOML.into(), "scenarios/paper.toml (built in)"),
        "paper-strict" => (PAPER_STRICT_TOML.into(), "scenarios/paper-strict.toml (built in)"),
        "quick" => (QUICK_TOML.into(), "scenarios/quick.toml (built in)"),
        "paper-highest-eval" => (
            with_highest_eval_rules(PAPER_TOML, "paper", name).into(),
            "scenarios/paper.toml + the memory rules before issue 16 (built in)",
        ),
        "paper-strict-highest-eval" => (
            with_highest_eval_rules(PAPER_STRICT_TOML, "paper-strict", name).into(),
            "scenarios/paper-strict.toml + the memory rules before issue 16 (built in)",
        ),
        _ => return None,
    })
}

/// `toml` (a scenario named `name`) renamed `new_name`, with its evaluated-memory rules
/// replaced by [`HIGHEST_EVAL_RULES`]. `[learner]` must be its last table (as in every shipped
/// scenario), so the keys appended land in it.
pub fn with_highest_eval_rules(toml: &str, name: &str, new_name: &str) -> String {
    let renamed = toml.replacen(&format!("name = \"{name}\""), &format!("name = \"{new_name}\""), 1);
    let is_rule = |line: &str| {
        let key = line.split('=').next().unwrap_or("").trim();
        matches!(key, "memory_full" | "memory_offer" | "memory_eval")
    };
    let mut out: String = renamed.lines().filter(|l| !is_rule(l)).flat_map(|l| [l, "\n"]).collect();
    out.push_str(HIGHEST_EVAL_RULES);
    out
}

/// Reference speeds a scenario or a script may ask for, m/s (inclusive bounds): slow enough
/// for a walking-pace run, fast enough to fail every turn, and never an episode without end.
pub const SPEED_RANGE: [f64; 2] = [0.5, 60.0];

/// Resource bounds of a scenario ([`Scenario::validate`]; the paper scenario's figures in
/// parentheses). Hidden layers of the policy (paper: 2).
pub const MAX_LAYERS: usize = 16;
/// Parameters of the policy network (paper: 4,609): with Adam's two moments and EWC's Fisher and
/// anchor, five copies of 8 bytes each.
pub const MAX_PARAMETERS: usize = 1_000_000;
/// Runs the task plan holds (paper: 54).
pub const MAX_PLANNED_RUNS: usize = 10_000;
/// Samples the plan makes at its reference speeds (paper: about 1.7 x 10^5): 48 bytes each in memory
/// and in a save, so a workbench of them stays within a save's decoding budget.
pub const MAX_PLANNED_SAMPLES: usize = 2_000_000;
/// GEM's stored gradients and its QP's matrix, (parameters + planned runs) x planned runs
/// (paper: 2.5 x 10^5), 8 bytes each.
pub const MAX_GEM_VALUES: usize = 50_000_000;

/// Most further tests (`[[evaluation.tests]]`) a scenario may have.
pub const MAX_TESTS: usize = 64;

/// A whole experiment: road, vehicle, controllers, episodes, task stream, learner, seed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, reported in results.
    pub name: String,
    /// Master seed: every random number of an experiment derives from it.
    pub seed: u64,
    pub road: RoadConfig,
    pub vehicle: VehicleConfig,
    pub simulation: SimulationConfig,
    pub speed_control: SpeedControlConfig,
    pub failure: FailureConfig,
    pub pure_pursuit: PurePursuitConfig,
    pub mpc: MpcConfig,
    pub evaluation: EvaluationConfig,
    pub tasks: TaskStreamConfig,
    pub learner: LearnerConfig,
}

/// Road geometry: waypoints interpolated by a C2 spline, and named arc-length sections.
///
/// The waypoints are typed in (`waypoints`) or read from a road file (`source`, issue 19):
/// loading a scenario file reads the source into `waypoints` and `widths`, so a scenario in a
/// save or a results folder carries the points it drove and needs no file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    /// Waypoints `[x, y]` in metres, in driving order (at least 4, no two equal in a row).
    #[serde(default)]
    pub waypoints: Vec<[f64; 2]>,
    /// Spacing of the dense arc-length lookup table, metres.
    #[serde(default = "default_sample_step")]
    pub sample_step: f64,
    /// Named sections `[start, end)` in arc length along the road.
    #[serde(default)]
    pub sections: Vec<SectionConfig>,
    /// The road file the waypoints were read from (absent for typed waypoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<RoadSource>,
    /// Drivable distance `[right, left]` of each waypoint, m (from the road file, or typed):
    /// where given, "off-road" is leaving it rather than `failure.max_abs_ey`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub widths: Option<Vec<[f64; 2]>>,
}

/// The road table's default spacing, m.
fn default_sample_step() -> f64 {
    0.1
}

/// A road file: OpenDRIVE (`xodr`) or a centre-line CSV (`csv`), its path relative to the
/// scenario file. See [`crate::road::source`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RoadSource {
    /// OpenDRIVE file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xodr: Option<String>,
    /// Centre-line CSV file (TUM racetrack format or plain `x,y`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub csv: Option<String>,
    /// OpenDRIVE: the road id (default: the file's first road, or `route[0]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road: Option<String>,
    /// OpenDRIVE: road ids joined in driving order by their links.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub route: Vec<String>,
    /// OpenDRIVE: the lane whose centre is the path, relative to the driving direction
    /// (negative = right); `"right"` (the default: the first right-hand driving lane) or
    /// `"reference"` (the reference line, no widths).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane: Option<LaneSpec>,
    /// OpenDRIVE: spacing of the points read along the reference line, m (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    /// CSV: the points are a closed lap (the spline is closed smoothly over the seam).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub closed: bool,
}

/// An OpenDRIVE lane: an id, or `"right"` / `"reference"`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum LaneSpec {
    Id(i32),
    Name(String),
}

/// One named road section, an arc-length interval.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SectionConfig {
    pub name: String,
    /// Arc length where the section starts, metres.
    pub start: f64,
    /// Arc length where the section ends, metres.
    pub end: f64,
}

/// Vehicle body of the 3-DOF dual-track model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// Mass m, kg.
    pub mass: f64,
    /// Yaw moment of inertia Iz, kg m^2.
    pub yaw_inertia: f64,
    /// Distance CG to front axle a, m.
    pub cg_to_front: f64,
    /// Distance CG to rear axle b, m.
    pub cg_to_rear: f64,
    /// CG height h, m (load transfer).
    pub cg_height: f64,
    /// Front track width, m.
    pub track_front: f64,
    /// Rear track width, m.
    pub track_rear: f64,
    /// Aerodynamic drag: air density rho * drag coefficient Cd * frontal area A, kg/m.
    pub drag_rho_cd_a: f64,
    /// Rolling resistance coefficient (force = c_rr * Fz), dimensionless.
    pub rolling_resistance: f64,
    /// Front tyres (magic formula).
    pub tyre_front: TyreConfig,
    /// Rear tyres (magic formula).
    pub tyre_rear: TyreConfig,
    /// Steering actuator.
    pub steering: SteeringConfig,
    /// The preset these values started from (`vehicle = "name"`, [`crate::vehicle::presets`]);
    /// absent for a car typed in full.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
}

/// Pacejka magic-formula lateral tyre: Fy = D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TyreConfig {
    /// Stiffness factor B, 1/rad.
    pub b: f64,
    /// Shape factor C.
    pub c: f64,
    /// Curvature factor E.
    pub e: f64,
    /// Friction coefficient mu.
    pub mu: f64,
}

/// Steering actuator: first-order lag, rate limit, saturation (road-wheel angle).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SteeringConfig {
    /// Time constant of the lag, s.
    pub time_constant: f64,
    /// Maximum road-wheel angle rate, rad/s.
    pub max_rate: f64,
    /// Maximum road-wheel angle, rad.
    pub max_angle: f64,
}

/// Integration and control timing.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    /// RK4 integration step, s.
    pub dt: f64,
    /// Control period (zero-order hold of steering and drive commands), s.
    pub control_period: f64,
    /// Below this wheel speed, m/s, slip angles are computed with this speed in the denominator.
    pub min_slip_speed: f64,
}

/// PI speed controller holding the reference speed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpeedControlConfig {
    /// Proportional gain, (m/s^2) per (m/s).
    pub kp: f64,
    /// Integral gain, (m/s^2) per m.
    pub ki: f64,
    /// Largest commanded acceleration, m/s^2.
    pub max_accel: f64,
    /// Largest commanded deceleration (positive number), m/s^2.
    pub max_decel: f64,
}

/// When an episode counts as failed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FailureConfig {
    /// |e_y| beyond this (road half-width margin), m, is "off-road".
    pub max_abs_ey: f64,
    /// |atan(vy / vx)| beyond this, rad, is "sideslip".
    pub max_sideslip: f64,
    /// Time-out = factor * section length / reference speed + 10 s.
    pub timeout_factor: f64,
    /// What "off-road" means on a road with widths (issue 19): leaving the drivable width
    /// (`"widths"`, the default) or `|e_y| > max_abs_ey` as on a road without them.
    #[serde(default, skip_serializing_if = "OffRoadRule::is_default")]
    pub off_road: OffRoadRule,
}

/// See [`FailureConfig::off_road`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OffRoadRule {
    /// `e_y > left(s)` or `-e_y > right(s)` where the road has widths, else `max_abs_ey`.
    #[default]
    Widths,
    /// `|e_y| > max_abs_ey` everywhere.
    MaxAbsEy,
}

impl OffRoadRule {
    fn is_default(&self) -> bool {
        *self == OffRoadRule::default()
    }
}

/// Pure pursuit: delta = atan(2 L sin(alpha) / Ld), Ld = gain * v + min_lookahead.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PurePursuitConfig {
    /// Lookahead gain k, s.
    pub gain: f64,
    /// Minimum lookahead L0, m.
    pub min_lookahead: f64,
}

fn default_true() -> bool {
    true
}

/// Dynamic MPC on the linear error-state bicycle model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Prediction horizon N (steps).
    pub horizon: usize,
    /// Prediction step, s.
    pub step: f64,
    /// Weight on e_y^2.
    pub q_ey: f64,
    /// Weight on e_y'^2.
    pub q_ey_rate: f64,
    /// Weight on e_psi^2.
    pub q_epsi: f64,
    /// Weight on e_psi'^2.
    pub q_epsi_rate: f64,
    /// Weight on delta^2.
    pub r_delta: f64,
    /// Weight on (delta_k - delta_{k-1})^2.
    pub r_rate: f64,
    /// Constraint |delta| <= max_steer, rad.
    pub max_steer: f64,
    /// Constraint |delta rate| <= max_steer_rate, rad/s.
    pub max_steer_rate: f64,
    /// Use the unconstrained minimiser when it satisfies every constraint (then it is the QP's
    /// solution) and call clarabel only otherwise. Optional, default on; `false` calls clarabel
    /// at every step (the two agree to about 1e-7 rad per solve, not bit for bit).
    #[serde(default = "default_true")]
    pub closed_form_shortcut: bool,
}

/// The closed-loop test episode (paper: S1 at 10 m/s).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EvaluationConfig {
    pub section: String,
    pub speed: f64,
    /// Speed profile name, see [`SpeedProfile`].
    pub profile: String,
    /// Closed-loop validation drives after each task (optional): episodes on the training
    /// sections at speeds and profiles outside the stream, used to choose settings without
    /// looking at the test section.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub validation: Vec<ValidationDrive>,
    /// Further closed-loop tests after each task (`[[evaluation.tests]]`, issue 19): other
    /// sections, speeds, roads and cars, reported beside the main test above.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tests: Vec<TestDrive>,
}

/// One further closed-loop test: a stretch of a road at a speed, with a car.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TestDrive {
    /// Its name in results, summaries and the Tasks pane (unique among the tests).
    pub name: String,
    /// Another road (`road = { source = { csv = "..." } }`, or waypoints); absent: this
    /// scenario's road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road: Option<RoadConfig>,
    /// A section of the test's road, by name ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section: Option<String>,
    /// ... or an arc-length range `[start, end]` of it, m. Neither: the whole road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// Reference speed, m/s.
    pub speed: f64,
    /// Speed profile name, see [`SpeedProfile`] (default `constant`).
    #[serde(default = "constant_profile")]
    pub profile: String,
    /// Another car (a table, or `vehicle = "preset"`); absent: this scenario's car.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleConfig>,
}

/// The default speed profile of a test.
fn constant_profile() -> String {
    "constant".into()
}

/// One closed-loop validation episode.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ValidationDrive {
    pub section: String,
    pub speed: f64,
    /// Speed profile name, see [`SpeedProfile`].
    pub profile: String,
}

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

/// How the collection runs are excited so that the relabelled experience contains recovery
/// manoeuvres (see [`crate::excitation`]). Every field is optional; a zero turns its part off.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ExcitationConfig {
    /// Largest random initial heading offset of a run, rad (uniform in [-a, a]).
    pub initial_heading: f64,
    /// Mean time between kicks, s (each gap uniform in [0.5, 1.5] x this); 0 = no kicks.
    pub kick_interval: f64,
    /// Largest lateral jump of a kick, m (uniform in [-a, a], to the vehicle's left).
    pub kick_lateral: f64,
    /// Largest heading jump of a kick, rad (uniform in [-a, a]).
    pub kick_heading: f64,
    /// Standard deviation of the steering noise added to the MPC's command, rad; 0 = none.
    pub noise_std: f64,
    /// Corner frequency of the noise's first-order low-pass, Hz.
    pub noise_bandwidth: f64,
}

impl Default for ExcitationConfig {
    fn default() -> Self {
        ExcitationConfig {
            initial_heading: 0.0,
            kick_interval: 0.0,
            kick_lateral: 0.0,
            kick_heading: 0.0,
            noise_std: 0.0,
            noise_bandwidth: 1.0,
        }
    }
}

/// A group of runs of the task stream.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    pub section: String,
    /// Reference speeds, m/s.
    pub speeds: Vec<f64>,
    /// Speed profiles, see [`SpeedProfile`].
    pub profiles: Vec<String>,
    /// Runs per (speed, profile), each with its own seeded initial offset.
    pub repetitions: usize,
}

/// Policy and continual-learning settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    /// Hidden layer widths of the MLP (paper: [64, 64]).
    pub hidden: Vec<usize>,
    /// Epochs over each task's training set.
    pub epochs: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Episodic memory capacity (samples).
    pub memory_capacity: usize,
    /// Samples offered to the memory per task (random quota for `agem`, `replay`, `gem`).
    pub memory_per_task: usize,
    /// Memory minibatch size for g_ref / replay.
    pub memory_batch: usize,
    /// Similarity threshold eta of eq. 8-10 (squared distance of standardised states). A
    /// larger eta merges more samples into one entry, so the evaluated memory fills later.
    pub eta: f64,
    /// The evaluated memory (`agem-me`): what a novel sample does when the memory is full,
    /// `"highest-eval"`, `"balanced"` or `"coverage"` ([`crate::learn::memory::full`]).
    /// Optional, default [`DEFAULT_MEMORY_FULL`] (chosen by validation, README "The evaluated
    /// memory's rules"); always serialised, so results of different rules never share a
    /// scenario hash.
    #[serde(default = "default_memory_full")]
    pub memory_full: MemoryFull,
    /// The evaluated memory: the order a task's samples are offered in, `"stream"` (data
    /// order) or `"shuffled"` (seeded) ([`crate::learn::memory::offer`]). Optional, default
    /// [`DEFAULT_MEMORY_OFFER`]; always serialised.
    #[serde(default = "default_memory_offer")]
    pub memory_offer: OfferOrder,
    /// The evaluated memory: at most this many samples of a task are offered (a seeded
    /// subset); absent: all of them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory_offer_quota: Option<usize>,
    /// The evaluated memory's EVAL of eq. 9: `"steering-effort"` (eq. 11, a^2), `"zero"` or
    /// `"label-deviation"` ([`crate::learn::memory::eval`]). Optional, default
    /// [`DEFAULT_MEMORY_EVAL`]; always serialised.
    #[serde(default = "default_memory_eval")]
    pub memory_eval: Eval,
    /// EWC penalty weight lambda.
    pub ewc_lambda: f64,
    /// GEM margin (gamma >= 0 in the dual QP).
    pub gem_margin: f64,
    /// Physical feature scales [x_ref, y_ref, vx, vy, r] and action scale: x / scale.
    pub feature_scales: [f64; 5],
    /// Action scale, rad: the network predicts delta / action_scale.
    pub action_scale: f64,
    /// Methods run by `lpt experiment` when `--methods` is not given.
    pub methods: Vec<String>,
    /// A training step diverges when its loss exceeds this factor times the task's reference
    /// loss (or is not finite): the step is not applied and learning of the task ends
    /// ([`crate::learn::learner`], "Divergence"). Optional, default
    /// [`DEFAULT_DIVERGENCE_FACTOR`], in [1, 1e300]; not serialised at its default, so the
    /// scenario hash of a scenario without it is what it was before the setting existed.
    #[serde(default = "default_divergence_factor", skip_serializing_if = "is_default_divergence_factor")]
    pub divergence_factor: f64,
    /// The arithmetic of the network's forward and backward passes, `"f32"` or `"f64"`
    /// ([`crate::learn::real`]: `f32` passes with `f64` master weights). Optional, default
    /// [`DEFAULT_PRECISION`] (`"f32"`, chosen by validation: README, "Speed (issue 8)");
    /// `"f64"` computes every result as before the setting existed. Always serialised, so
    /// results of the two never share a scenario hash.
    #[serde(default = "default_precision")]
    pub precision: Precision,
}

/// The default `learner.divergence_factor`: six orders of magnitude above the reference loss.
pub const DEFAULT_DIVERGENCE_FACTOR: f64 = 1e6;

/// The default `learner.precision`.
pub const DEFAULT_PRECISION: Precision = Precision::F32;

/// The default `learner.memory_full`, chosen by the pre-registered validation of issue 16
/// (`benches/results/memory-rules/`). The types' own `Default` is the rule before issue 16,
/// what a save written before the setting existed holds.
pub const DEFAULT_MEMORY_FULL: MemoryFull = MemoryFull::Coverage;
/// The default `learner.memory_offer` (validated with [`DEFAULT_MEMORY_FULL`]).
pub const DEFAULT_MEMORY_OFFER: OfferOrder = OfferOrder::Shuffled;
/// The default `learner.memory_eval` (validated with [`DEFAULT_MEMORY_FULL`]).
pub const DEFAULT_MEMORY_EVAL: Eval = Eval::LabelDeviation;

fn default_memory_full() -> MemoryFull {
    DEFAULT_MEMORY_FULL
}

fn default_memory_offer() -> OfferOrder {
    DEFAULT_MEMORY_OFFER
}

fn default_memory_eval() -> Eval {
    DEFAULT_MEMORY_EVAL
}

fn default_precision() -> Precision {
    DEFAULT_PRECISION
}

fn default_divergence_factor() -> f64 {
    DEFAULT_DIVERGENCE_FACTOR
}

fn is_default_divergence_factor(v: &f64) -> bool {
    v.to_bits() == DEFAULT_DIVERGENCE_FACTOR.to_bits()
}

/// A reference-speed profile along a section, parsed from its name.
///
/// - `constant`: v(s) = V
/// - `sine:AMP:WAVELENGTH`: v(s) = V + AMP sin(2 pi s / WAVELENGTH) (s from the section start)
/// - `ramp:DELTA`: v(s) = V + DELTA * s / L (linear over the section length L)
///
/// The result is floored at 1 m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedProfile {
    Constant,
    Sine { amplitude: f64, wavelength: f64 },
    Ramp { delta: f64 },
}

impl SpeedProfile {
    /// Parse `constant`, `sine:AMP:WAVELENGTH` or `ramp:DELTA`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let parts: Vec<&str> = text.split(':').collect();
        let num = |s: &str| -> Result<f64, String> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{s}` is not a number in speed profile `{text}`"))
        };
        match parts.as_slice() {
            ["constant"] => Ok(SpeedProfile::Constant),
            ["sine", amp, wl] => {
                let (amplitude, wavelength) = (num(amp)?, num(wl)?);
                if wavelength <= 0.0 {
                    return Err(format!("wavelength must be > 0 in `{text}`"));
                }
                Ok(SpeedProfile::Sine { amplitude, wavelength })
            }
            ["ramp", d] => Ok(SpeedProfile::Ramp { delta: num(d)? }),
            _ => Err(format!(
                "unknown speed profile `{text}` (expected constant, sine:AMP:WAVELENGTH or ramp:DELTA)"
            )),
        }
    }

    /// Reference speed at distance `s_rel` from the section start, section length `length`.
    pub fn speed(&self, base: f64, s_rel: f64, length: f64) -> f64 {
        let v = match *self {
            SpeedProfile::Constant => base,
            SpeedProfile::Sine { amplitude, wavelength } => {
                base + amplitude * (2.0 * std::f64::consts::PI * s_rel / wavelength).sin()
            }
            SpeedProfile::Ramp { delta } => base + delta * (s_rel / length.max(1e-9)).clamp(0.0, 1.0),
        };
        v.max(1.0)
    }
}

/// A scenario error that names where it is: file, line, column and field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: field `{field}`: {message}")]
    Invalid { file: String, line: usize, column: usize, field: String, message: String },
}

impl Scenario {
    /// The embedded default scenario (`scenarios/paper.toml`).
    pub fn paper() -> Self {
        #[expect(clippy::expect_used, reason = "the embedded file is tested (scenario::tests)")]
        Self::from_toml_str(PAPER_TOML, "scenarios/paper.toml").expect("embedded paper.toml is valid")
    }

    /// The embedded quick scenario (`scenarios/quick.toml`).
    pub fn quick() -> Self {
        #[expect(clippy::expect_used, reason = "the embedded file is tested (scenario::tests)")]
        Self::from_toml_str(QUICK_TOML, "scenarios/quick.toml").expect("embedded quick.toml is valid")
    }

    /// Seed-independent fingerprint of the scenario: FNV-1a 64 ([`crate::seed::fnv1a64`]) of
    /// the canonical `serde_json` serialisation (fields in declaration order) of a copy with
    /// `seed = 0`, as 16 lower-case hex digits. Two experiments are comparable across seeds
    /// when their hashes are equal.
    pub fn seedless_hash(&self) -> String {
        let canonical = Scenario { seed: 0, ..self.clone() };
        #[expect(clippy::expect_used, reason = "plain data with string keys always serialises")]
        let json = serde_json::to_string(&canonical).expect("a scenario serialises");
        format!("{:016x}", crate::seed::fnv1a64(json.as_bytes()))
    }

    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Io { file: file.clone(), source })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate TOML text; `file` names the source in errors, and road files
    /// (`source`) are read relative to its folder. Vehicle presets are expanded first.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let invalid = |field: &str, message: String| {
            let (line, column) = locate_field(text, field);
            ScenarioError::Invalid { file: file.to_string(), line, column, field: field.to_string(), message }
        };
        let mut scenario = Self::parse(text, file)?;
        let base = Path::new(file).parent().unwrap_or(Path::new(""));
        crate::road::source::resolve(&mut scenario.road, base).map_err(|m| invalid("road.source", m))?;
        for (i, t) in scenario.evaluation.tests.iter_mut().enumerate() {
            if let Some(road) = &mut t.road {
                crate::road::source::resolve(road, base)
                    .map_err(|m| invalid(&format!("evaluation.tests[{i}].road.source"), m))?;
            }
        }
        scenario.validate().map_err(|(field, message)| invalid(&field, message))?;
        Ok(scenario)
    }

    /// Deserialise TOML text (presets expanded), without reading road files or validating.
    fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let deserializer = toml::Deserializer::parse(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ScenarioError::Invalid {
                file: file.to_string(),
                line,
                column,
                field: "(syntax)".into(),
                message: e.message().trim().to_string(),
            }
        })?;
        let located = |e: serde_path_to_error::Error<toml::de::Error>| {
            let field = e.path().to_string();
            let inner = e.inner();
            let (line, column) = match inner.span() {
                Some(s) => line_col(text, s.start),
                None => locate_field(text, &field),
            };
            ScenarioError::Invalid {
                file: file.to_string(),
                line,
                column,
                field,
                message: inner.message().trim().to_string(),
            }
        };
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError::Invalid {
            file: file.to_string(),
            line: 1,
            column: 1,
            field: "(syntax)".into(),
            message: e.message().trim().to_string(),
        })?;
        let expanded = expand_presets(&mut table).map_err(|(field, message)| {
            let (line, column) = locate_field(text, &field);
            ScenarioError::Invalid { file: file.to_string(), line, column, field, message }
        })?;
        if expanded {
            // Spans are gone with the expansion: errors are located by their field's name.
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(located)
        } else {
            serde_path_to_error::deserialize(deserializer).map_err(located)
        }
    }

    /// Range checks. Returns the dotted field path and a message for the first bad value.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut c = Checker::default();
        let r = &self.road;
        c.range(r.sample_step, 0.001, 10.0, "road.sample_step");
        // The road itself: waypoints (finite, bounded, no repeats), a finite spline and
        // arc-length table of bounded size, sections inside it.
        if c.first.is_none()
            && let Err((field, message)) = crate::road::Road::from_config(r)
        {
            c.fail(&field, &message);
        }
        c.check(!r.sections.is_empty(), "road.sections", "needs at least one section");
        for (i, s) in r.sections.iter().enumerate() {
            c.check(!s.name.is_empty(), &format!("road.sections[{i}].name"), "must not be empty");
            c.range(s.start, 0.0, 1e7, &format!("road.sections[{i}].start"));
            c.check(s.end > s.start, &format!("road.sections[{i}].end"), "must be greater than start");
            if r.sections.iter().take(i).any(|o| o.name == s.name) {
                c.fail(&format!("road.sections[{i}].name"), &format!("duplicate section name `{}`", s.name));
            }
        }
        check_vehicle(&mut c, &self.vehicle, "vehicle");
        let s = &self.simulation;
        c.range(s.dt, 1e-5, 0.05, "simulation.dt");
        c.range(s.control_period, 1e-4, 1.0, "simulation.control_period");
        c.check(
            s.control_period >= s.dt
                && ((s.control_period / s.dt) - (s.control_period / s.dt).round()).abs() < 1e-6,
            "simulation.control_period",
            "must be a whole multiple of simulation.dt",
        );
        c.range(s.min_slip_speed, 0.01, 10.0, "simulation.min_slip_speed");
        let sc = &self.speed_control;
        c.range(sc.kp, 0.0, 100.0, "speed_control.kp");
        c.range(sc.ki, 0.0, 100.0, "speed_control.ki");
        c.range(sc.max_accel, 0.01, 30.0, "speed_control.max_accel");
        c.range(sc.max_decel, 0.01, 30.0, "speed_control.max_decel");
        let f = &self.failure;
        c.range(f.max_abs_ey, 0.01, 100.0, "failure.max_abs_ey");
        c.range(f.max_sideslip, 0.01, 1.5, "failure.max_sideslip");
        c.range(f.timeout_factor, 1.0, 100.0, "failure.timeout_factor");
        c.range(self.pure_pursuit.gain, 0.0, 10.0, "pure_pursuit.gain");
        c.range(self.pure_pursuit.min_lookahead, 0.1, 100.0, "pure_pursuit.min_lookahead");
        let m = &self.mpc;
        c.check((1..=200).contains(&m.horizon), "mpc.horizon", "must be in 1..=200");
        c.range(m.step, 1e-3, 1.0, "mpc.step");
        for (name, w) in [
            ("q_ey", m.q_ey),
            ("q_ey_rate", m.q_ey_rate),
            ("q_epsi", m.q_epsi),
            ("q_epsi_rate", m.q_epsi_rate),
            ("r_delta", m.r_delta),
            ("r_rate", m.r_rate),
        ] {
            c.range(w, 0.0, 1e9, &format!("mpc.{name}"));
        }
        c.check(
            m.r_delta + m.r_rate > 0.0,
            "mpc.r_delta",
            "r_delta + r_rate must be > 0 (the QP must be strictly convex)",
        );
        c.range(m.max_steer, 1e-3, 1.2, "mpc.max_steer");
        c.range(m.max_steer_rate, 1e-3, 20.0, "mpc.max_steer_rate");
        let e = &self.evaluation;
        self.check_section(&mut c, &e.section, "evaluation.section");
        c.range(e.speed, SPEED_RANGE[0], SPEED_RANGE[1], "evaluation.speed");
        c.profile(&e.profile, "evaluation.profile");
        for (i, v) in e.validation.iter().enumerate() {
            self.check_section(&mut c, &v.section, &format!("evaluation.validation[{i}].section"));
            c.range(v.speed, SPEED_RANGE[0], SPEED_RANGE[1], &format!("evaluation.validation[{i}].speed"));
            c.profile(&v.profile, &format!("evaluation.validation[{i}].profile"));
        }
        for (i, t) in e.tests.iter().enumerate() {
            let field = format!("evaluation.tests[{i}]");
            c.check(!t.name.is_empty(), &format!("{field}.name"), "must not be empty");
            if e.tests.iter().take(i).any(|o| o.name == t.name) {
                c.fail(&format!("{field}.name"), &format!("duplicate test name `{}`", t.name));
            }
            c.range(t.speed, SPEED_RANGE[0], SPEED_RANGE[1], &format!("{field}.speed"));
            c.profile(&t.profile, &format!("{field}.profile"));
            if let Some(v) = &t.vehicle {
                check_vehicle(&mut c, v, &format!("{field}.vehicle"));
            }
            if c.first.is_none()
                && let Err((f, m)) = self.test_scenario(i)
            {
                c.fail(&f, &m);
            }
        }
        c.check(e.tests.len() <= MAX_TESTS, "evaluation.tests", &format!("at most {MAX_TESTS} tests"));
        let t = &self.tasks;
        c.range(t.lookahead, 0.1, 50.0, "tasks.lookahead");
        c.range(t.test_fraction, 0.01, 0.9, "tasks.test_fraction");
        c.check((1..=100).contains(&t.test_blocks), "tasks.test_blocks", "must be in 1..=100");
        c.range(t.initial_offset, 0.0, 5.0, "tasks.initial_offset");
        let x = &t.excitation;
        c.range(x.initial_heading, 0.0, 0.5, "tasks.excitation.initial_heading");
        c.check(
            x.kick_interval == 0.0 || (x.kick_interval.is_finite() && (0.2..=1e4).contains(&x.kick_interval)),
            "tasks.excitation.kick_interval",
            &format!("{} must be 0 (no kicks) or in [0.2, 10000] s", x.kick_interval),
        );
        c.range(x.kick_lateral, 0.0, 2.0, "tasks.excitation.kick_lateral");
        c.range(x.kick_heading, 0.0, 0.5, "tasks.excitation.kick_heading");
        c.range(x.noise_std, 0.0, 0.3, "tasks.excitation.noise_std");
        let nyquist = 0.5 / self.simulation.control_period;
        c.range(x.noise_bandwidth, 1e-3, nyquist.max(1e-3), "tasks.excitation.noise_bandwidth");
        for (i, en) in t.entries.iter().enumerate() {
            self.check_section(&mut c, &en.section, &format!("tasks.entries[{i}].section"));
            c.check(!en.speeds.is_empty(), &format!("tasks.entries[{i}].speeds"), "needs at least one speed");
            for (j, sp) in en.speeds.iter().enumerate() {
                c.range(*sp, SPEED_RANGE[0], SPEED_RANGE[1], &format!("tasks.entries[{i}].speeds[{j}]"));
            }
            c.check(
                !en.profiles.is_empty(),
                &format!("tasks.entries[{i}].profiles"),
                "needs at least one profile",
            );
            for (j, p) in en.profiles.iter().enumerate() {
                c.profile(p, &format!("tasks.entries[{i}].profiles[{j}]"));
            }
            c.check(
                (1..=1000).contains(&en.repetitions),
                &format!("tasks.entries[{i}].repetitions"),
                "must be in 1..=1000",
            );
        }
        let l = &self.learner;
        c.check(
            !l.hidden.is_empty() && l.hidden.iter().all(|h| (1..=4096).contains(h)),
            "learner.hidden",
            "needs 1 or more widths in 1..=4096",
        );
        c.check((1..=10_000).contains(&l.epochs), "learner.epochs", "must be in 1..=10000");
        c.check((1..=1_000_000).contains(&l.batch_size), "learner.batch_size", "must be in 1..=1000000");
        c.range(l.learning_rate, 1e-8, 1.0, "learner.learning_rate");
        c.check(l.memory_capacity >= 1, "learner.memory_capacity", "must be >= 1");
        c.check(l.memory_per_task >= 1, "learner.memory_per_task", "must be >= 1");
        c.check(l.memory_offer_quota.is_none_or(|q| q >= 1), "learner.memory_offer_quota", "must be >= 1");
        c.check(l.memory_batch >= 1, "learner.memory_batch", "must be >= 1");
        c.range(l.eta, 0.0, 1e6, "learner.eta");
        c.range(l.ewc_lambda, 0.0, 1e9, "learner.ewc_lambda");
        c.range(l.gem_margin, 0.0, 10.0, "learner.gem_margin");
        for (i, sc) in l.feature_scales.iter().enumerate() {
            c.range(*sc, 1e-6, 1e6, &format!("learner.feature_scales[{i}]"));
        }
        c.range(l.action_scale, 1e-6, 10.0, "learner.action_scale");
        c.check(!l.methods.is_empty(), "learner.methods", "needs at least one method");
        for (i, name) in l.methods.iter().enumerate() {
            let field = format!("learner.methods[{i}]");
            match crate::learn::strategy::Method::parse(name) {
                Err(e) => c.fail(&field, &e),
                Ok(_) if l.methods.iter().take(i).any(|m| m == name) => {
                    c.fail(&field, &format!("method `{name}` listed twice"))
                }
                Ok(_) => {}
            }
        }
        c.range(l.divergence_factor, 1.0, 1e300, "learner.divergence_factor");
        if c.first.is_none() {
            self.check_resources(&mut c);
        }
        c.done()
    }

    /// The bounds on products (see [`MAX_LAYERS`] and the constants after it): each width and
    /// count is checked on its own above; these keep what they multiply to within memory, so
    /// that `lpt scenario check` refuses what `lpt run` could not allocate.
    fn check_resources(&self, c: &mut Checker) {
        let l = &self.learner;
        c.check(
            l.hidden.len() <= MAX_LAYERS,
            "learner.hidden",
            &format!("{} hidden layers, at most {MAX_LAYERS}", l.hidden.len()),
        );
        let params = self.network_parameters();
        c.check(
            params <= MAX_PARAMETERS,
            "learner.hidden",
            &format!("a network of {params} parameters, at most {MAX_PARAMETERS}"),
        );
        let runs = self.planned_runs();
        c.check(
            runs <= MAX_PLANNED_RUNS,
            "tasks.entries",
            &format!("{runs} planned runs, at most {MAX_PLANNED_RUNS}"),
        );
        let samples = self.planned_samples();
        c.check(
            samples <= MAX_PLANNED_SAMPLES as f64,
            "tasks.entries",
            &format!(
                "about {samples:.0} samples planned (each run's section length / (speed x control period)), \
                 at most {MAX_PLANNED_SAMPLES}"
            ),
        );
        let gem = l.methods.iter().any(|m| m == "gem");
        let gem_values = (params as f64 + runs as f64) * runs as f64;
        c.check(
            !gem || gem_values <= MAX_GEM_VALUES as f64,
            "learner.methods",
            &format!(
                "gem keeps one gradient per task and a QP over the tasks: ({params} parameters + \
                 {runs} runs) x {runs} runs = {gem_values:.0} values, at most {MAX_GEM_VALUES}"
            ),
        );
    }

    /// Parameters of the policy network: `sum (n_in + 1) n_out` over its layers, from the
    /// state (5) through `learner.hidden` to the action (1); saturating.
    pub fn network_parameters(&self) -> usize {
        let mut sizes = vec![crate::learn::dataset::STATE_DIM];
        sizes.extend(&self.learner.hidden);
        sizes.push(1);
        sizes.iter().zip(sizes.iter().skip(1)).fold(0usize, |acc, (&n_in, &n_out)| {
            acc.saturating_add(n_in.saturating_add(1).saturating_mul(n_out))
        })
    }

    /// Runs the task plan holds: `sum speeds x profiles x repetitions` over the entries.
    pub fn planned_runs(&self) -> usize {
        self.tasks.entries.iter().fold(0usize, |acc, e| {
            acc.saturating_add(e.speeds.len().saturating_mul(e.profiles.len()).saturating_mul(e.repetitions))
        })
    }

    /// Samples the task plan makes at its reference speeds: `sum length / (speed x control
    /// period)` over the planned runs (an estimate: a run records one sample per control step).
    pub fn planned_samples(&self) -> f64 {
        let period = self.simulation.control_period;
        self.tasks
            .entries
            .iter()
            .map(|e| {
                let length = self.section(&e.section).map_or(0.0, |s| s.end - s.start);
                let per_profile: f64 = e.speeds.iter().map(|v| length / (v * period)).sum();
                per_profile * (e.profiles.len() * e.repetitions) as f64
            })
            .sum()
    }

    fn check_section(&self, c: &mut Checker, name: &str, field: &str) {
        if !self.road.sections.iter().any(|s| s.name == name) {
            let known: Vec<&str> = self.road.sections.iter().map(|s| s.name.as_str()).collect();
            c.fail(field, &format!("unknown section `{name}` (known: {})", known.join(", ")));
        }
    }

    /// The section with this name.
    pub fn section(&self, name: &str) -> Option<&SectionConfig> {
        self.road.sections.iter().find(|s| s.name == name)
    }

    /// The scenario further test `i` drives: this one with the test's road (its stretch added
    /// as a section when it is a range or the whole road) and car, its evaluation the test,
    /// without further tests or validation drives. Also the test's name. Errors name the field.
    pub fn test_scenario(&self, i: usize) -> Result<(Scenario, String), (String, String)> {
        let field = format!("evaluation.tests[{i}]");
        let t = self.evaluation.tests.get(i).ok_or_else(|| (field.clone(), "no such test".to_string()))?;
        let mut road = t.road.clone().unwrap_or_else(|| self.road.clone());
        let built = crate::road::Road::from_config(&road).map_err(|(f, m)| (format!("{field}.{f}"), m))?;
        let section = match (&t.section, t.range) {
            (Some(_), Some(_)) => {
                return Err((format!("{field}.range"), "give a section or a range, not both".into()));
            }
            (Some(name), None) => {
                if built.section(name).is_none() {
                    let known: Vec<&str> = road.sections.iter().map(|s| s.name.as_str()).collect();
                    let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
                    return Err((
                        format!("{field}.section"),
                        format!("unknown section `{name}` of the test's road (known: {known})"),
                    ));
                }
                name.clone()
            }
            (None, range) => {
                let length = built.length();
                let [start, end] = range.unwrap_or([0.0, length]);
                if !(start.is_finite()
                    && end.is_finite()
                    && 0.0 <= start
                    && start < end
                    && end <= length + 1e-9)
                {
                    return Err((
                        format!("{field}.range"),
                        format!(
                            "[{start}, {end}] must satisfy 0 <= start < end <= {length:.3} m (the road's length)"
                        ),
                    ));
                }
                let name = format!("{} (test)", t.name);
                road.sections.retain(|s| s.name != name);
                road.sections.push(SectionConfig { name: name.clone(), start, end: end.min(length) });
                name
            }
        };
        let evaluation = EvaluationConfig {
            section,
            speed: t.speed,
            profile: t.profile.clone(),
            validation: Vec::new(),
            tests: Vec::new(),
        };
        let vehicle = t.vehicle.clone().unwrap_or_else(|| self.vehicle.clone());
        Ok((Scenario { road, vehicle, evaluation, ..self.clone() }, t.name.clone()))
    }
}

/// Expand vehicle presets in place: `vehicle = "name"`, or a `vehicle` table with
/// `preset = "name"` and fields that override the preset's (tables merged key by key), at the
/// top level and in each `[[evaluation.tests]]`. Returns whether any was expanded; an unknown
/// name is an error on its field.
fn expand_presets(doc: &mut toml::Table) -> Result<bool, (String, String)> {
    let mut expanded = expand_vehicle(doc, "vehicle")?;
    if let Some(toml::Value::Table(evaluation)) = doc.get_mut("evaluation")
        && let Some(toml::Value::Array(tests)) = evaluation.get_mut("tests")
    {
        for (i, t) in tests.iter_mut().enumerate() {
            if let toml::Value::Table(t) = t {
                expanded |= expand_vehicle(t, &format!("evaluation.tests[{i}].vehicle"))?;
            }
        }
    }
    Ok(expanded)
}

/// [`expand_presets`] for the `vehicle` key of one table; `field` names it in errors.
fn expand_vehicle(table: &mut toml::Table, field: &str) -> Result<bool, (String, String)> {
    let (name, overrides) = match table.get("vehicle") {
        Some(toml::Value::String(name)) => (name.clone(), toml::Table::new()),
        Some(toml::Value::Table(t)) => match t.get("preset") {
            Some(toml::Value::String(name)) => (name.clone(), t.clone()),
            Some(_) => return Err((format!("{field}.preset"), "must be a preset name".into())),
            None => return Ok(false),
        },
        _ => return Ok(false),
    };
    let Some(preset) = crate::vehicle::presets::preset(&name) else {
        let known = crate::vehicle::presets::names();
        return Err((field.to_string(), format!("unknown vehicle preset `{name}` (known: {known})")));
    };
    let mut value = toml::Value::try_from(preset).map_err(|e| (field.to_string(), e.to_string()))?;
    merge(&mut value, toml::Value::Table(overrides));
    table.insert("vehicle".into(), value);
    Ok(true)
}

/// Overlay `over` on `base`: tables key by key (recursively), any other value replaces.
fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// Range checks of a car; `p` is its field path (`vehicle`, `evaluation.tests[0].vehicle`).
fn check_vehicle(c: &mut Checker, v: &VehicleConfig, p: &str) {
    c.range(v.mass, 1.0, 1e5, &format!("{p}.mass"));
    c.range(v.yaw_inertia, 1.0, 1e6, &format!("{p}.yaw_inertia"));
    c.range(v.cg_to_front, 0.1, 10.0, &format!("{p}.cg_to_front"));
    c.range(v.cg_to_rear, 0.1, 10.0, &format!("{p}.cg_to_rear"));
    c.range(v.cg_height, 0.0, 5.0, &format!("{p}.cg_height"));
    c.range(v.track_front, 0.3, 5.0, &format!("{p}.track_front"));
    c.range(v.track_rear, 0.3, 5.0, &format!("{p}.track_rear"));
    c.range(v.drag_rho_cd_a, 0.0, 100.0, &format!("{p}.drag_rho_cd_a"));
    c.range(v.rolling_resistance, 0.0, 0.5, &format!("{p}.rolling_resistance"));
    for (name, t) in [("tyre_front", &v.tyre_front), ("tyre_rear", &v.tyre_rear)] {
        c.range(t.b, 0.1, 100.0, &format!("{p}.{name}.b"));
        c.range(t.c, 0.1, 3.0, &format!("{p}.{name}.c"));
        c.range(t.e, -10.0, 1.0, &format!("{p}.{name}.e"));
        c.range(t.mu, 0.05, 2.0, &format!("{p}.{name}.mu"));
    }
    c.range(v.steering.time_constant, 1e-4, 2.0, &format!("{p}.steering.time_constant"));
    c.range(v.steering.max_rate, 1e-3, 20.0, &format!("{p}.steering.max_rate"));
    c.range(v.steering.max_angle, 1e-3, 1.2, &format!("{p}.steering.max_angle"));
}

/// Collects the first failed check.
#[derive(Default)]
struct Checker {
    first: Option<(String, String)>,
}

impl Checker {
    fn fail(&mut self, field: &str, message: &str) {
        if self.first.is_none() {
            self.first = Some((field.to_string(), message.to_string()));
        }
    }
    fn check(&mut self, ok: bool, field: &str, message: &str) {
        if !ok {
            self.fail(field, message);
        }
    }
    fn range(&mut self, v: f64, lo: f64, hi: f64, field: &str) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.fail(field, &format!("{v} is out of range [{lo}, {hi}]"));
        }
    }
    fn profile(&mut self, p: &str, field: &str) {
        if let Err(m) = SpeedProfile::parse(p) {
            self.fail(field, &m);
        }
    }
    fn done(self) -> Result<(), (String, String)> {
        match self.first {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
    (line, column)
}

/// Split a dotted field path such as `road.sections[2].end` into segments `road`, `sections[2]`, `end`.
fn path_segments(path: &str) -> Vec<String> {
    path.split('.').filter(|s| !s.is_empty()).map(str::to_string).collect()
}

/// Segment without its index: `sections[2]` -> `sections`.
fn base_name(seg: &str) -> &str {
    seg.split('[').next().unwrap_or(seg)
}

/// Find the line and column of a field in TOML text by following table headers and keys.
///
/// Handles `[table]`, `[[array.of.tables]]` (counting elements) and `key = value` lines, which is
/// what scenario files use. Returns the best (longest) match, or (1, 1).
fn locate_field(text: &str, field: &str) -> (usize, usize) {
    let want = path_segments(field);
    let mut table: Vec<String> = Vec::new();
    let mut array_counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut best: (usize, (usize, usize)) = (0, (1, 1));
    let score = |have: &[String]| -> usize {
        let mut n = 0;
        for (h, w) in have.iter().zip(want.iter()) {
            if h == w || (!h.contains('[') && h == base_name(w)) {
                n += 1;
            } else {
                return 0;
            }
        }
        if n == have.len() { n } else { 0 }
    };
    // Open brackets of a multi-line value: its continuation lines are not table headers.
    let mut value_depth = 0usize;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let indent = raw.len() - raw.trim_start().len();
        if value_depth > 0 {
            value_depth = bracket_depth(line, value_depth);
            continue;
        }
        if line.starts_with("[[") {
            let name = line.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string();
            let count = array_counts.entry(name.clone()).or_insert(0);
            let mut segs = path_segments(&name);
            if let Some(last) = segs.last_mut() {
                *last = format!("{last}[{count}]");
            }
            *count += 1;
            table = segs;
            let s = score(&table);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
            }
        } else if line.starts_with('[') {
            let name = line.trim_start_matches('[').split(']').next().unwrap_or("").trim();
            table = path_segments(name);
            let s = score(&table);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
            }
        } else if let Some((key, _)) = line.split_once('=') {
            let key = key.trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                continue;
            }
            value_depth = bracket_depth(line.split_once('=').map_or("", |kv| kv.1), 0);
            let mut have = table.clone();
            have.extend(path_segments(key));
            let s = score(&have);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
                // `key = [ ... ]` holding the wanted element `key[j]`: point at the element.
                let element = want.get(have.len() - 1).and_then(|w| array_index(w));
                if s == have.len()
                    && let Some(j) = element
                    && let Some(at) = locate_array_element(text, i, j)
                {
                    best = (s + 1, at);
                }
            }
        }
    }
    best.1
}

/// Bracket depth after `line`, starting from `depth` (strings and comments skipped).
fn bracket_depth(line: &str, mut depth: usize) -> usize {
    let mut in_string = false;
    for ch in line.chars() {
        match ch {
            '"' => in_string = !in_string,
            '#' if !in_string => break,
            '[' if !in_string => depth += 1,
            ']' if !in_string => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    depth
}

/// The index of a path segment such as `waypoints[3]`.
fn array_index(seg: &str) -> Option<usize> {
    seg.split_once('[')?.1.strip_suffix(']')?.parse().ok()
}

/// 1-based line and column of element `index` of the inline array that is the value of the
/// `key = [...]` on 0-based line `line` (which may span lines, nest arrays and hold comments
/// and strings); `None` when there are fewer elements.
fn locate_array_element(text: &str, line: usize, index: usize) -> Option<(usize, usize)> {
    let start: usize = text.split_inclusive('\n').take(line).map(str::len).sum();
    let rest = &text[start..];
    let open = rest.find('=')? + rest[rest.find('=')?..].find('[')?;
    let (mut depth, mut element, mut in_string, mut in_comment) = (0usize, 0usize, false, false);
    let mut waiting = false; // at depth 1, before the next element's first character
    for (off, ch) in rest[open..].char_indices() {
        if in_comment {
            in_comment = ch != '\n';
            continue;
        }
        if in_string {
            in_string = ch != '"';
            continue;
        }
        if waiting && !ch.is_whitespace() && ch != ',' && ch != '#' && ch != ']' {
            if element == index {
                return Some(line_col(text, start + open + off));
            }
            waiting = false;
        }
        match ch {
            '#' => in_comment = true,
            '"' => in_string = true,
            '[' => {
                depth += 1;
                waiting |= depth == 1;
            }
            ']' if depth == 1 => return None,
            ']' => depth -= 1,
            ',' if depth == 1 => {
                element += 1;
                waiting = true;
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod road_tests;

#[cfg(test)]
mod tests {
    use super::*;

    /// Each width and count has its range; their products are bounded too, and the refusal
    /// names the field and both numbers (the paper scenario sits far inside every bound).
    #[test]
    fn resource_products_are_bounded() {
        let p = Scenario::paper();
        assert_eq!(p.network_parameters(), 4609);
        assert_eq!(p.planned_runs(), 54);
        let samples = p.planned_samples();
        assert!(samples > 5e4 && samples < MAX_PLANNED_SAMPLES as f64 / 5.0, "{samples}");
        let refusal = |f: &dyn Fn(&mut Scenario)| {
            let mut s = Scenario::quick();
            f(&mut s);
            s.validate().unwrap_err()
        };
        let (field, why) = refusal(&|s| s.learner.hidden = vec![4096; 3]);
        assert_eq!(field, "learner.hidden");
        assert!(why.contains("parameters, at most 1000000"), "{why}");
        let (field, why) = refusal(&|s| s.learner.hidden = vec![4; MAX_LAYERS + 1]);
        assert_eq!((field.as_str(), why.as_str()), ("learner.hidden", "17 hidden layers, at most 16"));
        let (field, why) = refusal(&|s| {
            let e = s.tasks.entries[0].clone();
            s.tasks.entries = vec![crate::scenario::TaskEntry { repetitions: 1000, ..e }; 11];
        });
        assert_eq!(field, "tasks.entries");
        assert!(why.contains("planned runs, at most 10000") || why.contains("samples planned"), "{why}");
        // Many samples from few runs: a slow run on a long section at a short control period.
        let (field, why) = refusal(&|s| {
            s.simulation.control_period = s.simulation.dt;
            for e in &mut s.tasks.entries {
                e.speeds = vec![SPEED_RANGE[0]];
                e.repetitions = 200;
            }
        });
        assert_eq!(field, "tasks.entries");
        assert!(why.contains("samples planned"), "{why}");
        let (field, why) = refusal(&|s| {
            s.learner.methods.push("gem".into());
            s.learner.hidden = vec![700, 700];
            s.tasks.entries[0].repetitions = 120;
        });
        assert_eq!(field, "learner.methods", "{why}");
        // A scenario file names the file and line of the field.
        let text = QUICK_TOML.replace("repetitions = 1\n", "repetitions = 1000\n");
        let e = Scenario::from_toml_str(&text, "big.toml").unwrap_err().to_string();
        assert!(e.contains("big.toml:") && e.contains("tasks.entries"), "{e}");
    }

    /// An element of an inline array is located at its first character, across lines,
    /// nested arrays, comments and strings with commas.
    /// The built-in `paper-highest-eval` (and its strict twin) is `paper` but for its name and
    /// the evaluated memory's rules before issue 16; `paper` states the defaults; a scenario
    /// without the keys gets the defaults; a bad value of each setting is refused by name.
    #[test]
    fn paper_highest_eval_and_the_memory_settings() {
        for (base, old_name) in
            [("paper", "paper-highest-eval"), ("paper-strict", "paper-strict-highest-eval")]
        {
            let (toml, _) = built_in(old_name).unwrap();
            let old = Scenario::from_toml_str(&toml, "p.toml").unwrap();
            assert_eq!(old.name, old_name);
            let l = &old.learner;
            assert_eq!(
                (l.memory_full, l.memory_offer, l.memory_eval),
                (MemoryFull::HighestEval, OfferOrder::Stream, Eval::SteeringEffort)
            );
            assert_eq!(l.memory_offer_quota, None);
            let new = Scenario::from_toml_str(&built_in(base).unwrap().0, "p.toml").unwrap();
            assert_eq!(
                (new.learner.memory_full, new.learner.memory_offer, new.learner.memory_eval),
                (DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER, DEFAULT_MEMORY_EVAL)
            );
            assert_eq!(
                LearnerConfig {
                    memory_full: new.learner.memory_full,
                    memory_offer: new.learner.memory_offer,
                    memory_eval: new.learner.memory_eval,
                    ..l.clone()
                },
                new.learner
            );
            assert_eq!(Scenario { name: new.name.clone(), learner: new.learner.clone(), ..old }, new);
        }
        assert_eq!(
            (DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER, DEFAULT_MEMORY_EVAL),
            (MemoryFull::Coverage, OfferOrder::Shuffled, Eval::LabelDeviation)
        );
        // Without the keys: the defaults.
        let bare = with_highest_eval_rules(PAPER_TOML, "paper", "bare").replace(HIGHEST_EVAL_RULES, "");
        assert!(!bare.contains("memory_full") && !bare.contains("memory_eval"));
        let s = Scenario::from_toml_str(&bare, "p.toml").unwrap();
        assert_eq!(Scenario::paper().learner, s.learner);
        let no_rules = with_highest_eval_rules(PAPER_TOML, "paper", "paper").replace(HIGHEST_EVAL_RULES, "");
        for (key, bad) in [
            ("memory_full", "\"newest\""),
            ("memory_offer", "\"random\""),
            ("memory_eval", "\"a4\""),
            ("memory_offer_quota", "0"),
        ] {
            let text = format!("{no_rules}{key} = {bad}\n");
            let e = Scenario::from_toml_str(&text, "p.toml").unwrap_err().to_string();
            assert!(e.contains(&format!("learner.{key}")), "{key}: {e}");
        }
        let text = format!("{no_rules}memory_offer_quota = 300\nmemory_full = \"balanced\"\n");
        let s = Scenario::from_toml_str(&text, "p.toml").unwrap();
        assert_eq!((s.learner.memory_offer_quota, s.learner.memory_full), (Some(300), MemoryFull::Balanced));
    }

    #[test]
    fn array_elements_are_located() {
        let text =
            "[a]\nw = [\n  [0.0, 1.0], # one, two\n  [2.0,\n 3.0], [4.0, 5.0]]\np = [\"x,y\", \"z\"]\n";
        assert_eq!(locate_array_element(text, 1, 0), Some((3, 3)));
        assert_eq!(locate_array_element(text, 1, 1), Some((4, 3)));
        assert_eq!(locate_array_element(text, 1, 2), Some((5, 8)));
        assert_eq!(locate_array_element(text, 1, 3), None);
        assert_eq!(locate_array_element(text, 5, 1), Some((6, 13)));
        assert_eq!(locate_field(text, "a.w[2]"), (5, 8));
        assert_eq!(locate_field(text, "a.p[1]"), (6, 13));
    }

    /// The excitation table is optional (absent = the strict protocol), range-checked, and its
    /// errors are located like any other field's.
    #[test]
    fn excitation_is_optional_checked_and_located() {
        let strict = Scenario::from_toml_str(PAPER_STRICT_TOML, "paper-strict.toml").unwrap();
        assert_eq!(strict.tasks.excitation, ExcitationConfig::default());
        let with = |body: &str| format!("{PAPER_STRICT_TOML}\n[tasks.excitation]\n{body}\n");
        let ok = Scenario::from_toml_str(&with("noise_std = 0.02\nkick_interval = 3.0"), "x.toml").unwrap();
        assert_eq!((ok.tasks.excitation.noise_std, ok.tasks.excitation.kick_interval), (0.02, 3.0));
        assert_eq!(ok.tasks.excitation.noise_bandwidth, 1.0, "absent fields take their defaults");
        let lines = PAPER_STRICT_TOML.lines().count();
        for (body, field, needle) in [
            ("noise_std = 0.9", "tasks.excitation.noise_std", "out of range"),
            ("kick_interval = 0.05", "tasks.excitation.kick_interval", "must be 0"),
            ("kick_lateral = -1.0", "tasks.excitation.kick_lateral", "out of range"),
            ("noise_bandwidth = 40.0", "tasks.excitation.noise_bandwidth", "out of range"),
            ("initial_heading = nan", "tasks.excitation.initial_heading", "out of range"),
            ("bogus = 1", "tasks.excitation.bogus", "unknown field"),
        ] {
            let e = Scenario::from_toml_str(&with(body), "x.toml").unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(needle), "{body}: {e}");
            assert!(e.starts_with(&format!("x.toml:{}:", lines + 3)), "{body}: {e}");
        }
        let bad = format!(
            "{PAPER_STRICT_TOML}\n[[evaluation.validation]]\nsection = \"S9\"\nspeed = 3.0\nprofile = \"constant\"\n"
        );
        let e = Scenario::from_toml_str(&bad, "x.toml").unwrap_err().to_string();
        assert!(e.contains("evaluation.validation[0].section") && e.contains("unknown section"), "{e}");
    }

    #[test]
    fn method_names_are_checked_where_written() {
        let mut s = Scenario::quick();
        s.learner.methods = vec!["naive".into(), "ewc".into(), "naive".into()];
        let (field, message) = s.validate().unwrap_err();
        assert_eq!((field.as_str(), message.as_str()), ("learner.methods[2]", "method `naive` listed twice"));
        s.learner.methods = vec!["SGD".into()];
        let (field, message) = s.validate().unwrap_err();
        assert_eq!(field, "learner.methods[0]");
        assert!(message.starts_with("unknown method `SGD`"), "{message}");
    }

    #[test]
    fn embedded_scenarios_are_valid() {
        let p = Scenario::paper();
        assert_eq!(p.name, "paper");
        let q = Scenario::quick();
        assert_eq!(q.name, "quick");
    }

    #[test]
    fn seedless_hash_ignores_only_the_seed() {
        let q = Scenario::quick();
        let h = q.seedless_hash();
        assert_eq!(h.len(), 16);
        assert_eq!(Scenario { seed: 12345, ..q.clone() }.seedless_hash(), h);
        let mut other = q.clone();
        other.learner.epochs += 1;
        assert_ne!(other.seedless_hash(), h);
        assert_ne!(Scenario::paper().seedless_hash(), h);
    }

    /// `learner.divergence_factor` is optional: absent, it is the default and the scenario
    /// serialises (and hashes) as without the setting; set, it is kept and hashed; out of
    /// range, it is refused by name.
    #[test]
    fn divergence_factor_defaults_without_changing_the_hash() {
        let q = Scenario::quick();
        assert_eq!(q.learner.divergence_factor, DEFAULT_DIVERGENCE_FACTOR);
        assert!(!serde_json::to_string(&q).unwrap().contains("divergence_factor"));
        let text = QUICK_TOML.replacen("[learner]\n", "[learner]\ndivergence_factor = 1e3\n", 1);
        let set = Scenario::from_toml_str(&text, "q.toml").unwrap();
        assert_eq!(set.learner.divergence_factor, 1e3);
        assert_ne!(set.seedless_hash(), q.seedless_hash());
        let back: Scenario = serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
        let bad = QUICK_TOML.replacen("[learner]\n", "[learner]\ndivergence_factor = 0.5\n", 1);
        let err = Scenario::from_toml_str(&bad, "q.toml").unwrap_err().to_string();
        assert!(err.contains("learner.divergence_factor"), "{err}");
    }

    /// `learner.precision`: absent it is [`DEFAULT_PRECISION`]; it is always serialised, so
    /// `f32` and `f64` scenarios never share a hash; other names are refused with the field's
    /// place.
    #[test]
    fn precision_parses_defaults_and_enters_the_hash() {
        let q = Scenario::quick();
        let absent =
            Scenario::from_toml_str(&QUICK_TOML.replace("precision = \"f32\"\n", ""), "q.toml").unwrap();
        assert_eq!(absent.learner.precision, DEFAULT_PRECISION);
        let text = QUICK_TOML.replace("precision = \"f32\"", "precision = \"f64\"");
        let f64_set = Scenario::from_toml_str(&text, "q.toml").unwrap();
        assert_eq!(f64_set.learner.precision, Precision::F64);
        assert_ne!(f64_set.seedless_hash(), q.seedless_hash());
        assert!(serde_json::to_string(&q).unwrap().contains(r#""precision":"f32""#));
        let back: Scenario = serde_json::from_str(&serde_json::to_string(&f64_set).unwrap()).unwrap();
        assert_eq!(back, f64_set);
        let bad = QUICK_TOML.replace("precision = \"f32\"", "precision = \"f16\"");
        let err = Scenario::from_toml_str(&bad, "q.toml").unwrap_err().to_string();
        assert!(err.contains("q.toml:") && err.contains("learner.precision"), "{err}");
    }

    #[test]
    fn unknown_key_names_line_and_field() {
        let text = PAPER_TOML.replace("[vehicle.tyre_front]\n", "[vehicle.tyre_front]\nbogus = 1.0\n");
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("bogus"), "{err}");
        assert!(err.starts_with("x.toml:"), "{err}");
        let line = text.lines().position(|l| l.starts_with("bogus")).unwrap() + 1;
        assert!(err.contains(&format!(":{line}:")), "{err} (expected line {line})");
    }

    #[test]
    fn out_of_range_value_names_line_and_field() {
        let text = PAPER_TOML.replacen("mu = 1.0", "mu = -3.0", 1);
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        let line = text.lines().position(|l| l.trim_start().starts_with("mu = -3.0")).unwrap() + 1;
        assert!(err.contains("vehicle.tyre_front.mu"), "{err}");
        assert!(err.contains(&format!("x.toml:{line}:")), "{err} (expected line {line})");
    }

    #[test]
    fn syntax_error_names_line() {
        let text = "name = \"x\"\nseed = = 3\n";
        let err = Scenario::from_toml_str(text, "bad.toml").unwrap_err().to_string();
        assert!(err.starts_with("bad.toml:2:"), "{err}");
    }

    #[test]
    fn wrong_type_names_field() {
        let text = PAPER_TOML.replacen("seed = ", "seed = \"abc\" #", 1);
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("`seed`"), "{err}");
    }

    #[test]
    fn array_table_fields_are_located() {
        let text = "[a]\nx = 1\n[[a.s]]\nend = 1\n[[a.s]]\nend = 2\n";
        assert_eq!(locate_field(text, "a.s[1].end"), (6, 1));
        assert_eq!(locate_field(text, "a.x"), (2, 1));
    }

    #[test]
    fn speed_profiles_parse_and_evaluate() {
        assert_eq!(SpeedProfile::parse("constant").unwrap(), SpeedProfile::Constant);
        let s = SpeedProfile::parse("sine:2:100").unwrap();
        assert!((s.speed(10.0, 25.0, 200.0) - 12.0).abs() < 1e-12);
        let r = SpeedProfile::parse("ramp:-4").unwrap();
        assert!((r.speed(10.0, 100.0, 200.0) - 8.0).abs() < 1e-12);
        assert!(SpeedProfile::parse("sine:2").is_err());
        assert!(SpeedProfile::parse("warp").is_err());
    }
}
