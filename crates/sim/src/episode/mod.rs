//! Closed-loop episodes: the plant, a steering controller and the PI speed controller driving
//! one road section at a reference speed, with a trace and the paper's tracking metrics.
//!
//! One control step (period `Tc`):
//! 1. project the CG on the road: s, e_y (positive left), e_psi = wrap(psi - heading(s));
//! 2. check failure (non-finite state, |e_y| > limit, |beta| = |atan(vy/vx)| > limit, time-out)
//!    and completion (s >= section end);
//! 3. v_ref = profile(s - start); the controller returns delta_cmd (a NaN or infinite command
//!    ends the episode as failed, [`Failure::ControllerOutput`]: it is never passed on to the
//!    plant); the speed controller returns the longitudinal force;
//! 4. record the trace row, then integrate the plant with RK4 for `Tc / dt` steps, inputs held.

mod profile;
mod settings;

pub use profile::{SpeedProfile, check_profile, check_speed};
pub use settings::{FailureConfig, OffRoadRule, SPEED_RANGE, SimulationConfig};

use crate::config::SimConfig;
use crate::control::{Controller, Observation, SolveStatus};
use crate::excitation::{Disturbance, DisturbanceState, Kick};
use crate::road::{Road, Section, wrap_angle};
use crate::vehicle::speed::SpeedController;
use crate::vehicle::{Plant, PlantInput, VehicleState};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What to drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// Section name.
    pub section: String,
    /// Base reference speed, m/s.
    pub speed: f64,
    /// Speed profile text (see [`SpeedProfile`]).
    pub profile: String,
    /// Initial lateral offset from the road, m (positive left).
    pub initial_offset: f64,
    /// Initial heading offset from the road, rad (counter-clockwise).
    #[serde(default)]
    pub initial_heading: f64,
    /// Kicks and steering noise during the run (collection runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<Disturbance>,
}

impl EpisodeSpec {
    /// A constant-speed run from the road centre.
    pub fn constant(section: &str, speed: f64) -> Self {
        EpisodeSpec {
            section: section.to_string(),
            speed,
            profile: "constant".into(),
            initial_offset: 0.0,
            initial_heading: 0.0,
            disturbance: None,
        }
    }
}

/// Why an episode failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Failure {
    /// A state variable became NaN or infinite.
    NonFinite,
    /// |atan(vy / vx)| exceeded the limit (rad).
    Sideslip { beta: f64 },
    /// |e_y| exceeded the road half-width margin (m).
    OffRoad { e_y: f64 },
    /// The section was not finished in time (s).
    Timeout { t: f64 },
    /// The controller returned a NaN or infinite steering command (e.g. a policy with NaN
    /// weights); the episode ends before the command reaches the plant.
    ControllerOutput,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NonFinite => write!(f, "non-finite state"),
            Failure::Sideslip { beta } => write!(f, "sideslip {:.1} deg", beta.to_degrees()),
            Failure::OffRoad { e_y } => write!(f, "off-road e_y {e_y:.2} m"),
            Failure::Timeout { t } => write!(f, "time-out at {t:.1} s"),
            Failure::ControllerOutput => write!(f, "non-finite steering command"),
        }
    }
}

/// One trace row, recorded at the start of each control step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    pub t: f64,
    pub s: f64,
    pub x: f64,
    pub y: f64,
    pub psi: f64,
    pub vx: f64,
    pub vy: f64,
    pub r: f64,
    /// Steering command, rad.
    pub delta_cmd: f64,
    /// Road-wheel angle after the actuator, rad.
    pub delta: f64,
    pub e_y: f64,
    pub e_psi: f64,
    /// Reference speed, m/s.
    pub v_ref: f64,
    /// Preview/target point of the controller (NaN when it has none).
    pub preview_x: f64,
    pub preview_y: f64,
    /// QP solve time, us (NaN when the controller solves none). Wall clock: not deterministic.
    pub solve_us: f64,
    /// How this step's QP was solved (`None` for controllers that solve none).
    pub solve_status: Option<SolveStatus>,
    /// Steering noise added to the controller's command this step, rad (`delta_cmd` includes it).
    pub noise: f64,
    /// Whether a kick moved the vehicle just before this row (the driven path breaks here).
    pub kicked: bool,
}

impl TraceRow {
    /// The plant state recorded in this row.
    pub fn state(&self) -> VehicleState {
        VehicleState {
            x: self.x,
            y: self.y,
            psi: self.psi,
            vx: self.vx,
            vy: self.vy,
            r: self.r,
            delta: self.delta,
        }
    }
}

/// Tracking metrics of an episode (paper Fig. 4-5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub completed: bool,
    /// Failure reason, `None` when completed.
    pub failure: Option<String>,
    /// Mean |e_y| over control steps, m.
    pub mean_abs_ey: f64,
    /// Max |e_y|, m.
    pub max_abs_ey: f64,
    /// sqrt(mean e_y^2), m.
    pub rms_ey: f64,
    /// Max |e_psi|, rad.
    pub max_abs_epsi: f64,
    /// Steering smoothness: mean `|delta_cmd[k] - delta_cmd[k-1]| / Tc`, rad/s.
    pub mean_abs_steer_rate: f64,
    /// Arc length driven within the section, m.
    pub distance: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Control steps.
    pub steps: usize,
    /// QP solves that fell back.
    pub fallbacks: usize,
}

/// A running (or finished) closed-loop episode.
#[derive(Debug, Clone)]
pub struct Episode {
    pub spec: EpisodeSpec,
    road: Arc<Road>,
    section: Section,
    profile: SpeedProfile,
    plant: Plant,
    speed: SpeedController,
    failure_cfg: FailureConfig,
    state: VehicleState,
    t: f64,
    dt: f64,
    control_period: f64,
    substeps: usize,
    timeout: f64,
    s_hint: f64,
    prev_cmd: f64,
    trace: Vec<TraceRow>,
    outcome: Option<Result<(), Failure>>,
    disturbance: Option<DisturbanceState>,
    kicked: bool,
}

/// An episode's time-out, s: `failure.timeout_factor` x the section's `length` / the lowest
/// speed the profile asks of reference speed `speed` (floored at 1 m/s), + 10 s.
fn timeout(config: &SimConfig, length: f64, speed: f64, profile: &SpeedProfile) -> f64 {
    let min_speed = (speed - speed_dip(profile)).max(1.0);
    config.failure.timeout_factor * length / min_speed + 10.0
}

/// The most control steps an episode of `spec` on `road` can take: its time-out over the
/// control period, and the step that ends it. (What bounds a driven run's samples.)
pub fn max_steps(config: &SimConfig, road: &Road, spec: &EpisodeSpec) -> Result<usize, String> {
    let section = road.section(&spec.section).ok_or_else(|| format!("unknown section `{}`", spec.section))?;
    let profile = SpeedProfile::parse(&spec.profile)?;
    let t = timeout(config, section.end - section.start, spec.speed, &profile);
    Ok((t / config.simulation.control_period).ceil() as usize + 1)
}

impl Episode {
    /// Place the vehicle at the section start (offset to the left by `initial_offset`),
    /// heading along the road turned by `initial_heading`, at the profile's initial reference
    /// speed.
    pub fn new(config: &SimConfig, road: Arc<Road>, spec: EpisodeSpec) -> Result<Self, String> {
        let section = road.section(&spec.section).cloned().ok_or_else(|| {
            let known: Vec<&str> = road.sections().iter().map(|s| s.name.as_str()).collect();
            format!("unknown section `{}` (known: {})", spec.section, known.join(", "))
        })?;
        let profile = SpeedProfile::parse(&spec.profile)?;
        if !(spec.speed.is_finite() && spec.speed > 0.0) {
            return Err(format!("speed must be > 0, got {}", spec.speed));
        }
        let length = section.end - section.start;
        let start = road.sample(section.start);
        let (sin, cos) = start.heading.sin_cos();
        let state = VehicleState {
            x: start.x - sin * spec.initial_offset,
            y: start.y + cos * spec.initial_offset,
            psi: start.heading + spec.initial_heading,
            vx: profile.speed(spec.speed, 0.0, length),
            ..VehicleState::default()
        };
        let sim = &config.simulation;
        let substeps = (sim.control_period / sim.dt).round() as usize;
        Ok(Episode {
            timeout: timeout(config, length, spec.speed, &profile),
            profile,
            plant: Plant::new(&config.vehicle, sim.min_slip_speed),
            speed: SpeedController::new(&config.speed_control),
            failure_cfg: config.failure.clone(),
            state,
            t: 0.0,
            dt: sim.control_period / substeps as f64,
            control_period: sim.control_period,
            substeps,
            s_hint: section.start,
            prev_cmd: 0.0,
            trace: Vec::new(),
            outcome: None,
            disturbance: spec.disturbance.map(|d| DisturbanceState::new(d, sim.control_period)),
            kicked: false,
            spec,
            road,
            section,
        })
    }

    /// Advance one control step. Returns `true` once the episode has ended.
    pub fn step(&mut self, controller: &mut dyn Controller) -> bool {
        if self.outcome.is_some() {
            return true;
        }
        let st = self.state;
        let finite = [st.x, st.y, st.psi, st.vx, st.vy, st.r, st.delta].iter().all(|v| v.is_finite());
        if !finite {
            self.outcome = Some(Err(Failure::NonFinite));
            return true;
        }
        let projection = self.road.project(st.x, st.y, Some(self.s_hint));
        self.s_hint = projection.s;
        let e_psi = wrap_angle(st.psi - self.road.sample(projection.s).heading);
        let beta = st.vy.atan2(st.vx.abs().max(0.1));
        if projection.s >= self.section.end {
            self.outcome = Some(Ok(()));
            return true;
        }
        let off_road = match (self.failure_cfg.off_road, self.road.drivable(projection.s)) {
            (OffRoadRule::Widths, Some([right, left])) => projection.e_y > left || -projection.e_y > right,
            _ => projection.e_y.abs() > self.failure_cfg.max_abs_ey,
        };
        let failure = if off_road {
            Some(Failure::OffRoad { e_y: projection.e_y })
        } else if beta.abs() > self.failure_cfg.max_sideslip {
            Some(Failure::Sideslip { beta })
        } else if self.t > self.timeout {
            Some(Failure::Timeout { t: self.t })
        } else {
            None
        };
        if let Some(f) = failure {
            self.outcome = Some(Err(f));
            return true;
        }
        let length = self.section.end - self.section.start;
        let v_ref = self.profile.speed(self.spec.speed, projection.s - self.section.start, length);
        let obs = Observation {
            t: self.t,
            state: &st,
            road: &self.road,
            projection,
            e_psi,
            prev_delta_cmd: self.prev_cmd,
            speed_ref: v_ref,
            dt: self.control_period,
        };
        let decision = controller.steer(&obs);
        let commanded = decision.delta_cmd;
        if !commanded.is_finite() {
            self.outcome = Some(Err(Failure::ControllerOutput));
            return true;
        }
        // Steering noise is a disturbance the controller does not know of: it sees its own
        // previous command (`prev_cmd`), while the plant and the log get the executed one.
        let noise = self.disturbance.as_mut().map_or(0.0, DisturbanceState::next_noise);
        // Without noise the command is used as it is (adding 0.0 would turn -0.0 into +0.0).
        let delta_cmd = if noise != 0.0 { commanded + noise } else { commanded };
        let force = self.speed.force(
            v_ref,
            st.vx,
            self.control_period,
            self.plant.cfg.mass,
            self.plant.resistance(st.vx),
        );
        let [preview_x, preview_y] = decision.preview.unwrap_or([f64::NAN, f64::NAN]);
        self.trace.push(TraceRow {
            t: self.t,
            s: projection.s,
            x: st.x,
            y: st.y,
            psi: st.psi,
            vx: st.vx,
            vy: st.vy,
            r: st.r,
            delta_cmd,
            delta: st.delta,
            e_y: projection.e_y,
            e_psi,
            v_ref,
            preview_x,
            preview_y,
            solve_us: decision.solve.map(|s| s.micros).unwrap_or(f64::NAN),
            solve_status: decision.solve.map(|s| s.status),
            noise,
            kicked: std::mem::take(&mut self.kicked),
        });
        let input = PlantInput { delta_cmd, force_cmd: force };
        self.plant.set_friction(self.road.friction_at(projection.s));
        for _ in 0..self.substeps {
            self.plant.step(&mut self.state, &input, self.dt);
        }
        self.t += self.control_period;
        self.prev_cmd = commanded;
        if let Some(d) = self.disturbance.as_mut() {
            self.kicked = d.kick_if_due(self.t, &mut self.state);
        }
        false
    }

    /// Advance up to `n` control steps; returns `true` once the episode has ended.
    pub fn tick(&mut self, controller: &mut dyn Controller, n: usize) -> bool {
        for _ in 0..n {
            if self.step(controller) {
                return true;
            }
        }
        self.is_done()
    }

    /// Run to the end (completion or failure).
    pub fn run(&mut self, controller: &mut dyn Controller) -> EpisodeMetrics {
        while !self.step(controller) {}
        self.metrics()
    }

    /// The most control steps ([`Episode::step`] calls that do something, the one that ends
    /// it included) this episode can take from now: every episode has ended once its time
    /// passes its timeout.
    pub fn max_steps(&self) -> usize {
        if self.is_done() {
            return 0;
        }
        // Saturating: a scenario's timeout and control period are finite and positive.
        ((self.timeout - self.t).max(0.0) / self.control_period).ceil() as usize + 3
    }

    pub fn is_done(&self) -> bool {
        self.outcome.is_some()
    }

    /// `None` while running, `Some(Ok(()))` when completed, `Some(Err(f))` when failed.
    pub fn outcome(&self) -> Option<Result<(), Failure>> {
        self.outcome
    }

    pub fn trace(&self) -> &[TraceRow] {
        &self.trace
    }

    /// The kicks applied so far (empty without a disturbance).
    pub fn kicks(&self) -> &[Kick] {
        self.disturbance.as_ref().map_or(&[], |d| d.kicks())
    }

    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn section(&self) -> &Section {
        &self.section
    }

    pub fn road(&self) -> &Arc<Road> {
        &self.road
    }

    /// Metrics of the trace so far.
    pub fn metrics(&self) -> EpisodeMetrics {
        let tr = &self.trace;
        let n = tr.len().max(1) as f64;
        let mean_abs_ey = tr.iter().map(|r| r.e_y.abs()).sum::<f64>() / n;
        let max_abs_ey = tr.iter().map(|r| r.e_y.abs()).fold(0.0, f64::max);
        let rms_ey = (tr.iter().map(|r| r.e_y * r.e_y).sum::<f64>() / n).sqrt();
        let max_abs_epsi = tr.iter().map(|r| r.e_psi.abs()).fold(0.0, f64::max);
        let rates: Vec<f64> =
            tr.windows(2).map(|w| (w[1].delta_cmd - w[0].delta_cmd).abs() / self.control_period).collect();
        let mean_abs_steer_rate =
            if rates.is_empty() { 0.0 } else { rates.iter().sum::<f64>() / rates.len() as f64 };
        let (completed, failure) = match self.outcome {
            Some(Ok(())) => (true, None),
            Some(Err(f)) => (false, Some(f.to_string())),
            None => (false, Some("running".to_string())),
        };
        EpisodeMetrics {
            completed,
            failure,
            mean_abs_ey,
            max_abs_ey,
            rms_ey,
            max_abs_epsi,
            mean_abs_steer_rate,
            distance: tr.last().map(|r| r.s - self.section.start).unwrap_or(0.0),
            duration: self.t,
            steps: tr.len(),
            fallbacks: tr.iter().filter(|r| r.solve_status == Some(SolveStatus::Fallback)).count(),
        }
    }

    /// QP solves by how they were solved: (closed form, clarabel, fallback).
    pub fn solve_counts(&self) -> (usize, usize, usize) {
        let count = |st| self.trace.iter().filter(|r| r.solve_status == Some(st)).count();
        (count(SolveStatus::ClosedForm), count(SolveStatus::Solved), count(SolveStatus::Fallback))
    }

    /// Median and 99th percentile of the QP solve times, us (`None` without solves).
    pub fn solve_time_stats(&self) -> Option<(f64, f64)> {
        let mut v: Vec<f64> = self.trace.iter().map(|r| r.solve_us).filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some((percentile(&v, 0.5), percentile(&v, 0.99)))
    }
}

/// How far below its base a profile can take the reference speed (for the time-out).
fn speed_dip(profile: &SpeedProfile) -> f64 {
    match *profile {
        SpeedProfile::Constant => 0.0,
        SpeedProfile::Sine { amplitude, .. } => amplitude.abs(),
        SpeedProfile::Ramp { delta } => (-delta).max(0.0),
    }
}

/// Percentile of sorted data by the nearest-rank method.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    let idx = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[idx]
}

/// Write a trace as CSV with a header.
pub fn write_trace_csv(w: &mut impl std::io::Write, trace: &[TraceRow]) -> std::io::Result<()> {
    writeln!(w, "t,s,x,y,psi,vx,vy,r,delta_cmd,delta,e_y,e_psi,v_ref,preview_x,preview_y,solve_us")?;
    for r in trace {
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.t,
            r.s,
            r.x,
            r.y,
            r.psi,
            r.vx,
            r.vy,
            r.r,
            r.delta_cmd,
            r.delta,
            r.e_y,
            r.e_psi,
            r.v_ref,
            r.preview_x,
            r.preview_y,
            r.solve_us
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::SteerDecision;
    use crate::excitation::Disturbance;
    use crate::world::World;

    /// Drives straight, then returns `bad` from control step `at` on.
    struct BadAfter {
        at: usize,
        bad: f64,
        calls: usize,
    }

    impl Controller for BadAfter {
        fn name(&self) -> &str {
            "bad-after"
        }
        fn reset(&mut self) {
            self.calls = 0;
        }
        fn steer(&mut self, _obs: &Observation) -> SteerDecision {
            self.calls += 1;
            let delta_cmd = if self.calls > self.at { self.bad } else { 0.0 };
            SteerDecision { delta_cmd, preview: None, solve: None }
        }
    }

    fn all_finite(m: &EpisodeMetrics) -> bool {
        [m.mean_abs_ey, m.max_abs_ey, m.rms_ey, m.max_abs_epsi, m.mean_abs_steer_rate, m.distance, m.duration]
            .iter()
            .all(|v| v.is_finite())
    }

    /// A NaN or infinite steering command fails the episode with its reason at that step; the
    /// command never reaches the plant or the trace, so the metrics stay finite.
    #[test]
    fn a_non_finite_command_fails_the_episode() {
        let world = World::new(crate::testing::quick()).unwrap();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut ctrl = BadAfter { at: 7, bad, calls: 0 };
            let ep = world.drive(world.evaluation_spec(), &mut ctrl).unwrap();
            assert_eq!(ep.outcome(), Some(Err(Failure::ControllerOutput)), "{bad}");
            let m = ep.metrics();
            assert_eq!(m.failure.as_deref(), Some("non-finite steering command"));
            assert!(!m.completed);
            assert_eq!(m.steps, 7, "the rows before the bad command");
            assert!(ep.trace().iter().all(|r| r.delta_cmd == 0.0));
            assert!(all_finite(&m), "{m:?}");
        }
    }

    /// A plant state that becomes NaN (here: a kick of NaN metres) ends the episode at the next
    /// step as `non-finite state`; no NaN state enters the trace or the metrics.
    #[test]
    fn a_non_finite_state_fails_the_episode() {
        let world = World::new(crate::testing::quick()).unwrap();
        let disturbance = Disturbance {
            kick_interval: 1.0,
            kick_lateral: f64::NAN,
            kick_heading: 0.0,
            noise_std: 0.0,
            noise_bandwidth: 1.0,
            seed: 3,
        };
        let spec = EpisodeSpec { disturbance: Some(disturbance), ..world.evaluation_spec() };
        let mut mpc = world.baseline("mpc").unwrap();
        let ep = world.drive(spec, mpc.as_mut()).unwrap();
        assert_eq!(ep.outcome(), Some(Err(Failure::NonFinite)));
        let m = ep.metrics();
        assert_eq!(m.failure.as_deref(), Some("non-finite state"));
        assert_eq!(ep.kicks().len(), 1);
        assert!(m.steps > 10, "the kick comes after 0.5 to 1.5 s: {} steps", m.steps);
        let finite = |st: VehicleState| {
            [st.x, st.y, st.psi, st.vx, st.vy, st.r, st.delta].iter().all(|v| v.is_finite())
        };
        assert!(ep.trace().iter().all(|r| finite(r.state()) && r.e_y.is_finite()));
        assert!(all_finite(&m), "{m:?}");
    }

    #[test]
    fn an_episode_ends_within_its_max_steps() {
        let world = World::new(crate::testing::quick()).unwrap();
        for offset in [0.0, 5.0] {
            let mut ep = world
                .episode(super::EpisodeSpec { initial_offset: offset, ..world.evaluation_spec() })
                .unwrap();
            let most = ep.max_steps();
            let mut pp = world.baseline("pp").unwrap();
            let mut calls = 0;
            while calls <= most && !ep.step(pp.as_mut()) {
                calls += 1;
            }
            assert!(ep.is_done() && calls < most, "offset {offset}: {calls} of {most}");
            assert_eq!(ep.max_steps(), 0);
        }
    }
}
