//! The car's settings (`[vehicle]` of a scenario, or a preset) and their checks.

use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

use super::tyre::TyreConfig;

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
    /// Front tyres ([`crate::vehicle::tyre`]).
    pub tyre_front: TyreConfig,
    /// Rear tyres ([`crate::vehicle::tyre`]).
    pub tyre_rear: TyreConfig,
    /// The front axle's share of the lateral load transfer (roll-stiffness distribution), in
    /// [0, 1]; absent: the static-load share `b / L`. With a load-sensitive tyre a larger front
    /// share makes the car understeer more.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_stiffness_front: Option<f64>,
    /// How the tyres' cornering stiffness follows the road's friction f: it becomes f^k Ky
    /// with this k in [0, 1] (absent: 0, the slope is kept and only the grip falls). See
    /// [`crate::vehicle::plant`], "Road friction".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_slope_exponent: Option<f64>,
    /// Steering actuator.
    pub steering: SteeringConfig,
    /// The preset these values started from (`vehicle = "name"`, [`crate::vehicle::presets`]);
    /// absent for a car typed in full.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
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

impl VehicleConfig {
    /// The exponent k of the cornering stiffness's friction scaling f^k (default 0).
    pub fn friction_slope_exponent(&self) -> f64 {
        self.friction_slope_exponent.unwrap_or(0.0)
    }

    /// The grip limit `mu g` of the car on a road of relative friction 1, m/s^2: the lower of
    /// the front and rear tyres' friction coefficient at the static wheel load `Fz = m g / 4`,
    /// times `g`. A steady turn of curvature `kappa` at speed `v` needs `v^2 |kappa| <= f mu g`
    /// on a road of relative friction `f`.
    pub fn grip_limit(&self) -> f64 {
        let fz = self.mass * super::GRAVITY / 4.0;
        self.tyre_front.mu(fz).min(self.tyre_rear.mu(fz)) * super::GRAVITY
    }

    /// Range checks of a car; `p` is its field path (`vehicle`, `evaluation.tests[0].vehicle`).
    pub fn check(&self, c: &mut Checker, p: &str) {
        let v = self;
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
            t.check(c, &format!("{p}.{name}"));
        }
        if let Some(share) = v.roll_stiffness_front {
            c.range(share, 0.0, 1.0, &format!("{p}.roll_stiffness_front"));
        }
        if let Some(k) = v.friction_slope_exponent {
            c.range(k, 0.0, 1.0, &format!("{p}.friction_slope_exponent"));
        }
        c.range(v.steering.time_constant, 1e-4, 2.0, &format!("{p}.steering.time_constant"));
        c.range(v.steering.max_rate, 1e-3, 20.0, &format!("{p}.steering.max_rate"));
        c.range(v.steering.max_angle, 1e-3, 1.2, &format!("{p}.steering.max_angle"));
    }
}
