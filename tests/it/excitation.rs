//! Excitation of the experience: the strict protocol is unchanged bit for bit, the
//! disturbances are seeded, labels are the executed commands, and kicks and noise show up in
//! the logged runs as configured.

use lpt_collect::task_files::{read_stream, write_stream};
use lpt_collect::tasks::{collect, episode_samples, plan, run_episode_spec};
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::control::{Controller, Observation, SteerDecision};
use lpt_sim::excitation::ExcitationConfig;
use lpt_study::experiment::{results_json, run_method};

/// The quick scenario with the given excitation.
fn quick_with(excitation: ExcitationConfig) -> World {
    let mut s = Scenario::quick();
    s.tasks.excitation = excitation;
    World::new(s).unwrap()
}

fn excited() -> ExcitationConfig {
    ExcitationConfig {
        initial_heading: 0.05,
        kick_interval: 3.0,
        kick_lateral: 0.5,
        kick_heading: 0.05,
        noise_std: 0.02,
        noise_bandwidth: 1.0,
    }
}

/// Every key of `golden` is in `new` with the same value (new keys may be added).
fn assert_contains(golden: &serde_json::Value, new: &serde_json::Value, path: &str) {
    use serde_json::Value;
    match (golden, new) {
        (Value::Object(g), Value::Object(n)) => {
            for (k, v) in g {
                let sub = format!("{path}.{k}");
                let Some(nv) = n.get(k) else { panic!("{sub}: missing") };
                assert_contains(v, nv, &sub);
            }
        }
        (Value::Array(g), Value::Array(n)) => {
            assert_eq!(g.len(), n.len(), "{path}: length");
            for (i, (a, b)) in g.iter().zip(n).enumerate() {
                assert_contains(a, b, &format!("{path}[{i}]"));
            }
        }
        _ => assert_eq!(golden, new, "{path}"),
    }
}

/// `tests/golden/quick_strict_results.json` is `lpt experiment --scenario quick` written by the
/// build before excitation existed (commit 159340f). With excitation off, clarabel solving
/// every MPC step, f64 passes and the evaluated memory's old rules (as then), every number is
/// the same.
#[test]
fn excitation_off_reproduces_the_earlier_results_bit_for_bit() {
    // On the linear-in-load tyres of the time.
    let mut s = Scenario::quick_linear();
    // The golden file predates the MPC's closed-form shortcut (clarabel at every step) and
    // learner.precision (every pass in f64).
    s.mpc.closed_form_shortcut = false;
    s.learner.precision = lpt_learn::real::Precision::F64;
    // And the evaluated memory's earlier rules.
    s.learner.memory_full = lpt_learn::memory::MemoryFull::HighestEval;
    s.learner.memory_offer = lpt_learn::memory::OfferOrder::Stream;
    s.learner.memory_eval = lpt_learn::memory::Eval::SteeringEffort;
    let w = World::new(s).unwrap();
    let stream = collect(&w, true);
    let results: Vec<_> = [Method::Naive, Method::Agem, Method::AgemMe]
        .iter()
        .map(|m| run_method(&w, &stream.tasks, *m, w.scenario.seed, &|_| {}).0)
        .collect();
    let baselines: Vec<_> =
        ["pp", "mpc"].iter().map(|n| (n.to_string(), w.evaluate_baseline(n).unwrap())).collect();
    let doc = results_json("quick", w.scenario.seed, &results, &baselines);
    // Through text, as the file was written (floats round-trip exactly).
    let new: serde_json::Value = serde_json::from_str(&serde_json::to_string(&doc).unwrap()).unwrap();
    let golden: serde_json::Value =
        serde_json::from_str(include_str!("../golden/quick_strict_results.json")).unwrap();
    assert_contains(&golden, &new, "results");
}

#[test]
fn excitation_is_deterministic_by_seed() {
    let w = quick_with(excited());
    let a = collect(&w, true);
    assert_eq!(a, collect(&w, false), "parallel and serial collection agree");
    assert_eq!(a, collect(&w, true), "repeats exactly");
    let mut other = w.scenario.clone();
    other.seed += 1;
    let b = collect(&World::new(other).unwrap(), true);
    assert_ne!(a.runs[0].excitation, b.runs[0].excitation, "another seed, other kicks");
}

/// A controller that records what the MPC inside it commanded.
struct Recording {
    inner: Box<dyn Controller>,
    commands: Vec<f64>,
}

impl Controller for Recording {
    fn name(&self) -> &str {
        "recording"
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.commands.clear();
    }
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let d = self.inner.steer(obs);
        self.commands.push(d.delta_cmd);
        d
    }
}

#[test]
fn noise_labels_are_the_executed_commands() {
    let w = quick_with(ExcitationConfig { noise_std: 0.02, noise_bandwidth: 1.0, ..Default::default() });
    let run = &plan(&w)[0];
    let mut ctrl = Recording { inner: w.baseline("mpc").unwrap(), commands: Vec::new() };
    let ep = w.drive(run_episode_spec(run), &mut ctrl).unwrap();
    let trace = ep.trace();
    assert_eq!(trace.len(), ctrl.commands.len());
    for (row, mpc) in trace.iter().zip(&ctrl.commands) {
        assert_eq!(row.delta_cmd, mpc + row.noise, "executed = MPC + noise");
    }
    let driven = episode_samples(&w, &ep).unwrap();
    assert!(driven.samples.len() > 100);
    for (sample, row) in driven.samples.iter().zip(trace) {
        assert_eq!(sample.action, row.delta_cmd, "the label is the executed command");
    }
    // The noise is there with about the configured size.
    let rms = driven.excitation.noise_rms;
    assert!(rms > 0.01 && rms < 0.04, "noise rms {rms}");
}

#[test]
fn kicks_and_noise_appear_in_the_logged_runs_as_configured() {
    let cfg = excited();
    let w = quick_with(cfg.clone());
    let stream = collect(&w, true);
    let mut kicks = 0;
    let mut seconds = 0.0;
    for rec in &stream.runs {
        let spec = &rec.spec;
        assert!(spec.initial_heading.abs() <= cfg.initial_heading);
        assert!(spec.disturbance.is_some());
        for k in &rec.excitation.kicks {
            assert!(k.lateral.abs() <= cfg.kick_lateral && k.heading.abs() <= cfg.kick_heading);
        }
        kicks += rec.excitation.kicks.len();
        // Re-drive the run: its trace marks exactly the logged kicks, and the time it took.
        let mut mpc = w.baseline("mpc").unwrap();
        let ep = w.drive(run_episode_spec(spec), mpc.as_mut()).unwrap();
        let marked = ep.trace().iter().filter(|r| r.kicked).count();
        assert_eq!(marked, rec.excitation.kicks.len());
        seconds += ep.time();
        if rec.kept {
            assert!(
                rec.excitation.noise_rms > 0.005,
                "run {}: noise rms {}",
                spec.id,
                rec.excitation.noise_rms
            );
        }
    }
    // Gaps are uniform in [0.5, 1.5] x 3 s: about one kick per 3 s driven.
    let expected = seconds / cfg.kick_interval;
    assert!(
        (kicks as f64) > 0.6 * expected && (kicks as f64) < 1.4 * expected,
        "{kicks} kicks in {seconds} s"
    );
    // tasks.json keeps the excitation of every run.
    let dir = std::env::temp_dir().join(format!("lpt-excitation-{}", std::process::id()));
    write_stream(&dir, &stream).unwrap();
    assert_eq!(read_stream(&dir).unwrap(), stream);
    let text = std::fs::read_to_string(dir.join("tasks.json")).unwrap();
    assert!(text.contains("\"kicks\"") && text.contains("\"disturbance\"") && text.contains("\"noise_rms\""));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Validation drives run after every task when the scenario lists them, and are absent from
/// `results.json` when it does not; they never change the other numbers.
#[test]
fn validation_drives_are_recorded_per_task_without_changing_the_results() {
    let plain = quick_with(ExcitationConfig::default());
    let mut s = plain.scenario.clone();
    s.evaluation.validation = vec![lpt_sim::config::ValidationDrive {
        section: "S2".into(),
        speed: 7.25,
        profile: "sine:1:50".into(),
    }];
    let validated = World::new(s).unwrap();
    let stream = collect(&plain, true);
    let (a, _, _) = run_method(&plain, &stream.tasks, Method::Agem, 7, &|_| {});
    let (b, _, _) = run_method(&validated, &stream.tasks, Method::Agem, 7, &|_| {});
    assert_eq!(b.validation.len(), stream.tasks.len());
    assert!(b.validation.iter().all(|drives| drives.len() == 1 && drives[0].steps > 100));
    assert!(a.to_json().get("validation").is_none());
    assert!(b.to_json()["validation"][0][0]["completed"].is_boolean());
    assert_eq!((a.b, a.closed_loop), (b.b, b.closed_loop), "validation leaves the results alone");
}
