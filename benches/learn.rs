//! Learner benchmarks: one training step (batch 64: pack + loss_and_grad + Adam) of the paper's
//! 5-64-64-1 policy, reported in samples/s, and single-state inference.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lpt::learn::adam::Adam;
use lpt::learn::dataset::{FeatureScaling, MiniBatch, Policy, Sample};
use lpt::learn::mlp::{Mlp, Workspace};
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
        })
        .collect()
}

fn scaling() -> FeatureScaling {
    FeatureScaling::new([2.0, 1.0, 10.0, 0.5, 0.5], 0.3)
}

fn bench_train_step(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let samples = data(&mut rng, 4096);
    let sc = scaling();
    let mut mlp = Mlp::new(&[5, 64, 64, 1], &mut rng);
    let mut adam = Adam::with_lr(mlp.n_params(), 1e-3);
    let mut grad = vec![0.0; mlp.n_params()];
    let mut ws = Workspace::new();
    let mut batch = MiniBatch::new();
    let mut idx = vec![0usize; BATCH];

    let mut g = c.benchmark_group("learn");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("train_step_b64_5x64x64x1", |b| {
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
    g.bench_function("loss_and_grad_b64_5x64x64x1", |b| {
        b.iter(|| {
            black_box(mlp.loss_and_grad_with(&mut ws, black_box(&batch.inputs), &batch.targets, &mut grad))
        })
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

criterion_group!(benches, bench_train_step, bench_inference);
criterion_main!(benches);
