//! Closed-loop episodes: MPC and pure pursuit on S1 at 10 m/s (the paper's test episode),
//! reported as time per episode; the real-time factor is simulated time / wall time.

use criterion::{Criterion, criterion_group, criterion_main};
use lpt::episode::EpisodeSpec;
use lpt::scenario::Scenario;
use lpt::world::World;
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
}

criterion_group!(benches, episodes);
criterion_main!(benches);
