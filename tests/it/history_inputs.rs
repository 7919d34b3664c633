//! History inputs (`learner.inputs`): the collected samples carry the history the driving policy
//! sees; a wider network learns from them; the policy goes out as ONNX and safetensors and
//! drives the same from there; task files and saves keep the history bit for bit.

use lpt_collect::history::{Inputs, is_no_history};
use lpt_interchange::file_policy::{OnnxController, safetensors_controller};
use lpt_interchange::{Origin, onnx, safetensors};
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_scenario::{QUICK_TOML, Scenario};
use lpt_study::experiment::{policy_controller, run_method};
use lpt_workbench::{Command, Workbench};

fn world(inputs: &str) -> World {
    let text = QUICK_TOML.replacen("[learner]\n", &format!("[learner]\ninputs = \"{inputs}\"\n"), 1);
    World::new(Scenario::from_toml_str(&text, "quick.toml").unwrap()).unwrap()
}

fn tmpdir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-history-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn residual_inputs_are_collected_learned_exported_and_driven_alike() {
    let w = world("residual");
    let stream = lpt_collect::tasks::collect(&w, true);
    let paper = lpt_collect::tasks::collect(&world("paper"), true);
    // The same drives and states; only the history differs, and it starts at zero.
    assert_eq!(stream.tasks.len(), paper.tasks.len());
    for (t, p) in stream.tasks.iter().zip(&paper.tasks) {
        let states =
            |d: &lpt_learn::dataset::Dataset| d.iter().map(|s| (s.state, s.action)).collect::<Vec<_>>();
        assert_eq!(states(&t.train), states(&p.train));
        assert!(p.train.iter().all(|s| is_no_history(&s.history)));
        assert_eq!(t.train.samples[0].history, [0.0; 3], "a run starts without history");
        let moving = t.train.iter().filter(|s| s.history.iter().all(|h| *h != 0.0)).count();
        assert!(moving > t.train.len() / 2, "{moving} of {}", t.train.len());
    }

    let (_, learner, _) = run_method(&w, &stream.tasks, Method::Agem, w.scenario.seed, &|_| {});
    let policy = learner.policy;
    assert_eq!(policy.mlp.input_dim(), 8);
    assert_eq!(policy.scaling.inputs, Inputs::Residual);

    // The in-process drive on S1.
    let mut ctrl = policy_controller(&w, &Learner::new(Method::Agem, &w.scenario.learner, 1));
    ctrl.policy = policy.clone();
    let ep = w.drive(w.evaluation_spec(), &mut ctrl).unwrap();
    let in_process = ep.metrics();

    // ONNX: an [1, 8] input with the history's scales in the graph; driven, the same episode.
    let meta = lpt_workbench::export::metadata(&w.scenario, &Origin { method: "agem".into(), tasks: 4 });
    assert!(meta.iter().any(|(k, v)| k == "lpt.inputs" && v == "residual"), "{meta:?}");
    let bytes = onnx::policy_model(&policy, &meta);
    let (lookahead, max_steer) = (w.scenario.tasks.lookahead, w.scenario.vehicle.steering.max_angle);
    let mut model =
        OnnxController::from_bytes_with(&bytes, "p.onnx", lookahead, max_steer, w.history_spec()).unwrap();
    let h = [0.02, -0.01, 0.3];
    let s = [2.0, 0.1, 10.0, 0.05, 0.1];
    assert!((model.raw_with(&s, &h).unwrap() - policy.predict_with(&s, &h)).abs() < 1e-6);
    assert_ne!(policy.predict_with(&s, &h), policy.predict(&s), "the history is an input");
    let again = w.drive(w.evaluation_spec(), &mut model).unwrap().metrics();
    // The graph computes in its own summation order; over a drive of several hundred steps
    // (this one leaves the road, which amplifies rounding) the deviation agrees to 0.1 mm.
    assert_eq!((again.completed, again.steps), (in_process.completed, in_process.steps));
    assert!((again.max_abs_ey - in_process.max_abs_ey).abs() < 1e-4, "{again:?} vs {in_process:?}");
    // A paper-input contract refuses the wider model, naming the width.
    let err = OnnxController::from_bytes(&bytes, "p.onnx", lookahead, max_steer).unwrap_err();
    assert!(err.contains("[1, 5]"), "{err}");

    // safetensors: the weights, the scales and the inputs bit for bit; driven, the same drive.
    let dir = tmpdir("files");
    let file = dir.join("p.safetensors");
    std::fs::write(&file, safetensors::write(&policy, &meta)).unwrap();
    let read = safetensors::read(&std::fs::read(&file).unwrap(), "p.safetensors").unwrap();
    assert_eq!(read.policy.mlp.with_precision(policy.mlp.precision()), policy.mlp);
    assert_eq!(read.policy.scaling, policy.scaling);
    let mut from_file = safetensors_controller(
        file.to_str().unwrap(),
        lookahead,
        max_steer,
        w.scenario.learner.precision,
        w.history_spec(),
    )
    .unwrap();
    assert_eq!(w.drive(w.evaluation_spec(), &mut from_file).unwrap().metrics(), in_process);

    // Task files: the three history columns, read back bit for bit.
    lpt_collect::task_files::write_stream(&dir.join("tasks"), &stream).unwrap();
    let csv = std::fs::read_to_string(dir.join("tasks/task_000_train.csv")).unwrap();
    assert!(csv.starts_with("x_ref,y_ref,vx,vy,r,delta,h_steer,h_r,h_ay\n"), "{}", &csv[..60]);
    assert_eq!(lpt_collect::task_files::read_stream(&dir.join("tasks")).unwrap().tasks, stream.tasks);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A workbench on history inputs saves and loads its samples, memory and policies bit for bit.
#[test]
fn a_save_keeps_the_history() {
    let dir = tmpdir("save");
    let file = dir.join("h.lptsave");
    let mut wb = Workbench::new(world("measured")).unwrap();
    for line in ["collect 2", "learn 2", &format!("save {}", file.display())] {
        wb.execute(Command::parse(line).unwrap().unwrap()).unwrap();
    }
    assert!(wb.tasks().iter().any(|t| t.train.iter().any(|s| !is_no_history(&s.history))));
    let mut back = Workbench::new(world("measured")).unwrap();
    back.execute(Command::parse(&format!("load {}", file.display())).unwrap().unwrap()).unwrap();
    assert_eq!(back.tasks(), wb.tasks());
    assert!(back.snapshot_bytes() == wb.snapshot_bytes());
    // A save carries its scenario: loaded where the paper's inputs were, the history comes along.
    let mut paper = Workbench::new(world("paper")).unwrap();
    paper.execute(Command::parse(&format!("load {}", file.display())).unwrap().unwrap()).unwrap();
    assert_eq!(paper.world().scenario.learner.inputs, Inputs::Measured);
    assert_eq!(paper.tasks(), wb.tasks());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `residual-only`: the network is 5 + 2 wide, sees the residuals but not the previous
/// command, and its ONNX model takes the same two values.
#[test]
fn residual_only_sees_the_residuals_and_not_the_command() {
    let w = world("residual-only");
    let policy = Learner::new(Method::Agem, &w.scenario.learner, 1).policy;
    assert_eq!(policy.mlp.input_dim(), 7);
    let s = [2.0, 0.1, 10.0, 0.05, 0.1];
    let h = [0.02, -0.01, 0.3];
    assert_eq!(policy.predict_with(&s, &h), policy.predict_with(&s, &[0.5, -0.01, 0.3]), "no command");
    assert_ne!(policy.predict_with(&s, &h), policy.predict_with(&s, &[0.02, -0.01, 0.0]));
    let meta = lpt_workbench::export::metadata(&w.scenario, &Origin { method: "agem".into(), tasks: 0 });
    let bytes = onnx::policy_model(&policy, &meta);
    let (lookahead, max_steer) = (w.scenario.tasks.lookahead, w.scenario.vehicle.steering.max_angle);
    let model =
        OnnxController::from_bytes_with(&bytes, "p.onnx", lookahead, max_steer, w.history_spec()).unwrap();
    assert!((model.raw_with(&s, &h).unwrap() - policy.predict_with(&s, &h)).abs() < 1e-6);
    let contract = onnx::contract_with(lookahead, Inputs::ResidualOnly, 5);
    let input = &contract.iter().find(|(k, _)| k == "lpt.input").unwrap().1;
    assert!(input.contains("[batch, 7]") && !input.contains("previous command"), "{input}");
}
