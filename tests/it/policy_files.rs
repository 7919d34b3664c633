//! Policies out and in (ONNX, safetensors): the exported ONNX run by tract gives the in-process policy's
//! steering; a policy driven as `onnx:FILE` reproduces the in-process episode; safetensors
//! round-trips the weights bit for bit; `lpt export` (with `--task`) and `lpt track
//! --controller onnx:FILE`; bad files refused with the reason.

use lpt_interchange::file_policy::OnnxController;
use lpt_interchange::{Origin, onnx, safetensors};
use lpt_learn::dataset::Policy;
use lpt_learn::policy_controller::observed_states;
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_scenario::{QUICK_TOML, Scenario};
use lpt_study::experiment::{policy_controller, run_method};
use rand::{RngExt, SeedableRng};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn lpt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpt")).args(args).output().expect("run lpt")
}

fn world() -> World {
    World::new(Scenario::from_toml_str(QUICK_TOML, "quick.toml").unwrap()).unwrap()
}

/// A policy learned by A-GEM on the quick stream (once per test binary).
fn learned() -> &'static (World, Policy) {
    static L: OnceLock<(World, Policy)> = OnceLock::new();
    L.get_or_init(|| {
        let w = world();
        let stream = lpt_collect::tasks::collect(&w, true);
        let (_, learner, _) = run_method(&w, &stream.tasks, Method::Agem, w.scenario.seed, &|_| {});
        (w, learner.policy)
    })
}

fn exported(w: &World, p: &Policy) -> OnnxController {
    let meta = lpt_workbench::export::metadata(&w.scenario, &Origin { method: "agem".into(), tasks: 4 });
    let bytes = onnx::policy_model(p, &meta);
    OnnxController::from_bytes(
        &bytes,
        "p.onnx",
        w.scenario.tasks.lookahead,
        w.scenario.vehicle.steering.max_angle,
    )
    .unwrap()
}

#[test]
fn onnx_gives_the_in_process_steering_on_random_states_and_an_s1_episode() {
    let (w, p) = learned();
    let model = exported(w, p);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        let s = [
            rng.random_range(0.0..6.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(0.0..20.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.5..1.5),
        ];
        worst = worst.max((model.raw(&s).unwrap() - p.predict(&s)).abs());
    }
    assert!(worst < 1e-6, "random states: worst difference {worst:e} rad");
    // Every state of an S1 episode the in-process policy drives.
    let mut ctrl =
        policy_controller(w, &lpt_learn::learner::Learner::new(Method::Agem, &w.scenario.learner, 1));
    ctrl.policy = p.clone();
    let ep = w.drive(w.evaluation_spec(), &mut ctrl).unwrap();
    let states = observed_states(&w.road, w.scenario.tasks.lookahead, ep.trace());
    assert!(states.len() > 500);
    let worst = states.iter().map(|s| (model.raw(s).unwrap() - p.predict(s)).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "S1 states: worst difference {worst:e} rad");
    // Driven as a controller, the model reproduces the episode.
    let mut onnx_ctrl = exported(w, p);
    let again = w.drive(w.evaluation_spec(), &mut onnx_ctrl).unwrap();
    let (a, b) = (ep.metrics(), again.metrics());
    assert_eq!(a.completed, b.completed);
    assert!((a.max_abs_ey - b.max_abs_ey).abs() < 1e-6, "{} vs {}", a.max_abs_ey, b.max_abs_ey);
}

#[test]
fn safetensors_round_trips_bit_for_bit_and_drives_the_same_episode() {
    let (w, p) = learned();
    let bytes = safetensors::write(
        p,
        &lpt_workbench::export::metadata(&w.scenario, &Origin { method: "agem".into(), tasks: 4 }),
    );
    let back = safetensors::read(&bytes, "p.safetensors").unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(back.policy.mlp.params()), bits(p.mlp.params()));
    assert_eq!(back.metadata["lpt.method"], "agem");
    assert_eq!(back.metadata["lpt.scenario_hash"], w.scenario.seedless_hash());
}

#[test]
fn bad_onnx_files_are_refused_with_the_reason() {
    let (_, p) = learned();
    let load = |case: &str, b: &[u8]| match OnnxController::from_bytes(b, "bad.onnx", 2.0, 0.6) {
        Ok(_) => panic!("{case}: accepted"),
        Err(e) => e,
    };
    let good = onnx::policy_model(p, &[]);
    let e = load("truncated", &good[..good.len() / 2]);
    assert!(e.contains("bad.onnx: not a readable ONNX model"), "{e}");
    assert!(load("text", b"not onnx at all").contains("bad.onnx"));
    // A network of 4 inputs does not take the [1, 5] state.
    let four = Policy {
        mlp: lpt_learn::mlp::Mlp::from_params(&[4, 3, 1], vec![0.1; 19]).unwrap(),
        scaling: p.scaling,
    };
    let e = load("four inputs", &onnx::policy_model(&four, &[]));
    assert!(e.contains("[1, 5]"), "{e}");
    // Two outputs.
    let two = Policy {
        mlp: lpt_learn::mlp::Mlp::from_params(&[5, 3, 2], vec![0.1; 26]).unwrap(),
        scaling: p.scaling,
    };
    let e = load("two outputs", &onnx::policy_model(&two, &[]));
    assert!(e.contains("2 values"), "{e}");
    // Non-finite weights, anywhere.
    for at in [0, p.mlp.n_params() - 1] {
        let mut nan = p.clone();
        nan.mlp.params_mut()[at] = if at == 0 { f64::NAN } else { f64::INFINITY };
        let e = load("NaN weight", &onnx::policy_model(&nan, &[]));
        assert!(e.contains("weights must be finite") && e.contains("initializer `"), "{e}");
    }
}

#[test]
fn export_and_track_from_the_command_line() {
    let dir = std::env::temp_dir().join(format!("lpt-policy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let quick = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml");
    let script = dir.join("s.lpt");
    let (s2, s4) = (dir.join("two.json"), dir.join("four.json"));
    let wb_onnx = dir.join("wb.onnx");
    std::fs::write(
        &script,
        format!(
            "collect all\nlearn 2\nsave {}\nlearn all\nsave {}\nexport agem {}\n",
            s2.display(),
            s4.display(),
            wb_onnx.display()
        ),
    )
    .unwrap();
    let run = lpt(&["run", "--scenario", quick, script.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = |name: &str| dir.join(name).display().to_string();
    for args in [
        vec!["export", s4.to_str().unwrap(), "--method", "agem", "--out", &out("four.onnx")],
        vec!["export", s4.to_str().unwrap(), "--method", "agem", "--out", &out("four.safetensors")],
        vec![
            "export",
            s4.to_str().unwrap(),
            "--method",
            "agem",
            "--task",
            "2",
            "--out",
            &out("two-of-four.safetensors"),
        ],
        vec!["export", s2.to_str().unwrap(), "--method", "agem", "--out", &out("two.safetensors")],
    ] {
        let r = lpt(&args);
        assert!(r.status.success(), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
        assert!(String::from_utf8_lossy(&r.stdout).contains("agem policy after task"));
    }
    // The script's `export` writes what `lpt export` writes from its save.
    assert_eq!(std::fs::read(&wb_onnx).unwrap(), std::fs::read(out("four.onnx")).unwrap());
    // The policy after task 2, relearned from the four-task save, is the one saved after task 2.
    assert_eq!(
        std::fs::read(out("two-of-four.safetensors")).unwrap(),
        std::fs::read(out("two.safetensors")).unwrap()
    );
    let track_run = |controller: &str| {
        lpt(&[
            "track",
            "--scenario",
            quick,
            "--section",
            "S1",
            "--speed",
            "10",
            "--controller",
            controller,
            "--json",
        ])
    };
    let track = |controller: &str| {
        let r = track_run(controller);
        assert!(r.status.success(), "{controller}: {}", String::from_utf8_lossy(&r.stderr));
        serde_json::from_slice::<serde_json::Value>(&r.stdout).unwrap()
    };
    let (a, b) = (
        track(&format!("onnx:{}", out("four.onnx"))),
        track(&format!("safetensors:{}", out("four.safetensors"))),
    );
    assert_eq!(a["completed"], b["completed"]);
    assert!((a["max_abs_ey"].as_f64().unwrap() - b["max_abs_ey"].as_f64().unwrap()).abs() < 1e-6, "{a} {b}");
    // Refusals: an unknown extension, a task beyond the save, a missing model.
    let r = lpt(&["export", s2.to_str().unwrap(), "--out", &out("p.bin")]);
    assert_eq!(r.status.code(), Some(1));
    let r =
        lpt(&["export", s2.to_str().unwrap(), "--method", "agem", "--task", "3", "--out", &out("p.onnx")]);
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("has learned tasks 1..=2"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let r = track_run(&format!("onnx:{}", out("none.onnx")));
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("none.onnx: cannot read"));
    baseline_in_experiment_and_reproduce(quick, &out("four.onnx"), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--baseline onnx:FILE`: the exported A-GEM policy driven beside PP and MPC in `lpt experiment`
/// gives the A-GEM method's own closed-loop record after the last task (the same policy on the
/// same episode), on the main test and the further ones; `lpt reproduce` reuses a seed folder
/// only for the same file bytes.
fn baseline_in_experiment_and_reproduce(quick: &str, four_onnx: &str, dir: &std::path::Path) {
    let exp = dir.join("exp");
    let spec = format!("onnx:{four_onnx}");
    let args = ["experiment", "--scenario", quick, "--methods", "agem", "--baseline", &spec, "--quiet"];
    let r = lpt(&[&args[..], &["--out", exp.to_str().unwrap()]].concat());
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stderr.lines().any(|l| l.starts_with("onnx:four.onnx")), "{stderr}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("results.json")).unwrap()).unwrap();
    let b = &doc["baselines"];
    assert!(b["pp"].is_object() && b["mpc"].is_object(), "{b}");
    let mine = &b["onnx:four.onnx"];
    let agem = doc["methods"]["agem"]["closed_loop"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(mine["completed"], agem["completed"], "{mine} {agem}");
    let (x, y) = (mine["max_abs_ey"].as_f64().unwrap(), agem["max_abs_ey"].as_f64().unwrap());
    assert!((x - y).abs() < 1e-6, "file {x} vs method {y}");
    let file = &doc["baseline_files"]["onnx:four.onnx"];
    assert_eq!(file["bytes"].as_u64().unwrap(), std::fs::metadata(four_onnx).unwrap().len());
    let tasks = doc["tasks"].as_u64().unwrap();
    let trace = std::fs::read_to_string(exp.join(format!("trace_task_{tasks}.csv"))).unwrap();
    assert!(trace.lines().any(|l| l.starts_with("onnx:four.onnx,")));
    // reproduce: a seed folder made with this file is reused; with other bytes, recomputed.
    let rep = dir.join("rep");
    let reproduce = |spec: &str| {
        let r = lpt(&[
            "reproduce",
            "--scenario",
            quick,
            "--seed-list",
            "7",
            "--methods",
            "agem",
            "--baseline",
            spec,
            "--quiet",
            "--out",
            rep.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    reproduce(&spec);
    assert!(reproduce(&spec).contains("seed 7: reused"));
    let other = dir.join("other").join("four.onnx");
    std::fs::create_dir_all(other.parent().unwrap()).unwrap();
    let w = world();
    let p = Policy::from_config(&w.scenario.learner, &mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
    std::fs::write(&other, onnx::policy_model(&p, &onnx::contract(w.scenario.tasks.lookahead))).unwrap();
    let again = reproduce(&format!("onnx:{}", other.display()));
    assert!(again.contains("baseline `onnx:four.onnx` was another file"), "{again}");
    let summary = std::fs::read_to_string(rep.join("summary.md")).unwrap();
    assert!(summary.contains("| onnx:four.onnx |"), "{summary}");
    // A file that is not a model is refused before anything is learned.
    let r = lpt(
        &[&args[..5], &["--baseline", "onnx:/nonexistent.onnx", "--out", exp.to_str().unwrap()]].concat()
    );
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--baseline `onnx:/nonexistent.onnx`"));
}
