//! Steady-state cornering of the plant: the handling diagram a vehicle engineer reads.
//!
//! At forward speed `vx` and road-wheel angle `delta` (the actuator settled, `delta_cmd =
//! delta`) the steady state is the `(vy, r, F)` at which the plant's `vx' = vy' = r' = 0` (`F`
//! the longitudinal force that holds the speed). It is found by Newton's method on the plant's
//! own derivative ([`Plant::derivative`]) with a finite-difference Jacobian, so each point is an
//! exact equilibrium of the dual-track model (load transfer and tyres included), not a
//! transient: a steady-state ramp steer. The handling diagram plots
//!
//! ```text
//! delta - delta_A   against   ay = vx r,      delta_A = L r / vx   (Ackermann: L / R)
//! ```
//!
//! whose slope is the understeer gradient: `K = (m / L) (b / Cf - a / Cr)` of the linear
//! bicycle at small `ay` ([`super::LinearBicycle::understeer_gradient`]), growing with `ay`
//! as the tyres saturate and, with load-sensitive tyres, as the load transfer takes stiffness
//! from each axle.

use nalgebra::{Matrix3, Vector3};

use super::plant::{Plant, PlantInput, VehicleState};

/// One steady state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SteadyState {
    /// Road-wheel angle, rad.
    pub delta: f64,
    /// Lateral velocity, m/s.
    pub vy: f64,
    /// Yaw rate, rad/s.
    pub r: f64,
    /// Lateral acceleration `vx r`, m/s^2.
    pub ay: f64,
    /// `delta - L r / vx`, rad.
    pub delta_minus_ackermann: f64,
    /// Sideslip `atan(vy / vx)`, rad.
    pub sideslip: f64,
}

/// The steady state at `vx` and `delta`, starting Newton's method from `guess` (`vy`, `r`,
/// `F`); `None` if it does not converge (beyond the tyres' limit there is none).
pub fn steady_state(plant: &Plant, vx: f64, delta: f64, guess: [f64; 3]) -> Option<(SteadyState, [f64; 3])> {
    let residual = |z: &Vector3<f64>| {
        let s = VehicleState { vx, vy: z[0], r: z[1], delta, ..VehicleState::default() };
        let d = plant.derivative(&s, &PlantInput { delta_cmd: delta, force_cmd: z[2] });
        Vector3::new(d.vx, d.vy, d.r)
    };
    let mut z = Vector3::from(guess);
    let steps = [1e-7, 1e-7, 1e-3];
    for _ in 0..60 {
        let f = residual(&z);
        if f.iter().all(|v| v.abs() < 1e-11) {
            let (vy, r) = (z[0], z[1]);
            let l = plant.wheelbase();
            let point = SteadyState {
                delta,
                vy,
                r,
                ay: vx * r,
                delta_minus_ackermann: delta - l * r / vx,
                sideslip: (vy / vx).atan(),
            };
            return Some((point, [z[0], z[1], z[2]]));
        }
        let mut j = Matrix3::zeros();
        for k in 0..3 {
            let mut zp = z;
            zp[k] += steps[k];
            let col = (residual(&zp) - f) / steps[k];
            j.set_column(k, &col);
        }
        let dz = j.lu().solve(&(-f))?;
        z += dz;
        if !z.iter().all(|v| v.is_finite()) || z[0].abs() > vx {
            return None;
        }
    }
    None
}

/// The handling diagram at speed `vx`: steady states for road-wheel angles `step, 2 step,
/// ...` while they exist (at most `max_delta`), each started from the last.
pub fn ramp_steer(plant: &Plant, vx: f64, step: f64, max_delta: f64) -> Vec<SteadyState> {
    let mut out = Vec::new();
    let mut guess = [0.0, 0.0, plant.resistance(vx)];
    let mut k = 1;
    while k as f64 * step <= max_delta {
        match steady_state(plant, vx, k as f64 * step, guess) {
            Some((p, z)) => {
                out.push(p);
                guess = z;
            }
            None => break,
        }
        k += 1;
    }
    out
}

/// The slope `d(delta - delta_A) / d ay` of a handling diagram at `ay` (linear interpolation
/// between the neighbouring points' secant slopes); `None` outside the diagram.
pub fn understeer_at(points: &[SteadyState], ay: f64) -> Option<f64> {
    let i = points.windows(2).position(|w| w[0].ay <= ay && ay <= w[1].ay)?;
    let (p, q) = (points[i], points[i + 1]);
    Some((q.delta_minus_ackermann - p.delta_minus_ackermann) / (q.ay - p.ay))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{LinearBicycle, VehicleConfig, presets};

    fn diagram(car: &VehicleConfig) -> Vec<SteadyState> {
        ramp_steer(&Plant::new(car, 1.0), 20.0, 0.0005, 0.2)
    }

    /// The car without drag and rolling resistance: at steady state no drive force is needed,
    /// so none is split over the wheels.
    fn coasting(car: VehicleConfig) -> VehicleConfig {
        VehicleConfig { drag_rho_cd_a: 0.0, rolling_resistance: 0.0, ..car }
    }

    /// At small lateral acceleration the plant's understeer gradient is the linear bicycle's
    /// (static-load axle stiffnesses), for the linear and the load-sensitive tyres alike, when
    /// no drive force is needed (the plant splits a drive force over the wheels by their load,
    /// so in a turn the outer wheels push harder: a yaw moment into the turn that lowers the
    /// understeer gradient of the paper car at 20 m/s by about 7 %; measured below).
    #[test]
    fn the_slope_at_small_ay_is_the_linear_understeer_gradient() {
        for car in [presets::paper(), presets::paper_load_sensitive()] {
            let with_resistance = understeer_at(&diagram(&car), 0.3).unwrap();
            let car = coasting(car);
            let k = LinearBicycle::from_config(&car).understeer_gradient();
            assert!(with_resistance < k && with_resistance > 0.85 * k, "{with_resistance:e} vs {k:e}");
            let d = diagram(&car);
            let slope = understeer_at(&d, 0.3).unwrap();
            assert!((slope - k).abs() <= 0.02 * k, "slope {slope:e} vs K {k:e}");
            // Every point is an equilibrium: the derivative vanishes there.
            let p = Plant::new(&car, 1.0);
            let s = VehicleState {
                vx: 20.0,
                vy: d[10].vy,
                r: d[10].r,
                delta: d[10].delta,
                ..VehicleState::default()
            };
            let (_, z) = steady_state(&p, 20.0, d[10].delta, [d[10].vy, d[10].r, 0.0]).unwrap();
            let der = p.derivative(&s, &PlantInput { delta_cmd: d[10].delta, force_cmd: z[2] });
            assert!(der.vy.abs() < 1e-9 && der.r.abs() < 1e-9);
        }
    }

    /// With load-sensitive tyres the load transfer takes stiffness from each axle: the
    /// understeer gradient grows with the lateral acceleration, and moving the roll stiffness
    /// to the front raises it (measured, coasting at 20 m/s and 5 m/s^2: 2.2e-3 rad/(m/s^2) with
    /// 70 % of it on the front axle, about 0 with 30 %). With tyres linear in the load where the
    /// load goes acts only through the steered wheels' geometry (1.35e-3 against 1.22e-3).
    #[test]
    fn load_transfer_shapes_the_handling_only_with_load_sensitive_tyres() {
        let mf = presets::paper_load_sensitive();
        let d = diagram(&mf);
        let (low, high) = (understeer_at(&d, 0.5).unwrap(), understeer_at(&d, 5.0).unwrap());
        assert!(high > low * 1.1, "K at 5 m/s^2 {high:e} vs at 0.5 {low:e}");
        let with_front_share =
            |car: &VehicleConfig, share| VehicleConfig { roll_stiffness_front: Some(share), ..car.clone() };
        let front = diagram(&with_front_share(&mf, 0.7));
        let rear = diagram(&with_front_share(&mf, 0.3));
        let (kf, kr) = (understeer_at(&front, 5.0).unwrap(), understeer_at(&rear, 5.0).unwrap());
        assert!(kf > kr, "front share 0.7: {kf:e}, 0.3: {kr:e}");
        let lin = coasting(presets::paper());
        let (a, b) = (diagram(&with_front_share(&lin, 0.7)), diagram(&with_front_share(&lin, 0.3)));
        let (ka, kb) = (understeer_at(&a, 5.0).unwrap(), understeer_at(&b, 5.0).unwrap());
        let mf = coasting(mf);
        let (front, rear) = (diagram(&with_front_share(&mf, 0.7)), diagram(&with_front_share(&mf, 0.3)));
        let (kf, kr) = (understeer_at(&front, 5.0).unwrap(), understeer_at(&rear, 5.0).unwrap());
        assert!(kf - kr > 3.0 * (ka - kb).abs(), "load-sensitive: {kf:e} vs {kr:e}; linear {ka:e} vs {kb:e}");
    }
}
