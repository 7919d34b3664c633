//! Online estimates of the axle cornering stiffnesses for the adaptive MPC (`mpc.model =
//! "adaptive"`): recursive least squares with forgetting on what a car's sensors give, the yaw
//! rate and the lateral acceleration.
//!
//! # Measurements
//!
//! At control steps k-1 and k, T apart, the estimator sees the states (vx, vy, r, delta: the
//! road-wheel angle). Over the interval, with the means `x_bar = (x_{k-1} + x_k) / 2`,
//!
//! ```text
//! r'  = (r_k - r_{k-1}) / T
//! a_y = (vy_k - vy_{k-1}) / T + vx_bar r_bar          (what an accelerometer reads)
//! Fyf = (m b a_y + Iz r') / L,    Fyr = (m a a_y - Iz r') / L      (the bicycle's two axles)
//! alpha_f = delta_bar - (vy_bar + a r_bar) / vx_bar,   alpha_r = -(vy_bar - b r_bar) / vx_bar
//! ```
//!
//! m, Iz, a, b are the prior car's (the MPC's nominal car: it does not know a changed mass or
//! CG, so the estimates are the stiffnesses that make *its* bicycle match what it measures).
//!
//! # Recursive least squares
//!
//! Per axle, the scalar model `y = phi theta` with `y = F / C0`, `phi = alpha`, and
//! `theta = C / C0` (C0 the prior's stiffness, so theta starts at 1), forgetting factor lambda:
//!
//! ```text
//! K     = P phi / (lambda + phi^2 P)
//! theta = theta + K (y - phi theta)
//! P     = (P - K phi P) / lambda
//! ```
//!
//! It minimises `sum_i lambda^(n-i) (y_i - phi_i theta)^2 + lambda^n (theta - 1)^2 / P0`, with
//! P0 = 1 / (0.01 rad)^2: the prior weighs as one measurement at a slip of 0.01 rad. An axle is
//! updated only when `|alpha| >= mpc.adaptive_min_slip` and vx >= 3 m/s (on a straight the
//! ratio F / alpha is noise, and forgetting without information would blow P up); theta stays
//! in [0.2, 5] (a guard, not a model). `reset` (a new episode) returns to the prior.

use crate::vehicle::VehicleState;
use crate::vehicle::bicycle::LinearBicycle;

/// P0: the prior weighs as one measurement at this slip angle, rad.
pub const PRIOR_SLIP: f64 = 0.01;
/// Below this speed no update, m/s.
pub const MIN_UPDATE_SPEED: f64 = 3.0;
/// The estimate's guard band, relative to the prior.
pub const THETA_RANGE: (f64, f64) = (0.2, 5.0);

/// What the estimator keeps of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    vx: f64,
    vy: f64,
    r: f64,
    delta: f64,
}

impl Sample {
    fn of(s: &VehicleState) -> Self {
        Sample { vx: s.vx, vy: s.vy, r: s.r, delta: s.delta }
    }
}

/// One axle's scalar RLS state: theta = C / C0 and its P.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxleRls {
    theta: f64,
    p: f64,
    updates: u64,
}

impl AxleRls {
    const PRIOR: AxleRls = AxleRls { theta: 1.0, p: 1.0 / (PRIOR_SLIP * PRIOR_SLIP), updates: 0 };

    /// One RLS step on `y = phi theta` with forgetting `lambda` (module docs).
    fn update(&mut self, phi: f64, y: f64, lambda: f64) {
        let k = self.p * phi / (lambda + phi * phi * self.p);
        self.theta = (self.theta + k * (y - phi * self.theta)).clamp(THETA_RANGE.0, THETA_RANGE.1);
        self.p = (self.p - k * phi * self.p) / lambda;
        self.updates += 1;
    }
}

/// The adaptive MPC's estimate of the axle cornering stiffnesses (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessEstimator {
    prior: LinearBicycle,
    forgetting: f64,
    min_slip: f64,
    front: AxleRls,
    rear: AxleRls,
    prev: Option<Sample>,
}

impl StiffnessEstimator {
    /// Starting at `prior`'s stiffnesses, forgetting factor `forgetting` in (0, 1], updates at
    /// slips of at least `min_slip` rad.
    pub fn new(prior: &LinearBicycle, forgetting: f64, min_slip: f64) -> Self {
        StiffnessEstimator {
            prior: *prior,
            forgetting,
            min_slip,
            front: AxleRls::PRIOR,
            rear: AxleRls::PRIOR,
            prev: None,
        }
    }

    /// Back to the prior (a new episode).
    pub fn reset(&mut self) {
        *self = StiffnessEstimator::new(&self.prior, self.forgetting, self.min_slip);
    }

    /// The state at a control step, `dt` after the previous one.
    pub fn observe(&mut self, state: &VehicleState, dt: f64) {
        let now = Sample::of(state);
        let Some(prev) = self.prev.replace(now) else { return };
        let p = &self.prior;
        let mean = |f: fn(&Sample) -> f64| 0.5 * (f(&prev) + f(&now));
        let (vx, vy, r, delta) = (mean(|s| s.vx), mean(|s| s.vy), mean(|s| s.r), mean(|s| s.delta));
        if !(dt > 0.0 && vx >= MIN_UPDATE_SPEED) {
            return;
        }
        let r_dot = (now.r - prev.r) / dt;
        let ay = (now.vy - prev.vy) / dt + vx * r;
        let l = p.wheelbase();
        let fyf = (p.mass * p.b * ay + p.yaw_inertia * r_dot) / l;
        let fyr = (p.mass * p.a * ay - p.yaw_inertia * r_dot) / l;
        let alpha_f = delta - (vy + p.a * r) / vx;
        let alpha_r = -(vy - p.b * r) / vx;
        for (axle, alpha, force, c0) in
            [(&mut self.front, alpha_f, fyf, p.cf), (&mut self.rear, alpha_r, fyr, p.cr)]
        {
            if alpha.abs() >= self.min_slip && force.is_finite() {
                axle.update(alpha, force / c0, self.forgetting);
            }
        }
    }

    /// The prior's bicycle with the estimated stiffnesses (Cf, Cr).
    pub fn model(&self) -> LinearBicycle {
        LinearBicycle {
            cf: self.front.theta * self.prior.cf,
            cr: self.rear.theta * self.prior.cr,
            ..self.prior
        }
    }

    /// Updates taken per axle (front, rear).
    pub fn updates(&self) -> (u64, u64) {
        (self.front.updates, self.rear.updates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::plant::{Plant, PlantInput};
    use crate::vehicle::{TyreConfig, presets};

    /// The steering of the test drives, rad at time t: two sines.
    fn steer(t: f64) -> f64 {
        use std::f64::consts::PI;
        0.03 * (2.0 * PI * 0.4 * t).sin() + 0.015 * (2.0 * PI * 1.1 * t).sin()
    }

    /// A drive at 10 m/s, `seconds` long, fed to the estimator every 20 ms; `step(state, t, dt)`
    /// advances the truth by one control period from time t.
    fn drive(
        est: &mut StiffnessEstimator,
        seconds: f64,
        mut step: impl FnMut(&mut VehicleState, f64, f64),
    ) -> VehicleState {
        let control = 0.02;
        let mut s = VehicleState { vx: 10.0, ..VehicleState::default() };
        for k in 0..(seconds / control) as usize {
            est.observe(&s, control);
            step(&mut s, k as f64 * control, control);
        }
        s
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// On the linear bicycle itself (integrated finely), from priors 40 % low and 50 % high,
    /// the estimates converge to the true stiffnesses (measured: within 0.16 % after 20 s; the
    /// rest is the interval means' O(T^2)).
    #[test]
    fn converges_on_the_linear_bicycle() {
        let truth = LinearBicycle::from_config(&presets::paper());
        for scale in [0.6, 1.5] {
            let prior = LinearBicycle { cf: scale * truth.cf, cr: scale * truth.cr, ..truth };
            let mut est = StiffnessEstimator::new(&prior, 0.99, 0.002);
            drive(&mut est, 20.0, |s, t, dt| {
                let n = 100;
                let h = dt / n as f64;
                for i in 0..n {
                    let delta = steer(t + (i as f64 + 0.5) * h);
                    let af = delta - (s.vy + truth.a * s.r) / s.vx;
                    let ar = -(s.vy - truth.b * s.r) / s.vx;
                    let (ff, fr) = (truth.cf * af, truth.cr * ar);
                    s.vy += h * ((ff + fr) / truth.mass - s.vx * s.r);
                    s.r += h * (truth.a * ff - truth.b * fr) / truth.yaw_inertia;
                }
                s.delta = steer(t + dt);
            });
            let m = est.model();
            assert!(
                rel(m.cf, truth.cf) < 0.005 && rel(m.cr, truth.cr) < 0.005,
                "{scale}: {m:?} vs {truth:?}"
            );
            let (f, r) = est.updates();
            assert!(f > 500 && r > 500, "{f} {r}");
        }
    }

    /// On the dual-track plant with tyres made linear over the slips driven (B / 20, mu x 20:
    /// the same slope B C mu Fz), the estimates converge to the bicycle's static-load slopes
    /// (measured: 1.0 % front, 0.4 % rear; the dual track is not exactly a bicycle: the front
    /// forces turn with the wheels, the drive force has a lateral part).
    #[test]
    fn converges_on_the_dual_track_plant_with_linear_tyres() {
        let mut car = presets::paper();
        for tyre in [&mut car.tyre_front, &mut car.tyre_rear] {
            let TyreConfig::LinearLoad(t) = tyre else { panic!("the paper car's tyres") };
            t.b /= 20.0;
            t.mu *= 20.0;
        }
        let truth = LinearBicycle::from_config(&car);
        let prior = LinearBicycle { cf: 0.6 * truth.cf, cr: 1.4 * truth.cr, ..truth };
        let mut est = StiffnessEstimator::new(&prior, 0.99, 0.002);
        let plant = Plant::new(&car, 1.0);
        let end = drive(&mut est, 20.0, |s, t, dt| {
            // Hold the speed: the drive force balances the resistance.
            let u = PlantInput { delta_cmd: steer(t), force_cmd: plant.resistance(s.vx) };
            for _ in 0..10 {
                plant.step(s, &u, dt / 10.0);
            }
        });
        assert!((end.vx - 10.0).abs() < 0.5, "{end:?}");
        let m = est.model();
        assert!(rel(m.cf, truth.cf) < 0.02 && rel(m.cr, truth.cr) < 0.02, "{m:?} vs {truth:?}");
    }

    /// Without slip (a straight) nothing is learned, and `reset` returns to the prior.
    #[test]
    fn no_excitation_no_update_and_reset_returns_to_the_prior() {
        let prior = LinearBicycle::from_config(&presets::paper());
        let mut est = StiffnessEstimator::new(&prior, 0.99, 0.002);
        drive(&mut est, 5.0, |s, _, _| s.delta = 0.0);
        assert_eq!((est.updates(), est.model()), ((0, 0), prior));
        let fresh = StiffnessEstimator::new(&prior, 0.99, 0.002);
        drive(&mut est, 5.0, |s, t, _| {
            s.delta = steer(t);
            s.r = 0.5 * s.delta;
        });
        assert_ne!(est, fresh);
        est.reset();
        assert_eq!(est, fresh);
    }
}
