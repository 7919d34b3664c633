//! Closed-loop episodes: MPC and pure pursuit on S1 at 10 m/s (the paper's test episode),
//! reported as time per episode; the real-time factor is simulated time / wall time. And one
//! collection run (the first planned run of the paper stream: MPC drive, relabelling, split)
//! with the MPC's closed-form shortcut (the default) and with clarabel at every step.

use criterion::{Criterion, criterion_group, criterion_main};
use lpt_collect::tasks::{drive_run, plan};
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::EpisodeSpec;
use std::hint::black_box;

fn episodes(c: &mut Criterion) {
    let world = World::new(Scenario::paper()).unwrap();
    let mut group = c.benchmark_group("episode");
    group.sample_size(10);
    for name in ["mpc", "pp"] {
        let mut ctrl = world.baseline(name).unwrap();
        let sim_seconds = world.drive(EpisodeSpec::constant("S1", 10.0), ctrl.as_mut()).unwrap().time();
        eprintln!("episode S1@10 with {name}: {sim_seconds:.1} s simulated");
        group.bench_function(format!("S1_10mps_{name}"), |b| {
            b.iter(|| {
                black_box(world.drive(EpisodeSpec::constant("S1", 10.0), ctrl.as_mut()).unwrap().metrics())
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("collection_run");
    group.sample_size(10);
    for (name, shortcut) in [("shortcut", true), ("clarabel_only", false)] {
        let mut scenario = Scenario::paper();
        scenario.mpc.closed_form_shortcut = shortcut;
        let world = World::new(scenario).unwrap();
        let run = plan(&world).into_iter().next().expect("the paper plan has runs");
        group.bench_function(format!("paper_run_0_{name}"), |b| {
            b.iter(|| black_box(drive_run(&world, &run).map(|r| r.samples.len())))
        });
    }
    group.finish();
}

criterion_group!(benches, episodes);
criterion_main!(benches);
