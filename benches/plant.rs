//! Plant benchmarks: one RK4 step of the dual-track plant in a steady turn (paper vehicle, on
//! its load-sensitive tyres and on the linear ones), and a 10 s open-loop run. Target (DESIGN.md section 6): >= 500k RK4 steps/s.
//!
//! After the criterion runs, a short self-timed summary prints the median step time and
//! steps/s = 1 / median.

use criterion::{Criterion, Throughput};
use lpt_scenario::Scenario;
use lpt_sim::vehicle::plant::{Plant, PlantInput, VehicleState};
use lpt_sim::vehicle::{SpeedController, SteerProfile, simulate_open_loop};
use std::hint::black_box;
use std::time::Instant;

/// The paper vehicle (`car`, or the scenario's) settled in a steady left turn at 10 m/s with
/// 0.05 rad of steering.
fn steady_turn(car: Option<lpt_sim::vehicle::VehicleConfig>) -> (Plant, VehicleState, PlantInput, f64) {
    let sc = Scenario::paper();
    let plant = Plant::new(&car.unwrap_or(sc.vehicle), sc.simulation.min_slip_speed);
    let mut speed = SpeedController::new(&sc.speed_control);
    let dt = sc.simulation.dt;
    let cp = sc.simulation.control_period;
    let mut s = VehicleState { vx: 10.0, ..VehicleState::default() };
    let mut u = PlantInput::default();
    for _ in 0..(5.0 / cp) as usize {
        u = PlantInput {
            delta_cmd: 0.05,
            force_cmd: speed.force(10.0, s.vx, cp, plant.cfg.mass, plant.resistance(s.vx)),
        };
        for _ in 0..(cp / dt).round() as usize {
            plant.step(&mut s, &u, dt);
        }
    }
    assert!(s.r > 0.1, "not turning: {s:?}");
    (plant, s, u, dt)
}

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant");
    g.throughput(Throughput::Elements(1));
    for (name, car) in [
        ("rk4_step_steady_turn", None),
        ("rk4_step_steady_turn_linear_tyres", lpt_sim::vehicle::presets::preset("paper")),
    ] {
        let (plant, s0, u, dt) = steady_turn(car);
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut s = black_box(s0);
                plant.step(&mut s, black_box(&u), dt);
                s
            })
        });
    }
    g.finish();
}

fn bench_open_loop(c: &mut Criterion) {
    let sim = Scenario::paper().sim();
    let profile = SteerProfile::parse("step:0.05@1").unwrap();
    let mut g = c.benchmark_group("open_loop");
    g.sample_size(20);
    g.bench_function("step_10s_at_10mps", |b| {
        b.iter(|| simulate_open_loop(black_box(&sim), 10.0, &profile, 10.0))
    });
    g.finish();
}

/// Median of 41 batches of 20k steps, printed as ns/step and steps/s.
fn summary() {
    let (plant, s0, u, dt) = steady_turn(None);
    let batch = 20_000;
    let mut times: Vec<f64> = (0..41)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..batch {
                let mut s = black_box(s0);
                plant.step(&mut s, black_box(&u), dt);
                black_box(s);
            }
            start.elapsed().as_secs_f64() / batch as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "summary: Plant::step median {:.1} ns = {:.0} RK4 steps/s (target >= 500000)",
        median * 1e9,
        1.0 / median
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench_step(&mut c);
    bench_open_loop(&mut c);
    c.final_summary();
    summary();
}
