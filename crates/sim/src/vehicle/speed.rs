//! PI speed controller.
//!
//! e = v_ref - vx, a = clamp(kp e + ki I, -max_decel, max_accel), I = int e dt with
//! conditional-integration anti-windup: the integral is frozen whenever the unclamped command
//! would be saturated and integrating would push it further into saturation. The force request
//! is F = m a + F_res, where F_res is the resistance feed-forward supplied by the caller
//! (normally [`Plant::resistance`](super::Plant::resistance) at the current speed).

use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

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

impl SpeedControlConfig {
    /// Range checks under `[speed_control]`.
    pub fn check(&self, c: &mut Checker) {
        c.range(self.kp, 0.0, 100.0, "speed_control.kp");
        c.range(self.ki, 0.0, 100.0, "speed_control.ki");
        c.range(self.max_accel, 0.01, 30.0, "speed_control.max_accel");
        c.range(self.max_decel, 0.01, 30.0, "speed_control.max_decel");
    }
}

/// PI speed controller: a = kp (v_ref - v) + ki int (v_ref - v) dt, clamped, with
/// anti-windup; force = m a + resistance feed-forward.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpeedController {
    pub cfg: SpeedControlConfig,
    pub integral: f64,
}

impl SpeedController {
    pub fn new(cfg: &SpeedControlConfig) -> Self {
        SpeedController { cfg: cfg.clone(), integral: 0.0 }
    }

    /// Clears the integral state.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// Commanded acceleration, m/s^2, for one control period `dt`; updates the integral.
    pub fn acceleration(&mut self, v_ref: f64, vx: f64, dt: f64) -> f64 {
        let c = &self.cfg;
        let (lo, hi) = (-c.max_decel, c.max_accel);
        let e = v_ref - vx;
        let candidate = self.integral + e * dt;
        let unclamped = c.kp * e + c.ki * candidate;
        let winding_up = (unclamped > hi && e > 0.0) || (unclamped < lo && e < 0.0);
        if !winding_up && candidate.is_finite() {
            self.integral = candidate;
        }
        (c.kp * e + c.ki * self.integral).clamp(lo, hi)
    }

    /// Longitudinal force request, N, for one control period `dt`.
    pub fn force(&mut self, v_ref: f64, vx: f64, dt: f64, mass: f64, resistance: f64) -> f64 {
        mass * self.acceleration(v_ref, vx, dt) + resistance
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctl() -> SpeedController {
        SpeedController::new(&crate::testing::paper().speed_control)
    }

    #[test]
    fn proportional_and_integral_action() {
        let mut c = ctl();
        let (kp, ki) = (c.cfg.kp, c.cfg.ki);
        let a = c.acceleration(10.0, 9.5, 0.02);
        assert!((a - (kp * 0.5 + ki * 0.01)).abs() < 1e-12, "a {a}");
        assert!((c.integral - 0.01).abs() < 1e-15);
        // At zero error only the feed-forward and the integral remain.
        let f = c.force(10.0, 10.0, 0.02, 2000.0, 300.0);
        assert!((f - (2000.0 * ki * 0.01 + 300.0)).abs() < 1e-9, "f {f}");
    }

    #[test]
    fn clamps_and_does_not_wind_up() {
        let mut c = ctl();
        for _ in 0..1000 {
            let a = c.acceleration(30.0, 0.0, 0.02);
            assert_eq!(a, c.cfg.max_accel);
        }
        assert_eq!(c.integral, 0.0, "integral wound up while saturated");
        for _ in 0..1000 {
            assert_eq!(c.acceleration(0.0, 30.0, 0.02), -c.cfg.max_decel);
        }
        assert_eq!(c.integral, 0.0);
        // Unwinding is always allowed: saturated high by a large integral, a negative error
        // still reduces it.
        c.integral = 100.0;
        assert_eq!(c.acceleration(10.0, 11.0, 0.02), c.cfg.max_accel);
        assert!((c.integral - (100.0 - 0.02)).abs() < 1e-12, "{}", c.integral);
    }

    #[test]
    fn deterministic_and_serialisable() {
        let mut a = ctl();
        let mut b = ctl();
        for k in 0..50 {
            let v = 5.0 + 0.1 * k as f64;
            assert_eq!(a.force(10.0, v, 0.02, 2000.0, 100.0), b.force(10.0, v, 0.02, 2000.0, 100.0));
        }
        let json = serde_json::to_string(&a).unwrap();
        let back: SpeedController = serde_json::from_str(&json).unwrap();
        assert_eq!(back, a);
        a.reset();
        assert_eq!(a.integral, 0.0);
    }
}
