//! Closed-loop behaviour on the default (paper) scenario: what issue 2 promises.

use lpt::episode::EpisodeSpec;
use lpt::scenario::Scenario;
use lpt::world::World;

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
