//! Inputs that once panicked or hung (issue 9), kept as regression cases: every file in
//! `tests/regressions/` must give a clean error that names the place. A scenario file's first
//! line says which field the error must name: `# expect: FIELD`.

use lpt::scenario::Scenario;
use std::path::PathBuf;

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
