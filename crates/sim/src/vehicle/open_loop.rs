//! Open-loop manoeuvres: a steering-command profile applied to the plant while the PI speed
//! controller holds a constant speed. Backs `lpt sim` (CSV columns t,x,y,psi,vx,vy,r,delta).

use super::plant::{Plant, PlantInput, VehicleState};
use super::speed::SpeedController;
use crate::config::SimConfig;

/// A steering-command profile (road-wheel angle command, rad, against time, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SteerProfile {
    /// `step:AMP@T0`: 0 before T0, AMP from T0 on.
    Step { amplitude: f64, t0: f64 },
    /// `sine:AMP:HZ`: AMP sin(2 pi HZ t).
    Sine { amplitude: f64, hz: f64 },
}

impl SteerProfile {
    /// Parse `step:AMP@T0` or `sine:AMP:HZ`. Errors name the text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let num = |s: &str, what: &str| -> Result<f64, String> {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{what} `{s}` is not a finite number in steer profile `{text}`"))
        };
        let bad = || format!("unknown steer profile `{text}` (expected step:AMP@T0 or sine:AMP:HZ)");
        let (kind, rest) = text.trim().split_once(':').ok_or_else(bad)?;
        match kind {
            "step" => {
                let (amp, t0) = rest
                    .split_once('@')
                    .ok_or_else(|| format!("steer profile `{text}`: a step is step:AMP@T0 (missing `@`)"))?;
                let amplitude = num(amp, "amplitude")?;
                let t0 = num(t0, "start time")?;
                if t0 < 0.0 {
                    return Err(format!("steer profile `{text}`: start time must be >= 0"));
                }
                Ok(SteerProfile::Step { amplitude, t0 })
            }
            "sine" => {
                let (amp, hz) = rest.split_once(':').ok_or_else(|| {
                    format!("steer profile `{text}`: a sine is sine:AMP:HZ (missing `:HZ`)")
                })?;
                let amplitude = num(amp, "amplitude")?;
                let hz = num(hz, "frequency")?;
                if hz <= 0.0 {
                    return Err(format!("steer profile `{text}`: frequency must be > 0"));
                }
                Ok(SteerProfile::Sine { amplitude, hz })
            }
            _ => Err(bad()),
        }
    }

    /// Steering command at time `t`, rad.
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            SteerProfile::Step { amplitude, t0 } => {
                if t >= t0 {
                    amplitude
                } else {
                    0.0
                }
            }
            SteerProfile::Sine { amplitude, hz } => amplitude * (2.0 * std::f64::consts::PI * hz * t).sin(),
        }
    }
}

impl std::str::FromStr for SteerProfile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        SteerProfile::parse(s)
    }
}

/// One recorded sample of an open-loop run (state at time t; `delta` is the actuator angle).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OpenLoopRow {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub psi: f64,
    pub vx: f64,
    pub vy: f64,
    pub r: f64,
    pub delta: f64,
}

impl OpenLoopRow {
    /// CSV header matching [`OpenLoopRow::csv_line`].
    pub const CSV_HEADER: &'static str = "t,x,y,psi,vx,vy,r,delta";

    fn new(t: f64, s: &VehicleState) -> Self {
        OpenLoopRow { t, x: s.x, y: s.y, psi: s.psi, vx: s.vx, vy: s.vy, r: s.r, delta: s.delta }
    }

    /// The row as one CSV line (no newline), full precision.
    pub fn csv_line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{}",
            self.t, self.x, self.y, self.psi, self.vx, self.vy, self.r, self.delta
        )
    }
}

/// Drives the scenario's vehicle from straight ahead (X = Y = psi = 0, vx = `speed`,
/// vy = r = delta = 0) for `duration` seconds with the steering command `profile` and the PI
/// speed controller holding `speed`.
///
/// Commands are computed every control period (`scenario.simulation.control_period`) and
/// zero-order held over it; the plant is integrated by RK4 at `scenario.simulation.dt`. One row
/// is recorded per control period at t = k * control_period, k = 0 ..= floor(duration /
/// control_period), t = 0 included. The run stops early (after recording it) if the state
/// becomes non-finite.
pub fn simulate_open_loop(
    config: &SimConfig,
    speed: f64,
    profile: &SteerProfile,
    duration: f64,
) -> Vec<OpenLoopRow> {
    let sim = &config.simulation;
    let plant = Plant::new(&config.vehicle, sim.min_slip_speed);
    let mut speed_ctl = SpeedController::new(&config.speed_control);
    let cp = sim.control_period;
    let substeps = ((cp / sim.dt).round() as usize).max(1);
    let dt = cp / substeps as f64;
    let periods = if duration > 0.0 { (duration / cp + 1e-9).floor() as usize } else { 0 };
    let mut s = VehicleState { vx: speed, ..VehicleState::default() };
    let mut rows = Vec::with_capacity(periods + 1);
    rows.push(OpenLoopRow::new(0.0, &s));
    for k in 0..periods {
        let t = k as f64 * cp;
        let u = PlantInput {
            delta_cmd: profile.at(t),
            force_cmd: speed_ctl.force(speed, s.vx, cp, plant.cfg.mass, plant.resistance(s.vx)),
        };
        for _ in 0..substeps {
            plant.step(&mut s, &u, dt);
        }
        rows.push(OpenLoopRow::new((k + 1) as f64 * cp, &s));
        if !s.is_finite() {
            break;
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_valid_profiles() {
        assert_eq!(SteerProfile::parse("step:0.05@1.5"), Ok(SteerProfile::Step { amplitude: 0.05, t0: 1.5 }));
        assert_eq!(
            "step:-0.1@0".parse::<SteerProfile>(),
            Ok(SteerProfile::Step { amplitude: -0.1, t0: 0.0 })
        );
        assert_eq!(SteerProfile::parse("sine:0.02:0.5"), Ok(SteerProfile::Sine { amplitude: 0.02, hz: 0.5 }));
    }

    #[test]
    fn rejects_invalid_profiles_naming_the_text() {
        for text in [
            "",
            "step",
            "step:0.1",
            "step:abc@1",
            "step:0.1@x",
            "step:0.1@-1",
            "sine:0.1",
            "sine:0.1:0",
            "sine:0.1:-2",
            "sine:nan:1",
            "ramp:1:2",
            "step:inf@1",
        ] {
            let err = SteerProfile::parse(text).expect_err(text);
            assert!(err.contains(&format!("`{text}`")), "error `{err}` must name `{text}`");
        }
    }

    #[test]
    fn profile_values() {
        let step = SteerProfile::parse("step:0.05@1").unwrap();
        assert_eq!(step.at(0.0), 0.0);
        assert_eq!(step.at(0.999), 0.0);
        assert_eq!(step.at(1.0), 0.05);
        assert_eq!(step.at(10.0), 0.05);
        let sine = SteerProfile::parse("sine:0.1:0.25").unwrap();
        assert_eq!(sine.at(0.0), 0.0);
        assert!((sine.at(1.0) - 0.1).abs() < 1e-12);
        assert!((sine.at(3.0) + 0.1).abs() < 1e-12);
    }

    #[test]
    fn open_loop_step_rows() {
        let sc = crate::testing::paper();
        let cp = sc.simulation.control_period;
        let profile = SteerProfile::parse("step:0.03@1").unwrap();
        let rows = simulate_open_loop(&sc, 10.0, &profile, 3.0);
        assert_eq!(rows.len(), (3.0 / cp).round() as usize + 1);
        assert_eq!(rows[0].t, 0.0);
        assert_eq!(rows[0].vx, 10.0);
        for (k, row) in rows.iter().enumerate() {
            assert!((row.t - k as f64 * cp).abs() < 1e-12);
            if row.t <= 1.0 + 1e-12 {
                // Nothing has been commanded yet: straight ahead, no steering.
                assert_eq!(row.delta, 0.0, "delta at t = {}", row.t);
                assert_eq!(row.y, 0.0);
                assert_eq!(row.r, 0.0);
            }
        }
        let last = rows.last().unwrap();
        assert!(last.delta > 0.029 && last.r > 0.0 && last.y > 0.0, "{last:?}");
        assert!((last.vx - 10.0).abs() < 0.1, "speed held: {}", last.vx);
        assert_eq!(last.csv_line().split(',').count(), OpenLoopRow::CSV_HEADER.split(',').count());
    }

    #[test]
    fn open_loop_is_deterministic() {
        let sc = crate::testing::paper();
        let profile = SteerProfile::parse("sine:0.05:0.5").unwrap();
        let a = simulate_open_loop(&sc, 8.0, &profile, 2.0);
        let b = simulate_open_loop(&sc, 8.0, &profile, 2.0);
        assert_eq!(a, b);
        assert_eq!(simulate_open_loop(&sc, 8.0, &profile, 0.0).len(), 1);
    }
}
