//! End-to-end tests of the `lpt` binary: stable CLI output and clean errors.

use std::path::PathBuf;
use std::process::{Command, Output};

fn lpt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpt")).args(args).output().expect("run lpt")
}

/// `lpt track --scenario quick --section S2 --speed 8` plus `extra`; asserts success.
fn track_quick(extra: &[&str]) -> Output {
    let mut args = vec!["track", "--scenario", "quick", "--section", "S2", "--speed", "8"];
    args.extend_from_slice(extra);
    let out = lpt(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn scenario_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml")).unwrap()
}

#[test]
fn track_json_has_the_stable_keys() {
    let out = track_quick(&["--controller", "mpc", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for key in
        ["completed", "failure", "mean_abs_ey", "max_abs_ey", "rms_ey", "max_abs_epsi", "mean_abs_steer_rate"]
    {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["completed"], serde_json::Value::Bool(true), "{v}");
    let solve = &v["solve_us"];
    assert!(
        solve["median"].as_f64().unwrap() > 0.0
            && solve["p99"].as_f64().unwrap() >= solve["median"].as_f64().unwrap()
    );
}

#[test]
fn track_writes_a_trace_csv() {
    let csv = tmp("trace.csv");
    track_quick(&["--controller", "pp", "--csv", csv.to_str().unwrap()]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("t,s,x,y,psi,vx,vy,r,delta_cmd,delta,e_y,e_psi"));
    assert!(lines.count() > 100);
}

#[test]
fn sim_writes_the_documented_columns() {
    let csv = tmp("sim.csv");
    let out = lpt(&[
        "sim",
        "--speed",
        "10",
        "--steer",
        "step:0.02@1.0",
        "--duration",
        "3",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,x,y,psi,vx,vy,r,delta");
    // A left step gives a positive yaw rate at the end (ISO 8855).
    let last: Vec<f64> = lines.last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!(last[6] > 0.0 && last[7] > 0.0, "{last:?}");
}

#[test]
fn scenario_check_summarises() {
    let out = lpt(&["scenario", "check", concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in ["road:", "S1", "S2", "S3", "min radius", "vehicle:", "f32 passes"] {
        assert!(text.contains(needle), "missing {needle} in\n{text}");
    }
}

/// `lpt scenario show NAME` prints the built-in's TOML, which reads back as the built-in; with a
/// history variant of it, `scenario check` names the policy's inputs. A name that is not built
/// in is an error naming the built-ins.
#[test]
fn scenario_show_prints_a_built_in_to_start_from() {
    let out = lpt(&["scenario", "show", "adapt-load"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let (toml, _) = lpt_scenario::built_in("adapt-load").unwrap();
    assert_eq!(text, toml);
    let path = tmp("shown.toml");
    std::fs::write(&path, text.replacen("[learner]\n", "[learner]\ninputs = \"residual\"\n", 1)).unwrap();
    let out = lpt(&["scenario", "check", path.to_str().unwrap()]);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("policy inputs: the state and the residual history over 5 steps"), "{summary}");
    assert!(summary.contains("): 8 network inputs"), "{summary}");
    let out = lpt(&["scenario", "show", "nope"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nope: not a built-in scenario") && err.contains("adapt-load-alone"), "{err}");
}

/// Writes `text` to a file, runs `scenario check` on it and returns (exit code, stderr).
fn check_bad(name: &str, text: &str) -> (i32, String) {
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    let out = lpt(&["scenario", "check", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.code().unwrap_or(-1), stderr)
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn malformed_scenarios_exit_nonzero_with_line_and_field() {
    let base = scenario_text();

    let bad = base.replacen("mass = 2000.0", "mass = = 2000.0", 1);
    let (code, err) = check_bad("syntax.toml", &bad);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(&format!("syntax.toml:{}:", line_of(&bad, "mass = = "))), "{err}");

    let bad = base.replacen("cg_height = 0.35", "cg_height = 0.35\ncg_hieght = 0.4", 1);
    let (code, err) = check_bad("unknown.toml", &bad);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("cg_hieght"), "{err}");
    assert!(err.contains(&format!("unknown.toml:{}:", line_of(&bad, "cg_hieght"))), "{err}");

    let bad = base.replacen("control_period = 0.02", "control_period = 5.0", 1);
    let (code, err) = check_bad("range.toml", &bad);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("simulation.control_period"), "{err}");
    assert!(err.contains(&format!("range.toml:{}:", line_of(&bad, "control_period = 5.0"))), "{err}");
}

#[test]
fn missing_file_is_a_clean_error() {
    let out = lpt(&["scenario", "check", "/nonexistent/x.toml"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/x.toml") && err.contains("cannot read"), "{err}");
    let out = lpt(&["scenario", "check", "nonexistent"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no such scenario file"));
}

#[test]
fn collect_and_experiment_write_the_documented_files() {
    let col = tmp("collection");
    let out = lpt(&["collect", "--scenario", "quick", "--out", col.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tasks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(col.join("tasks.json")).unwrap()).unwrap();
    let first = &tasks.as_array().unwrap()[0];
    for key in ["id", "section", "speed", "profile", "kept", "reason", "train", "test", "samples"] {
        assert!(first.get(key).is_some(), "tasks.json lacks {key}: {first}");
    }
    let id = first["id"].as_u64().unwrap();
    let csv = std::fs::read_to_string(col.join(format!("task_{id:03}_train.csv"))).unwrap();
    assert_eq!(csv.lines().next(), Some("x_ref,y_ref,vx,vy,r,delta"));

    let exp = tmp("experiment");
    let out = lpt(&[
        "experiment",
        "--scenario",
        "quick",
        "--methods",
        "naive,agem",
        "--tasks",
        col.to_str().unwrap(),
        "--out",
        exp.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("results.json")).unwrap()).unwrap();
    for key in ["scenario", "seed", "methods", "baselines"] {
        assert!(r.get(key).is_some(), "results.json lacks {key}");
    }
    let naive = &r["methods"]["naive"];
    for key in ["b", "B", "bwt", "forgetting", "closed_loop", "memory_size"] {
        assert!(naive.get(key).is_some(), "methods.naive lacks {key}");
    }
    assert!(r["baselines"]["mpc"]["max_abs_ey"].as_f64().is_some());
    // Every closed-loop test has a coverage (tasks are learned before each test).
    for c in naive["closed_loop"].as_array().unwrap() {
        let (p95, max) = (c["coverage"].as_f64().unwrap(), c["coverage_max"].as_f64().unwrap());
        assert!(p95.is_finite() && p95 >= 0.0 && p95 <= max, "{c}");
    }
    let csv = std::fs::read_to_string(exp.join("closed_loop.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(",mean_abs_steer_rate,coverage"));
    let first = lines.next().unwrap();
    let cov: f64 = first.rsplit(',').next().unwrap().parse().unwrap();
    assert_eq!(cov, naive["closed_loop"][0]["coverage"].as_f64().unwrap(), "{first}");
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("timing.json")).unwrap()).unwrap();
    assert!(timing["methods"]["agem"]["train_seconds"].as_f64().unwrap() > 0.0);
    for f in ["B.csv", "closed_loop.csv", "b_naive.csv", "b_agem.csv"] {
        assert!(exp.join(f).exists(), "{f} missing");
    }
    let bad = lpt(&["experiment", "--scenario", "quick", "--methods", "sgd", "--out", exp.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown method `sgd`"));
}

#[test]
fn the_tui_without_a_terminal_is_a_clean_error() {
    let out =
        Command::new(env!("CARGO_BIN_EXE_lpt")).stdin(std::process::Stdio::null()).output().expect("run lpt");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("needs a terminal") && err.contains("lpt run"), "{err}");
}

#[test]
fn plot_of_a_missing_folder_is_a_clean_error() {
    let out = lpt(&["plot", "/nonexistent/experiment"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("results.json: cannot read"));
}

/// A reader that goes away (`lpt ... | head -1`) ends `lpt` by SIGPIPE like any Unix filter,
/// never by a panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["scenario", "check", "paper"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run lpt");
    drop(child.stdout.take()); // the reader is gone before lpt writes its first line
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?} {stderr}", out.status);
}

/// Standard output on a full device (`> /dev/full`) is an error with exit code 1, not a panic.
#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    for args in [
        &["scenario", "check", "quick"][..],
        &["track", "--scenario", "quick", "--section", "S2", "--speed", "8"],
    ] {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
        let out = Command::new(env!("CARGO_BIN_EXE_lpt")).args(args).stdout(full).output().expect("run lpt");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("error: cannot write to standard output"), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// Run `lpt` in `dir`.
fn lpt_in(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpt")).current_dir(dir).args(args).output().expect("run lpt")
}

/// A folder named like a built-in scenario does not shadow it; a name with `/` or `.toml`
/// is a path (and a missing one says so).
#[test]
fn a_folder_never_shadows_a_built_in_scenario() {
    let dir = tmp("shadow");
    std::fs::create_dir_all(dir.join("quick")).unwrap();
    let out = lpt_in(&dir, &["scenario", "check", "quick"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = lpt_in(&dir, &["scenario", "check", "./quick"]);
    assert_eq!(out.status.code(), Some(1));
    let out = lpt_in(&dir, &["scenario", "check", "nothere.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothere.toml"));
}

/// `lpt run --json` reports a failed `assert` as a JSON event (and stderr), exit 1; a save
/// into a folder that does not exist is refused by name; `lpt tui --load` of a save of
/// another scenario than `--scenario` is refused before any terminal is needed.
#[test]
fn failures_are_events_and_saves_name_their_folder() {
    let dir = tmp("json-assert");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("a.lpt"), "assert learned == 1\n").unwrap();
    let out = lpt_in(&dir, &["run", "--scenario", "quick", "--json", "a.lpt"]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(last["event"], "failed", "{stdout}");
    assert!(last["message"].as_str().unwrap().starts_with("a.lpt:1: "), "{last}");
    std::fs::write(dir.join("s.lpt"), "save no/such/dir/x\n").unwrap();
    let out = lpt_in(&dir, &["run", "--scenario", "quick", "s.lpt"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the folder no/such/dir does not exist"));
    assert!(!dir.join("no").exists());
    std::fs::write(dir.join("ok.lpt"), "save q\n").unwrap();
    let out = lpt_in(&dir, &["run", "--scenario", "quick", "ok.lpt"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("saves/q.lptsave").is_file(), "bare names go to saves/NAME.lptsave");
    let out = lpt_in(&dir, &["tui", "--scenario", "paper", "--load", "q"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("holds scenario `quick`") && err.contains("--scenario"), "{err}");
    // The same scenario passes the check (and then needs a terminal).
    let out = lpt_in(&dir, &["tui", "--scenario", "quick", "--load", "q"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs a terminal"));
}

/// `lpt tyre` and `lpt handling` print their tables and write their curves; the load-sensitive
/// paper car loses cornering stiffness per unit of load above its static load, and reaches
/// less lateral acceleration than on the linear tyres.
#[test]
fn tyre_and_handling_draw_their_curves() {
    let dir = tmp("curves");
    let out = lpt(&["tyre", "--scenario", "paper", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("magic-formula") && text.contains("front  magic-formula       1.0"), "{text}");
    for f in ["tyre_fy.csv", "tyre_load.csv", "tyre_fy.svg", "tyre_ky.svg"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let load = std::fs::read_to_string(dir.join("tyre_load.csv")).unwrap();
    let front: Vec<(f64, f64)> = load
        .lines()
        .filter(|l| l.starts_with("front,"))
        .map(|l| {
            let c: Vec<f64> = l.split(',').skip(1).map(|v| v.parse().unwrap()).collect();
            (c[0], c[1])
        })
        .collect();
    let per_load: Vec<f64> = front.iter().map(|(fz, ky)| ky / fz).collect();
    assert!(per_load.windows(2).all(|w| w[1] < w[0]), "Ky / Fz falls with the load");
    let ay_max = |scenario: &str| {
        let out = lpt(&["handling", "--scenario", scenario, "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        let row = text.lines().find(|l| l.starts_with(scenario)).unwrap().to_string();
        row.split_whitespace().last().unwrap().parse::<f64>().unwrap()
    };
    let (sensitive, linear) = (ay_max("paper"), ay_max("paper-linear"));
    assert!(sensitive < linear && sensitive > 0.7 * linear, "{sensitive} vs {linear}");
    assert!(dir.join("handling.svg").is_file() && dir.join("handling.csv").is_file());
    let bad = lpt(&["handling", "--scenario", "paper", "--presets", "tesla"]);
    assert_eq!(bad.status.code(), Some(1), "{}", String::from_utf8_lossy(&bad.stderr));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown vehicle preset `tesla`"));
}

/// `lpt experiment --scenario SCENARIO --methods naive` into `tmp(out)`: its results.json.
fn experiment_results(scenario: &str, out: &str) -> serde_json::Value {
    let exp = tmp(out);
    let args = [
        "experiment",
        "--scenario",
        scenario,
        "--methods",
        "naive",
        "--out",
        exp.to_str().unwrap(),
        "--quiet",
    ];
    let run = lpt(&args);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    serde_json::from_str(&std::fs::read_to_string(exp.join("results.json")).unwrap()).unwrap()
}

/// An experiment on a phased stream with a stale MPC: `results.json` says each task's phase,
/// its judging test, samples and seconds, which car each MPC planned on, and the loaded car's
/// further test is driven after each task by the policies, `mpc` and the variant `mpc:true`.
/// Its summary (`lpt reproduce --merge`) holds the adaptation of each phase with Fig. 4 of the
/// judging test, and `lpt compare` pairs the last phases.
#[test]
fn a_phased_experiment_records_phases_and_mpc_models() {
    let text = lpt_scenario::QUICK_TOML.replacen("[mpc]\n", "[mpc]\nmodel = \"nominal\"\n", 1);
    let text = text.replacen("[evaluation]\n", "[evaluation]\nbaselines = [\"mpc:true\"]\n", 1);
    let at = text.find("[learner]").unwrap();
    let phases = "[[tasks.phases]]\nname = \"dry\"\n[[tasks.phases]]\nname = \"heavy\"\nfriction = 0.8\n\
                  vehicle = { mass = 2600.0 }\ntest = \"S1-heavy\"\n";
    let test = "[[evaluation.tests]]\nname = \"S1-heavy\"\nsection = \"S1\"\nspeed = 8.0\nfriction = 0.8\n\
                vehicle = { preset = \"paper-load-sensitive\", mass = 2600.0 }\n";
    let file = tmp("phased.toml");
    std::fs::write(&file, format!("{}{phases}\n{}\n{test}", &text[..at], &text[at..])).unwrap();
    let r = experiment_results(file.to_str().unwrap(), "phased-experiment");
    let phases: Vec<&str> =
        r["task_phases"].as_array().unwrap().iter().map(|p| p.as_str().unwrap()).collect();
    let tasks = r["tasks"].as_u64().unwrap() as usize;
    assert_eq!(phases.len(), tasks);
    assert!(phases.first() == Some(&"dry") && phases.last() == Some(&"heavy"), "{phases:?}");
    assert!(phases.windows(2).all(|w| !(w[0] == "heavy" && w[1] == "dry")), "after, not interleaved");
    assert_eq!(r["phase_tests"], serde_json::json!({ "dry": null, "heavy": "S1-heavy" }));
    assert_eq!(r["task_samples"].as_array().unwrap().len(), tasks);
    assert!(r["task_seconds"].as_array().unwrap().iter().all(|s| s.as_f64().unwrap() > 0.0));
    assert_eq!(r["mpc_models"], serde_json::json!({ "baseline": "nominal", "collect": "nominal" }));
    let tests = r["methods"]["naive"]["tests"]["S1-heavy"].as_array().unwrap();
    assert_eq!(tests.len(), phases.len(), "one drive after each task");
    let ey = |b: &str| r["baseline_tests"][b]["S1-heavy"]["max_abs_ey"].as_f64().unwrap();
    assert_ne!(ey("mpc"), ey("mpc:true"), "the stale MPC and the true one drive differently");
    // The summary: both phases, the heavy one judged on its test from its first task.
    let sum = tmp("phased-summary");
    let exp = tmp("phased-experiment");
    let run =
        lpt(&["reproduce", "--merge", exp.to_str().unwrap(), "--out", sum.to_str().unwrap(), "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sum.join("summary.json")).unwrap()).unwrap();
    let a = &s["adaptation"];
    assert_eq!(a["recovery_window"], 3);
    let heavy = &a["phases"][1];
    assert_eq!((heavy["name"].as_str(), heavy["test"].as_str()), (Some("heavy"), Some("S1-heavy")));
    let first = phases.iter().position(|p| *p == "heavy").unwrap() + 1;
    assert_eq!(heavy["first_task_per_seed"][0].as_u64(), Some(first as u64));
    assert!(heavy["methods"]["naive"]["recovery_tasks_censored"]["per_seed"][0].as_f64().is_some());
    assert!(heavy["baselines"]["mpc:true"]["completed_per_seed"].is_array());
    assert!(std::fs::read_to_string(sum.join("summary.md")).unwrap().contains("### Phase 2 `heavy`"));
    assert!(
        std::fs::read_to_string(sum.join("fig4_max_deviation_S1-heavy.svg"))
            .unwrap()
            .contains("switch to heavy")
    );
    let cmp = lpt(&["compare", exp.to_str().unwrap(), exp.to_str().unwrap()]);
    assert!(cmp.status.success(), "{}", String::from_utf8_lossy(&cmp.stderr));
    assert!(String::from_utf8_lossy(&cmp.stdout).contains("heavy/heavy: recovery_tasks_censored"));
    // Without phases and with the true model neither key is written.
    let r = experiment_results("quick", "plain-experiment");
    assert!(
        r.get("task_phases").is_none() && r.get("mpc_models").is_none() && r.get("task_samples").is_none()
    );
}
