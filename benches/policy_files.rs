//! The costs of policy files: exporting a policy (ONNX, safetensors) and one control step's inference
//! through tract against the in-process forward pass (the paper's 5-64-64-1 network, f32).
//!   cargo bench --bench policy_files

use criterion::{Criterion, criterion_group, criterion_main};
use lpt_interchange::file_policy::OnnxController;
use lpt_interchange::{onnx, safetensors};
use lpt_learn::dataset::Policy;
use lpt_scenario::Scenario;
use rand::SeedableRng;
use std::hint::black_box;

fn policy() -> Policy {
    let cfg = &Scenario::paper().learner;
    Policy::from_config(cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1))
}

fn bench(c: &mut Criterion) {
    let p = policy();
    let meta = onnx::contract(2.0);
    c.bench_function("export_onnx_paper_policy", |b| b.iter(|| black_box(onnx::policy_model(&p, &meta))));
    c.bench_function("export_safetensors_paper_policy", |b| {
        b.iter(|| black_box(safetensors::write(&p, &meta)))
    });
    let model = OnnxController::from_bytes(&onnx::policy_model(&p, &meta), "p.onnx", 2.0, 0.6).unwrap();
    let state = [2.0, 0.1, 10.0, 0.05, 0.2];
    c.bench_function("inference_tract_onnx_one_state", |b| {
        b.iter(|| black_box(model.raw(black_box(&state)).unwrap()))
    });
    c.bench_function("inference_in_process_one_state", |b| {
        b.iter(|| black_box(p.predict(black_box(&state))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
