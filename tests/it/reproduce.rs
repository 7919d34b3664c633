//! End-to-end tests of `lpt reproduce` through the binary: seed folders, summary, figures,
//! resume, merge and clean errors. Quick scenario only (about 1-2 s per experiment).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn lpt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpt")).args(args).output().expect("run lpt")
}

fn ok(args: &[&str]) -> Output {
    let out = lpt(args);
    assert!(out.status.success(), "lpt {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-reproduce-{}", std::process::id())).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `lpt reproduce --scenario quick --seeds 2`, run once for all tests (read only: tests that
/// change it work on a copy).
fn reproduced() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tmp("shared");
        let t0 = std::time::Instant::now();
        let out = ok(&["reproduce", "--scenario", "quick", "--seeds", "2", "--out", s(&dir), "--quiet"]);
        eprintln!("lpt reproduce --scenario quick --seeds 2: {:.1} s", t0.elapsed().as_secs_f64());
        let err = stderr(&out);
        assert!(!err.contains("reused"), "{err}");
        dir
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Every file below `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(snapshot(&p));
        } else {
            out.insert(p.clone(), std::fs::read(&p).unwrap());
        }
    }
    out
}

/// The text contents of every `<text>` element of an SVG (which must parse as XML).
fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc =
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: not XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.tag_name().name() == "text")
        .map(|n| {
            n.descendants()
                .filter(|d| d.is_text())
                .filter_map(|d| d.text())
                .collect::<String>()
                .trim()
                .to_string()
        })
        .collect()
}

fn methods_of(results: &serde_json::Value) -> Vec<String> {
    results["methods_list"].as_array().unwrap().iter().map(|m| m.as_str().unwrap().to_string()).collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn reproduce_writes_seed_folders_a_summary_and_figures() {
    let dir = reproduced();
    let r: Vec<serde_json::Value> =
        [1, 2].iter().map(|n| json(&dir.join(format!("seed_{n}/results.json")))).collect();
    for (n, res) in [1u64, 2].iter().zip(&r) {
        assert_eq!(res["seed"].as_u64(), Some(*n));
        assert_eq!(res["scenario_hash"], r[0]["scenario_hash"]);
        assert!(dir.join(format!("seed_{n}/timing.json")).exists());
        assert!(dir.join(format!("seed_{n}/B.csv")).exists());
    }
    let methods = methods_of(&r[0]);
    assert_eq!(methods, ["naive", "agem", "agem-me"]);
    let t = r[0]["tasks"].as_u64().unwrap() as usize;
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["seeds"], serde_json::json!([1, 2]));
    assert_eq!(summary["scenario_hash"], r[0]["scenario_hash"]);
    for m in &methods {
        // Final B by hand: mean and standard deviation (n - 1) over the two seeds.
        let fb: Vec<f64> = r
            .iter()
            .map(|x| x["methods"][m]["B"].as_array().unwrap().last().unwrap().as_f64().unwrap())
            .collect();
        let mean = (fb[0] + fb[1]) / 2.0;
        let sd = (((fb[0] - mean).powi(2) + (fb[1] - mean).powi(2)) / 1.0).sqrt();
        let got = &summary["per_method"][m]["final_B"];
        assert_eq!(got["per_seed"], serde_json::json!(fb), "{m}");
        assert!(close(got["mean"].as_f64().unwrap(), mean), "{m}: {got}");
        assert!(close(got["std"].as_f64().unwrap(), sd), "{m}: {got}");
        // 95 % interval with t(0.975, 1) = 12.706.
        let half = 12.706_204_736 * sd / 2f64.sqrt();
        assert!((got["ci95_high"].as_f64().unwrap() - (mean + half)).abs() <= 1e-8 * (mean + half), "{got}");
        // Completion "after task 20": fewer than 21 tasks, so the second half (k > floor(T/2)).
        let (mut done, mut tests) = (0, 0);
        for x in &r {
            for c in &x["methods"][m]["closed_loop"].as_array().unwrap()[t / 2..] {
                tests += 1;
                done += usize::from(c["completed"].as_bool().unwrap());
            }
        }
        let comp = &summary["per_method"][m]["completion_after_20"];
        assert_eq!(
            (comp["completed"].as_u64(), comp["tests"].as_u64()),
            (Some(done as u64), Some(tests as u64)),
            "{m}"
        );
        assert!(summary["timing"]["samples_per_second"][m]["mean"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(summary["after_task_20"]["first_task_per_seed"], serde_json::json!([t / 2 + 1, t / 2 + 1]));
    assert_eq!(
        summary["comparisons"].as_array().unwrap().len(),
        8,
        "naive-agem and agem-agem-me, 4 metrics each"
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(
        md.contains("second half") && md.contains("| final B [rad^2] |") && md.contains("Wilcoxon"),
        "{md}"
    );

    // One legend entry (series) per method in each figure; Fig. 5 also has PP and MPC.
    for fig in ["fig3_average_mse.svg", "fig4_max_deviation.svg", "fig5_tracking.svg"] {
        let texts = svg_texts(&dir.join(fig));
        for m in &methods {
            assert_eq!(texts.iter().filter(|x| *x == m).count(), 1, "{fig}: {m} in {texts:?}");
        }
        if fig.starts_with("fig5") {
            for b in ["pp", "mpc"] {
                assert_eq!(texts.iter().filter(|x| *x == b).count(), 1, "{fig}: {b}");
            }
        }
    }
    let fig4 = svg_texts(&dir.join("fig4_max_deviation.svg"));
    assert!(fig4.iter().any(|x| x == "mpc (baseline)") && fig4.iter().any(|x| x == "pp (baseline)"));
    // The trace of Fig. 5 (task 39 clamped to the last task) is in the first seed's folder.
    let trace = std::fs::read_to_string(dir.join(format!("seed_1/trace_task_{t}.csv"))).unwrap();
    assert!(trace.starts_with("controller,t,s,e_y,e_psi,delta_cmd\n"));
    for c in ["pp", "mpc", "naive", "agem", "agem-me"] {
        assert!(trace.lines().any(|l| l.starts_with(&format!("{c},"))), "no {c} rows");
    }
}

#[test]
fn merge_of_separate_experiments_gives_the_same_summary() {
    let shared = reproduced();
    let a = tmp("merge-a");
    let b = tmp("merge-b");
    ok(&["experiment", "--scenario", "quick", "--seed", "1", "--out", s(&a.join("seed_1")), "--quiet"]);
    ok(&["experiment", "--scenario", "quick", "--seed", "2", "--out", s(&b.join("seed_2")), "--quiet"]);
    // The same experiment gives the same results.json, bit for bit, inside or outside reproduce.
    for (dir, n) in [(&a, 1), (&b, 2)] {
        let name = format!("seed_{n}/results.json");
        assert_eq!(std::fs::read(dir.join(&name)).unwrap(), std::fs::read(shared.join(&name)).unwrap());
    }
    // A folder of seed_* folders and a seed folder itself.
    let m = tmp("merge-out");
    ok(&["reproduce", "--merge", s(&a), s(&b.join("seed_2")), "--out", s(&m), "--quiet"]);
    let merged = json(&m.join("summary.json"));
    assert_eq!(without_timing(merged), without_timing(json(&shared.join("summary.json"))));
    for fig in ["fig3_average_mse.svg", "fig4_max_deviation.svg", "fig5_tracking.svg"] {
        assert!(m.join(fig).exists(), "{fig}");
    }
}

#[test]
fn a_second_run_reuses_finished_seeds_and_recomputes_damaged_ones() {
    let dir = tmp("resume");
    copy_dir(reproduced(), &dir);
    let seeds_before: BTreeMap<PathBuf, Vec<u8>> =
        snapshot(&dir).into_iter().filter(|(p, _)| p.to_string_lossy().contains("seed_")).collect();
    let args = ["reproduce", "--scenario", "quick", "--seeds", "2", "--out", s(&dir), "--quiet"];
    let err = stderr(&ok(&args));
    assert!(err.contains("seed 1: reused") && err.contains("seed 2: reused"), "{err}");
    let after = snapshot(&dir);
    for (p, bytes) in &seeds_before {
        assert_eq!(after.get(p), Some(bytes), "{} changed", p.display());
    }

    // A truncated results.json is named, not used, and recomputed to the same bytes.
    let results = dir.join("seed_2/results.json");
    let original = std::fs::read(&results).unwrap();
    std::fs::write(&results, &original[..original.len() / 2]).unwrap();
    let err = stderr(&ok(&args));
    assert!(err.contains("seed 1: reused"), "{err}");
    assert!(err.contains("seed 2:") && err.contains("damaged") && err.contains("recomputing"), "{err}");
    assert!(err.contains("seed 2: computed"), "{err}");
    assert_eq!(std::fs::read(&results).unwrap(), original);

    // A missing Fig. 5 trace is recomputed (deterministic: the same bytes).
    let t = json(&results)["tasks"].as_u64().unwrap();
    let trace = dir.join(format!("seed_1/trace_task_{t}.csv"));
    let original = std::fs::read(&trace).unwrap();
    std::fs::remove_file(&trace).unwrap();
    let err = stderr(&ok(&args));
    assert!(err.contains("recomputing the traces of seed 1"), "{err}");
    assert_eq!(std::fs::read(&trace).unwrap(), original);
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let out = lpt(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "lpt {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "lpt {args:?}: `{n}` not in {err}");
    }
}

#[test]
fn bad_input_is_a_clean_error_naming_the_folder() {
    let out = tmp("errors-out");
    let o = s(&out);
    for (option, value, needle) in [
        ("--seed-list", "1,x", "`x` is not a seed"),
        ("--seed-list", "", "--seed-list: no seed"),
        ("--methods", "", "--methods: no method given"),
        ("--methods", "sgd", "unknown method `sgd`"),
    ] {
        fails_with(&["reproduce", "--scenario", "quick", option, value, "--out", o], &[needle]);
    }

    let empty = tmp("errors-empty");
    fails_with(&["reproduce", "--merge", s(&empty), "--out", o], &[s(&empty), "no results.json"]);
    let unfinished = tmp("errors-unfinished");
    std::fs::create_dir_all(unfinished.join("seed_3")).unwrap();
    std::fs::write(unfinished.join("seed_3/timing.json"), "{}").unwrap();
    fails_with(
        &["reproduce", "--merge", s(&unfinished), "--out", o],
        &[s(&unfinished.join("seed_3")), "no results.json"],
    );

    let shared = reproduced();
    let seed_1 = shared.join("seed_1");
    let broken = tmp("errors-broken");
    copy_dir(&seed_1, &broken);
    std::fs::write(broken.join("results.json"), "{\"scenario\": ").unwrap();
    fails_with(
        &["reproduce", "--merge", s(&seed_1), s(&broken), "--out", o],
        &[s(&broken), "not a valid results.json"],
    );
    let twin = tmp("errors-twin");
    copy_dir(&seed_1, &twin);
    fails_with(
        &["reproduce", "--merge", s(&seed_1), s(&twin), "--out", o],
        &["seed 1 appears twice", s(&twin)],
    );

    // Another method set (agem dropped from a copy relabelled as seed 5).
    let fewer = tmp("errors-fewer");
    copy_dir(&seed_1, &fewer);
    let mut r = json(&fewer.join("results.json"));
    r["seed"] = 5.into();
    r["methods"].as_object_mut().unwrap().remove("agem");
    r["methods_list"] = serde_json::json!(["naive", "agem-me"]);
    std::fs::write(fewer.join("results.json"), r.to_string()).unwrap();
    fails_with(&["reproduce", "--merge", s(&seed_1), s(&fewer), "--out", o], &[s(&fewer), "methods"]);

    // A folder produced with another scenario file (fewer epochs) is refused.
    let other = tmp("errors-other");
    let toml = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml")).unwrap();
    let file = other.join("quick-2-epochs.toml");
    std::fs::write(&file, toml.replace("epochs = 5", "epochs = 2")).unwrap();
    ok(&["experiment", "--scenario", s(&file), "--seed", "3", "--out", s(&other.join("seed_3")), "--quiet"]);
    fails_with(
        &["reproduce", "--merge", s(shared), s(&other.join("seed_3")), "--out", o],
        &[s(&other.join("seed_3")), "scenario_hash", "another scenario"],
    );
}

/// `lpt compare`: the quick run against the same seeds in f64 arithmetic. Every paired
/// difference is the difference of the two summaries' per-seed values, the means are theirs;
/// a run against itself differs nowhere; runs without a common seed are a clean error.
#[test]
fn compare_pairs_two_runs_by_seed() {
    let shared = reproduced();
    let f64_dir = tmp("compare-f64");
    let scenario = f64_dir.join("quick_f64.toml");
    let text =
        include_str!("../../scenarios/quick.toml").replace("precision = \"f32\"", "precision = \"f64\"");
    std::fs::write(&scenario, text).unwrap();
    let run = f64_dir.join("run");
    ok(&["reproduce", "--scenario", s(&scenario), "--seeds", "2", "--out", s(&run), "--quiet"]);
    let out_json = f64_dir.join("compare.json");
    let printed =
        String::from_utf8(ok(&["compare", s(shared), s(&run), "--out", s(&out_json)]).stdout).unwrap();
    assert!(printed.contains("| agem | final_B |"), "{printed}");
    let doc = json(&out_json);
    let (sa, sb) = (json(&shared.join("summary.json")), json(&run.join("summary.json")));
    assert_ne!(doc["a"]["scenario_hash"], doc["b"]["scenario_hash"], "the precision is in the hash");
    assert_eq!(doc["seeds"], serde_json::json!([1, 2]));
    let metrics = doc["metrics"].as_array().unwrap();
    assert_eq!(
        metrics.len(),
        3 * 7 + 2 * 3,
        "three methods, six metrics (no validation drives in quick) and readiness, three memory metrics for the two memory methods"
    );
    let mut differing = 0;
    for m in metrics {
        let (method, metric) = (m["method"].as_str().unwrap(), m["metric"].as_str().unwrap());
        let per_seed = |s: &serde_json::Value| {
            let v = &s["per_method"][method];
            let v = if metric == "completion_rate_after_20" {
                &v["completion_after_20"]["rate"]
            } else if metric == "ready_at_censored" {
                &s["readiness"]["methods"][method]["test"]["censored"]
            } else if let Some(m) = metric.strip_prefix("memory_") {
                &v["memory_after_last_task"][m]
            } else {
                &v[metric]
            };
            v["per_seed"].as_array().unwrap().iter().map(|x| x.as_f64()).collect::<Vec<_>>()
        };
        let (xa, xb) = (per_seed(&sa), per_seed(&sb));
        let want: Vec<f64> = xa.iter().zip(&xb).filter_map(|(a, b)| Some((*a)? - (*b)?)).collect();
        let got: Vec<f64> =
            m["differences"].as_array().unwrap().iter().map(|d| d.as_f64().unwrap()).collect();
        assert_eq!(got, want, "{method} {metric}");
        differing += usize::from(want.iter().any(|d| *d != 0.0));
        if let Some(w) = m["wilcoxon"].as_object() {
            // Two pairs: the smallest two-sided exact p is 2 / 2^2.
            assert!(w["p_value"].as_f64().unwrap() >= 0.5, "{method} {metric}: {w:?}");
        }
    }
    assert!(differing >= 3, "f32 and f64 arithmetic give different numbers ({differing} metrics differ)");

    let itself = String::from_utf8(ok(&["compare", s(shared), s(shared)]).stdout).unwrap();
    let rows: Vec<&str> =
        itself.lines().filter(|l| l.starts_with("| naive") || l.starts_with("| agem")).collect();
    assert_eq!(rows.len(), 27, "{itself}");
    assert!(rows.iter().all(|r| r.ends_with("| 0 | - |")), "{itself}");

    let (only_1, only_2) = (tmp("compare-1"), tmp("compare-2"));
    copy_dir(&shared.join("seed_1"), &only_1.join("seed_1"));
    copy_dir(&shared.join("seed_2"), &only_2.join("seed_2"));
    fails_with(&["compare", s(&only_1), s(&only_2)], &["share no seed"]);
    fails_with(&["compare", s(&only_1), s(&f64_dir.join("nothing"))], &["nothing"]);
}

/// `lpt autopsy` on a reproduced folder: the test re-drives as recorded, the report and its
/// files are written, the same twice, and bad requests are refused with a reason.
#[test]
fn autopsy_examines_a_recorded_test_and_refuses_what_it_cannot() {
    let dir = reproduced();
    let out = tmp("autopsy");
    let args = ["autopsy", s(dir), "--seed", "1", "--method", "agem-me", "--task", "2", "--out", s(&out)];
    let text = String::from_utf8_lossy(&ok(&args).stdout).into_owned();
    assert!(text.contains("agem-me seed 1 after task 2 on evaluation: verdict "), "{text}");
    let file = out.join("autopsy_agem-me_test_task_2.json");
    let first = std::fs::read(&file).unwrap();
    assert!(out.join("autopsy_agem-me_test_task_2.svg").exists());
    let doc = json(&file);
    let recorded = json(&dir.join("seed_1/results.json"));
    let test = &recorded["methods"]["agem-me"]["closed_loop"][1];
    assert_eq!(doc["metrics"]["completed"], test["completed"]);
    assert_eq!(doc["metrics"]["max_abs_ey"], test["max_abs_ey"]);
    assert_eq!(doc["autopsy"]["task"], 2);
    assert!(!doc["autopsy"]["window"].as_array().unwrap().is_empty());
    let rules = ["beyond-the-tyres", "outside-experience", "never-learned", "forgotten", "compounding"];
    assert!(
        rules.contains(&doc["autopsy"]["verdict"]["rule"].as_str().unwrap()),
        "{}",
        doc["autopsy"]["verdict"]
    );
    ok(&args);
    assert_eq!(std::fs::read(&file).unwrap(), first, "the same autopsy twice");

    // Every failed test, or the statement that none failed.
    let failed = ok(&["autopsy", s(dir), "--seed", "1", "--method", "naive", "--failed", "--out", s(&out)]);
    let failures = recorded["methods"]["naive"]["closed_loop"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["completed"] == false)
        .count();
    let said = String::from_utf8_lossy(&failed.stdout).into_owned();
    assert_eq!(said.matches(": verdict ").count(), failures, "{said}");

    let refused = |extra: &[&str], code: i32, why: &str| {
        let mut a = vec!["autopsy", s(dir), "--seed", "1"];
        a.extend_from_slice(extra);
        let o = lpt(&a);
        assert_eq!(o.status.code(), Some(code), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{a:?}: {}", stderr(&o));
    };
    refused(&["--method", "agem"], 2, "--task");
    refused(&["--method", "agem", "--task", "999"], 1, "tests after tasks 1..=");
    refused(&["--method", "gem", "--task", "1"], 1, "no method `gem`");
    refused(&["--method", "agem", "--task", "1", "--scenario", "paper"], 1, "another hash");
    refused(&["--method", "agem", "--task", "1", "--test", "nowhere"], 1, "no further test `nowhere`");
    let o = lpt(&["autopsy", s(dir), "--method", "agem", "--task", "1"]);
    assert!(stderr(&o).contains("name one with --seed"), "{}", stderr(&o));
}
