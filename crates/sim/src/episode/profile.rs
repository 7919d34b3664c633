//! Reference-speed profiles along a section.

use lpt_base::settings::Checker;

/// A reference-speed profile along a section, parsed from its name.
///
/// - `constant`: v(s) = V
/// - `sine:AMP:WAVELENGTH`: v(s) = V + AMP sin(2 pi s / WAVELENGTH) (s from the section start)
/// - `ramp:DELTA`: v(s) = V + DELTA * s / L (linear over the section length L)
///
/// The result is floored at 1 m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedProfile {
    Constant,
    Sine { amplitude: f64, wavelength: f64 },
    Ramp { delta: f64 },
}

impl SpeedProfile {
    /// Parse `constant`, `sine:AMP:WAVELENGTH` or `ramp:DELTA`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let parts: Vec<&str> = text.split(':').collect();
        let num = |s: &str| -> Result<f64, String> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{s}` is not a number in speed profile `{text}`"))
        };
        match parts.as_slice() {
            ["constant"] => Ok(SpeedProfile::Constant),
            ["sine", amp, wl] => {
                let (amplitude, wavelength) = (num(amp)?, num(wl)?);
                if wavelength <= 0.0 {
                    return Err(format!("wavelength must be > 0 in `{text}`"));
                }
                Ok(SpeedProfile::Sine { amplitude, wavelength })
            }
            ["ramp", d] => Ok(SpeedProfile::Ramp { delta: num(d)? }),
            _ => Err(format!(
                "unknown speed profile `{text}` (expected constant, sine:AMP:WAVELENGTH or ramp:DELTA)"
            )),
        }
    }

    /// Reference speed at distance `s_rel` from the section start, section length `length`.
    pub fn speed(&self, base: f64, s_rel: f64, length: f64) -> f64 {
        let v = match *self {
            SpeedProfile::Constant => base,
            SpeedProfile::Sine { amplitude, wavelength } => {
                base + amplitude * (2.0 * std::f64::consts::PI * s_rel / wavelength).sin()
            }
            SpeedProfile::Ramp { delta } => base + delta * (s_rel / length.max(1e-9)).clamp(0.0, 1.0),
        };
        v.max(1.0)
    }
}

/// Fail `field` unless `profile` names a speed profile.
pub fn check_profile(c: &mut Checker, profile: &str, field: &str) {
    if let Err(m) = SpeedProfile::parse(profile) {
        c.fail(field, &m);
    }
}

/// Fail `field` unless `speed` is within [`super::SPEED_RANGE`].
pub fn check_speed(c: &mut Checker, speed: f64, field: &str) {
    c.range(speed, super::SPEED_RANGE[0], super::SPEED_RANGE[1], field);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_profiles_parse_and_evaluate() {
        assert_eq!(SpeedProfile::parse("constant").unwrap(), SpeedProfile::Constant);
        let s = SpeedProfile::parse("sine:2:100").unwrap();
        assert!((s.speed(10.0, 25.0, 200.0) - 12.0).abs() < 1e-12);
        let r = SpeedProfile::parse("ramp:-4").unwrap();
        assert!((r.speed(10.0, 100.0, 200.0) - 8.0).abs() < 1e-12);
        assert!(SpeedProfile::parse("sine:2").is_err());
        assert!(SpeedProfile::parse("warp").is_err());
    }
}
