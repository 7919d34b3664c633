//! History inputs of the policy (`learner.inputs`): what the last control steps add to the
//! paper's five features, so that a policy can tell which car it drives.
//!
//! At control step k (states x_0..x_k seen, commands u_0..u_{k-1} given, T the control period)
//! the history is three numbers `h_k`; which of them the network sees is [`Inputs::width`]:
//!
//! ```text
//! paper     (width 0)  nothing: the network sees [x_ref, y_ref, vx, vy, r] (the paper)
//! steer     (width 1)  h = [u_{k-1}]
//! measured  (width 3)  h = [u_{k-1}, mean_j r_j, mean_j ay_j]
//! residual  (width 3)  h = [u_{k-1}, mean_j (r'_j - r'^_j), mean_j (ay_j - ay^_j)]
//! residual-only (2)    the residual's last two values, without u_{k-1}
//! ```
//!
//! The network sees the values [`Inputs::slots`] names, in order.
//!
//! The means run over the last `N = learner.history_steps` steps j = k-N+1..k that have a
//! predecessor (fewer at the start). The measured lateral acceleration is the one an
//! accelerometer gives over the step, as the adaptive MPC's estimator takes it
//! ([`lpt_sim::control::adaptive`]): `ay_j = (vy_j - vy_{j-1}) / T + vx_{j-1} r_{j-1}`, and
//! the yaw acceleration `r'_j = (r_j - r_{j-1}) / T`. The predictions are the nominal car's
//! linear bicycle (the scenario's `[vehicle]`, [`LinearBicycle`]) at x_{j-1} with its
//! road-wheel angle delta_{j-1} (so they are one explicit Euler step of it):
//!
//! ```text
//! alpha_f = delta - (vy + a r) / vx,   alpha_r = -(vy - b r) / vx
//! ay^_j   = (Cf alpha_f + Cr alpha_r) / m
//! r'^_j   = (a Cf alpha_f - b Cr alpha_r) / Iz
//! ```
//!
//! (vx below 1 m/s counts as 1 m/s.) So on the nominal car in the linear range the residuals are
//! near zero, and a heavier car, a softer tyre or a wet road shows as a steady residual. Before
//! the first command u_{-1} = 0. The history restarts (as at an episode's start) where a kick
//! breaks the driven path, since the policy never drives through one.
//!
//! The same [`HistoryTracker`] makes the history of a collection log ([`history_of_log`]) and the
//! history a policy sees while it drives, so the two agree bit for bit.

use lpt_sim::vehicle::VehicleState;
use lpt_sim::vehicle::bicycle::LinearBicycle;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// History values a sample holds (the widest [`Inputs`]).
pub const HISTORY_DIM: usize = 3;

/// The history of one control step (module docs); unused slots are 0.
pub type History = [f64; HISTORY_DIM];

/// No history: what every sample of the paper's inputs holds.
pub const NO_HISTORY: History = [0.0; HISTORY_DIM];

/// Whether `h` is [`NO_HISTORY`] bit for bit (so it need not be written).
pub fn is_no_history(h: &History) -> bool {
    h.iter().all(|x| x.to_bits() == 0)
}

/// The default `learner.history_steps`: the means run over 5 control steps (0.25 s at 20 Hz).
pub const DEFAULT_HISTORY_STEPS: usize = 5;

/// Most steps a history mean may run over.
pub const MAX_HISTORY_STEPS: usize = 1000;

/// What the policy sees beyond the paper's five features (`learner.inputs`, module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Inputs {
    /// The paper's five features.
    #[default]
    Paper,
    /// And the previous steering command.
    Steer,
    /// And the previous command, the mean yaw rate and lateral acceleration of the last steps.
    Measured,
    /// And the previous command, the mean error of the yaw rate and lateral acceleration against
    /// the nominal car's one-step prediction.
    Residual,
    /// The residual's two errors without the previous command (which predicts most of a
    /// label, so a network may lean on it: the "copycat" of behaviour cloning).
    ResidualOnly,
}

impl Inputs {
    /// Every choice, in the order of the module docs.
    pub const ALL: [Inputs; 5] =
        [Inputs::Paper, Inputs::Steer, Inputs::Measured, Inputs::Residual, Inputs::ResidualOnly];

    /// Its name in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Inputs::Paper => "paper",
            Inputs::Steer => "steer",
            Inputs::Measured => "measured",
            Inputs::Residual => "residual",
            Inputs::ResidualOnly => "residual-only",
        }
    }

    /// The slots of the history the network sees, in order.
    pub fn slots(self) -> &'static [usize] {
        match self {
            Inputs::Paper => &[],
            Inputs::Steer => &[0],
            Inputs::Measured | Inputs::Residual => &[0, 1, 2],
            Inputs::ResidualOnly => &[1, 2],
        }
    }

    /// History values the network sees.
    pub fn width(self) -> usize {
        self.slots().len()
    }

    pub fn is_paper(&self) -> bool {
        *self == Inputs::Paper
    }
}

/// Everything the history of a drive depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistorySpec {
    pub inputs: Inputs,
    /// N of the means.
    pub steps: usize,
    /// Control period T, s.
    pub period: f64,
    /// The nominal car's linear bicycle (the residuals' model).
    pub nominal: LinearBicycle,
}

impl HistorySpec {
    /// The paper's inputs: no history, so no model or period is needed (the ones given are
    /// never used).
    pub fn none() -> Self {
        let nominal = LinearBicycle { mass: 1.0, yaw_inertia: 1.0, a: 1.0, b: 1.0, cf: 1.0, cr: 1.0 };
        HistorySpec { inputs: Inputs::Paper, steps: DEFAULT_HISTORY_STEPS, period: 1.0, nominal }
    }

    /// Whether the history is all zeros (the paper's inputs).
    pub fn is_paper(&self) -> bool {
        self.inputs.is_paper()
    }
}

/// Below this speed the prediction divides by it, m/s.
const MIN_PREDICTION_SPEED: f64 = 1.0;

/// The history of a drive, one step at a time (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryTracker {
    spec: HistorySpec,
    /// The previous state and the command given there.
    prev: Option<(VehicleState, f64)>,
    /// Per step of the window, the two averaged values (measured or residual).
    window: VecDeque<[f64; 2]>,
}

impl HistoryTracker {
    pub fn new(spec: HistorySpec) -> Self {
        HistoryTracker { spec, prev: None, window: VecDeque::with_capacity(spec.steps + 1) }
    }

    /// The inputs this history is kept for.
    pub fn inputs(&self) -> Inputs {
        self.spec.inputs
    }

    /// Back to the start of a drive.
    pub fn reset(&mut self) {
        self.prev = None;
        self.window.clear();
    }

    /// The history at the state `now` (before a command is given there); call
    /// [`HistoryTracker::commanded`] with that command before the next state.
    pub fn observe(&mut self, now: &VehicleState) -> History {
        let inputs = self.spec.inputs;
        if inputs.is_paper() {
            return NO_HISTORY;
        }
        let last_command = self.prev.map_or(0.0, |(_, u)| u);
        if inputs == Inputs::Steer {
            return [last_command, 0.0, 0.0];
        }
        if let Some((prev, _)) = self.prev {
            let t = self.spec.period;
            let ay = (now.vy - prev.vy) / t + prev.vx * prev.r;
            let values = if matches!(inputs, Inputs::Residual | Inputs::ResidualOnly) {
                let (ay_hat, yaw_acc_hat) = self.predict(&prev);
                [(now.r - prev.r) / t - yaw_acc_hat, ay - ay_hat]
            } else {
                [now.r, ay]
            };
            if self.window.len() == self.spec.steps {
                self.window.pop_front();
            }
            self.window.push_back(values);
        }
        let n = self.window.len();
        if n == 0 {
            return [last_command, 0.0, 0.0];
        }
        let (s0, s1) = self.window.iter().fold((0.0, 0.0), |(a, b), v| (a + v[0], b + v[1]));
        [last_command, s0 / n as f64, s1 / n as f64]
    }

    /// The command given at the state last observed.
    pub fn commanded(&mut self, now: &VehicleState, command: f64) {
        self.prev = Some((*now, command));
    }

    /// The nominal bicycle's lateral and yaw accelerations at `x` (module docs).
    fn predict(&self, x: &VehicleState) -> (f64, f64) {
        let p = &self.spec.nominal;
        let vx = x.vx.max(MIN_PREDICTION_SPEED);
        let alpha_f = x.delta - (x.vy + p.a * x.r) / vx;
        let alpha_r = -(x.vy - p.b * x.r) / vx;
        let (ff, fr) = (p.cf * alpha_f, p.cr * alpha_r);
        ((ff + fr) / p.mass, (p.a * ff - p.b * fr) / p.yaw_inertia)
    }
}

/// The history at every step of a collection log of states and the commands given there,
/// restarting before the rows listed in `breaks` (sorted; module docs).
pub fn history_of_log(log: &[(VehicleState, f64)], breaks: &[usize], spec: &HistorySpec) -> Vec<History> {
    if spec.is_paper() {
        return vec![NO_HISTORY; log.len()];
    }
    let mut tracker = HistoryTracker::new(*spec);
    let mut breaks = breaks.iter().peekable();
    log.iter()
        .enumerate()
        .map(|(k, (state, command))| {
            let mut restart = false;
            while let Some(&b) = breaks.next_if(|&&b| b <= k) {
                restart |= b == k;
            }
            if restart {
                tracker.reset();
            }
            let h = tracker.observe(state);
            tracker.commanded(state, *command);
            h
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(inputs: Inputs, steps: usize) -> HistorySpec {
        let nominal = LinearBicycle::from_config(&lpt_sim::vehicle::presets::paper());
        HistorySpec { inputs, steps, period: 0.05, nominal }
    }

    fn state(vx: f64, vy: f64, r: f64, delta: f64) -> VehicleState {
        VehicleState { x: 0.0, y: 0.0, psi: 0.0, vx, vy, r, delta }
    }

    /// A log of the nominal linear bicycle itself, stepped with the same explicit Euler step,
    /// under a varying steering: its residuals are zero to rounding.
    fn bicycle_log(spec: &HistorySpec, n: usize) -> Vec<(VehicleState, f64)> {
        let p = spec.nominal;
        let t = spec.period;
        let mut x = state(12.0, 0.0, 0.0, 0.0);
        let mut log = Vec::new();
        for k in 0..n {
            let u = 0.05 * (0.3 * k as f64).sin();
            x.delta = u;
            log.push((x, u));
            let af = x.delta - (x.vy + p.a * x.r) / x.vx;
            let ar = -(x.vy - p.b * x.r) / x.vx;
            let (ff, fr) = (p.cf * af, p.cr * ar);
            let ay = (ff + fr) / p.mass;
            let r_next = x.r + t * (p.a * ff - p.b * fr) / p.yaw_inertia;
            // vy' = ay - vx r, so (vy_next - vy) / T + vx r = ay.
            x.vy += t * (ay - x.vx * x.r);
            x.r = r_next;
        }
        log
    }

    #[test]
    fn the_paper_inputs_have_no_history() {
        let s = spec(Inputs::Paper, 5);
        let log = bicycle_log(&s, 20);
        assert!(history_of_log(&log, &[], &s).iter().all(is_no_history));
        assert_eq!(Inputs::Paper.width(), 0);
        assert!(!is_no_history(&[-0.0, 0.0, 0.0]), "-0.0 is not written away");
    }

    #[test]
    fn steer_is_the_previous_command() {
        let s = spec(Inputs::Steer, 5);
        let log = bicycle_log(&s, 20);
        let h = history_of_log(&log, &[], &s);
        assert_eq!(h[0], [0.0, 0.0, 0.0]);
        for k in 1..20 {
            assert_eq!(h[k], [log[k - 1].1, 0.0, 0.0]);
        }
    }

    #[test]
    fn residuals_of_the_nominal_bicycle_vanish() {
        let s = spec(Inputs::Residual, 4);
        let log = bicycle_log(&s, 200);
        let h = history_of_log(&log, &[], &s);
        let peak_r = log.iter().map(|(x, _)| x.r.abs()).fold(0.0, f64::max);
        assert!(peak_r > 0.02, "the steering excites the yaw: {peak_r}");
        for (k, h) in h.iter().enumerate() {
            assert!(h[1].abs() < 1e-9 && h[2].abs() < 1e-9, "step {k}: {h:?}");
        }
    }

    /// A car with 30 % more mass than the model: the same command turns it less, so the yaw
    /// rate builds slower than predicted and the residual is negative while turning left.
    #[test]
    fn a_heavier_car_shows_a_residual() {
        let s = spec(Inputs::Residual, 4);
        let mut heavy = s;
        heavy.nominal.mass *= 1.3;
        heavy.nominal.yaw_inertia *= 1.3;
        let log = bicycle_log(&heavy, 12);
        let h = history_of_log(&log, &[], &s);
        // Steering left for the first steps (u = 0.05 sin(0.3 k) > 0 for k = 1..10).
        assert!(h[6][1] < -1e-4, "{:?}", h[6]);
    }

    /// The residual without the previous command: the same values in slots 1 and 2, and the
    /// network sees exactly those two.
    #[test]
    fn residual_only_keeps_the_residuals_and_drops_the_command() {
        let full = spec(Inputs::Residual, 4);
        let only = spec(Inputs::ResidualOnly, 4);
        let mut heavy = full;
        heavy.nominal.mass *= 1.3;
        let log = bicycle_log(&heavy, 30);
        let (a, b) = (history_of_log(&log, &[], &full), history_of_log(&log, &[], &only));
        for k in 0..30 {
            assert_eq!(a[k][1..], b[k][1..], "step {k}");
        }
        assert!(a[6][0] != 0.0, "the full residual carries the command");
        assert_eq!(Inputs::ResidualOnly.slots(), &[1, 2]);
        assert_eq!(Inputs::ResidualOnly.width(), 2);
        assert_eq!(Inputs::ALL.iter().map(|i| i.width()).collect::<Vec<_>>(), [0, 1, 3, 3, 2]);
    }

    #[test]
    fn measured_means_run_over_the_last_steps() {
        let s = spec(Inputs::Measured, 3);
        let log = bicycle_log(&s, 10);
        let h = history_of_log(&log, &[], &s);
        let t = s.period;
        let ay = |j: usize| {
            let (p, n) = (&log[j - 1].0, &log[j].0);
            (n.vy - p.vy) / t + p.vx * p.r
        };
        assert_eq!(h[0], [0.0, 0.0, 0.0]);
        assert_eq!(h[1], [log[0].1, log[1].0.r, ay(1)]);
        let k = 7;
        let mean_r = (log[5].0.r + log[6].0.r + log[7].0.r) / 3.0;
        let mean_ay = (ay(5) + ay(6) + ay(7)) / 3.0;
        assert!((h[k][1] - mean_r).abs() < 1e-15 && (h[k][2] - mean_ay).abs() < 1e-12, "{:?}", h[k]);
    }

    #[test]
    fn a_break_restarts_the_history_and_the_tracker_agrees_with_the_log() {
        let s = spec(Inputs::Measured, 3);
        let log = bicycle_log(&s, 30);
        let h = history_of_log(&log, &[10, 20], &s);
        assert_eq!(h[10], [0.0, 0.0, 0.0]);
        assert_eq!(h[20], [0.0, 0.0, 0.0]);
        let mut tracker = HistoryTracker::new(s);
        for (k, (x, u)) in log.iter().enumerate().take(10) {
            assert_eq!(tracker.observe(x), h[k]);
            tracker.commanded(x, *u);
        }
        tracker.reset();
        for (k, (x, u)) in log.iter().enumerate().skip(10).take(10) {
            assert_eq!(tracker.observe(x).map(f64::to_bits), h[k].map(f64::to_bits));
            tracker.commanded(x, *u);
        }
    }
}
