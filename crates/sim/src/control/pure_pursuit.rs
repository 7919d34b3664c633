//! Pure pursuit from the rear axle.
//!
//! The rear axle R = CG - b (cos psi, sin psi) is projected on the road (arc length s_R); the
//! target T is the road point at s_R + Ld with the lookahead Ld = k vx + L0. With alpha the
//! bearing of T seen from R minus the heading psi (wrapped to (-pi, pi]) and Ld' = |T - R|,
//!
//! ```text
//! delta = atan(2 L sin(alpha) / Ld')
//! ```
//!
//! which is the steering angle of a kinematic bicycle whose rear axle drives the circle through
//! R (tangent to the heading) and T. The command is clamped to the actuator's +-max_steer.

use super::{Controller, Observation, SteerDecision};
use crate::road::wrap_angle;
use crate::vehicle::VehicleConfig;
use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

/// Pure pursuit: delta = atan(2 L sin(alpha) / Ld), Ld = gain * v + min_lookahead.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PurePursuitConfig {
    /// Lookahead gain k, s.
    pub gain: f64,
    /// Minimum lookahead L0, m.
    pub min_lookahead: f64,
}

impl PurePursuitConfig {
    /// Range checks under `[pure_pursuit]`.
    pub fn check(&self, c: &mut Checker) {
        c.range(self.gain, 0.0, 10.0, "pure_pursuit.gain");
        c.range(self.min_lookahead, 0.1, 100.0, "pure_pursuit.min_lookahead");
    }
}

/// Pure pursuit from the rear axle: delta = atan(2 L sin(alpha) / Ld), Ld = k v + L0.
#[derive(Debug, Clone)]
pub struct PurePursuit {
    pub cfg: PurePursuitConfig,
    /// Wheelbase L, m.
    pub wheelbase: f64,
    /// CG to rear axle, m.
    pub cg_to_rear: f64,
    /// Steering saturation, rad.
    pub max_steer: f64,
}

impl PurePursuit {
    pub fn new(cfg: &PurePursuitConfig, vehicle: &VehicleConfig) -> Self {
        PurePursuit {
            cfg: cfg.clone(),
            wheelbase: vehicle.cg_to_front + vehicle.cg_to_rear,
            cg_to_rear: vehicle.cg_to_rear,
            max_steer: vehicle.steering.max_angle,
        }
    }

    /// Lookahead distance Ld = k max(vx, 0) + L0, m.
    pub fn lookahead(&self, vx: f64) -> f64 {
        self.cfg.gain * vx.max(0.0) + self.cfg.min_lookahead
    }
}

/// Pure-pursuit steering angle (unclamped), rad.
///
/// `rear_axle`: rear-axle position (world), `psi`: heading, `target`: target point (world),
/// `wheelbase`: L. Returns atan(2 L sin(alpha) / Ld) where alpha = wrap(bearing(target) - psi)
/// and Ld = |target - rear_axle|; 0 when the target coincides with the rear axle.
pub fn pure_pursuit_angle(rear_axle: [f64; 2], psi: f64, target: [f64; 2], wheelbase: f64) -> f64 {
    let dx = target[0] - rear_axle[0];
    let dy = target[1] - rear_axle[1];
    let ld = dx.hypot(dy);
    if ld <= 1e-9 {
        return 0.0;
    }
    let alpha = wrap_angle(dy.atan2(dx) - psi);
    (2.0 * wheelbase * alpha.sin() / ld).atan()
}

impl Controller for PurePursuit {
    fn name(&self) -> &str {
        "pp"
    }

    fn reset(&mut self) {}

    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let st = obs.state;
        let b = self.cg_to_rear;
        let rear = [st.x - b * st.psi.cos(), st.y - b * st.psi.sin()];
        let s_rear = obs.road.project(rear[0], rear[1], Some(obs.projection.s - b)).s;
        let target = obs.road.sample(s_rear + self.lookahead(st.vx));
        let target = [target.x, target.y];
        let delta =
            pure_pursuit_angle(rear, st.psi, target, self.wheelbase).clamp(-self.max_steer, self.max_steer);
        SteerDecision { delta_cmd: delta, preview: Some(target), solve: None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: f64 = 3.0;

    #[test]
    fn circle_chord_gives_atan_l_over_r() {
        // Rear axle on a circle of radius R centred at (cx, cy), heading tangent (CCW = left
        // turn); target on the same circle at chord Ld.
        for &(r, ld, theta0) in &[(15.0, 5.0, 0.3), (30.0, 7.0, -2.0), (100.0, 3.0, 2.9)] {
            let (cx, cy) = (4.0, -7.0);
            let rear = [cx + r * f64::cos(theta0), cy + r * f64::sin(theta0)];
            let psi = theta0 + std::f64::consts::FRAC_PI_2;
            let dtheta = 2.0 * (ld / (2.0 * r)).asin();
            let target = [cx + r * f64::cos(theta0 + dtheta), cy + r * f64::sin(theta0 + dtheta)];
            let d = pure_pursuit_angle(rear, psi, target, L);
            assert!((d - (L / r).atan()).abs() < 1e-9, "R {r}: {d}");
            // The mirrored (clockwise) circle gives the negative angle.
            let rear_m = [cx + r * f64::cos(theta0), cy + r * f64::sin(theta0)];
            let psi_m = theta0 - std::f64::consts::FRAC_PI_2;
            let target_m = [cx + r * f64::cos(theta0 - dtheta), cy + r * f64::sin(theta0 - dtheta)];
            let dm = pure_pursuit_angle(rear_m, psi_m, target_m, L);
            assert!((dm + (L / r).atan()).abs() < 1e-9, "R {r} mirrored: {dm}");
        }
    }

    #[test]
    fn straight_ahead_is_zero_and_left_is_positive() {
        let psi: f64 = 0.7;
        let rear = [1.0, 2.0];
        let ahead = [rear[0] + 5.0 * psi.cos(), rear[1] + 5.0 * psi.sin()];
        assert!(pure_pursuit_angle(rear, psi, ahead, L).abs() < 1e-12);
        // Left of the heading: rotate the heading by +0.2 rad.
        let left = [rear[0] + 5.0 * (psi + 0.2).cos(), rear[1] + 5.0 * (psi + 0.2).sin()];
        assert!(pure_pursuit_angle(rear, psi, left, L) > 0.0);
        let right = [rear[0] + 5.0 * (psi - 0.2).cos(), rear[1] + 5.0 * (psi - 0.2).sin()];
        assert!(pure_pursuit_angle(rear, psi, right, L) < 0.0);
        // Degenerate target at the rear axle.
        assert_eq!(pure_pursuit_angle(rear, psi, rear, L), 0.0);
    }

    #[test]
    fn angle_wrapping_across_pi() {
        // Heading just below +pi, target just "above" it (bearing near -pi): a small left turn.
        let psi = std::f64::consts::PI - 0.05;
        let target = [10.0 * (psi + 0.1).cos(), 10.0 * (psi + 0.1).sin()];
        let d = pure_pursuit_angle([0.0, 0.0], psi, target, L);
        let expected = (2.0 * L * 0.1f64.sin() / 10.0).atan();
        assert!((d - expected).abs() < 1e-12, "{d} vs {expected}");
    }
}
