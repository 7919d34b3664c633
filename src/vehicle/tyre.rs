//! Pacejka magic-formula lateral tyre. (Skeleton.)

use crate::scenario::TyreConfig;

/// Lateral force, N: Fy = D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz.
pub fn lateral_force(tyre: &TyreConfig, slip_angle: f64, fz: f64) -> f64 {
    let _ = (tyre, slip_angle, fz);
    todo!()
}

/// Cornering stiffness at load fz: dFy/da at a = 0 = B C D = B C mu Fz, N/rad.
pub fn cornering_stiffness(tyre: &TyreConfig, fz: f64) -> f64 {
    tyre.b * tyre.c * tyre.mu * fz
}
