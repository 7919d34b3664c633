//! Generated task folders: a small collected stream written by `write_stream`, one of
//! its files (`tasks.json` or a CSV file) mutated by [`crate::common::mutate`], read by `read_stream`
//! (what `lpt experiment --tasks DIR` does). Never a panic; a refusal names the file and the
//! place in it (`FILE:LINE[:COLUMN]`, serde's `line L column C`, or the JSON path `[i].field`);
//! an accepted folder round-trips bit for bit and, now and then, a method learns its first task.

use lpt_collect::task_files::{read_stream, write_stream};
use lpt_collect::tasks::{TaskStream, collect};
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::common::mutate::{apply_two, mutation};

/// The quick scenario's stream with every task cut to its first 40 training and 15 test
/// samples (small files, so mutations hit headers, rows and the JSON alike), written once.
fn base() -> &'static (PathBuf, Vec<String>, World) {
    static BASE: OnceLock<(PathBuf, Vec<String>, World)> = OnceLock::new();
    BASE.get_or_init(|| {
        let world = World::new(Scenario::quick()).unwrap();
        let mut stream: TaskStream = collect(&world, true);
        for t in &mut stream.tasks {
            t.train.samples.truncate(40);
            t.test.samples.truncate(15);
        }
        let dir = std::env::temp_dir().join(format!("lpt-gen-tasks-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_stream(&dir.join("base"), &stream).unwrap();
        let mut files: Vec<String> = std::fs::read_dir(dir.join("base"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        files.sort();
        (dir, files, world)
    })
}

/// A copy of the base folder (hard links) with `file` replaced by `text`.
fn case_dir(root: &Path, files: &[String], file: &str, text: &str) -> PathBuf {
    static CASES: AtomicU64 = AtomicU64::new(0);
    let dir = root.join(format!("case-{}", CASES.fetch_add(1, Ordering::Relaxed)));
    std::fs::create_dir_all(&dir).unwrap();
    for f in files {
        if f != file {
            std::fs::hard_link(root.join("base").join(f), dir.join(f)).unwrap();
        }
    }
    std::fs::write(dir.join(file), text).unwrap();
    dir
}

/// True when `msg` names `file` and a place: a line in it, or the JSON path of the entry of
/// `tasks.json` that disagrees with it.
fn names_the_place(msg: &str, file: &str) -> bool {
    let Some(at) = msg.find(file) else { return false };
    let digit_after = |p: &str| msg.split(p).skip(1).any(|r| r.starts_with(|c: char| c.is_ascii_digit()));
    let line_number =
        msg[at + file.len()..].strip_prefix(':').is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()));
    let json_path = digit_after("tasks.json: [");
    let serde_place = msg.contains(" line ") && msg.contains(" column ");
    let missing = msg.contains("cannot read");
    line_number || json_path || serde_place || missing
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, rng_seed: RngSeed::Fixed(9), ..ProptestConfig::default() })]

    #[test]
    fn mutated_task_folders_never_panic_and_errors_name_the_place(
        which in any::<usize>(),
        m1 in mutation(),
        m2 in proptest::option::of(mutation()),
        learn in proptest::bool::weighted(0.01),
    ) {
        let (root, files, world) = base();
        // Half of the cases mutate tasks.json, the rest one of the CSV files.
        let file = if which % 2 == 0 {
            "tasks.json"
        } else {
            files[(which / 2) % files.len()].as_str()
        };
        let text = std::fs::read_to_string(root.join("base").join(file)).unwrap();
        let Some(mutated) = apply_two(&text, &m1, m2.as_ref()) else { return Ok(()) };
        let dir = case_dir(root, files, file, &mutated);
        let read = read_stream(&dir);
        match read {
            Err(e) => {
                let msg = format!("{e:#}");
                prop_assert!(names_the_place(&msg, file), "not located: {msg}");
            }
            Ok(stream) => {
                // Accepted: what is read writes back and reads again bit for bit...
                let again = dir.join("again");
                write_stream(&again, &stream).unwrap();
                prop_assert_eq!(&read_stream(&again).unwrap(), &stream);
                // ...and a method can learn from it.
                if learn && !stream.tasks.is_empty() {
                    let mut l = Learner::new(Method::AgemMe, &world.scenario.learner, 1);
                    l.learn_task(&stream.tasks, 0);
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
