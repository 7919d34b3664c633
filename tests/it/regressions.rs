//! Inputs that once panicked or hung, kept as regression cases: every file in
//! `tests/regressions/` must give a clean error that names the place. A scenario file's first
//! line says which field the error must name: `# expect: FIELD`. A script (`script_*.lpt`,
//! run on the tiny test scenario) says what its refusal must contain: `# expect: TEXT`. A save
//! (`save_*.lptsave`, binary) is listed in [`SAVES`] with the place its refusal names or, for a
//! save that is valid and once panicked a use of it, none: it loads and can be used.

use lpt_scenario::Scenario;
use lpt_workbench::{Script, ScriptFailure, Workbench};
use std::path::PathBuf;

use crate::common::saves::{named_place, use_it};

/// Each regression save and the place in the saved document its refusal must name (`None`:
/// the save is valid, loads, and using it does not panic). Found by `tests/generated_saves.rs`:
/// the `next_id` and `tui` ones as it is, the others with the content checks of
/// `Workbench::from_snapshot` switched off (each panicked a command or a query after its load:
/// an index out of range, an overflow).
const SAVES: &[(&str, Option<&str>)] = &[
    ("save_learned_beyond_tasks.lptsave", Some("learned")),
    ("save_learner_duplicated.lptsave", Some("learners")),
    ("save_memory_next_id_max.lptsave", Some("learners[0].memory.next_id")),
    ("save_mlp_sizes_overflow.lptsave", Some("learners[0].policy.mlp")),
    ("save_results_empty.lptsave", Some("results")),
    ("save_results_short.lptsave", Some("results")),
    ("save_run_task_out_of_range.lptsave", Some("stream.runs[1].task")),
    // Its memory entry's action of 1e308 is not the sample it names (refused: a checked invariant).
    ("save_tui_scatter_1e308.lptsave", Some("learners[1].memory.entries[0].action")),
];

fn cases(ext: &str) -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/regressions");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/regressions exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    files.sort();
    files
}

#[test]
fn regression_scenarios_are_located_errors() {
    let files = cases("toml");
    assert!(!files.is_empty());
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).expect("# expect: FIELD");
        let err = Scenario::load(&path).expect_err("a regression input is refused").to_string();
        let file = path.display().to_string();
        assert!(err.starts_with(&format!("{file}:")), "{err}");
        assert!(err.contains(&format!("field `{expect}`")), "{}: {err}", path.display());
        // file:line:column
        let loc: Vec<&str> = err[file.len() + 1..].splitn(3, ':').collect();
        assert!(loc[0].parse::<usize>().is_ok_and(|l| l > 0) && loc[1].parse::<usize>().is_ok(), "{err}");
    }
}

#[test]
fn regression_scripts_are_refused_with_their_line() {
    let files = cases("lpt");
    assert!(!files.is_empty());
    let dir = std::env::temp_dir().join(format!("lpt-regression-scripts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).expect("# expect: TEXT");
        let name = path.display().to_string();
        let failure = match Script::parse(&name, &text) {
            Ok(script) => {
                crate::common::scripts::run_tiny(script, &dir).1.expect_err("a regression script fails")
            }
            Err(f) => f,
        };
        let line = match &failure {
            ScriptFailure::Parse { error, .. } => error.line,
            ScriptFailure::Command { line, .. } => *line,
            other => panic!("{name}: {other}"),
        };
        let err = failure.to_string();
        assert!(err.starts_with(&format!("{name}:{line}:")) && line > 1, "{err}");
        assert!(err.contains(expect), "{name}: `{expect}` not in: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn regression_saves_are_refused_by_place() {
    let files = cases("lptsave");
    let names: Vec<String> =
        files.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    let listed: Vec<&str> = SAVES.iter().map(|(f, _)| *f).collect();
    assert_eq!(names, listed, "every regression save is listed in SAVES, in name order");
    for (path, (_, want)) in files.iter().zip(SAVES) {
        match (Workbench::load_file(path), want) {
            (Ok(wb), None) => drop(use_it(wb)),
            (Ok(_), Some(_)) => panic!("{}: a regression save is refused", path.display()),
            (Err(e), None) => panic!("{e}"),
            (Err(e), Some(want)) => {
                assert!(e.starts_with(&format!("{}: ", path.display())), "{e}");
                assert_eq!(named_place(&e), Some(*want), "{e}");
            }
        }
    }
}
