//! One dynamic-MPC solve at the paper's horizon (N = 20): model, exact discretisation,
//! condensing and the clarabel QP, for a state tracking an arc (no constraint active), a typical
//! curvy state with an active rate constraint and a state with active steering / rate
//! constraints, with the solver rebuilt each step, updated in place, or behind the closed-form
//! shortcut (which only the tracking state can take).

use criterion::{Criterion, criterion_group, criterion_main};
use lpt_scenario::Scenario;
use lpt_sim::control::mpc::{Mpc, QpMode};
use std::hint::black_box;

fn bench_mpc(c: &mut Criterion) {
    let sc = Scenario::paper();
    let n = sc.mpc.horizon;
    let dt = sc.simulation.control_period;
    // Curvature rising from 1/30 toward 1/20 1/m along the horizon.
    let curvy: Vec<f64> =
        (0..n).map(|k| 1.0 / 30.0 + (1.0 / 20.0 - 1.0 / 30.0) * k as f64 / n as f64).collect();
    let sharp = vec![1.0 / 15.0; n];
    // (name, x0, vx, curvature preview, previous command)
    type Case<'a> = (&'a str, [f64; 4], f64, &'a [f64], f64);
    let steady = vec![1.0 / 30.0; n];
    let cases: [Case; 3] = [
        // Tracking a 30 m arc closely: no constraint active, the shortcut's case.
        ("tracking", [0.005, 0.0, 0.01, 0.0], 10.0, &steady, f64::NAN),
        ("typical", [0.3, 0.0, 0.05, 0.0], 10.0, &curvy, 0.1),
        ("saturated", [-1.5, 0.0, 0.3, 0.0], 12.0, &sharp, 0.0),
    ];
    let mut group = c.benchmark_group("mpc_solve_n20");
    for (name, x0, vx, kappa, prev) in cases {
        // Tracking: the previous command is the steady one (the fixed point prev = u*_0).
        let prev = if prev.is_nan() {
            let m = Mpc::new(&sc.mpc, &sc.vehicle);
            (0..50).fold(0.0, |p, _| m.unconstrained(x0, vx, kappa, p, dt)[0])
        } else {
            prev
        };
        // Clarabel at every solve (the shortcut off), with the QP updated in place or rebuilt.
        let mut clarabel_only = sc.mpc.clone();
        clarabel_only.closed_form_shortcut = false;
        for (mode_name, mode) in [("update", QpMode::UpdateInPlace), ("rebuild", QpMode::Rebuild)] {
            let mut mpc = Mpc::new(&clarabel_only, &sc.vehicle);
            mpc.mode = mode;
            // Vary vx slightly so nothing can be cached between iterations.
            let mut i = 0u32;
            group.bench_function(format!("{name}/{mode_name}"), |bch| {
                bch.iter(|| {
                    i = i.wrapping_add(1);
                    let v = vx + 1e-3 * (i % 7) as f64;
                    black_box(mpc.solve(black_box(x0), v, black_box(kappa), prev, dt))
                })
            });
            assert_eq!(mpc.fallbacks, 0, "{name}/{mode_name} fell back");
        }
        // With the closed-form shortcut: U* when feasible, clarabel otherwise.
        let mut cfg = sc.mpc.clone();
        cfg.closed_form_shortcut = true;
        let mut mpc = Mpc::new(&cfg, &sc.vehicle);
        let mut i = 0u32;
        let taken = mpc.solve(x0, vx, kappa, prev, dt).status == lpt_sim::control::SolveStatus::ClosedForm;
        assert_eq!(taken, name == "tracking", "{name}: shortcut taken = {taken}");
        group.bench_function(format!("{name}/shortcut"), |bch| {
            bch.iter(|| {
                i = i.wrapping_add(1);
                let v = vx + 1e-3 * (i % 7) as f64;
                black_box(mpc.solve(black_box(x0), v, black_box(kappa), prev, dt))
            })
        });
        // The closed-form unconstrained solution, for scale.
        let mpc = Mpc::new(&sc.mpc, &sc.vehicle);
        group.bench_function(format!("{name}/closed_form"), |bch| {
            bch.iter(|| black_box(mpc.unconstrained(black_box(x0), vx, black_box(kappa), prev, dt)))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_mpc);
criterion_main!(benches);
