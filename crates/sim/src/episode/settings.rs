//! An episode's settings: the integration and control timing (`[simulation]`), when an
//! episode fails (`[failure]`), and the range of reference speeds.

use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

/// Reference speeds a scenario or a script may ask for, m/s (inclusive bounds): slow enough
/// for a walking-pace run, fast enough to fail every turn, and never an episode without end.
pub const SPEED_RANGE: [f64; 2] = [0.5, 60.0];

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
    /// What "off-road" means on a road with widths (e.g. one read from a road file): leaving
    /// the drivable width (`"widths"`, the default) or `|e_y| > max_abs_ey` as on a road without them.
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

impl SimulationConfig {
    /// Range checks under `[simulation]`.
    pub fn check(&self, c: &mut Checker) {
        let s = self;
        c.range(s.dt, 1e-5, 0.05, "simulation.dt");
        c.range(s.control_period, 1e-4, 1.0, "simulation.control_period");
        c.check(
            s.control_period >= s.dt
                && ((s.control_period / s.dt) - (s.control_period / s.dt).round()).abs() < 1e-6,
            "simulation.control_period",
            "must be a whole multiple of simulation.dt",
        );
        c.range(s.min_slip_speed, 0.01, 10.0, "simulation.min_slip_speed");
    }
}

impl FailureConfig {
    /// Range checks under `[failure]`.
    pub fn check(&self, c: &mut Checker) {
        c.range(self.max_abs_ey, 0.01, 100.0, "failure.max_abs_ey");
        c.range(self.max_sideslip, 0.01, 1.5, "failure.max_sideslip");
        c.range(self.timeout_factor, 1.0, 100.0, "failure.timeout_factor");
    }
}
