//! The workbench: headless scripts end to end, saves (load and continue bit for bit, refusal of
//! damaged files), slicing independence, the memory export.

use lpt_scenario::world::World;
use lpt_scenario::{QUICK_TOML, Scenario};
use lpt_study::experiment::run_method;
use lpt_workbench::{Command, Count, Event, Workbench, WorkbenchError, save};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml");
const QUICK_SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scripts/quick.lpt");

fn world() -> World {
    World::new(Scenario::from_toml_str(QUICK_TOML, "quick.toml").unwrap()).unwrap()
}

fn bench() -> Workbench {
    Workbench::new(world()).unwrap()
}

/// A fresh, empty folder for one test.
fn tmpdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-wb-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn cmd(line: &str) -> Command {
    Command::parse(line).unwrap().unwrap()
}

fn exec(wb: &mut Workbench, lines: &[&str]) {
    for l in lines {
        wb.execute(cmd(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
    }
}

/// Run `lpt run` in `cwd` on a script text.
fn lpt_run(cwd: &Path, script: &str, extra: &[&str]) -> Output {
    let path = cwd.join(format!("script-{}.lpt", fnv(script)));
    std::fs::write(&path, script).unwrap();
    let mut args = vec!["run", "--scenario", QUICK];
    args.extend_from_slice(extra);
    let p = path.to_str().unwrap().to_string();
    args.push(&p);
    std::process::Command::new(env!("CARGO_BIN_EXE_lpt")).args(&args).current_dir(cwd).output().unwrap()
}

fn fnv(s: &str) -> u64 {
    lpt_workbench::save::fnv1a64(s.as_bytes())
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Every file of a folder with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

#[test]
fn quick_script_end_to_end_then_load_and_continue_is_bit_identical() {
    let dir = tmpdir("e2e");
    // The shipped script: collect, learn, evaluate, assert, save (to saves/quick.lptsave).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["run", "--scenario", QUICK, QUICK_SCRIPT])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let evaluate: Vec<&str> = stdout.lines().filter(|l| l.starts_with("evaluate")).collect();
    assert_eq!(evaluate.len(), 1, "{stdout}");
    assert!(evaluate[0].contains("agem-me B="), "{}", evaluate[0]);
    assert!(dir.join("saves/quick.lptsave").is_file());

    // Interrupted: stop after two tasks, save; load in a new process and finish.
    let a = lpt_run(&dir, "collect all\nlearn 2\nsave mid\n", &[]);
    assert!(a.status.success(), "{}", text(&a.stderr));
    let b = lpt_run(&dir, "load mid\nassert learned == 2\nlearn all\nevaluate\nsave resumed\n", &["--json"]);
    assert!(b.status.success(), "{}", text(&b.stderr));
    for line in text(&b.stdout).lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("JSON line");
        assert!(v.get("event").is_some(), "{line}");
    }
    // Uninterrupted.
    let c = lpt_run(&dir, "collect all\nlearn 2\nlearn all\nevaluate\nsave straight\n", &[]);
    assert!(c.status.success(), "{}", text(&c.stderr));
    let resumed = std::fs::read(dir.join("saves/resumed.lptsave")).unwrap();
    let straight = std::fs::read(dir.join("saves/straight.lptsave")).unwrap();
    assert!(resumed == straight, "load-and-continue differs from the uninterrupted run");
    // The evaluate lines agree too.
    let ev = |o: &Output| {
        text(&o.stdout).lines().filter(|l| l.starts_with("evaluate")).map(String::from).collect::<Vec<_>>()
    };
    assert_eq!(ev(&c), vec![evaluate[0].to_string()]);

    // `lpt memory` on the save.
    let csv = dir.join("mem.csv");
    let m = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["memory", "saves/straight.lptsave", "--method", "agem", "--csv", csv.to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(m.status.success(), "{}", text(&m.stderr));
    let entries = std::fs::read_to_string(&csv).unwrap();
    let mut lines = entries.lines();
    assert_eq!(lines.next().unwrap(), lpt_workbench::export::MEMORY_HEADER);
    assert_eq!(lines.count(), 400, "agem keeps 100 samples per task");
    let log = std::fs::read_to_string(dir.join("mem.log.csv")).unwrap();
    let mut lines = log.lines();
    assert_eq!(lines.next().unwrap(), lpt_workbench::export::LOG_HEADER);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 400);
    assert!(rows.iter().all(|r| r.split(',').count() == 13 && r.contains(",inserted,")), "{}", rows[0]);
    // agem-me (the save's selected method is the first, naive, which has no memory).
    let m = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["memory", "saves/straight.lptsave", "--method", "agem-me", "--csv", "me.csv"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(m.status.success(), "{}", text(&m.stderr));
    assert!(std::fs::read_to_string(dir.join("me.log.csv")).unwrap().lines().count() > 1000);
    // Its diagnostics after each of the four tests: sizes that follow the memory, histograms
    // that sum to one.
    let diag: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("me.diagnostics.json")).unwrap()).unwrap();
    let diag = diag.as_array().unwrap();
    assert_eq!(diag.len(), 4);
    let last = &diag[3];
    assert_eq!(
        last["size"].as_u64().unwrap() as usize,
        std::fs::read_to_string(dir.join("me.csv")).unwrap().lines().count() - 1
    );
    for h in ["histogram", "data_histogram"] {
        let sum: f64 = last[h].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{h}: {sum}");
    }
    assert!(text(&m.stdout).contains("diagnostics of 4 tests"), "{}", text(&m.stdout));
    let none = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["memory", "saves/straight.lptsave", "--csv", "n.csv"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(none.status.code(), Some(1));
    assert!(text(&none.stderr).contains("naive` keeps no episodic memory"), "{}", text(&none.stderr));
}

#[test]
fn in_process_load_and_continue_matches_experiment_bit_for_bit() {
    let dir = tmpdir("resume");
    let save = dir.join("mid.json");
    let save = save.to_str().unwrap();
    let mut wb = bench();
    exec(&mut wb, &["collect all", "learn 1", "episode S1 10 agem-me", "tick 250"]);
    exec(&mut wb, &[&format!("save {save}")]);
    exec(&mut wb, &["learn all", "tick 100", "evaluate"]);

    let mut resumed = bench();
    exec(&mut resumed, &[&format!("load {save}")]);
    assert_eq!(resumed.episode_steps(), 250);
    assert_eq!(
        key(resumed.episode_trace()),
        key(&wb.episode_trace()[..250]),
        "episode re-simulated to its step"
    );
    exec(&mut resumed, &["learn all", "tick 100", "evaluate"]);
    assert!(resumed.snapshot_bytes() == wb.snapshot_bytes());

    // The same numbers as `lpt experiment`'s protocol.
    let w = world();
    for r in wb.results() {
        let (expected, _, _) = run_method(&w, wb.tasks(), r.method, w.scenario.seed, &|_| {});
        assert_eq!(r, &expected, "{}", r.method.name());
    }
    let stream = lpt_collect::tasks::collect(&w, true);
    assert_eq!(wb.tasks(), &stream.tasks[..]);
    assert_eq!(wb.runs(), &stream.runs[..]);
}

/// Trace rows without the wall-clock solve time (NaN for a policy, so never equal).
fn key(trace: &[lpt_sim::episode::TraceRow]) -> Vec<[u64; 6]> {
    trace.iter().map(|r| [r.t, r.s, r.x, r.y, r.e_y, r.delta_cmd].map(f64::to_bits)).collect()
}

#[test]
fn results_do_not_depend_on_slicing() {
    let lines = [
        "collect 2",
        "learn 1",
        "episode S1 10 agem",
        "tick 37",
        "evaluate",
        "collect all",
        "learn 2",
        "controller pp",
        "episode S2 8",
        "tick 120",
        "method agem-me",
    ];
    let drive = |budget: usize| {
        let mut wb = bench();
        for l in lines {
            wb.apply(cmd(l)).unwrap();
            let mut calls = 0;
            while !wb.advance(budget) {
                calls += 1;
                assert!(wb.busy() && wb.activity().is_some());
            }
            if budget == 1 && l.starts_with("learn") {
                assert!(calls > 100, "{l}: {calls} slices");
            }
        }
        wb
    };
    let fine = drive(1);
    let coarse = drive(1 << 30);
    assert!(fine.snapshot_bytes() == coarse.snapshot_bytes());
    assert_eq!(fine.events(), coarse.events());
    assert_eq!(fine.episode_trace().len(), 120);
}

#[test]
fn damaged_saves_are_refused_and_nothing_changes() {
    let dir = tmpdir("damaged");
    let mut wb = bench();
    exec(&mut wb, &["collect 1", "learn 1", "episode S2 7 pp", "tick 10"]);
    let good = dir.join("good.json");
    exec(&mut wb, &[&format!("save {}", good.display())]);
    let bytes = std::fs::read(&good).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let payload = &bytes[nl + 1..];

    let mut flipped = bytes.clone();
    let mid = nl + 1 + payload.len() / 2;
    flipped[mid] ^= 0x01;
    let header_v6 = String::from_utf8(bytes[..nl].to_vec()).unwrap().replacen(" 5 ", " 6 ", 1);
    let mut v6 = header_v6.into_bytes();
    v6.extend_from_slice(&bytes[nl..]);
    // A save as lpt wrote it before compact saves: version 1, a JSON payload.
    let json = br#"{"scenario":{},"learned":1}"#;
    let mut v1 = format!("lpt-workbench-save 1 {} {:016x}\n", json.len(), save::fnv1a64(json)).into_bytes();
    v1.extend_from_slice(json);
    // A valid file whose snapshot does not describe a consistent workbench.
    let mut lying = save::read(&good).unwrap();
    lying.learned = 3;
    // A valid header over a compressed stream cut short.
    let doc_len = save::decode_header(&bytes).unwrap().document_len.unwrap();
    let cut = save::encode(&payload[..payload.len() / 2], doc_len);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated.json", bytes[..bytes.len() - 100].to_vec(), "truncated"),
        ("cut-header.json", bytes[..10].to_vec(), "not an lpt workbench save"),
        ("empty.json", Vec::new(), "empty file"),
        ("flipped.json", flipped, "checksum"),
        ("v6.json", v6, "version 6 is not supported"),
        ("v1.json", v1, "a version-1 save, written by an older lpt"),
        ("lying.json", save::to_bytes(&lying).unwrap(), "inconsistent"),
        ("cut-stream.json", cut, "truncated compressed payload"),
        ("plain.json", payload.to_vec(), "not an lpt workbench save"),
    ];
    for (name, content, _) in &cases {
        std::fs::write(dir.join(name), content).unwrap();
    }
    let before_files = files(&dir);
    let before_state = wb.snapshot_bytes();
    let before_events = wb.events().len();
    for (name, _, want) in &cases {
        let path = dir.join(name);
        let err = wb.apply(Command::Load(path.display().to_string())).unwrap_err();
        assert!(matches!(err, WorkbenchError::Load(_)), "{name}: {err}");
        let msg = err.to_string();
        assert!(msg.contains(want) && msg.contains(name), "{name}: {msg}");
        assert!(wb.snapshot_bytes() == before_state, "{name}: the workbench changed");
    }
    let missing = wb.apply(Command::Load(dir.join("nope.json").display().to_string())).unwrap_err();
    assert!(missing.to_string().contains("nope.json: no such save (looked for"), "{missing}");
    assert_eq!(files(&dir), before_files, "files changed");
    assert_eq!(wb.events().len(), before_events);
    assert_eq!(wb.episode_steps(), 10);
    // The good file still loads, and a save over it replaces it atomically (no temp left).
    exec(&mut wb, &[&format!("load {}", good.display()), &format!("save {}", good.display())]);
    assert_eq!(std::fs::read(&good).unwrap(), bytes);
    assert_eq!(files(&dir).len(), before_files.len());
}

#[test]
fn busy_workbench_refuses_state_changes_and_stops_cleanly() {
    let mut wb = bench();
    exec(&mut wb, &["collect 2"]);
    wb.apply(Command::Learn(Count::All)).unwrap();
    wb.advance(10);
    assert!(wb.busy());
    let a = wb.activity().unwrap();
    assert!(a.label.starts_with("learning task 1/2"), "{}", a.label);
    assert!(a.label.ends_with("(task 1 of the 2 this job learns)"), "the bar's scope is named: {}", a.label);
    for c in ["save x", "collect", "evaluate", "episode S1 10", "assert tasks == 2"] {
        assert!(matches!(wb.apply(cmd(c)), Err(WorkbenchError::Busy(_))), "{c}");
    }
    wb.apply(cmd("method agem")).unwrap();
    wb.apply(cmd("stop")).unwrap();
    wb.run_until_idle().unwrap();
    assert_eq!(wb.learned(), 1, "stop finishes the task in progress");
    assert!(matches!(wb.events().last(), Some(Event::Stopped { .. })));
    assert_eq!(wb.selected_method().name(), "agem");
    // Errors of idle commands are clear.
    let err = |c: &str, wb: &mut Workbench| wb.apply(cmd(c)).unwrap_err().to_string();
    assert!(err("learn 5", &mut wb).contains("only 1 collected task"));
    assert!(err("collect 9", &mut wb).contains("only 2 of 4"));
    assert!(err("method gem", &mut wb).contains("not among this scenario's learner.methods"));
    // A name outside the vocabulary is refused when read; one the scenario lacks when run.
    assert!(Command::parse("controller lqr").unwrap_err().contains("unknown controller `lqr`"));
    assert!(err("controller gem", &mut wb).contains("not among this scenario's learner.methods"));
    assert!(err("episode S9 5", &mut wb).contains("unknown section `S9`"));
    assert!(err("tick 5", &mut wb).contains("no episode"));
    assert!(err("assert bwt < 1", &mut wb).contains("undefined before two tasks"));
    assert!(err("assert B > 1", &mut wb).contains("B = "));
    assert!(err("assert completed", &mut wb).contains("completed"));
}

#[test]
fn script_errors_exit_non_zero_with_the_line_number() {
    let dir = tmpdir("errors");
    let out = lpt_run(&dir, "# comment\ncollect 1\nfly to the moon\n", &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(err.contains(".lpt:3:1: unknown command `fly`"), "{err}");
    assert!(out.stdout.is_empty(), "a parse error stops the script before any work");

    let out = lpt_run(&dir, "collect 1\n\nassert tasks > 5\nlearn\n", &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(err.contains(".lpt:3: assertion failed: tasks > 5: tasks = 1"), "{err}");
    let stdout = text(&out.stdout);
    assert!(stdout.starts_with("collect run 1/4") && !stdout.contains("learn"), "{stdout}");

    let out = lpt_run(&dir, "learn\n", &[]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains(".lpt:1: learn: no task collected yet"), "{}", text(&out.stderr));

    let out = lpt_run(&dir, "load missing\n", &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains(
            ".lpt:1: load refused: missing: no such save (looked for missing, saves/missing.lptsave"
        ),
        "{err}"
    );
}

#[test]
fn episodes_ticks_and_asserts() {
    let mut wb = bench();
    exec(&mut wb, &["episode S1 10 mpc", "tick 5", "tick 5"]);
    assert_eq!(wb.episode_steps(), 10);
    assert!(matches!(wb.events().last(), Some(Event::Ticked { steps: 5, total_steps: 10, .. })));
    exec(&mut wb, &["run", "assert completed", "assert max_abs_ey < 0.1", "assert steps > 1000"]);
    assert!(matches!(wb.events().last(), Some(Event::AssertPassed { .. })));
    assert!(wb.events().iter().any(|e| matches!(e, Event::EpisodeEnded { .. })));
    // Untrained policy: the closed-loop test of evaluate fails, so `not completed` holds.
    exec(&mut wb, &["collect 1", "evaluate", "assert not naive.completed", "assert agem.max_abs_ey > 0"]);
    let ev = wb.evaluation().unwrap();
    assert_eq!(ev.len(), 3);
    assert!(ev.iter().all(|m| m.b.is_none() && m.learned == 0));
    assert_eq!(wb.events().iter().filter(|e| matches!(e, Event::Evaluate { .. })).count(), 1);
}

/// The shipped paper-protocol script holds (about 2 minutes in release: `cargo test --release
/// --test workbench -- --ignored`).
#[test]
#[ignore]
fn paper_script_holds() {
    let dir = tmpdir("paper");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["run", "--scenario", "paper", concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.lpt")])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(dir.join("saves/paper.lptsave").is_file());
}

/// Drive the commands of `lines` to idle with `advance(budget)` slices.
fn drive_lines(wb: &mut Workbench, lines: &[&str], budget: usize) {
    for l in lines {
        wb.apply(cmd(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
        while !wb.advance(budget) {}
    }
}

/// `collect` on the worker pool equals serial collection bit for bit (stream, tasks, events),
/// however the work is sliced (budget 1, a huge budget, wall-clock frames) and split over
/// several `collect` commands; and it equals `lpt collect`'s stream.
#[test]
fn parallel_workbench_collection_equals_serial() {
    let lines = ["collect 1", "collect 2", "collect all", "collect"];
    let mut serial = bench();
    serial.set_parallel_collect(false);
    assert!(!serial.parallel_collect());
    drive_lines(&mut serial, &lines, 1);
    assert_eq!(serial.runs().len(), serial.plan().len());
    let mut runs = Vec::new();
    for budget in [1, 1 << 30] {
        let mut pool = bench();
        assert!(pool.parallel_collect(), "the pool is the default");
        drive_lines(&mut pool, &lines, budget);
        runs.push(pool);
    }
    let mut framed = bench();
    for l in lines {
        framed.apply(cmd(l)).unwrap();
        while !framed.advance_for(std::time::Duration::from_millis(1)) {}
    }
    runs.push(framed);
    let stream = lpt_collect::tasks::collect(&world(), true);
    for (i, wb) in runs.iter().enumerate() {
        assert!(wb.snapshot_bytes() == serial.snapshot_bytes(), "case {i}: the state differs");
        assert_eq!(wb.events(), serial.events(), "case {i}");
        assert_eq!(wb.runs(), &stream.runs[..], "case {i}");
        assert_eq!(wb.tasks(), &stream.tasks[..], "case {i}");
    }
    // The whole protocol after a pool collection matches the serial one too.
    let rest = ["learn 1", "evaluate"];
    drive_lines(&mut serial, &rest, 1 << 30);
    drive_lines(&mut runs[0], &rest, 1 << 30);
    assert!(runs[0].snapshot_bytes() == serial.snapshot_bytes());
    assert_eq!(runs[0].events(), serial.events());
}

/// The Collected events only (a stopped run also logs `stopped` and, later, `collect`).
fn collected(wb: &Workbench) -> Vec<Event> {
    wb.events().iter().filter(|e| matches!(e, Event::Collected { .. })).cloned().collect()
}

/// `stop` in the middle of a pool collection keeps a prefix of the plan (the runs finished in
/// order), cancels the rest, and a later `collect` reaches the uninterrupted stream.
#[test]
fn stop_mid_parallel_collection_keeps_a_prefix_and_collect_continues() {
    let mut straight = bench();
    exec(&mut straight, &["collect all", "learn 1"]);
    // Stop after one committed run, and stop before any (nothing committed yet, or the runs
    // that happen to be finished already).
    for advance_first in [true, false] {
        let mut wb = bench();
        wb.apply(cmd("collect all")).unwrap();
        if advance_first {
            assert!(!wb.advance(1), "one run committed, the others still to come");
            assert_eq!(wb.runs().len(), 1);
            assert!(wb.busy());
        }
        wb.apply(cmd("stop")).unwrap();
        assert!(!wb.busy(), "stop ends a collect job at once");
        let n = wb.runs().len();
        assert!(n >= usize::from(advance_first));
        assert_eq!(wb.runs(), &straight.runs()[..n], "a prefix of the plan");
        assert_eq!(collected(&wb), collected(&straight)[..n]);
        if n < wb.plan().len() {
            assert_eq!(wb.events().last(), Some(&Event::Stopped { what: format!("collect after {n} runs") }));
        }
        // Nothing of the abandoned work leaks into later state.
        exec(&mut wb, &["collect all", "learn 1"]);
        assert!(wb.snapshot_bytes() == straight.snapshot_bytes(), "advance_first={advance_first}");
        assert_eq!(collected(&wb), collected(&straight));
    }
}

/// Dropping a workbench (or replacing it by a load) while the pool collects is clean: the
/// workers are cancelled, and the pool serves the next workbench.
#[test]
fn dropping_the_workbench_mid_collection_is_clean() {
    for advance_first in [true, false] {
        let mut wb = bench();
        wb.apply(cmd("collect all")).unwrap();
        if advance_first {
            wb.advance(1);
        }
        drop(wb);
    }
    let mut wb = bench();
    exec(&mut wb, &["collect all"]);
    assert_eq!(wb.runs().len(), wb.plan().len());
}

/// `lpt run` prints the same event log whatever the pool's thread count.
#[test]
fn script_events_do_not_depend_on_the_thread_count() {
    let dir = tmpdir("threads");
    let script = dir.join("collect.lpt");
    std::fs::write(&script, "collect 3\ncollect\nlearn 1\n").unwrap();
    let run = |threads: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
            .args(["run", "--json", "--scenario", QUICK, script.to_str().unwrap()])
            .env("RAYON_NUM_THREADS", threads)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
        out.stdout
    };
    let one = run("1");
    assert!(text(&one).lines().count() == 5, "{}", text(&one));
    assert_eq!(text(&one), text(&run("3")));
}

/// quick.toml with a validation drive and two further tests (S1 slower; a stretch of an
/// OpenDRIVE road with a CommonRoad car).
fn quick_with_further_tests() -> World {
    let xodr = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/xodr/esmini_curves.xodr");
    let text = format!(
        "{QUICK_TOML}\n[[evaluation.validation]]\nsection = \"S2\"\nspeed = 7.0\nprofile = \"constant\"\n\n\
         [[evaluation.tests]]\nname = \"slow\"\nsection = \"S1\"\nspeed = 6.0\n\n\
         [[evaluation.tests]]\nname = \"curves\"\nroad = {{ source = {{ xodr = \"{xodr}\" }} }}\nrange = [0.0, 150.0]\nspeed = 9.0\nvehicle = \"commonroad-bmw-320i\"\n"
    );
    World::new(Scenario::from_toml_str(&text, "quick.toml").unwrap()).unwrap()
}

/// The workbench drives the validation drives and further tests after each task in its slices
/// (one control step per unit, never a whole drive in one slice), with the same numbers as
/// `lpt experiment`'s protocol.
#[test]
fn further_tests_run_in_slices_with_the_experiments_numbers() {
    let slices = |w: World| {
        let mut wb = Workbench::new(w).unwrap();
        exec(&mut wb, &["collect all"]);
        wb.apply(cmd("learn all")).unwrap();
        let mut calls = 0usize;
        while !wb.advance(1) {
            calls += 1;
        }
        (wb, calls)
    };
    let (plain, plain_calls) = slices(world());
    let w = quick_with_further_tests();
    let (wb, calls) = slices(w.clone());
    let mut further_steps = 0;
    for r in wb.results() {
        let (expected, _, _) = run_method(&w, wb.tasks(), r.method, w.scenario.seed, &|_| {});
        assert_eq!(r, &expected, "{}", r.method.name());
        assert_eq!(r.tests.len(), wb.tasks().len());
        assert!(r.tests.iter().all(|t| t.len() == 2));
        further_steps += r.tests.iter().flatten().map(|t| t.metrics.steps).sum::<usize>();
        further_steps += r.validation.iter().flatten().map(|m| m.steps).sum::<usize>();
    }
    // Same stream and learning; every further step took a slice of its own.
    assert_eq!(plain.tasks(), wb.tasks());
    assert!(
        calls >= plain_calls + further_steps,
        "{calls} slices, {plain_calls} without, {further_steps} further steps"
    );
}

/// `autopsy` examines the ended drive of a method's policy (re-learning the method: the same
/// examination as `lpt autopsy`), and refuses what it cannot examine with the reason.
#[test]
fn autopsy_examines_a_policy_drive_and_refuses_the_rest() {
    let mut wb = bench();
    let refused = |wb: &mut Workbench, why: &str| {
        let e = wb.execute(cmd("autopsy")).unwrap_err().to_string();
        assert!(e.contains(why), "{e}");
    };
    refused(&mut wb, "no episode");
    exec(&mut wb, &["collect all", "learn 2", "episode S1 10 mpc", "run"]);
    refused(&mut wb, "driven by `mpc`");
    exec(&mut wb, &["episode S1 14 agem", "tick 5"]);
    refused(&mut wb, "still running");
    exec(&mut wb, &["run", "autopsy"]);
    let (method, a) = wb.autopsy().expect("an autopsy");
    assert_eq!((method, a.task), ("agem", 2));
    assert_eq!(a.knowledge.len(), 2 * usize::from(a.onset.is_some()));
    let said = wb.events().iter().rev().find_map(|e| match e {
        Event::Autopsy { verdict, .. } => Some(verdict.clone()),
        _ => None,
    });
    assert_eq!(said, Some(a.verdict.to_string()));
    exec(&mut wb, &["learn 1"]);
    refused(&mut wb, "has learned since this episode");
    assert!(wb.autopsy().is_some(), "kept until the next episode");
    exec(&mut wb, &["episode S1 14 agem", "run"]);
    assert!(wb.autopsy().is_none(), "a new episode has none");
}
