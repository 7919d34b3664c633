//! Learner benchmarks: one training step (batch 64: pack + loss_and_grad + Adam) of the paper's
//! 5-64-64-1 policy, reported in samples/s; one step of each paper method's learner on real
//! paper tasks with its memory filled (A-GEM's step includes the memory batch and the
//! projection); both in f64 and f32 passes (`learner.precision`); the evaluated memory's update
//! at the end of a task; the evaluation after a task (b row and closed-loop test);
//! single-state inference.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lpt_collect::tasks::collect_first;
use lpt_learn::adam::Adam;
use lpt_learn::dataset::{FeatureScaling, MiniBatch, Policy, Sample};
use lpt_learn::learner::Learner;
use lpt_learn::memory::{EpisodicMemory, EvalContext, Evaluator, MemoryFull, NeighbourSearch, Selection};
use lpt_learn::mlp::{Mlp, Precision, Workspace};
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_study::coverage::CoverageIndex;
use lpt_study::experiment::Checkpoint;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BATCH: usize = 64;

fn data(rng: &mut ChaCha8Rng, n: usize) -> Vec<Sample> {
    (0..n)
        .map(|_| Sample {
            state: [
                rng.random_range(1.0..3.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(3.0..15.0),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            ],
            action: rng.random_range(-0.3..0.3),
            history: Default::default(),
        })
        .collect()
}

fn scaling() -> FeatureScaling {
    FeatureScaling::new([2.0, 1.0, 10.0, 0.5, 0.5], 0.3)
}

fn bench_train_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("learn");
    g.throughput(Throughput::Elements(BATCH as u64));
    for precision in [Precision::F64, Precision::F32] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let samples = data(&mut rng, 4096);
        let sc = scaling();
        let mut mlp = Mlp::new(&[5, 64, 64, 1], &mut rng).with_precision(precision);
        let mut adam = Adam::with_lr(mlp.n_params(), 1e-3);
        let mut grad = vec![0.0; mlp.n_params()];
        let mut ws = Workspace::new();
        let mut batch = MiniBatch::new();
        let mut idx = vec![0usize; BATCH];
        let name = precision.name();
        g.bench_function(format!("train_step_b64_5x64x64x1_{name}"), |b| {
            b.iter(|| {
                for i in idx.iter_mut() {
                    *i = rng.random_range(0..samples.len());
                }
                batch.fill(&sc, &samples, &idx);
                let loss = mlp.loss_and_grad_with(&mut ws, &batch.inputs, &batch.targets, &mut grad);
                adam.step(mlp.params_mut(), &grad);
                black_box(loss)
            })
        });
        g.bench_function(format!("loss_and_grad_b64_5x64x64x1_{name}"), |b| {
            b.iter(|| {
                black_box(mlp.loss_and_grad_with(
                    &mut ws,
                    black_box(&batch.inputs),
                    &batch.targets,
                    &mut grad,
                ))
            })
        });
    }
    g.finish();
}

/// A learner of each paper method that has learned the first paper tasks (memories filled),
/// then one training step of a further task: samples/s of the current task as in `timing.json`.
fn bench_method_steps(c: &mut Criterion) {
    let world = World::new(Scenario::paper()).unwrap();
    let stream = collect_first(&world, 4);
    let tasks = &stream.tasks;
    assert!(tasks.len() >= 3, "the first paper runs give tasks");
    let mut cfg = world.scenario.learner.clone();
    let mut g = c.benchmark_group("learner_step");
    g.throughput(Throughput::Elements(cfg.batch_size as u64));
    for precision in [Precision::F64, Precision::F32] {
        cfg.precision = precision;
        for method in [Method::Naive, Method::Agem, Method::AgemMe] {
            cfg.epochs = world.scenario.learner.epochs;
            let mut learner = Learner::new(method, &cfg, 1);
            for k in 0..tasks.len() - 1 {
                learner.learn_task(tasks, k);
            }
            // Enough epochs that the benchmark never ends the task.
            learner.cfg.epochs = usize::MAX / (tasks[tasks.len() - 1].train.len() + 1);
            learner.begin_task(tasks, tasks.len() - 1);
            let name = format!("{}_{}", method.name(), precision.name());
            g.bench_function(name, |b| b.iter(|| black_box(learner.advance(tasks, 1))));
        }
    }
    g.finish();

    // The evaluated memory's update at the end of a task (eq. 8-10 over every training sample
    // of the last task), from the memory the AgemMe learner holds after the earlier tasks.
    let mut learner = Learner::new(Method::AgemMe, &world.scenario.learner, 1);
    for k in 0..tasks.len() - 1 {
        learner.learn_task(tasks, k);
    }
    let memory = learner.memory.clone().expect("agem-me has a memory");
    let last = &tasks[tasks.len() - 1];
    let mut g = c.benchmark_group("memory");
    g.throughput(Throughput::Elements(last.train.len() as u64));
    let eval = memory.config().eval;
    for search in [NeighbourSearch::Index, NeighbourSearch::Scan] {
        g.bench_function(format!("offer_task_evaluated_{}_entries_{search:?}", memory.len()), |b| {
            b.iter_batched(
                || memory.clone(),
                |mut m| {
                    let data = last.train.samples.as_slice();
                    black_box(m.offer_task_searching(last.index, data, &eval, search).decisions.len())
                },
                criterion::BatchSize::SmallInput,
            )
        });
    }
    // The EVAL alone: scoring the last task's samples (label-deviation: each sample's
    // neighbourhood within eta).
    let samples: Vec<([f64; 5], f64)> = last.train.samples.iter().map(|s| (s.state, s.action)).collect();
    let Selection::Evaluated { eta, scales, .. } = memory.config().selection else {
        panic!("agem-me evaluates")
    };
    let ctx = EvalContext { eta, scales };
    g.bench_function(format!("score_task_{}_samples_{}", samples.len(), eval.name()), |b| {
        b.iter(|| black_box(eval.score_task(&samples, &ctx)))
    });
    // A full memory (capacity entries of spread-out random states) offered 2700 more.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut full = learner.memory.clone().expect("agem-me has a memory");
    let mut k = 1000;
    while full.len() < world.scenario.learner.memory_capacity {
        full.offer_task(k, data(&mut rng, 2700).as_slice());
        k += 1;
    }
    let offered = data(&mut rng, 2700);
    for search in [NeighbourSearch::Index, NeighbourSearch::Scan] {
        g.bench_function(format!("offer_task_evaluated_full_{}_entries_{search:?}", full.len()), |b| {
            b.iter_batched(
                || full.clone(),
                |mut m| {
                    black_box(m.offer_task_searching(k, offered.as_slice(), &eval, search).decisions.len())
                },
                criterion::BatchSize::SmallInput,
            )
        });
    }
    // The same under the `coverage` full rule (its nearest entries and closest pair).
    let mut config = *full.config();
    if let Selection::Evaluated { full, .. } = &mut config.selection {
        *full = MemoryFull::Coverage;
    }
    let mut spread = EpisodicMemory::new(config).expect("a valid memory");
    let mut k = 1000;
    while spread.len() < world.scenario.learner.memory_capacity {
        spread.offer_task(k, data(&mut rng, 2700).as_slice());
        k += 1;
    }
    g.bench_function(format!("offer_task_evaluated_full_{}_entries_coverage", spread.len()), |b| {
        b.iter_batched(
            || spread.clone(),
            |mut m| black_box(m.offer_task(k, offered.as_slice()).decisions.len()),
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();

    // The evaluation after a task: the b row over these tasks and the closed-loop test (S1 at
    // 10 m/s with the coverage against the tasks learned).
    let mut learner = Learner::new(Method::Naive, &world.scenario.learner, 1);
    learner.learn_task(tasks, 0);
    let mut index = CoverageIndex::new(learner.policy.scaling);
    index.extend_to(tasks, 1);
    let checkpoint = Checkpoint::of(&learner);
    let mut g = c.benchmark_group("evaluation");
    g.sample_size(10);
    g.bench_function(format!("after_task_b_row_{}_tasks_and_S1_test", tasks.len()), |b| {
        b.iter(|| black_box(checkpoint.evaluate(&world, tasks, &index)))
    });
    g.finish();

    // The coverage statistic's index: grown over every task, then asked for the nearest
    // training state of the earlier tasks to each state of the last task, nudged.
    let mut g = c.benchmark_group("coverage");
    let scaling = learner.policy.scaling;
    g.bench_function(format!("grow_index_{}_tasks", tasks.len()), |b| {
        b.iter(|| {
            let mut index = CoverageIndex::new(scaling);
            index.extend_to(tasks, tasks.len());
            black_box(index.len())
        })
    });
    let mut index = CoverageIndex::new(scaling);
    index.extend_to(tasks, tasks.len());
    let queries: Vec<[f64; 5]> =
        tasks[tasks.len() - 1].train.iter().map(|s| s.state.map(|v| v * 1.01 + 0.001)).collect();
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function(format!("nearest_{}_states_of_the_last_task", queries.len()), |b| {
        b.iter(|| black_box(index.coverage(&queries, tasks.len() - 1)))
    });
    g.finish();
}

fn bench_inference(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let samples = data(&mut rng, 256);
    let policy = Policy::new(Mlp::new(&[5, 64, 64, 1], &mut rng), scaling());
    let mut k = 0;
    c.bench_function("policy_predict_5x64x64x1", |b| {
        b.iter(|| {
            k = (k + 1) % samples.len();
            black_box(policy.predict(black_box(&samples[k].state)))
        })
    });
}

criterion_group!(benches, bench_train_step, bench_method_steps, bench_inference);
criterion_main!(benches);
