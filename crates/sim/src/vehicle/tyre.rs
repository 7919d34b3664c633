//! Pacejka magic-formula lateral tyre.
//!
//! Fy(a) = D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz.
//!
//! Sign convention: a positive slip angle (wheel heading to the left of its velocity) gives a
//! positive (leftward, ISO 8855) lateral force. The formula is odd in the slip angle and linear
//! in the load, so the cornering stiffness dFy/da at a = 0 is B C mu Fz.

use crate::vehicle::TyreConfig;

/// Lateral force, N: Fy = D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz.
///
/// `slip_angle` in rad, `fz` the normal load in N; a negative (or NaN) load is clamped to 0
/// (a wheel off the ground carries no force).
#[inline]
pub fn lateral_force(tyre: &TyreConfig, slip_angle: f64, fz: f64) -> f64 {
    let d = tyre.mu * fz.max(0.0);
    let ba = tyre.b * slip_angle;
    let phi = ba - tyre.e * (ba - ba.atan());
    d * (tyre.c * phi.atan()).sin()
}

/// Cornering stiffness at load fz: dFy/da at a = 0 = B C D = B C mu Fz, N/rad.
pub fn cornering_stiffness(tyre: &TyreConfig, fz: f64) -> f64 {
    tyre.b * tyre.c * tyre.mu * fz
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tyre() -> TyreConfig {
        crate::testing::paper().vehicle.tyre_front
    }

    #[test]
    fn zero_force_at_zero_slip() {
        let t = tyre();
        assert_eq!(lateral_force(&t, 0.0, 5000.0), 0.0);
    }

    #[test]
    fn odd_symmetry_and_sign() {
        let t = tyre();
        for &a in &[1e-4, 0.01, 0.05, 0.1, 0.2, 0.5, 1.0] {
            let fp = lateral_force(&t, a, 5000.0);
            let fm = lateral_force(&t, -a, 5000.0);
            assert!(fp > 0.0, "positive slip must give positive force at a = {a}");
            assert_eq!(fp, -fm, "odd symmetry at a = {a}");
        }
    }

    #[test]
    fn slope_at_zero_is_bcd() {
        let t = crate::testing::paper().vehicle.tyre_rear;
        let fz = 4500.0;
        let h = 1e-6;
        let fd = (lateral_force(&t, h, fz) - lateral_force(&t, -h, fz)) / (2.0 * h);
        let exact = cornering_stiffness(&t, fz);
        assert!((exact - t.b * t.c * t.mu * fz).abs() < 1e-9);
        let rel = (fd - exact).abs() / exact;
        assert!(rel < 1e-6, "slope {fd} vs B C mu Fz {exact} (rel {rel:e})");
    }

    #[test]
    fn peak_is_near_mu_fz() {
        let t = tyre();
        let fz = 5000.0;
        let (mut peak, mut at) = (0.0_f64, 0.0);
        for i in 1..=2000 {
            let a = i as f64 * 0.0005; // up to 1 rad
            let f = lateral_force(&t, a, fz);
            if f > peak {
                peak = f;
                at = a;
            }
        }
        let d = t.mu * fz;
        assert!(peak <= d * (1.0 + 1e-12), "peak {peak} exceeds mu Fz {d}");
        assert!(peak > 0.999 * d, "peak {peak} not near mu Fz {d}");
        // A dry-road tyre peaks at a few degrees to about 12 degrees of slip.
        assert!(at > 0.05 && at < 0.25, "peak at slip {at} rad");
    }

    #[test]
    fn negative_load_gives_no_force() {
        let t = tyre();
        assert_eq!(lateral_force(&t, 0.1, -100.0), 0.0);
    }
}
