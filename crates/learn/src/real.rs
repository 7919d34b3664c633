//! The arithmetic a network's passes compute in: [`Precision`] and the [`Real`] element types.
//!
//! A network's parameters always live in `f64` (Adam, the projections, EWC and saves work on
//! them). With [`Precision::F64`] (the default) every forward and backward pass computes in
//! `f64`. With [`Precision::F32`] each pass first rounds the parameters, inputs and targets to
//! `f32`, computes every product, `tanh` and sum in `f32` (twice the vector width), and widens
//! the outputs, losses and gradients back to `f64`: mixed precision with `f64` master weights,
//! the arithmetic of a single-precision deep-learning framework.

use serde::{Deserialize, Serialize};

/// The floating-point type of a network's passes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Every pass in `f64`.
    #[default]
    F64,
    /// Every pass in `f32` (parameters rounded per pass; gradients widened to `f64`).
    F32,
}

impl Precision {
    /// Whether this is the default, [`Precision::F64`] (for `skip_serializing_if`).
    pub fn is_f64(&self) -> bool {
        *self == Precision::F64
    }

    /// The setting's name in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

/// An element type the network kernels are written over (`f64` or `f32`).
pub trait Real: nalgebra::RealField + Copy + Default {
    /// `x` rounded to this type (exact for `f64`).
    fn of_f64(x: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// The vectorisable hyperbolic tangent of the kernels ([`tanh_f64`], [`tanh_f32`]).
    fn fast_tanh(self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn of_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn fast_tanh(self) -> Self {
        tanh_f64(self)
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn fast_tanh(self) -> Self {
        tanh_f32(self)
    }
}

/// Hyperbolic tangent, `1 - 2 / (exp(2|x|) + 1)` with the sign of `x`, using a branch-free
/// `exp` (range reduction by ln 2, degree-13 Taylor polynomial, exponent by bit manipulation)
/// so that loops over it vectorise. Absolute error about 1e-16 everywhere (relative accuracy is
/// lost only for |x| < 1e-8 or so, where the absolute error is still ~1e-16); NaN propagates.
#[inline(always)]
pub fn tanh_f64(x: f64) -> f64 {
    // tanh(|x|) rounds to 1 for |x| > 19.06.
    let ax = x.abs();
    let ax = if ax > 20.0 { 20.0 } else { ax };
    let e = exp_small_f64(2.0 * ax);
    (1.0 - 2.0 / (e + 1.0)).copysign(x)
}

/// `exp(y)` for `0 <= y <= 40` (or NaN), branch-free.
#[inline(always)]
fn exp_small_f64(y: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer
    // ln 2 split as in fdlibm: LN2_HI has its low 32 bits zero, so k * LN2_HI is exact.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    let kf = y * std::f64::consts::LOG2_E + SHIFT;
    let k = kf - SHIFT;
    let r = (y - k * LN2_HI) - k * LN2_LO; // |r| <= ln2 / 2
    // exp(r) = sum r^i / i!, i <= 13 (truncation < 5e-18 relative).
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^k from the integer sitting in the low mantissa bits of kf.
    let ki = kf.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(ki.wrapping_add(1023) << 52);
    p * scale
}

/// Single-precision [`tanh_f64`]: the same formula with an `f32` `exp` (degree-7 Taylor
/// polynomial after reduction by ln 2). Absolute error below 2e-7 (about 2 ulp of 1) everywhere;
/// `tanh(|x|)` rounds to 1 in `f32` for |x| > 9.01, where the argument is clamped; NaN propagates.
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    let ax = x.abs();
    let ax = if ax > 9.5 { 9.5 } else { ax };
    let e = exp_small_f32(2.0 * ax);
    (1.0 - 2.0 / (e + 1.0)).copysign(x)
}

/// `exp(y)` in `f32` for `0 <= y <= 19` (or NaN), branch-free.
#[inline(always)]
fn exp_small_f32(y: f32) -> f32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    // ln 2 split as in Cephes: LN2_HI has few mantissa bits, so k * LN2_HI is exact for k < 2^9.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let kf = y * std::f32::consts::LOG2_E + SHIFT;
    let k = kf - SHIFT;
    let r = (y - k * LN2_HI) - k * LN2_LO; // |r| <= ln2 / 2 (slightly more from rounding)
    // exp(r) = sum r^i / i!, i <= 7 (truncation < 6e-9 relative).
    let mut p = 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    let ki = kf.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f32::from_bits(ki.wrapping_add(127) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_f64_matches_std() {
        let mut worst: f64 = 0.0;
        for k in -400_000..=400_000 {
            let x = k as f64 * 5e-5;
            worst = worst.max((tanh_f64(x) - x.tanh()).abs());
        }
        for x in [25.0, -25.0, 1e300, f64::INFINITY, f64::NEG_INFINITY, 1e-12, -0.0] {
            assert!((tanh_f64(x) - x.tanh()).abs() <= 2e-16, "x = {x}");
        }
        assert!(tanh_f64(f64::NAN).is_nan());
        assert!(worst <= 3e-16, "worst abs error {worst:e}");
    }

    /// Against the `f64` tangent of the same `f32` argument: the error is what rounding to
    /// `f32` allows (half an ulp of 1 is 6e-8) plus the polynomial's and divide's few ulp.
    #[test]
    fn tanh_f32_matches_std() {
        let mut worst: f64 = 0.0;
        for k in -400_000..=400_000 {
            let x = k as f32 * 5e-5;
            worst = worst.max((f64::from(tanh_f32(x)) - f64::from(x).tanh()).abs());
        }
        for x in [9.0f32, 9.6, -12.0, 1e30, f32::INFINITY, f32::NEG_INFINITY, 1e-8, -0.0] {
            let err = (f64::from(tanh_f32(x)) - f64::from(x).tanh()).abs();
            assert!(err <= 1.2e-7, "x = {x}: {err:e}");
        }
        assert_eq!(tanh_f32(-0.0).to_bits(), (-0.0f32).to_bits());
        assert!(tanh_f32(f32::NAN).is_nan());
        assert!(worst <= 2e-7, "worst abs error {worst:e}");
    }

    #[test]
    fn precision_names_and_default() {
        assert_eq!(Precision::default(), Precision::F64);
        assert!(Precision::F64.is_f64() && !Precision::F32.is_f64());
        assert_eq!(serde_json::to_string(&Precision::F32).unwrap(), "\"f32\"");
        assert_eq!(serde_json::from_str::<Precision>("\"f64\"").unwrap(), Precision::F64);
        assert_eq!(Precision::F32.name(), "f32");
    }
}
