//! Inputs that once panicked or hung (issue 9), kept as regression cases: every file in
//! `tests/regressions/` must give a clean error that names the place. A scenario file's first
//! line says which field the error must name: `# expect: FIELD`. A script (`script_*.lpt`,
//! run on the tiny test scenario) says what its refusal must contain: `# expect: TEXT`.

use lpt::scenario::Scenario;
use lpt::workbench::{Script, ScriptFailure};
use std::path::PathBuf;

mod common;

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
            Ok(script) => common::scripts::run_tiny(script, &dir).1.expect_err("a regression script fails"),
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
