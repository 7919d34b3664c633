//! End to end on other roads: `lpt experiment` and `lpt reproduce` on roads read from an OpenDRIVE
//! file and from a centre-line CSV, with further tests on other roads and a preset car;
//! `lpt scenario import` and `lpt scenario check` on real files; malformed road files refused
//! with a located error and an exit code.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn lpt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpt")).args(args).output().expect("run lpt")
}

fn data(rel: &str) -> String {
    format!("{}/tests/data/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-roads-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// quick.toml with its road replaced by `road` (sections S1..S3 over a road of >= 900 m), and
/// two further tests: a stretch of the Norisring with the BMW 320i, S1 at 8 m/s.
fn scenario(road: &str) -> String {
    let quick = lpt_scenario_text();
    let (start, end) = (quick.find("[road]").unwrap(), quick.find("[vehicle]").unwrap());
    format!(
        "{}{road}\n[[road.sections]]\nname = \"S1\"\nstart = 10.0\nend = 300.0\n[[road.sections]]\nname = \"S2\"\nstart = 310.0\nend = 600.0\n\
         [[road.sections]]\nname = \"S3\"\nstart = 610.0\nend = 900.0\n\n{}\n\
         [[evaluation.tests]]\nname = \"norisring\"\nroad = {{ source = {{ csv = \"{}\", closed = true }} }}\nrange = [0.0, 400.0]\nspeed = 8.0\nvehicle = \"commonroad-bmw-320i\"\n\n\
         [[evaluation.tests]]\nname = \"S1-slow\"\nsection = \"S1\"\nspeed = 6.0\n",
        &quick[..start],
        &quick[end..],
        data("tracks/Norisring.csv")
    )
}

fn lpt_scenario_text() -> String {
    std::fs::read_to_string(format!("{}/scenarios/quick.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn results(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

fn experiment_on(name: &str, road: &str) -> serde_json::Value {
    let dir = temp(name);
    let file = dir.join("s.toml");
    std::fs::write(&file, scenario(road)).unwrap();
    let check = lpt(&["scenario", "check", file.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{text}{}", String::from_utf8_lossy(&check.stderr));
    assert!(
        text.contains("read from") && text.contains("test norisring") && text.contains("commonroad-bmw-320i"),
        "{text}"
    );
    let out = dir.join("out");
    let run =
        lpt(&["experiment", "--scenario", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("test norisring:") && stderr.contains("test S1-slow:"), "{stderr}");
    let doc = results(&out);
    let _ = std::fs::remove_dir_all(&dir);
    doc
}

/// Every method carries each further test after each task, the baselines each test once.
fn assert_further_tests(doc: &serde_json::Value) {
    assert_eq!(doc["tests_list"], serde_json::json!(["norisring", "S1-slow"]));
    let tasks = doc["tasks"].as_u64().unwrap() as usize;
    for (name, m) in doc["methods"].as_object().unwrap() {
        for test in ["norisring", "S1-slow"] {
            let per_task = m["tests"][test].as_array().unwrap_or_else(|| panic!("{name} {test}"));
            assert_eq!(per_task.len(), tasks, "{name} {test}");
            assert!(per_task.iter().enumerate().all(|(k, r)| r["task"] == k && r["max_abs_ey"].is_number()));
        }
    }
    for b in ["pp", "mpc"] {
        assert!(doc["baseline_tests"][b]["norisring"]["completed"].is_boolean(), "{b}");
    }
}

#[test]
fn experiment_on_an_opendrive_road() {
    let road = format!("[road]\nsource = {{ xodr = \"{}\" }}\n", data("xodr/esmini_curves.xodr"));
    let doc = experiment_on("xodr", &road);
    assert_further_tests(&doc);
}

#[test]
fn experiment_on_a_centre_line_road_and_reproduce() {
    let road = format!("[road]\nsource = {{ csv = \"{}\", closed = true }}\n", data("tracks/Norisring.csv"));
    let doc = experiment_on("csv", &road);
    assert_further_tests(&doc);
    // Two seeds through `lpt reproduce`: the summary reports each further test.
    let dir = temp("reproduce");
    let file = dir.join("s.toml");
    std::fs::write(&file, scenario(&road)).unwrap();
    let out = dir.join("out");
    let run = lpt(&[
        "reproduce",
        "--scenario",
        file.to_str().unwrap(),
        "--seeds",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("## Further tests")
            && md.contains("| norisring | agem |")
            && md.contains("| S1-slow | mpc |"),
        "{md}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["tests"][0]["name"], "norisring");
    assert_eq!(summary["tests"][0]["methods"]["agem"]["completed_per_seed"].as_array().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn import_writes_a_scenario_that_checks() {
    let dir = temp("import");
    for (file, extra) in
        [("tracks/Norisring.csv", vec!["--closed"]), ("xodr/esmini_curves.xodr", vec!["--lane", "-1"])]
    {
        let out = dir.join(format!("{}.toml", file.replace('/', "_")));
        let mut args = vec!["scenario", "import", &data(file), "--out", out.to_str().unwrap()]
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        args.extend(extra.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = lpt(&args);
        let text = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success(), "{text}{}", String::from_utf8_lossy(&run.stderr));
        assert!(text.contains("S1") && text.contains("(test)"), "{text}");
        let check = lpt(&["scenario", "check", out.to_str().unwrap()]);
        assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
        // A second import to the same file is refused and leaves it alone.
        let before = std::fs::read(&out).unwrap();
        let again = lpt(&args);
        assert_eq!(again.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
        assert_eq!(std::fs::read(&out).unwrap(), before);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_road_files_are_refused_with_their_location() {
    let dir = temp("malformed");
    let bad = dir.join("bad.xodr");
    std::fs::write(&bad, "<OpenDRIVE>\n  <road id=\"1\" length=\"10\">\n    <planView>\n      <geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"10\"><clothoid/></geometry>\n    </planView>\n  </road>\n</OpenDRIVE>\n").unwrap();
    let out = dir.join("s.toml");
    let run = lpt(&["scenario", "import", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.xodr:4:") && err.contains("geometry"), "names the line and element: {err}");
    assert!(!out.exists(), "nothing written");
    let scenario_file = dir.join("t.toml");
    std::fs::write(
        &scenario_file,
        scenario(&format!("[road]\nsource = {{ xodr = \"{}\" }}\n", bad.display())),
    )
    .unwrap();
    let check = lpt(&["scenario", "check", scenario_file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&check.stderr);
    assert_eq!(check.status.code(), Some(1), "{err}");
    assert!(err.contains("field `road.source`") && err.contains("bad.xodr:4:"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
