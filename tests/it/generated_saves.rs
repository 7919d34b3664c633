//! Generated saves: a small save (the tiny scenario `tests/scripts/saves.toml`, two
//! tasks collected, one learned by `agem`, `agem-me` and `ewc`, an evaluation and an episode
//! in progress) damaged at two levels.
//!
//! - Bytes of the file (a flipped byte, a cut): always refused, by the header, the checksum or
//!   the compressed stream; never a panic. Also a flipped byte of the compressed payload behind
//!   a re-written (valid) header: refused by the stream's own check or, when it still
//!   decompresses, taken on like a structural mutation.
//! - Structure: the MessagePack document decoded to an [`rmpv::Value`], one or two of its nodes
//!   changed (a number or any node replaced by an extreme: 1e308, -0, NaN, inf, a huge
//!   integer, nil, a string...; an array or map element deleted or duplicated, a vector cut,
//!   two fields' values swapped, a byte of the sample block flipped; or one of its floats,
//!   drawn uniformly, made extreme), re-encoded under a valid header. Either the load is refused with an error naming a place
//!   (`snapshot at `PATH``), or it is accepted; then a TUI frame is drawn, the restored episode
//!   run, `learn 1`, `evaluate`, a new episode and a few ticks done (errors are fine, a panic
//!   is not), a frame drawn again, and the state reached saves and loads again.
//!
//! An input that panics is also written to `target/generated-saves/` for
//! `tests/regressions/`.

use flate2::Compression;
use lpt_workbench::{Workbench, save};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use rmpv::Value;
use std::io::Write;
use std::sync::OnceLock;

use crate::common::saves::{bench, exec, named_place, use_it};

/// The base save: its file bytes, its document as a value and where its floats are.
struct Base {
    file: Vec<u8>,
    doc: Value,
    /// The path (child positions from the root) of every float of the document.
    floats: Vec<Vec<usize>>,
}

/// The paths of the floats under `v` (at `path`).
fn float_paths(v: &Value, path: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    let children: Box<dyn Iterator<Item = &Value>> = match v {
        Value::F64(_) => return out.push(path.clone()),
        Value::Array(a) => Box::new(a.iter()),
        Value::Map(m) => Box::new(m.iter().map(|(_, v)| v)),
        _ => return,
    };
    for (i, c) in children.enumerate() {
        path.push(i);
        float_paths(c, path, out);
        path.pop();
    }
}

/// The node at child positions `path`, if it is still there (an earlier change may have
/// removed it).
fn node_at<'a>(mut v: &'a mut Value, path: &[usize]) -> Option<&'a mut Value> {
    for &i in path {
        v = match v {
            Value::Array(a) => a.get_mut(i)?,
            Value::Map(m) => &mut m.get_mut(i)?.1,
            _ => return None,
        };
    }
    Some(v)
}

fn base() -> &'static Base {
    static BASE: OnceLock<Base> = OnceLock::new();
    BASE.get_or_init(|| {
        let mut wb = bench();
        exec(&mut wb, &["collect 2", "learn 1", "evaluate", "episode T1 8 agem-me", "tick 5"]);
        let file = save::to_bytes(&wb.snapshot()).unwrap();
        let doc = save::inflate(save::decode(&file).unwrap()).unwrap();
        let doc = rmpv::decode::read_value(&mut doc.as_slice()).unwrap();
        let mut floats = Vec::new();
        float_paths(&doc, &mut Vec::new(), &mut floats);
        Base { file, doc, floats }
    })
}

/// A save file of a document, under a valid header.
fn file_of(doc: &Value) -> Vec<u8> {
    let mut bytes = Vec::new();
    rmpv::encode::write_value(&mut bytes, doc).unwrap();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::new(save::LEVEL));
    z.write_all(&bytes).unwrap();
    save::encode(&z.finish().unwrap(), bytes.len())
}

/// What replaces a node.
const EXTREMES: usize = 16;
fn extreme(i: usize) -> Value {
    match i % EXTREMES {
        0 => Value::F64(1e308),
        1 => Value::F64(-1e308),
        2 => Value::F64(-0.0),
        3 => Value::F64(f64::NAN),
        4 => Value::F64(f64::INFINITY),
        5 => Value::F64(f64::NEG_INFINITY),
        6 => Value::from(u64::MAX),
        7 => Value::from(i64::MIN),
        8 => Value::from(-1),
        9 => Value::from(0),
        10 => Value::from(4_294_967_296u64),
        11 => Value::from(1),
        12 => Value::Nil,
        13 => Value::Boolean(true),
        14 => Value::from("nope"),
        _ => Value::Array(Vec::new()),
    }
}

/// One structural change at the node reached by `walk` (see [`node_mut`]).
#[derive(Debug, Clone)]
enum Change {
    Replace(usize),
    Delete(usize),
    Duplicate(usize),
    Cut(usize),
    Swap(usize, usize),
    FlipBlockByte(usize),
}

fn change() -> impl Strategy<Value = Change> {
    let n = any::<usize>();
    prop_oneof![
        4 => (0..EXTREMES).prop_map(Change::Replace),
        2 => n.prop_map(Change::Delete),
        1 => n.prop_map(Change::Duplicate),
        2 => n.prop_map(Change::Cut),
        2 => (n, n).prop_map(|(a, b)| Change::Swap(a, b)),
        1 => n.prop_map(Change::FlipBlockByte),
    ]
}

/// A node of the document, reached from the root by `walk`: at each array or map a step
/// either stops there (one time in ten) or goes into the child its number picks, so each
/// field of a struct is as likely as another, however long the vectors below it.
fn node_mut<'a>(mut v: &'a mut Value, walk: &[u32]) -> &'a mut Value {
    for &w in walk {
        let len = match &*v {
            Value::Array(a) => a.len(),
            Value::Map(m) => m.len(),
            _ => 0,
        };
        if len == 0 || w % 10 == 0 {
            break;
        }
        let i = (w / 10) as usize % len;
        v = match v {
            Value::Array(a) => &mut a[i],
            Value::Map(m) => &mut m[i].1,
            _ => unreachable!("a container"),
        };
    }
    v
}

/// Apply a change to a node; a change that does not fit the node replaces it instead.
fn apply(node: &mut Value, c: &Change) {
    match (node, c) {
        (Value::Array(a), Change::Delete(i)) if !a.is_empty() => drop(a.remove(i % a.len())),
        (Value::Map(m), Change::Delete(i)) if !m.is_empty() => drop(m.remove(i % m.len())),
        (Value::Array(a), Change::Duplicate(i)) if !a.is_empty() => {
            let i = i % a.len();
            a.insert(i, a[i].clone());
        }
        (Value::Map(m), Change::Duplicate(i)) if !m.is_empty() => {
            let i = i % m.len();
            m.insert(i, m[i].clone());
        }
        (Value::Array(a), Change::Cut(k)) => a.truncate(k % (a.len() + 1)),
        (Value::Map(m), Change::Cut(k)) => m.truncate(k % (m.len() + 1)),
        (Value::Binary(b), Change::Cut(k)) => b.truncate(k % (b.len() + 1)),
        (Value::Array(a), Change::Swap(i, j)) if !a.is_empty() => {
            let n = a.len();
            a.swap(i % n, j % n);
        }
        (Value::Map(m), Change::Swap(i, j)) if !m.is_empty() => {
            // Two fields swap their values (the keys stay).
            let n = m.len();
            let (i, j) = (i % n, j % n);
            let vi = std::mem::replace(&mut m[i].1, Value::Nil);
            let vj = std::mem::replace(&mut m[j].1, vi);
            m[i].1 = vj;
        }
        (Value::Binary(b), Change::FlipBlockByte(i)) if !b.is_empty() => {
            let n = b.len();
            b[i % n] ^= 0xa5;
        }
        (node, c) => {
            let which = match c {
                Change::Replace(i) | Change::Delete(i) | Change::Duplicate(i) | Change::Cut(i) => *i,
                Change::Swap(i, _) | Change::FlipBlockByte(i) => *i,
            };
            *node = extreme(which);
        }
    }
}

/// One damage of the document: a change at a node reached by a walk, or one of its floats
/// (the bulk of a save: weights, moments, metrics, memory entries), chosen uniformly,
/// replaced by an extreme float (the first six [`extreme`]s).
#[derive(Debug, Clone)]
enum Damage {
    Walk(Vec<u32>, Change),
    Float(prop::sample::Index, usize),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        2 => (prop::collection::vec(any::<u32>(), 10), change()).prop_map(|(w, c)| Damage::Walk(w, c)),
        1 => (any::<prop::sample::Index>(), 0..6usize).prop_map(|(i, x)| Damage::Float(i, x)),
    ]
}

fn damage_doc(doc: &mut Value, d: &Damage) {
    match d {
        Damage::Walk(walk, c) => apply(node_mut(doc, walk), c),
        Damage::Float(i, x) => {
            let floats = &base().floats;
            if let Some(node) = node_at(doc, &floats[i.index(floats.len())]) {
                *node = extreme(*x);
            }
        }
    }
}

/// Where an input that panicked is kept (for `tests/regressions/`).
fn keep_failing(file: &[u8]) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/generated-saves");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("save_{:016x}.lptsave", save::fnv1a64(file)));
    std::fs::write(&path, file).unwrap();
    path.display().to_string()
}

/// Load a save file as `load` does; on success use the workbench as a person would. Err: the
/// refusal (which must name a place). A panic fails the case, with the input kept.
fn load_and_use(file: &[u8]) -> Result<Option<String>, TestCaseError> {
    let run = || -> Result<Option<String>, String> {
        let snap = match save::from_bytes(file) {
            Ok(s) => s,
            Err(e) => return Ok(Some(e)),
        };
        let wb = match Workbench::from_snapshot(snap) {
            Ok(wb) => wb,
            Err(e) => return Ok(Some(e)),
        };
        let wb = use_it(wb);
        // What the commands made of an accepted save is itself a save that loads.
        let again = save::to_bytes(&wb.snapshot())?;
        Workbench::from_snapshot(save::from_bytes(&again)?)
            .map_err(|e| format!("a re-save is refused: {e}"))?;
        Ok(None)
    };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)) {
        Ok(Ok(refusal)) => Ok(refusal),
        Ok(Err(e)) => Err(TestCaseError::fail(format!("{e} (input kept at {})", keep_failing(file)))),
        Err(_) => Err(TestCaseError::fail(format!("panicked (input kept at {})", keep_failing(file)))),
    }
}

#[test]
fn the_base_save_loads_and_is_small() {
    let b = base();
    assert!(b.file.len() < 64_000, "{} bytes", b.file.len());
    let wb = Workbench::from_snapshot(save::from_bytes(&b.file).unwrap()).unwrap();
    assert_eq!((wb.tasks().len(), wb.learned(), wb.episode_steps()), (2, 1, 5));
    assert!(wb.memory_of(lpt_learn::strategy::Method::AgemMe).is_some_and(|m| !m.is_empty()));
    assert!(wb.evaluation().is_some());
    // The document re-encoded as it is gives the same file: mutations change only what they change.
    assert_eq!(file_of(&b.doc), b.file);
}

/// The node at a path of the document (`learners[1].adam.m`).
fn at<'a>(mut v: &'a mut Value, path: &str) -> &'a mut Value {
    for seg in path.split('.') {
        let (key, indices) = seg.split_once('[').map_or((seg, ""), |(k, rest)| (k, rest));
        let Value::Map(m) = v else { panic!("{path}: `{key}` is not in a map") };
        v = &mut m
            .iter_mut()
            .find(|(k, _)| k.as_str() == Some(key))
            .unwrap_or_else(|| panic!("{path}: no `{key}`"))
            .1;
        for i in indices.split('[').filter(|i| !i.is_empty()) {
            let i: usize = i.trim_end_matches(']').parse().unwrap();
            let Value::Array(a) = v else { panic!("{path}: not an array") };
            v = &mut a[i];
        }
    }
    v
}

#[test]
fn refusals_name_the_field_by_its_path() {
    let cut = |v: &mut Value| apply(v, &Change::Cut(0)); // empties it
    let set = |x: Value| move |v: &mut Value| *v = x.clone();
    let sizes = Value::Array([5u64, 2, 11, 1].map(Value::from).to_vec()); // as many parameters as 5-8-1
    #[allow(clippy::type_complexity)]
    let cases: Vec<(&str, Box<dyn Fn(&mut Value)>, &str)> = vec![
        ("learners[1].adam.m", Box::new(cut), "learners[1].adam.m"),
        ("learners[0].adam.t", Box::new(set(Value::from(0))), "learners[0].adam.t"),
        ("learners[0].policy.mlp.sizes", Box::new(set(sizes)), "learners[0].policy.mlp.sizes"),
        ("learners[0].cfg.epochs", Box::new(set(Value::from(3))), "learners[0].cfg"),
        (
            "learners[1].memory.entries[0].task",
            Box::new(set(Value::from(5))),
            "learners[1].memory.entries[0].sample",
        ),
        (
            "learners[1].memory.updates[0].counts.inserted",
            Box::new(set(Value::from(0))),
            "learners[1].memory.updates[0].counts",
        ),
        ("learners[2].ewc", Box::new(set(Value::Nil)), "learners[2].ewc"),
        ("results[2].b.rows[0]", Box::new(cut), "results[2].b.rows[0]"),
        ("results[0].memory_size", Box::new(cut), "results[0].memory_size"),
        ("stream.runs[0].task", Box::new(set(Value::Nil)), "stream.runs[0].task"),
        ("stream.tasks[1].index", Box::new(set(Value::from(0))), "stream.tasks[1].index"),
        ("stream.samples", Box::new(cut), "stream"),
        ("scenario.road.sample_step", Box::new(set(Value::F64(f64::NAN))), "scenario.road.sample_step"),
        ("last_test", Box::new(cut), "last_test"),
        ("evaluation[0].method", Box::new(set(Value::from("naive"))), "evaluation[0].method"),
        ("episode.steps", Box::new(set(Value::from(1_000_000_000u64))), "episode.steps"),
        ("episode.policy", Box::new(set(Value::Nil)), "episode.policy"),
        ("episode.spec.speed", Box::new(set(Value::F64(-1.0))), "episode.spec"),
        ("learned", Box::new(set(Value::from(2))), "learners[0].learned"),
        // Checked invariants: values off their invariants, redundant fields that disagree.
        ("learners[1].adam.v[0]", Box::new(set(Value::F64(-1e-9))), "learners[1].adam.v[0]"),
        ("learners[1].adam.m[2]", Box::new(set(Value::F64(f64::NAN))), "learners[1].adam.m[2]"),
        ("learners[1].adam.beta1_pow", Box::new(set(Value::F64(0.5))), "learners[1].adam.beta1_pow"),
        ("learners[0].adam.beta2_pow", Box::new(set(Value::F64(1.0))), "learners[0].adam.beta2_pow"),
        (
            "learners[1].memory.entries[0].action",
            Box::new(set(Value::F64(0.125))),
            "learners[1].memory.entries[0].action",
        ),
        (
            "learners[1].memory.entries[1].eval",
            Box::new(set(Value::F64(-1.0))),
            "learners[1].memory.entries[1].eval",
        ),
        ("episode.spec.initial_offset", Box::new(set(Value::F64(0.5))), "episode.spec"),
        ("learners[0].rng.stream", Box::new(set(Value::from(5))), "learners[0].rng"),
        ("evaluation[0].learned", Box::new(set(Value::from(9))), "evaluation[0].learned"),
        ("evaluation[1].memory_size", Box::new(set(Value::from(777))), "evaluation[1].memory_size"),
        ("evaluation[2].B", Box::new(set(Value::Nil)), "evaluation[2].B"),
        ("episode.spec.speed", Box::new(set(Value::F64(1e-300))), "episode.spec"),
    ];
    for (path, change, want) in cases {
        let mut doc = base().doc.clone();
        change(at(&mut doc, path));
        let e = load_and_use(&file_of(&doc)).unwrap().unwrap_or_else(|| panic!("{path}: accepted"));
        assert_eq!(named_place(&e), Some(want), "{path}: {e}");
    }
}

/// NaN weights are refused (learning never keeps them), naming the weight; NaN metrics and an
/// infinite last loss are recorded outcomes: they load bit for bit and the workbench works.
#[test]
fn nan_weights_are_refused_and_nan_outcomes_load_bit_for_bit() {
    let mut snap = save::from_bytes(&base().file).unwrap();
    let nan = f64::from_bits(0x7ff8_0000_0000_0bad);
    let mut bad = snap.clone();
    bad.learners[1].policy.mlp.params_mut()[4] = nan;
    let e =
        Workbench::from_snapshot(save::from_bytes(&save::to_bytes(&bad).unwrap()).unwrap()).err().unwrap();
    assert_eq!(named_place(&e), Some("learners[1].policy.mlp.params[4]"), "{e}");
    snap.learners[1].stats.last_loss = f64::INFINITY;
    snap.results[1].closed_loop[0].metrics.max_abs_ey = nan;
    let file = save::to_bytes(&snap).unwrap();
    let mut wb = Workbench::from_snapshot(save::from_bytes(&file).unwrap()).unwrap();
    let l = &wb.learners()[1];
    assert_eq!(l.stats.last_loss, f64::INFINITY);
    assert_eq!(wb.results()[1].closed_loop[0].metrics.max_abs_ey.to_bits(), nan.to_bits());
    assert_eq!(save::to_bytes(&wb.snapshot()).unwrap(), file, "saved again as it was");
    exec(&mut wb, &["learn 1", "evaluate", "method agem-me", "episode T1 8", "run"]);
    assert_eq!(wb.learned(), 2);
}

#[derive(Debug, Clone)]
enum ByteDamage {
    Flip(usize, u8),
    Cut(usize),
    /// A byte of the compressed payload flipped and the header written anew for it.
    FlipPayloadRehead(usize, u8),
    /// The header's document length replaced (a declared bomb, or one that lies).
    DocumentLength(usize),
}

fn byte_damage() -> impl Strategy<Value = ByteDamage> {
    let x = 1..=255u8;
    prop_oneof![
        (any::<usize>(), x.clone()).prop_map(|(i, x)| ByteDamage::Flip(i, x)),
        any::<usize>().prop_map(ByteDamage::Cut),
        (any::<usize>(), x).prop_map(|(i, x)| ByteDamage::FlipPayloadRehead(i, x)),
        prop_oneof![any::<usize>(), 0..200_000usize].prop_map(ByteDamage::DocumentLength),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, rng_seed: RngSeed::Fixed(9), ..ProptestConfig::default() })]

    #[test]
    fn damaged_bytes_are_refused(d in byte_damage()) {
        let file = &base().file;
        let nl = file.iter().position(|&b| b == b'\n').unwrap();
        let (bytes, always_refused) = match d {
            ByteDamage::Flip(i, x) => {
                let mut b = file.clone();
                b[i % file.len()] ^= x;
                (b, true)
            }
            ByteDamage::Cut(n) => (file[..n % file.len()].to_vec(), true),
            ByteDamage::FlipPayloadRehead(i, x) => {
                let mut payload = file[nl + 1..].to_vec();
                let n = payload.len();
                payload[i % n] ^= x;
                let doc_len = save::decode_header(file).unwrap().document_len.unwrap();
                (save::encode(&payload, doc_len), false)
            }
            ByteDamage::DocumentLength(n) => {
                let h = save::decode_header(file).unwrap();
                (save::encode(h.payload, n), h.document_len != Some(n))
            }
        };
        let refusal = load_and_use(&bytes)?;
        if always_refused {
            // One changed byte always changes the FNV-1a hash; a cut the length.
            let e = refusal.ok_or_else(|| TestCaseError::fail("a damaged file was accepted"))?;
            prop_assert!(
                ["not an lpt", "corrupt", "truncated", "empty file", "version", "budget"].iter().any(|w| e.contains(w)),
                "{e}"
            );
        } else if let Some(e) = refusal {
            prop_assert!(e.contains("compressed") || e.contains("corrupt") || named_place(&e).is_some(), "{e}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, rng_seed: RngSeed::Fixed(9), ..ProptestConfig::default() })]

    #[test]
    fn structurally_damaged_saves_are_refused_by_place_or_usable(
        first in damage(),
        second in proptest::option::of(damage()),
    ) {
        let mut doc = base().doc.clone();
        damage_doc(&mut doc, &first);
        if let Some(d) = &second {
            damage_doc(&mut doc, d);
        }
        if let Some(e) = load_and_use(&file_of(&doc))? {
            prop_assert!(named_place(&e).is_some(), "the refusal names no place: {e}");
        }
    }
}

/// The memory's diagnostics are derived data: a save whose diagnostics disagree with the memory
/// and its decision log (per-task counts that sum right but split wrong, evictions the log does
/// not show, a `filled_at` for a memory that was never full) is refused by the field; the save
/// as written loads.
#[test]
fn memory_diagnostics_that_disagree_with_the_memory_are_refused() {
    let snap = save::from_bytes(&base().file).unwrap();
    let i = snap.learners.iter().position(|l| l.memory.is_some()).unwrap();
    let k = snap.results[i].memory.len() - 1;
    assert!(Workbench::from_snapshot(snap.clone()).is_ok());
    let refused = |change: &dyn Fn(&mut lpt_learn::memory::diagnostics::MemoryDiagnostics)| {
        let mut bad = snap.clone();
        change(&mut bad.results[i].memory[k]);
        let file = save::to_bytes(&bad).unwrap();
        let e = Workbench::from_snapshot(save::from_bytes(&file).unwrap()).err().unwrap();
        named_place(&e).unwrap_or_default().to_string()
    };
    let field = |f: &str| format!("results[{i}].memory[{k}].{f}");
    let split_wrong = |d: &mut lpt_learn::memory::diagnostics::MemoryDiagnostics| {
        let (task, n) = d.per_task[0];
        d.per_task[0] = (task, n - 1);
        d.per_task.push((task + 100, 1)); // the same total, another split
    };
    assert_eq!(refused(&split_wrong), field("per_task"));
    assert_eq!(refused(&|d| d.evictions.similar = 1_000_000_000), field("evictions"));
    let not_full = snap.results[i].memory[k].filled_at.is_none();
    assert!(not_full, "one task learned: the memory is not full");
    assert_eq!(refused(&|d| d.filled_at = Some(0)), field("filled_at"));
    assert_eq!(refused(&|d| d.capacity += 1), field("capacity"));
}

/// A task may hold no more samples than its run could drive: a task not learned yet padded with
/// 200,000 zero samples (its run drives a few thousand control steps) is refused by the field.
#[test]
fn a_task_with_more_samples_than_its_run_drives_is_refused() {
    let mut snap = save::from_bytes(&base().file).unwrap();
    assert_eq!((snap.learned, snap.stream.tasks.len()), (1, 2));
    let zero = lpt_learn::dataset::Sample::new([0.0; 5], 0.0);
    snap.stream.tasks[1].train.samples = vec![zero; 200_000];
    let file = save::to_bytes(&snap).unwrap();
    let e = Workbench::from_snapshot(save::from_bytes(&file).unwrap()).err().unwrap();
    assert_eq!(named_place(&e), Some("stream.tasks[1].train"), "{e}");
    assert!(e.contains("200") && e.contains("control steps"), "{e}");
}
