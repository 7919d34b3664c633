//! Closed-loop behaviour on the default (paper) scenario: what the simulator core promises.

use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::EpisodeSpec;

fn world() -> World {
    World::new(Scenario::paper()).unwrap()
}

#[test]
fn mpc_completes_every_section_at_10_mps() {
    let w = world();
    for section in ["S1", "S2", "S3"] {
        let mut mpc = w.baseline("mpc").unwrap();
        let m = w.drive(EpisodeSpec::constant(section, 10.0), mpc.as_mut()).unwrap().metrics();
        assert!(m.completed, "MPC on {section} at 10 m/s: {:?}", m.failure);
        assert!(m.max_abs_ey < 1.0, "MPC on {section}: max |e_y| {}", m.max_abs_ey);
        assert_eq!(m.fallbacks, 0, "MPC on {section}: QP fallbacks");
    }
}

#[test]
fn mpc_tracks_s1_better_than_pure_pursuit() {
    let w = world();
    let mpc = w.evaluate_baseline("mpc").unwrap();
    let pp = w.evaluate_baseline("pp").unwrap();
    assert!(mpc.completed && pp.completed, "{mpc:?} {pp:?}");
    assert!(mpc.max_abs_ey < pp.max_abs_ey, "MPC {} vs PP {}", mpc.max_abs_ey, pp.max_abs_ey);
}

#[test]
fn mpc_fails_with_a_reason_at_15_mps() {
    let w = world();
    let failures: Vec<String> = ["S1", "S2", "S3"]
        .iter()
        .filter_map(|s| {
            let mut mpc = w.baseline("mpc").unwrap();
            w.drive(EpisodeSpec::constant(s, 15.0), mpc.as_mut()).unwrap().metrics().failure
        })
        .collect();
    assert!(!failures.is_empty(), "MPC completed every section at 15 m/s");
    assert!(failures.iter().all(|f| !f.is_empty()));
}

#[test]
fn mpc_never_violates_its_constraints_in_closed_loop() {
    let w = world();
    let cfg = &w.scenario.mpc;
    let tc = w.scenario.simulation.control_period;
    let mut mpc = w.baseline("mpc").unwrap();
    let ep = w.drive(EpisodeSpec::constant("S1", 10.0), mpc.as_mut()).unwrap();
    let mut prev = 0.0;
    let mut max_rate: f64 = 0.0;
    for row in ep.trace() {
        assert!(row.delta_cmd.abs() <= cfg.max_steer + 1e-7, "|delta| {} at t {}", row.delta_cmd, row.t);
        let rate = (row.delta_cmd - prev).abs() / tc;
        assert!(rate <= cfg.max_steer_rate + 1e-5, "rate {rate} at t {}", row.t);
        max_rate = max_rate.max(rate);
        prev = row.delta_cmd;
    }
    // The rate constraint is actually exercised somewhere on S1.
    assert!(max_rate > 0.3 * cfg.max_steer_rate, "max rate {max_rate}");
}

#[test]
fn episodes_are_deterministic() {
    let w = world();
    let run = || {
        let mut pp = w.baseline("pp").unwrap();
        w.drive(EpisodeSpec::constant("S2", 9.0), pp.as_mut()).unwrap().trace().to_vec()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (x.x.to_bits(), x.y.to_bits(), x.delta_cmd.to_bits()),
            (y.x.to_bits(), y.y.to_bits(), y.delta_cmd.to_bits())
        );
    }
}

/// Drives with the shortcut MPC and re-solves every step with clarabel alone.
struct ShortcutCheck {
    fast: lpt_sim::control::mpc::Mpc,
    exact: lpt_sim::control::mpc::Mpc,
    closed_form: usize,
    clarabel: usize,
    worst_gap: f64,
    worst_kkt: f64,
}

impl lpt_sim::control::Controller for ShortcutCheck {
    fn name(&self) -> &str {
        "mpc"
    }
    fn reset(&mut self) {
        self.fast.reset();
        self.exact.reset();
    }
    fn steer(&mut self, obs: &lpt_sim::control::Observation) -> lpt_sim::control::SteerDecision {
        use lpt_sim::control::SolveStatus;
        use lpt_sim::control::mpc::{constraint_adjoint, constraint_rows};
        let (x0, kappa) = self.fast.error_state(obs);
        let (vx, prev, dt) = (obs.state.vx, obs.prev_delta_cmd, obs.dt);
        let exact = self.exact.solve(x0, vx, &kappa, prev, dt);
        assert_eq!(exact.status, SolveStatus::Solved, "clarabel solves every step");
        // KKT of min U'HU + 2f'U s.t. GU <= g at clarabel's (u, z): stationarity
        // 2Hu + 2f + G'z = 0, primal and dual feasibility, complementary slackness.
        let qp = self.exact.build_qp(&self.exact.condensed(vx), x0, vx, &kappa, prev, dt);
        let u = nalgebra::DVector::from_column_slice(&exact.u);
        let grad = 2.0 * (&qp.h * &u + &qp.f);
        let gtz = constraint_adjoint(&exact.duals);
        let stationarity = grad.iter().zip(&gtz).map(|(a, b)| (a + b).abs()).fold(0.0, f64::max);
        let rows = constraint_rows(&exact.u);
        let mut kkt = stationarity / (1.0 + grad.amax());
        for ((gu, g), z) in rows.iter().zip(&qp.g_rhs).zip(&exact.duals) {
            kkt = kkt.max(gu - g).max(-z).max((z * (g - gu)).abs());
        }
        self.worst_kkt = self.worst_kkt.max(kkt);
        let fast = self.fast.solve(x0, vx, &kappa, prev, dt);
        match fast.status {
            SolveStatus::ClosedForm => {
                self.closed_form += 1;
                self.worst_gap = self.worst_gap.max((fast.u[0] - exact.u[0]).abs());
            }
            SolveStatus::Solved => self.clarabel += 1,
            SolveStatus::Fallback => panic!("the shortcut MPC fell back"),
        }
        let delta_cmd = fast.u[0].clamp(-self.fast.cfg.max_steer, self.fast.cfg.max_steer);
        lpt_sim::control::SteerDecision { delta_cmd, preview: None, solve: None }
    }
}

/// The closed-form shortcut: when the unconstrained minimiser is feasible it is the QP's solution.
/// On S1, S2, S3 at several speeds, every step: the shortcut's first move equals clarabel's within 1e-6
/// rad, and where the shortcut is not taken clarabel's answer satisfies the KKT conditions.
#[test]
fn closed_form_shortcut_equals_clarabel_and_clarabel_satisfies_kkt() {
    let w = world();
    let mut cfg = w.scenario.mpc.clone();
    cfg.closed_form_shortcut = true;
    let mut clarabel_only = cfg.clone();
    clarabel_only.closed_form_shortcut = false;
    let mut check = ShortcutCheck {
        fast: lpt_sim::control::mpc::Mpc::new(&cfg, &w.scenario.vehicle),
        exact: lpt_sim::control::mpc::Mpc::new(&clarabel_only, &w.scenario.vehicle),
        closed_form: 0,
        clarabel: 0,
        worst_gap: 0.0,
        worst_kkt: 0.0,
    };
    for section in ["S1", "S2", "S3"] {
        for speed in [5.0, 10.0, 14.0] {
            w.drive(EpisodeSpec::constant(section, speed), &mut check).unwrap();
        }
    }
    eprintln!(
        "shortcut: {} closed-form steps, {} clarabel steps, worst first-move gap {:e} rad, worst KKT {:e}",
        check.closed_form, check.clarabel, check.worst_gap, check.worst_kkt
    );
    assert!(check.closed_form > 1000 && check.clarabel > 100, "{} / {}", check.closed_form, check.clarabel);
    assert!(check.worst_gap < 1e-6, "shortcut vs clarabel first move: {:e} rad", check.worst_gap);
    assert!(check.worst_kkt < 1e-6, "worst KKT residual {:e}", check.worst_kkt);
}
