//! Faults in the loop, each injected through the public API: a training loss that
//! becomes NaN or explodes (poisoned task data), a policy whose weights are NaN, a plant state
//! that becomes NaN (a kick of NaN metres), an MPC QP that cannot be solved (an infeasible
//! previous command fed to the MPC); and the refusal to load a save of such a workbench.
//! States no command produces are injected with `Workbench::inject_fault`.

use lpt::cli::ScenarioChoice;
use lpt::cli::track::{TrackArgs, track_json};
use lpt::tui::{AppLike, UiState, ViewModel, render};
use lpt_collect::tasks::{TaskStream, collect, drive_run, plan};
use lpt_learn::learner::{DivergenceCause, Learner};
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::control::mpc::Mpc;
use lpt_sim::control::{Controller, Observation, SolveStatus, SteerDecision};
use lpt_sim::episode::{EpisodeMetrics, EpisodeSpec};
use lpt_sim::excitation::Disturbance;
use lpt_study::coverage::CoverageIndex;
use lpt_study::experiment::{closed_loop_record, policy_controller, results_json, run_method};
use lpt_workbench::{Command, Event, Metric, Workbench, WorkbenchError};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::path::PathBuf;
use std::sync::OnceLock;

fn world() -> World {
    World::new(Scenario::quick()).unwrap()
}

/// The quick scenario's stream, collected once for all tests.
fn stream() -> &'static TaskStream {
    static S: OnceLock<TaskStream> = OnceLock::new();
    S.get_or_init(|| collect(&world(), true))
}

/// A quick workbench holding the collected stream, changed by `fault` through its snapshot.
fn workbench_with(fault: impl FnOnce(&mut [Learner], &mut TaskStream)) -> Workbench {
    let mut s = Workbench::new(world()).unwrap().snapshot();
    s.stream = stream().clone();
    let mut wb = Workbench::from_snapshot(s).unwrap();
    wb.inject_fault(fault);
    wb
}

fn exec(wb: &mut Workbench, line: &str) -> Result<(), WorkbenchError> {
    wb.execute(Command::parse(line).unwrap().unwrap())
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Every tracking metric of an episode is finite.
fn finite_metrics(m: &EpisodeMetrics) -> bool {
    [m.mean_abs_ey, m.max_abs_ey, m.rms_ey, m.max_abs_epsi, m.mean_abs_steer_rate, m.distance, m.duration]
        .iter()
        .all(|v| v.is_finite())
}

/// A kick of NaN metres every ~0.2 s: the plant state becomes NaN at the first one.
fn nan_kick() -> Disturbance {
    Disturbance {
        kick_interval: 0.2,
        kick_lateral: f64::NAN,
        kick_heading: 0.0,
        noise_std: 0.0,
        noise_bandwidth: 1.0,
        seed: 5,
    }
}

/// A NaN action in task 1's training data makes the loss NaN: `lpt experiment`'s protocol
/// records the divergence (in the result and in results.json), keeps the last good weights
/// and goes on: every task is learned and evaluated, task 0 exactly as without the fault.
#[test]
fn the_experiment_goes_on_past_a_diverging_task() {
    let w = world();
    let mut tasks = stream().tasks.clone();
    tasks[1].train.samples[5].action = f64::NAN;
    let n = tasks.len();
    let (clean, _, _) = run_method(&w, &stream().tasks, Method::Naive, 7, &|_| {});
    for method in [Method::Naive, Method::AgemMe] {
        let (r, learner, _) = run_method(&w, &tasks, method, 7, &|_| {});
        assert_eq!(r.stats.diverged.len(), 1, "{method:?}");
        let d = &r.stats.diverged[0];
        assert_eq!((d.task, d.cause), (1, DivergenceCause::NonFiniteLoss), "{method:?}");
        assert_eq!((r.b.len(), r.closed_loop.len(), learner.learned), (n, n, n), "{method:?}");
        assert!(r.b.rows().iter().flatten().all(|v| v.is_finite()), "{method:?}: the test sets are clean");
        assert!(learner.policy.mlp.params().iter().all(|p| p.is_finite()), "{method:?}");
        if method == Method::Naive {
            assert_eq!(r.b.rows()[0], clean.b.rows()[0], "task 0 is learned before the fault");
            assert_eq!(r.closed_loop[0], clean.closed_loop[0]);
            assert_ne!(r.b.rows()[1], clean.b.rows()[1], "task 1 stopped early");
            assert!(clean.stats.diverged.is_empty());
        }
        let doc = results_json("quick", 7, std::slice::from_ref(&r), &[]);
        let j = &doc["methods"][method.name()]["diverged"][0];
        assert_eq!((j["task"].as_u64(), j["cause"].as_str()), (Some(1), Some("non-finite loss")), "{doc}");
    }
    let doc = results_json("quick", 7, std::slice::from_ref(&clean), &[]);
    assert!(doc["methods"]["naive"].get("diverged").is_none(), "no key without a divergence");
}

/// An exploding (finite, huge) loss through `lpt experiment`: a collection on disk whose
/// task 1 holds a steering label of 1e10 rad (finite in the default f32 passes too; 1e100
/// would overflow f32 and be a non-finite loss); the run completes, says so on stderr and in
/// results.json.
#[test]
fn lpt_experiment_reports_an_exploding_loss_and_completes() {
    let mut poisoned = stream().clone();
    poisoned.tasks[1].train.samples[5].action = 1e10;
    let dir = tmp("exploding-tasks");
    lpt_collect::task_files::write_stream(&dir, &poisoned).unwrap();
    let out = tmp("exploding-out");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["experiment", "--scenario", "quick", "--methods", "naive,agem", "--quiet", "--tasks"])
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    for m in ["naive", "agem"] {
        let line = format!("{m}: learning diverged on task 2 step ");
        assert!(err.contains(&line) && err.contains("loss above 1e6"), "{err}");
    }
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let d = &doc["methods"]["agem"]["diverged"];
    assert_eq!((d[0]["task"].as_u64(), d.as_array().map(Vec::len)), (Some(1), Some(1)), "{d}");
    assert!(d[0]["loss"].as_f64().unwrap() > 1e6, "{d}");
    let b = &doc["methods"]["agem"]["B"];
    assert_eq!(b.as_array().map(Vec::len), Some(poisoned.tasks.len()), "{b}");
}

/// A workbench (and a script) goes on past a diverged task by default, reporting the event;
/// `assert diverged == 0` is how a script stops on it, in the workbench and in `lpt run`.
#[test]
fn a_script_goes_on_past_divergence_or_stops_on_an_assertion() {
    // A finite sample (a save holds only finite ones) whose square overflows: the loss is inf.
    let poison = |_: &mut [Learner], s: &mut TaskStream| s.tasks[1].train.samples[5].action = 1e200;
    let mut wb = workbench_with(poison);
    let save = tmp("diverging.lpt-save");
    exec(&mut wb, &format!("save {}", save.display())).unwrap();
    exec(&mut wb, "learn all").unwrap();
    let diverged: Vec<(String, usize)> = wb
        .events()
        .iter()
        .filter_map(|e| match e {
            Event::LearningDiverged { method, task, .. } => Some((method.clone(), *task)),
            _ => None,
        })
        .collect();
    let methods: Vec<String> = wb.methods().iter().map(|m| m.name().to_string()).collect();
    assert_eq!(diverged, methods.iter().map(|m| (m.clone(), 1)).collect::<Vec<_>>());
    let learned = wb.events().iter().filter(|e| matches!(e, Event::Learned { .. })).count();
    assert_eq!((learned, wb.learned()), (stream().tasks.len(), stream().tasks.len()));
    for m in &methods {
        assert_eq!(wb.metric(Some(m), Metric::Diverged), Ok(1.0), "{m}");
    }
    exec(&mut wb, "assert diverged == 1").unwrap();
    // A workbench whose learners diverged saves and loads back as it was (the diverged task is
    // in no memory and no Fisher: the content checks of a save know it).
    let after = tmp("diverged-after.lpt-save");
    exec(&mut wb, &format!("save {}", after.display())).unwrap();
    let back = Workbench::load_file(&after).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.snapshot_bytes(), wb.snapshot_bytes());
    match exec(&mut wb, "assert naive.diverged == 0") {
        Err(WorkbenchError::AssertFailed(msg)) => assert!(msg.contains("naive.diverged = 1.0"), "{msg}"),
        other => panic!("{other:?}"),
    }
    let line = wb.events().iter().find(|e| matches!(e, Event::LearningDiverged { .. })).unwrap();
    assert!(line.to_string().contains("diverged at step"), "{line}");

    // The same through `lpt run`: load the poisoned save, learn; the script decides.
    let lpt_run = |script: &str| {
        let path = tmp(&format!("script-{}.lpt", script.len()));
        std::fs::write(&path, script).unwrap();
        std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
            .args(["run", "--scenario", "quick"])
            .arg(&path)
            .output()
            .unwrap()
    };
    let load = format!("load {}\nlearn all\n", save.display());
    let goes_on = lpt_run(&format!("{load}assert learned == 4\n"));
    let out = String::from_utf8_lossy(&goes_on.stdout);
    assert!(goes_on.status.success(), "{out}\n{}", String::from_utf8_lossy(&goes_on.stderr));
    assert!(out.contains("learn task 2 naive: diverged at step"), "{out}");
    assert!(out.contains("learn task 4/4"), "{out}");
    let stops = lpt_run(&format!("{load}assert agem.diverged == 0\nevaluate\n"));
    let err = String::from_utf8_lossy(&stops.stderr);
    assert_eq!(stops.status.code(), Some(1), "{err}");
    assert!(err.contains(":3: assertion failed: agem.diverged == 0: agem.diverged = 1.0"), "{err}");
    assert!(!String::from_utf8_lossy(&stops.stdout).contains("evaluate learned"));
}

/// The quick workbench with NaN weights in the naive policy and a NaN action in task 2's test
/// data, after `evaluate`, `learn 1`, and an episode of the naive policy driven to its end.
fn nan_workbench() -> Workbench {
    let mut wb = workbench_with(|learners, stream| {
        learners[0].policy.mlp.params_mut()[3] = f64::NAN;
        stream.tasks[2].test.samples[0].action = f64::NAN;
    });
    assert_eq!(wb.learners()[0].method, Method::Naive);
    for line in ["evaluate", "learn 1", "episode S1 10 naive", "run"] {
        exec(&mut wb, line).unwrap_or_else(|e| panic!("{line}: {e}"));
    }
    wb
}

/// A policy with a NaN weight outputs NaN: its closed-loop tests and episodes fail with that
/// reason (no 0.0 steering, no panic, finite tracking metrics); learning from NaN weights
/// diverges at once and the run goes on.
#[test]
fn a_nan_policy_fails_its_closed_loop_tests() {
    let mut wb = nan_workbench();
    let reason = Some("non-finite steering command".to_string());
    let Some(Event::Evaluate { methods, .. }) =
        wb.events().iter().find(|e| matches!(e, Event::Evaluate { .. }))
    else {
        panic!("no evaluate event")
    };
    assert_eq!((methods[0].completed, &methods[0].failure), (false, &reason));
    let test = wb.last_test(0).unwrap();
    assert_eq!((test.completed, &test.failure, test.steps), (false, &reason, 0));
    assert!(finite_metrics(test));
    let ep = wb.episode().unwrap();
    assert_eq!(ep.metrics().failure, reason);
    assert!(ep.trace().is_empty(), "the first command already is NaN");
    exec(&mut wb, "assert not completed").unwrap();
    let d = &wb.learners()[0].stats.diverged;
    // Learning from NaN weights ends the task at once, saying so (the guard never trains on,
    // nor keeps, weights that are not finite).
    assert_eq!((d.len(), d[0].task, d[0].step, d[0].cause), (1, 0, 0, DivergenceCause::NonFiniteWeights));
    assert!(wb.learners()[1..].iter().all(|l| l.stats.diverged.is_empty()));
    assert!(wb.metric(Some("naive"), Metric::B).unwrap().is_nan());
    assert!(matches!(exec(&mut wb, "assert naive.B < 1"), Err(WorkbenchError::AssertFailed(_))));
}

/// A workbench whose metrics hold NaN (test MSE of a NaN test sample, a NaN policy's b row and
/// evaluation, a NaN divergence loss) saves, but holds NaN weights and a NaN sample, which no
/// run writes: the save is refused on load, naming the field, and nothing on disk changes.
#[test]
fn a_save_with_nan_weights_is_refused_on_load() {
    let mut wb = nan_workbench();
    let results = wb.results();
    assert!(results[0].b.rows()[0].iter().all(|v| v.is_nan()), "the NaN policy's row");
    assert!(results[1].b.rows()[0][2].is_nan() && results[1].b.rows()[0][0].is_finite());
    assert!(wb.learners()[0].stats.diverged[0].loss.is_nan());
    let path = tmp("nan-metrics.lpt-save");
    exec(&mut wb, &format!("save {}", path.display())).unwrap();
    let before = std::fs::read(&path).unwrap();
    let e = Workbench::load_file(&path).err().expect("refused");
    assert!(e.contains("stream.tasks[2].test.samples[0]"), "{e}");
    let mut fixed = lpt_workbench::save::read(&path).unwrap();
    fixed.stream.tasks[2].test.samples[0].action = 0.0;
    let e = Workbench::from_snapshot(fixed).err().expect("refused");
    assert!(e.contains("learners[0].policy.mlp.params[3]"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

/// The TUI draws a workbench with NaN metrics and a failed NaN-policy episode, and a view
/// whose trace and curves are NaN or infinite, without panicking.
#[test]
fn the_tui_draws_nan_metrics_and_traces() {
    let draw = |vm: &ViewModel| {
        for (w, h) in [(80, 24), (160, 48)] {
            let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
            t.draw(|f| {
                render(f, f.area(), vm, &UiState::default());
            })
            .unwrap();
            let text = lpt::tui::render::buffer_text(t.backend().buffer());
            assert!(text.contains("Tasks") && text.contains("Trace"), "{text}");
        }
    };
    let app = lpt::tui::app::WorkbenchApp::new(nan_workbench());
    draw(&app.view_model());
    let w = world();
    let mut ep = w.episode(w.evaluation_spec()).unwrap();
    let mut mpc = w.baseline("mpc").unwrap();
    ep.tick(mpc.as_mut(), 50);
    let mut rows = ep.trace().to_vec();
    for (i, r) in rows.iter_mut().enumerate().skip(10) {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][i % 3];
        (r.x, r.y, r.e_y, r.delta_cmd, r.delta, r.s) = (bad, bad, bad, bad, bad, bad);
    }
    let methods = vec![lpt::tui::MethodSeries {
        name: "naive".into(),
        b: vec![f64::NAN, f64::INFINITY, 0.0, -1.0],
        max_abs_ey: vec![f64::NAN, f64::INFINITY, 0.1, 0.0],
        completed: vec![false, false, true, true],
    }];
    let vm = ViewModel {
        road: Some(ep.road()),
        section_range: Some([f64::NAN, f64::INFINITY]),
        trace: &rows,
        methods,
        method: "naive".into(),
        sim_time: f64::NAN,
        ..ViewModel::default()
    };
    draw(&vm);
}

/// Feeds the MPC an infeasible previous command (10 rad, far beyond the steering limit plus
/// one rate step) for control steps `from..to`: no steering satisfies the QP's constraints.
struct InfeasibleMpc {
    mpc: Mpc,
    from: usize,
    to: usize,
    calls: usize,
}

impl Controller for InfeasibleMpc {
    fn name(&self) -> &str {
        "mpc"
    }
    fn reset(&mut self) {
        self.mpc.reset();
        self.calls = 0;
    }
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        self.calls += 1;
        if (self.from..self.to).contains(&(self.calls - 1)) {
            self.mpc.steer(&Observation { prev_delta_cmd: 10.0, ..*obs })
        } else {
            self.mpc.steer(obs)
        }
    }
}

/// A QP clarabel cannot solve falls back (finite, saturated steering) and is counted: in the
/// MPC, in the trace, in the episode metrics and in `lpt track --json`'s `solves.fallback`.
#[test]
fn an_unsolvable_mpc_qp_falls_back_and_is_counted() {
    let w = world();
    let s = &w.scenario;
    let args = TrackArgs {
        scenario: ScenarioChoice::default(),
        section: "S1".into(),
        speed: 10.0,
        controller: "mpc".into(),
        profile: "constant".into(),
        json: true,
        csv: None,
    };
    let spec = EpisodeSpec::constant("S1", 10.0);
    for (from, to) in [(0, 0), (40, 46)] {
        let mut ctrl = InfeasibleMpc { mpc: Mpc::new(&s.mpc, &s.vehicle), from, to, calls: 0 };
        let ep = w.drive(spec.clone(), &mut ctrl).unwrap();
        let m = ep.metrics();
        assert!(m.steps > to, "{m:?}");
        let fell_back: Vec<usize> = (0..ep.trace().len())
            .filter(|&k| ep.trace()[k].solve_status == Some(SolveStatus::Fallback))
            .collect();
        assert_eq!(fell_back, (from..to).collect::<Vec<_>>());
        assert_eq!((m.fallbacks, ep.solve_counts().2, ctrl.mpc.fallbacks), (to - from, to - from, to - from));
        assert!(ep.trace()[from..to].iter().all(|r| r.delta_cmd.abs() == s.mpc.max_steer));
        let json = track_json(&args, &ep);
        assert_eq!(json["solves"]["fallback"].as_u64(), Some((to - from) as u64), "{json}");
        assert_eq!(json["fallbacks"].as_u64(), Some((to - from) as u64), "{json}");
    }
}

/// A plant state that becomes NaN fails a collection run (dropped with the reason, no task)
/// and a closed-loop test (failed with the reason, finite metrics and coverage), no panic.
#[test]
fn a_non_finite_plant_state_fails_collection_and_the_test() {
    let w = world();
    let mut spec = plan(&w)[0].clone();
    spec.disturbance = Some(nan_kick());
    let result = drive_run(&w, &spec);
    assert_eq!(result.as_ref().err().map(String::as_str), Some("non-finite state"));
    let mut s = TaskStream::new();
    s.push_run(&w, spec, result);
    assert_eq!(
        (s.runs[0].kept, s.runs[0].reason.as_deref(), s.tasks.len()),
        (false, Some("non-finite state"), 0)
    );

    let tasks = &stream().tasks;
    let mut learner = Learner::new(Method::Naive, &w.scenario.learner, 7);
    learner.learn_task(tasks, 0);
    let mut ctrl = policy_controller(&w, &learner);
    let ep =
        w.drive(EpisodeSpec { disturbance: Some(nan_kick()), ..w.evaluation_spec() }, &mut ctrl).unwrap();
    let mut index = CoverageIndex::new(learner.policy.scaling);
    index.extend_to(tasks, 1);
    let rec = closed_loop_record(&learner, &ctrl, &index, &ep);
    assert_eq!((rec.metrics.completed, rec.metrics.failure.as_deref()), (false, Some("non-finite state")));
    assert!(rec.metrics.steps > 0 && finite_metrics(&rec.metrics), "{:?}", rec.metrics);
    assert!(rec.coverage.is_some_and(f64::is_finite) && rec.coverage_max.is_some_and(f64::is_finite));
}
