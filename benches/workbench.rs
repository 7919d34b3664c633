//! Workbench timings (`cargo bench --bench workbench`): collecting the first runs of the paper
//! stream through the workbench (worker pool, and serial) against the `lpt collect` code path
//! (criterion); then, on the quick scenario, the wall time of `advance(budget)` slices while
//! collecting, learning and evaluating (what a UI frame waits for), and save / load of the
//! whole state.

use criterion::{Criterion, criterion_group};
use lpt_collect::tasks::{RunSpec, TaskStream, drive_run, plan};
use lpt_scenario::world::World;
use lpt_scenario::{QUICK_TOML, Scenario};
use lpt_workbench::{Command, Count, Workbench};
use rayon::prelude::*;
use std::time::Instant;

/// Runs of the paper stream collected per sample: a fixed prefix of the plan (the whole stream,
/// 54 runs, takes too long for criterion's samples on two cores; `lpt run` against
/// `lpt collect` on all of it is in the README).
const PAPER_RUNS: usize = 6;

/// The paper stream's first runs: through the workbench on the pool (as the TUI and `lpt run`
/// do) and serially, and as `lpt collect` does (`tasks::collect`: `par_iter` over the runs, then
/// the stream assembled in order). All three give the same stream (asserted once).
fn collect_paper(c: &mut Criterion) {
    let world = World::new(Scenario::paper()).unwrap();
    let runs: Vec<RunSpec> = plan(&world).into_iter().take(PAPER_RUNS).collect();
    let lpt_collect = || {
        let results: Vec<_> = runs.par_iter().map(|r| drive_run(&world, r)).collect();
        let mut stream = TaskStream::new();
        for (spec, result) in runs.iter().cloned().zip(results) {
            stream.push_run(&world, spec, result);
        }
        stream
    };
    let workbench = |parallel: bool| {
        let mut wb = Workbench::new(world.clone()).unwrap();
        wb.set_parallel_collect(parallel);
        wb.execute(Command::Collect(Count::N(PAPER_RUNS))).unwrap();
        wb
    };
    let expected = lpt_collect();
    assert!(workbench(true).runs() == &expected.runs[..] && workbench(false).tasks() == &expected.tasks[..]);
    let mut g = c.benchmark_group(format!("collect_paper_first_{PAPER_RUNS}_runs"));
    g.sample_size(10);
    g.bench_function("lpt_collect_path", |b| b.iter(lpt_collect));
    g.bench_function("workbench_pool", |b| b.iter(|| workbench(true)));
    g.bench_function("workbench_serial", |b| b.iter(|| workbench(false)));
    g.finish();
}

criterion_group!(benches, collect_paper);

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    benches();
    slices_and_saves();
    Criterion::default().configure_from_args().final_summary();
}

/// `advance` slices and save / load on the quick scenario (printed).
fn slices_and_saves() {
    let world = World::new(Scenario::from_toml_str(QUICK_TOML, "quick.toml").unwrap()).unwrap();
    for budget in [1usize, 64, 256, 1024, 0] {
        let mut wb = Workbench::new(world.clone()).unwrap();
        let t0 = Instant::now();
        let mut slices = Vec::new();
        for c in ["collect all", "learn all", "evaluate"] {
            wb.apply(Command::parse(c).unwrap().unwrap()).unwrap();
            loop {
                let t = Instant::now();
                // Budget 0 here stands for `advance_for(10 ms)`.
                let idle = if budget == 0 {
                    wb.advance_for(std::time::Duration::from_millis(10))
                } else {
                    wb.advance(budget)
                };
                slices.push(t.elapsed().as_secs_f64() * 1e3);
                if idle {
                    break;
                }
            }
        }
        let total = t0.elapsed().as_secs_f64();
        let n = slices.len();
        let med = percentile(&mut slices, 0.5);
        let p99 = percentile(&mut slices, 0.99);
        let max = slices[n - 1];
        println!(
            "{}: {n} slices, median {med:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; protocol {total:.2} s",
            if budget == 0 { "advance_for(10 ms)".to_string() } else { format!("advance({budget})") }
        );
    }
    let mut wb = Workbench::new(world).unwrap();
    for c in ["collect all", "learn all", "evaluate", "episode S1 10 agem-me", "tick 800"] {
        wb.execute(Command::parse(c).unwrap().unwrap()).unwrap();
    }
    let dir = std::env::temp_dir().join(format!("lpt-bench-{}", std::process::id()));
    let path = dir.join("quick.json");
    let t = Instant::now();
    wb.execute(Command::Save(path.display().to_string())).unwrap();
    let save_s = t.elapsed().as_secs_f64();
    let size = std::fs::metadata(&path).unwrap().len();
    let t = Instant::now();
    let back = Workbench::load_file(&path).unwrap();
    let load_s = t.elapsed().as_secs_f64();
    assert!(back.snapshot_bytes() == wb.snapshot_bytes());
    println!(
        "save {:.1} ms, load {:.1} ms (re-simulating 800 episode steps), {size} bytes",
        save_s * 1e3,
        load_s * 1e3
    );
    let _ = std::fs::remove_dir_all(&dir);
}
