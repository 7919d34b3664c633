//! Tests of the task stream's phases in a scenario file: a phase's car as overrides of
//! `[vehicle]` or as a preset, its road friction, the worlds its runs are driven in, and the
//! located refusals.

use super::*;
use crate::world::World;
use lpt_collect::tasks::{StreamSource, plan};
use lpt_sim::control::mpc::MpcModel;
use lpt_sim::vehicle::TyreConfig;

/// quick.toml with `phases` appended to its `[tasks]` (before `[learner]`).
fn with_phases(phases: &str) -> Result<Scenario, ScenarioError> {
    let at = QUICK_TOML.find("[learner]").unwrap();
    let text = format!("{}{phases}\n{}", &QUICK_TOML[..at], &QUICK_TOML[at..]);
    Scenario::from_toml_str(&text, "phases.toml")
}

const TWO_PHASES: &str = r#"
[[tasks.phases]]
name = "dry"

[[tasks.phases]]
name = "loaded-wet"
friction = 0.8
section_friction = { S2 = 0.75 }
vehicle = { mass = 2600.0, cg_height = 0.5, tyre_front = { pdy1 = 0.95 } }
"#;

#[test]
fn a_phase_car_overrides_the_scenarios_and_its_runs_drive_in_its_world() {
    let s = with_phases(TWO_PHASES).unwrap();
    let base = Scenario::quick();
    let loaded = s.tasks.phases[1].vehicle.as_ref().unwrap();
    assert_eq!((loaded.mass, loaded.cg_height), (2600.0, 0.5));
    assert_eq!(loaded.yaw_inertia, base.vehicle.yaw_inertia, "the rest is [vehicle]'s");
    let (TyreConfig::MagicFormula(f), TyreConfig::MagicFormula(b)) =
        (&loaded.tyre_front, &base.vehicle.tyre_front)
    else {
        panic!("quick drives magic-formula tyres")
    };
    assert_eq!((f.pdy1, f.pky1), (0.95, b.pky1), "a tyre table merges into [vehicle]'s");
    assert!(s.tasks.phases[0].vehicle.is_none());
    // A scenario without phases hashes as before; one with them does not.
    assert_ne!(s.seedless_hash(), base.seedless_hash());
    let w = World::new(s).unwrap();
    let runs = plan(&w);
    assert_eq!(runs.len(), 8);
    let (dry, wet) = (&runs[0], &runs[4]);
    assert!(std::ptr::eq(w.run_world(dry), &w.phases[0]));
    assert_eq!(w.run_world(wet).config.vehicle.mass, 2600.0);
    let road = &w.run_world(wet).road;
    let s2 = road.section("S2").unwrap();
    assert_eq!(road.friction_at(0.5 * (s2.start + s2.end)), 0.75);
    assert_eq!(road.friction_at(1.0), 0.8);
    assert_eq!(w.run_world(dry).road.friction_at(1.0), 1.0);
    let tag = wet.phase.as_ref().unwrap();
    assert_eq!(tag.car, "cg_height=0.5, mass=2600.0, tyre_front.pdy1=0.95");
    assert_eq!(tag.friction, 0.8);
    // The same planned run on the loaded car on a wet road is another drive.
    let moved = |r: &lpt_collect::tasks::RunSpec| lpt_collect::tasks::drive_run(&w, r).map(|d| d.samples);
    let same_spec_dry = lpt_collect::tasks::RunSpec { phase: dry.phase.clone(), ..wet.clone() };
    assert_ne!(moved(wet), moved(&same_spec_dry));
}

#[test]
fn a_phase_car_can_be_a_preset() {
    let s = with_phases(
        "[[tasks.phases]]\nname = \"a\"\n[[tasks.phases]]\nname = \"b\"\nvehicle = \"commonroad-bmw-320i\"\n\
         [[tasks.phases]]\nname = \"c\"\nvehicle = { preset = \"commonroad-bmw-320i\", mass = 1200.0 }\n",
    )
    .unwrap();
    let bmw = lpt_sim::vehicle::presets::preset("commonroad-bmw-320i").unwrap();
    assert_eq!(s.tasks.phases[1].vehicle.as_ref(), Some(&bmw));
    assert_eq!(s.tasks.phases[2].vehicle.as_ref().unwrap().mass, 1200.0);
    let w = World::new(s).unwrap();
    let tags: Vec<String> = plan(&w).iter().map(|r| r.phase.as_ref().unwrap().car.clone()).collect();
    assert_eq!(tags[4], "commonroad-bmw-320i");
    assert!(tags[8].contains("mass=1200.0"), "{}", tags[8]);
}

#[test]
fn bad_phases_are_refused_with_their_field() {
    let err = |phases: &str| with_phases(phases).unwrap_err().to_string();
    let e = err("[[tasks.phases]]\nname = \"a\"\nsection_friction = { S9 = 0.5 }\n");
    assert!(e.contains("tasks.phases[0].section_friction.S9") && e.contains("unknown section"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\nfriction = 0.0\n");
    assert!(e.contains("tasks.phases[0].friction"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\n[[tasks.phases]]\nname = \"a\"\n");
    assert!(e.contains("tasks.phases[1].name") && e.contains("duplicate"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\ntest = \"S1-wet\"\n");
    assert!(e.contains("tasks.phases[0].test") && e.contains("no test `S1-wet`"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\nschedule = \"interleave\"\n");
    assert!(e.contains("tasks.phases[0].schedule"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\nvehicle = { mass = -1.0 }\n");
    assert!(e.contains("tasks.phases[0].vehicle.mass"), "{e}");
    let e = err("[[tasks.phases]]\nname = \"a\"\nvehicle = \"no-such-car\"\n");
    assert!(e.contains("tasks.phases[0].vehicle") && e.contains("unknown vehicle preset"), "{e}");
    let e = err(
        "[[tasks.phases]]\nname = \"a\"\nentries = [{ section = \"S9\", speeds = [5.0], profiles = [\"constant\"], repetitions = 1 }]\n",
    );
    assert!(e.contains("tasks.phases[0].entries[0].section"), "{e}");
}

/// `tasks.json` says each run's phase, car and friction, and reads back to the same stream.
#[test]
fn task_files_record_each_runs_phase() {
    let w = World::new(with_phases(TWO_PHASES).unwrap()).unwrap();
    let stream = lpt_collect::tasks::collect_first(&w, 5);
    assert_eq!(stream.runs[4].spec.phase.as_ref().map(|p| p.index), Some(1));
    let dir = std::env::temp_dir().join(format!("lpt-phase-tasks-{}", std::process::id()));
    lpt_collect::task_files::write_stream(&dir, &stream).unwrap();
    let text = std::fs::read_to_string(dir.join("tasks.json")).unwrap();
    let rows: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(rows[4]["phase"]["name"], "loaded-wet");
    assert_eq!(rows[4]["phase"]["friction"], 0.8);
    assert_eq!(rows[4]["phase"]["section_friction"]["S2"], 0.75);
    assert_eq!(rows[0]["phase"]["car"], "[vehicle]");
    let back = lpt_collect::task_files::read_stream(&dir).unwrap();
    assert_eq!(back.runs, stream.runs);
    assert_eq!(back.check_against(&plan(&w), "s"), Ok(()));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// quick.toml with `lines` added to its `[mpc]` table.
fn with_mpc(lines: &str, phases: &str) -> Scenario {
    let base = format!("{}\n", QUICK_TOML.replacen("[mpc]\n", &format!("[mpc]\n{lines}\n"), 1));
    let at = base.find("[learner]").unwrap();
    let text = format!("{}{phases}\n{}", &base[..at], &base[at..]);
    Scenario::from_toml_str(&text, "mpc-model.toml").unwrap()
}

/// `mpc.model = "true"` plans on the car driven (the MPC of every earlier result, bit for bit);
/// `"nominal"` on `[vehicle]` whatever a phase drives, which changes the MPC's drive only where
/// the car differs; `collect_model` sets the collecting MPC alone; a bad name is refused.
#[test]
fn the_mpc_plans_on_the_car_its_model_names() {
    let drive = |s: &Scenario, phase: usize, collecting: bool| {
        let w = World::new(s.clone()).unwrap();
        let sim = &w.phases[phase];
        let mut mpc = if collecting { sim.collecting_mpc() } else { sim.baseline("mpc").unwrap() };
        let ep = sim.drive(lpt_sim::episode::EpisodeSpec::constant("S1", 8.0), mpc.as_mut()).unwrap();
        ep.trace().iter().map(|r| r.delta_cmd.to_bits()).collect::<Vec<_>>()
    };
    let phases = "[[tasks.phases]]\nname = \"a\"\n[[tasks.phases]]\nname = \"heavy\"\n\
                  vehicle = { mass = 2800.0, cg_to_front = 1.7, cg_to_rear = 1.3 }\n";
    let truth = with_mpc("", phases);
    assert_eq!(truth.mpc.model, MpcModel::True);
    let nominal = with_mpc("model = \"nominal\"", phases);
    assert_eq!(nominal.mpc.model, MpcModel::Nominal);
    // On the scenario's own car, nominal is the truth.
    assert!(drive(&truth, 0, false) == drive(&nominal, 0, false));
    // On the heavy car it is a stale model: another drive.
    assert!(drive(&truth, 1, false) != drive(&nominal, 1, false));
    assert!(drive(&nominal, 1, true) == drive(&nominal, 1, false), "collect_model absent: model");
    let collect = with_mpc("collect_model = \"nominal\"", phases);
    assert!(drive(&collect, 1, false) == drive(&truth, 1, false), "the baseline keeps the truth");
    assert!(drive(&collect, 1, true) == drive(&nominal, 1, false), "the collecting MPC is stale");
    // The adaptive MPC starts from [vehicle] and learns the heavy car's stiffnesses: neither
    // the stale drive nor the true one.
    let adaptive = with_mpc("model = \"adaptive\"", phases);
    assert_eq!(adaptive.mpc.model.label(), "adaptive");
    let adapted = drive(&adaptive, 1, false);
    assert!(adapted != drive(&nominal, 1, false) && adapted != drive(&truth, 1, false));
    // The default is not written back (a scenario's hash and results stay as they were).
    let text = toml::to_string(&truth.mpc).unwrap();
    assert!(!text.contains("model"), "{text}");
    assert!(toml::to_string(&nominal.mpc).unwrap().contains("model = \"nominal\""));
    let at = QUICK_TOML.find("[mpc]\n").unwrap() + 6;
    for (bad, says) in [
        ("model = \"nominal:no-such\"", "unknown vehicle preset"),
        ("model = \"stale\"", "expected \"true\""),
        ("adaptive_forgetting = 0.2", "mpc.adaptive_forgetting"),
        ("adaptive_min_slip = -1.0", "mpc.adaptive_min_slip"),
    ] {
        let text = format!("{}{bad}\n{}", &QUICK_TOML[..at], &QUICK_TOML[at..]);
        let e = Scenario::from_toml_str(&text, "m.toml").unwrap_err().to_string();
        assert!(e.contains("mpc.") && e.contains(says) && e.contains("m.toml:"), "{e}");
    }
    let preset = with_mpc("model = \"nominal:commonroad-bmw-320i\"", "");
    assert_eq!(preset.mpc.model.label(), "nominal:commonroad-bmw-320i");
}

/// A further test can drive another car on a wetter road: its world has the test's friction
/// over the road's and the sections' own, and its MPC plans on what `mpc.model` names; a
/// friction out of range is refused with its field.
#[test]
fn a_further_test_has_its_own_car_and_friction() {
    let test = "[[evaluation.tests]]\nname = \"wet-heavy\"\nsection = \"S1\"\nspeed = 8.0\nfriction = 0.7\n\
                vehicle = { preset = \"paper-load-sensitive\", mass = 2600.0 }\n";
    let s = with_mpc("model = \"nominal\"", test);
    assert_eq!(s.evaluation.tests[0].friction, Some(0.7));
    let w = World::new(s).unwrap();
    let t = &w.tests[0].world;
    assert_eq!((t.road.friction_at(1.0), t.scenario.vehicle.mass), (0.7, 2600.0));
    assert_eq!(t.sim.mpc_plan.car.as_ref().map(|c| c.mass), Some(w.scenario.vehicle.mass), "stale");
    assert_eq!(w.road.friction_at(1.0), 1.0, "the scenario's road keeps its own");
    let e = Scenario::from_toml_str(&format!("{QUICK_TOML}\n{}", test.replace("0.7", "9.0")), "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("evaluation.tests[0].friction"), "{e}");
}
