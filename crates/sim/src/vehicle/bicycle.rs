//! Linear single-track (bicycle) model built from the plant's parameters.
//!
//! Lateral dynamics at constant forward speed vx with small angles (Rajamani, ch. 2):
//!
//! m (vy' + vx r) = Fyf + Fyr,  Iz r' = a Fyf - b Fyr,
//! Fyf = Cf (delta - (vy + a r) / vx),  Fyr = Cr (-(vy - b r) / vx),
//!
//! where Cf, Cr are the axle cornering stiffnesses (both tyres of an axle). They are taken
//! from the magic-formula slope at the static wheel load: Cf = 2 B_f C_f mu_f m g b / (2 L),
//! Cr = 2 B_r C_r mu_r m g a / (2 L).
//!
//! Steady state: r = vx delta / (L + K vx^2), with the understeer gradient
//! K = (m / L) (b / Cf - a / Cr) in rad per m/s^2 (K > 0: understeer).

use super::GRAVITY;
use crate::vehicle::VehicleConfig;

/// Linear bicycle parameters; axle cornering stiffnesses from the tyre slope at static load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearBicycle {
    pub mass: f64,
    pub yaw_inertia: f64,
    pub a: f64,
    pub b: f64,
    /// Front axle cornering stiffness (both tyres), N/rad.
    pub cf: f64,
    /// Rear axle cornering stiffness (both tyres), N/rad.
    pub cr: f64,
}

impl LinearBicycle {
    /// Cf = 2 cornering_stiffness(front tyre, m g b / (2 L)),
    /// Cr = 2 cornering_stiffness(rear tyre, m g a / (2 L)).
    pub fn from_config(cfg: &VehicleConfig) -> Self {
        let (m, a, b) = (cfg.mass, cfg.cg_to_front, cfg.cg_to_rear);
        let l = a + b;
        let fz_front_wheel = m * GRAVITY * b / (2.0 * l);
        let fz_rear_wheel = m * GRAVITY * a / (2.0 * l);
        LinearBicycle {
            mass: m,
            yaw_inertia: cfg.yaw_inertia,
            a,
            b,
            cf: 2.0 * cfg.tyre_front.cornering_stiffness(fz_front_wheel),
            cr: 2.0 * cfg.tyre_rear.cornering_stiffness(fz_rear_wheel),
        }
    }

    /// Wheelbase L = a + b, m.
    pub fn wheelbase(&self) -> f64 {
        self.a + self.b
    }

    /// Understeer gradient K = (m / L) (b / Cf - a / Cr), rad per m/s^2.
    pub fn understeer_gradient(&self) -> f64 {
        self.mass / self.wheelbase() * (self.b / self.cf - self.a / self.cr)
    }

    /// Steady-state yaw rate r = vx delta / (L + K vx^2), rad/s, for road-wheel angle `delta`.
    pub fn steady_state_yaw_rate(&self, vx: f64, delta: f64) -> f64 {
        vx * delta / (self.wheelbase() + self.understeer_gradient() * vx * vx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_vehicle_is_mildly_understeering() {
        let cfg = crate::vehicle::presets::paper();
        let bike = LinearBicycle::from_config(&cfg);
        let k = bike.understeer_gradient();
        println!("Cf {:.1} N/rad, Cr {:.1} N/rad, K {k:.4e} rad/(m/s^2)", bike.cf, bike.cr);
        assert!(k > 0.0 && k < 0.005, "K {k}");
        assert!((bike.wheelbase() - 3.0).abs() < 1e-12);
        // Cf = 2 B C mu m g b / (2 L).
        let crate::vehicle::TyreConfig::LinearLoad(t) = &cfg.tyre_front else { panic!("the paper's car") };
        let cf = t.b * t.c * t.mu * cfg.mass * GRAVITY * cfg.cg_to_rear / 3.0;
        assert!((bike.cf - cf).abs() < 1e-6 * cf);
    }

    #[test]
    fn steady_state_yaw_rate_limits() {
        let bike = LinearBicycle::from_config(&crate::testing::paper().vehicle);
        // Low speed: kinematic r = vx delta / L.
        let r = bike.steady_state_yaw_rate(0.1, 0.1);
        assert!((r - 0.1 * 0.1 / 3.0).abs() < 1e-6);
        // Odd in delta; understeer lowers the yaw rate below kinematic at speed.
        assert_eq!(bike.steady_state_yaw_rate(20.0, -0.02), -bike.steady_state_yaw_rate(20.0, 0.02));
        assert!(bike.steady_state_yaw_rate(20.0, 0.02) < 20.0 * 0.02 / 3.0);
    }
}
