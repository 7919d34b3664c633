//! Excitation of the driving experience: disturbances during a collection run, so that the
//! hindsight-relabelled data contain recovery manoeuvres and not only perfect tracking.
//!
//! Two seeded parts, both functions of time only (never of the vehicle state), so a run is
//! fully determined by its [`Disturbance`]:
//!
//! - **Kicks.** At times t_1 < t_2 < ... with t_0 = 0 and t_{i+1} - t_i ~ U[0.5, 1.5] T_kick
//!   the pose jumps: the position by d_i ~ U[-d_max, d_max] to the vehicle's left,
//!   (X, Y) += d_i (-sin psi, cos psi), and the heading by dpsi_i ~ U[-psi_max, psi_max];
//!   the body-frame velocities are kept, so the car keeps its speed in its new direction. The
//!   controller then has to recover. A kick breaks the driven path, so relabelling treats the
//!   log between two kicks as one path (`lpt_collect::relabel::relabel_segments`).
//! - **Steering noise** in the style of DART (Laskey et al., 2017): the executed command is
//!   the controller's plus n_k, a stationary first-order low-pass (Ornstein-Uhlenbeck) process
//!   sampled at the control period T_c:
//!
//!   n_0 ~ N(0, sigma^2),  n_{k+1} = a n_k + sigma sqrt(1 - a^2) w_k,  w_k ~ N(0, 1),
//!   a = exp(-2 pi f_c T_c)
//!
//!   (standard deviation sigma, corner frequency f_c). The logged command, and so the label,
//!   is the executed one: the driven path is what that command produced.

use crate::vehicle::VehicleState;
use lpt_base::settings::Checker;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How the collection runs are excited so that the relabelled experience contains recovery
/// manoeuvres (see [`crate::excitation`]). Every field is optional; a zero turns its part off.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ExcitationConfig {
    /// Largest random initial heading offset of a run, rad (uniform in [-a, a]).
    pub initial_heading: f64,
    /// Mean time between kicks, s (each gap uniform in [0.5, 1.5] x this); 0 = no kicks.
    pub kick_interval: f64,
    /// Largest lateral jump of a kick, m (uniform in [-a, a], to the vehicle's left).
    pub kick_lateral: f64,
    /// Largest heading jump of a kick, rad (uniform in [-a, a]).
    pub kick_heading: f64,
    /// Standard deviation of the steering noise added to the MPC's command, rad; 0 = none.
    pub noise_std: f64,
    /// Corner frequency of the noise's first-order low-pass, Hz.
    pub noise_bandwidth: f64,
}

impl Default for ExcitationConfig {
    fn default() -> Self {
        ExcitationConfig {
            initial_heading: 0.0,
            kick_interval: 0.0,
            kick_lateral: 0.0,
            kick_heading: 0.0,
            noise_std: 0.0,
            noise_bandwidth: 1.0,
        }
    }
}

impl ExcitationConfig {
    /// Range checks under `tasks.excitation`; the noise's corner frequency must be below the
    /// Nyquist frequency of the control period `control_period`.
    pub fn check(&self, c: &mut Checker, control_period: f64) {
        let x = self;
        c.range(x.initial_heading, 0.0, 0.5, "tasks.excitation.initial_heading");
        c.check(
            x.kick_interval == 0.0 || (x.kick_interval.is_finite() && (0.2..=1e4).contains(&x.kick_interval)),
            "tasks.excitation.kick_interval",
            &format!("{} must be 0 (no kicks) or in [0.2, 10000] s", x.kick_interval),
        );
        c.range(x.kick_lateral, 0.0, 2.0, "tasks.excitation.kick_lateral");
        c.range(x.kick_heading, 0.0, 0.5, "tasks.excitation.kick_heading");
        c.range(x.noise_std, 0.0, 0.3, "tasks.excitation.noise_std");
        let nyquist = 0.5 / control_period;
        c.range(x.noise_bandwidth, 1e-3, nyquist.max(1e-3), "tasks.excitation.noise_bandwidth");
    }
}

/// The disturbance settings of one run plus its seed: everything needed to replay it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Mean time between kicks, s (0 = no kicks).
    pub kick_interval: f64,
    /// Largest lateral jump of a kick, m.
    pub kick_lateral: f64,
    /// Largest heading jump of a kick, rad.
    pub kick_heading: f64,
    /// Steering noise standard deviation, rad (0 = none).
    pub noise_std: f64,
    /// Steering noise corner frequency, Hz.
    pub noise_bandwidth: f64,
    /// Seed of this run's kick and noise generators.
    pub seed: u64,
}

impl Disturbance {
    /// The disturbance a scenario's excitation asks for, or `None` when it has no kicks and no
    /// noise (initial offsets are not disturbances: they are part of the start pose).
    pub fn from_config(cfg: &ExcitationConfig, seed: u64) -> Option<Self> {
        let kicks = cfg.kick_interval > 0.0 && (cfg.kick_lateral > 0.0 || cfg.kick_heading > 0.0);
        (kicks || cfg.noise_std > 0.0).then_some(Disturbance {
            kick_interval: if kicks { cfg.kick_interval } else { 0.0 },
            kick_lateral: cfg.kick_lateral,
            kick_heading: cfg.kick_heading,
            noise_std: cfg.noise_std,
            noise_bandwidth: cfg.noise_bandwidth,
            seed,
        })
    }
}

/// One kick as applied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kick {
    /// Simulation time, s.
    pub t: f64,
    /// Lateral jump to the vehicle's left, m.
    pub lateral: f64,
    /// Heading jump, rad.
    pub heading: f64,
}

/// The running generator of a [`Disturbance`] inside an episode.
#[derive(Debug, Clone)]
pub struct DisturbanceState {
    spec: Disturbance,
    kick_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    next_kick: f64,
    /// Current noise value n_k, rad.
    noise: f64,
    /// a = exp(-2 pi f_c T_c).
    decay: f64,
    kicks: Vec<Kick>,
}

/// A uniform draw in [-amplitude, amplitude].
fn symmetric(rng: &mut ChaCha8Rng, amplitude: f64) -> f64 {
    amplitude * (2.0 * rng.random::<f64>() - 1.0)
}

/// A standard normal draw (Box-Muller on two uniforms; portable and seeded).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl DisturbanceState {
    /// Start the generators for an episode with control period `control_period` (s).
    pub fn new(spec: Disturbance, control_period: f64) -> Self {
        let mut kick_rng = ChaCha8Rng::seed_from_u64(lpt_base::seed::derive(spec.seed, "kicks", 0));
        let mut noise_rng = ChaCha8Rng::seed_from_u64(lpt_base::seed::derive(spec.seed, "steering-noise", 0));
        let next_kick = if spec.kick_interval > 0.0 {
            spec.kick_interval * (0.5 + kick_rng.random::<f64>())
        } else {
            f64::INFINITY
        };
        let noise = spec.noise_std * standard_normal(&mut noise_rng);
        let decay = (-std::f64::consts::TAU * spec.noise_bandwidth * control_period).exp();
        DisturbanceState { spec, kick_rng, noise_rng, next_kick, noise, decay, kicks: Vec::new() }
    }

    /// The noise n_k for this control step; advances the process to n_{k+1}.
    pub fn next_noise(&mut self) -> f64 {
        if self.spec.noise_std == 0.0 {
            return 0.0;
        }
        let n = self.noise;
        let a = self.decay;
        self.noise =
            a * n + self.spec.noise_std * (1.0 - a * a).sqrt() * standard_normal(&mut self.noise_rng);
        n
    }

    /// Apply the kick due at time `t` (if any) to `state`; returns whether one was applied.
    pub fn kick_if_due(&mut self, t: f64, state: &mut VehicleState) -> bool {
        if t < self.next_kick {
            return false;
        }
        let lateral = symmetric(&mut self.kick_rng, self.spec.kick_lateral);
        let heading = symmetric(&mut self.kick_rng, self.spec.kick_heading);
        let (sin, cos) = state.psi.sin_cos();
        state.x -= sin * lateral;
        state.y += cos * lateral;
        state.psi += heading;
        self.kicks.push(Kick { t, lateral, heading });
        self.next_kick += self.spec.kick_interval * (0.5 + self.kick_rng.random::<f64>());
        true
    }

    /// The kicks applied so far.
    pub fn kicks(&self) -> &[Kick] {
        &self.kicks
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(noise_std: f64, bandwidth: f64, kick_interval: f64) -> Disturbance {
        Disturbance {
            kick_interval,
            kick_lateral: 0.5,
            kick_heading: 0.1,
            noise_std,
            noise_bandwidth: bandwidth,
            seed: 11,
        }
    }

    /// The OU process has the stationary variance sigma^2 and the lag-1 autocorrelation a.
    #[test]
    fn noise_has_the_stated_std_and_correlation() {
        let (sigma, fc, tc) = (0.02, 1.0, 0.02);
        let mut d = DisturbanceState::new(spec(sigma, fc, 0.0), tc);
        let n: Vec<f64> = (0..400_000).map(|_| d.next_noise()).collect();
        let mean = n.iter().sum::<f64>() / n.len() as f64;
        let var = n.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n.len() as f64;
        let lag1 = n.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / (n.len() - 1) as f64;
        let a = (-std::f64::consts::TAU * fc * tc).exp();
        assert!((var.sqrt() / sigma - 1.0).abs() < 0.05, "std {} vs {sigma}", var.sqrt());
        assert!((lag1 / var - a).abs() < 0.01, "rho1 {} vs {a}", lag1 / var);
        assert!(mean.abs() < 0.1 * sigma, "mean {mean}");
    }

    #[test]
    fn kicks_arrive_at_the_configured_rate_and_move_the_pose() {
        let mut d = DisturbanceState::new(spec(0.0, 1.0, 2.0), 0.02);
        let mut state = VehicleState { vx: 10.0, ..VehicleState::default() };
        let (mut t, mut n) = (0.0, 0);
        while t < 2000.0 {
            let before = state;
            if d.kick_if_due(t, &mut state) {
                n += 1;
                let k = d.kicks().last().copied().unwrap();
                assert!(k.lateral.abs() <= 0.5 && k.heading.abs() <= 0.1);
                let moved = (-(state.x - before.x) * before.psi.sin()
                    + (state.y - before.y) * before.psi.cos()
                    - k.lateral)
                    .abs();
                assert!(moved < 1e-12 && (state.psi - before.psi - k.heading).abs() < 1e-12);
                assert_eq!((state.vx, state.vy, state.r), (before.vx, before.vy, before.r));
            }
            t += 0.02;
        }
        // Mean gap 2 s: about 1000 kicks in 2000 s (gaps uniform in [1, 3] s, sd 0.58 s).
        assert!((950..=1050).contains(&n), "{n} kicks");
        let gaps: Vec<f64> = d.kicks().windows(2).map(|w| w[1].t - w[0].t).collect();
        assert!(gaps.iter().all(|g| *g >= 1.0 - 0.021 && *g <= 3.0 + 0.021));
    }

    #[test]
    fn replays_exactly_from_the_seed() {
        let run = |seed| {
            let mut d = DisturbanceState::new(Disturbance { seed, ..spec(0.03, 2.0, 1.0) }, 0.02);
            let mut st = VehicleState::default();
            let noise: Vec<f64> = (0..500)
                .map(|k| d.kick_if_due(k as f64 * 0.02, &mut st) as u8 as f64 + d.next_noise())
                .collect();
            (noise, d.kicks().to_vec())
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn nothing_configured_is_no_disturbance() {
        let off = ExcitationConfig::default();
        assert_eq!(Disturbance::from_config(&off, 1), None);
        let heading_only = ExcitationConfig { initial_heading: 0.1, ..off.clone() };
        assert_eq!(Disturbance::from_config(&heading_only, 1), None);
        let interval_without_size = ExcitationConfig { kick_interval: 3.0, ..off.clone() };
        assert_eq!(Disturbance::from_config(&interval_without_size, 1), None);
        let noise = ExcitationConfig { noise_std: 0.01, ..off };
        assert_eq!(Disturbance::from_config(&noise, 1).map(|d| d.kick_interval), Some(0.0));
    }
}
