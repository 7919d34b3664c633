//! `sgd-clip`, defined in this crate, registered, and run in the experiment protocol beside
//! A-GEM on the quick scenario; its setting and its state are checked like a built-in's.

use lpt_collect::tasks::collect;
use lpt_example_sgd_clip::register_sgd_clip;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_study::experiment::{results_json, run_method};

/// The quick scenario learning A-GEM and `sgd-clip`, with `clip` set to `clip`.
fn scenario_text(clip: &str) -> String {
    let quick = lpt_scenario::QUICK_TOML;
    let methods = "methods = [\"naive\", \"agem\", \"agem-me\"]";
    assert!(quick.contains(methods));
    let text = quick.replace(methods, "methods = [\"agem\", \"sgd-clip\"]");
    format!("{text}\n[learner.method_settings.sgd-clip]\nclip = {clip}\n")
}

#[test]
fn a_method_from_outside_runs_beside_agem() {
    let sgd_clip = register_sgd_clip();
    let scenario = Scenario::from_toml_str(&scenario_text("0.5"), "quick+sgd-clip.toml").unwrap();
    assert_eq!(scenario.learner.methods, ["agem", "sgd-clip"]);
    let world = World::new(scenario).unwrap();
    let stream = collect(&world, true);
    let methods: Vec<Method> =
        world.scenario.learner.methods.iter().map(|m| Method::parse(m).unwrap()).collect();
    assert_eq!(methods, [Method::Agem, sgd_clip]);
    let seed = world.scenario.seed;
    let runs: Vec<_> = methods.iter().map(|&m| run_method(&world, &stream.tasks, m, seed, &|_| {})).collect();
    let tasks = stream.tasks.len();
    for (result, learner, _) in &runs {
        assert_eq!(learner.learned, tasks, "{}", result.method.name());
        assert_eq!(result.closed_loop.len(), tasks, "a closed-loop test after every task");
        assert!(result.b.average_mse(tasks - 1).is_finite());
    }
    // The clip binds (0.5 in scaled units): steps were clipped, and the state counted them.
    let (clipped, learner, _) = &runs[1];
    assert!(clipped.stats.projections > 0, "no step was clipped");
    let results: Vec<_> = runs.iter().map(|(r, _, _)| r.clone()).collect();
    let json = results_json(&world.scenario.name, seed, &results, &[]);
    assert!(json["methods"]["sgd-clip"]["B"].is_array(), "results.json names it by its name");
    assert_eq!(json["methods"]["sgd-clip"]["label"], "SGD-clip");

    // Saved and restored with the learner, checked against a fresh one.
    let bytes = rmp_serde::to_vec_named(learner).unwrap();
    let restored: Learner = rmp_serde::from_slice(&bytes).unwrap();
    let fresh = Learner::new(sgd_clip, &world.scenario.learner, seed);
    restored.check_restored(&fresh, &stream.tasks, "learner").unwrap();
    let json = serde_json::to_value(learner).unwrap();
    assert_eq!(json["method"], serde_json::json!({ "Custom": "sgd-clip" }));
    assert_eq!(json["state"]["tasks"], tasks as u64);
    assert_eq!(json["state"]["clipped"], clipped.stats.projections);
    // A state this method could not have left is refused, naming the field.
    let mut tampered = json.clone();
    tampered["state"]["tasks"] = serde_json::json!(tasks + 1);
    let tampered: Learner = serde_json::from_value(tampered).unwrap();
    let (field, why) = tampered.check_restored(&fresh, &stream.tasks, "learner").unwrap_err();
    assert_eq!(field, "learner.state");
    assert!(why.contains(&format!("must be {tasks}")), "{why}");
}

#[test]
fn its_setting_is_checked_where_it_is_written() {
    register_sgd_clip();
    let err = Scenario::from_toml_str(&scenario_text("-1.0"), "quick+sgd-clip.toml").unwrap_err().to_string();
    assert!(err.contains("field `learner.method_settings.sgd-clip.clip`"), "{err}");
    assert!(err.contains("out of range"), "{err}");
    let text = scenario_text("0.5").replace("clip = 0.5", "clip = 0.5\nnorm = 2");
    let err = Scenario::from_toml_str(&text, "quick+sgd-clip.toml").unwrap_err().to_string();
    assert!(err.contains("sgd-clip.norm") && err.contains("unknown setting"), "{err}");
    // A built-in method takes no settings table.
    let text =
        scenario_text("0.5").replace("[learner.method_settings.sgd-clip]", "[learner.method_settings.agem]");
    let err = Scenario::from_toml_str(&text, "quick+sgd-clip.toml").unwrap_err().to_string();
    assert!(err.contains("method `agem` takes no settings"), "{err}");
}

/// The README's "Adding a method" shows this crate's code, as it is compiled here.
#[test]
fn the_readme_shows_this_code() {
    let readme = include_str!("../../../README.md");
    let code = include_str!("../src/lib.rs");
    assert!(readme.contains(code), "README.md's example is not examples/sgd-clip/src/lib.rs verbatim");
}
