//! Save and load of the paper-stream state (`cargo bench --bench save`): the state of
//! `lpt run --scenario paper scenarios/paper.lpt` (collect all, learn all, evaluate, the MPC
//! episode on S1 at 10 m/s driven to its end), built once (about a minute; or read from the
//! save named by `LPT_BENCH_PAPER_SAVE`, e.g. `saves/paper.json` written by that script).
//!
//! * `save/paper/write`: the `save` command (snapshot, encode, compress, atomic write);
//! * `save/paper/read`: reading and decoding the file into a snapshot (`lpt memory`'s part);
//! * `save/paper/load`: the `load` path, [`Workbench::load_file`]: read, decode and rebuild the
//!   workbench, which re-simulates the saved episode to its step;
//! * `save/paper-v1/write`, `save/paper-v1/read`: the same state in the version-1 format
//!   (header over the plain JSON of the snapshot, as lpt wrote it before compact saves), for
//!   comparison.

use criterion::{Criterion, criterion_group, criterion_main};
use lpt_collect::tasks::TaskStream;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::EpisodeMetrics;
use lpt_study::experiment::MethodResult;
use lpt_workbench::{Command, EpisodeSnapshot, MethodEvaluation, Snapshot, Workbench, save};
use std::hint::black_box;
use std::time::Instant;

fn paper_state() -> Workbench {
    if let Ok(path) = std::env::var("LPT_BENCH_PAPER_SAVE") {
        return Workbench::load_file(path.as_ref()).unwrap();
    }
    let t = Instant::now();
    let mut wb = Workbench::new(World::new(Scenario::paper()).unwrap()).unwrap();
    for c in ["collect all", "learn all", "evaluate", "episode S1 10 mpc", "run"] {
        wb.execute(Command::parse(c).unwrap().unwrap()).unwrap();
    }
    eprintln!("paper state built in {:.1} s", t.elapsed().as_secs_f64());
    wb
}

/// The version-1 document: the snapshot's fields in order, the stream as its plain JSON.
#[derive(serde::Serialize, serde::Deserialize)]
struct V1 {
    scenario: Scenario,
    stream: TaskStream,
    learners: Vec<Learner>,
    results: Vec<MethodResult>,
    last_test: Vec<Option<EpisodeMetrics>>,
    evaluation: Option<Vec<MethodEvaluation>>,
    learned: usize,
    method: Method,
    controller: String,
    episode: Option<EpisodeSnapshot>,
}

impl From<Snapshot> for V1 {
    fn from(s: Snapshot) -> Self {
        let Snapshot {
            scenario,
            stream,
            learners,
            results,
            last_test,
            evaluation,
            learned,
            method,
            controller,
            episode,
        } = s;
        V1 {
            scenario,
            stream,
            learners,
            results,
            last_test,
            evaluation,
            learned,
            method,
            controller,
            episode,
        }
    }
}

/// Write `v1` as lpt did before compact saves.
fn write_v1(path: &std::path::Path, v1: &V1) {
    let json = serde_json::to_vec(v1).unwrap();
    let mut file =
        format!("lpt-workbench-save 1 {} {:016x}\n", json.len(), save::fnv1a64(&json)).into_bytes();
    file.extend_from_slice(&json);
    lpt_base::files::write_atomic(path, &file).unwrap();
}

/// Read a version-1 file as lpt did before compact saves.
fn read_v1(path: &std::path::Path) -> V1 {
    let bytes = std::fs::read(path).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let payload = &bytes[nl + 1..];
    assert!(bytes[..nl].ends_with(format!("{:016x}", save::fnv1a64(payload)).as_bytes()));
    serde_json::from_slice(payload).unwrap()
}

fn bench_save(c: &mut Criterion) {
    let mut wb = paper_state();
    let dir = std::env::temp_dir().join(format!("lpt-bench-save-{}", std::process::id()));
    let path = dir.join("paper.json");
    let name = path.display().to_string();
    wb.execute(Command::Save(name.clone())).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let doc = wb.snapshot_bytes();
    eprintln!("paper save: {} bytes on disk, document {} bytes", bytes.len(), doc.len());
    assert!(Workbench::load_file(&path).unwrap().snapshot_bytes() == doc, "the save round-trips");

    let mut g = c.benchmark_group("save/paper");
    g.sample_size(10);
    g.bench_function("write", |b| b.iter(|| wb.execute(Command::Save(name.clone())).unwrap()));
    g.bench_function("read", |b| b.iter(|| black_box(save::read(&path).unwrap())));
    g.bench_function("load", |b| b.iter(|| black_box(Workbench::load_file(&path).unwrap())));
    g.finish();

    let v1 = V1::from(wb.snapshot());
    let v1_path = dir.join("paper-v1.json");
    write_v1(&v1_path, &v1);
    eprintln!("version-1 save: {} bytes", std::fs::metadata(&v1_path).unwrap().len());
    let mut g = c.benchmark_group("save/paper-v1");
    g.sample_size(10);
    g.bench_function("write", |b| b.iter(|| write_v1(&v1_path, black_box(&v1))));
    g.bench_function("read", |b| b.iter(|| black_box(read_v1(&v1_path))));
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench_save);
criterion_main!(benches);
