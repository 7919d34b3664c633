//! The built-in adaptation scenarios: `paper` with a second phase of its task stream in which
//! the plant changes, their control streams, in which it does not, and the changed plant's
//! phase on its own (the reference of forward transfer).
//!
//! - `adapt-wet`: the paper's runs on the dry road, then the same runs on a road of friction
//!   0.75 (the MPC that collects them is told nothing of the friction; no MPC is). Beside `pp`
//!   and `mpc` (the true car, blind to the friction) it drives `mpc:adaptive`.
//! - `adapt-load`: the paper's runs with the paper's car, then with the car loaded: mass and yaw
//!   inertia +30 % (2600 kg, 5200 kg m^2), the CG 0.2 m further back (a = 1.6 m) and 0.15 m
//!   higher (0.5 m), on the load-sensitive tyres. The collecting MPC knows the car
//!   (`collect_model = "true"`: the labels are the expert's); the baseline MPC plans on the
//!   paper car (`model = "nominal"`), the MPC tuned once and gone stale; `mpc:true` and
//!   `mpc:adaptive` drive beside it.
//! - `adapt-wet-control`, `adapt-load-control`: the same stream length, the second phase on the
//!   unchanged car and road (the same runs again, with the later runs' offsets and noise), so
//!   that "more data" and "adaptation" are told apart.
//! - `adapt-wet-alone`, `adapt-load-alone`: the paper's runs on the changed plant only, learned
//!   from scratch: a policy trained on that phase alone.
//!
//! Each drives, after every task, the evaluation on S1 with the first car (the paper's test)
//! and a further test on S1 with the second (`S1-wet`, `S1-loaded`; the control streams drive
//! it too, never learning on it). The second phase (and the alone stream's only one) is judged
//! on that further test (`test = ...`): recovery and completion in `summary.json`'s
//! `adaptation`.

/// One `[[tasks.phases]]` named `name`, with the table lines `lines`.
fn phase(name: &str, lines: &str) -> String {
    format!("\n[[tasks.phases]]\nname = \"{name}\"\n{lines}")
}

/// The road friction of `adapt-wet`'s second phase and test.
const WET_FRICTION: &str = "friction = 0.75\n";

/// The loaded car: the paper's car on the load-sensitive tyres (its `[vehicle]`) with overrides.
const LOADED_CAR: &str = "vehicle = { preset = \"paper-load-sensitive\", mass = 2600.0, yaw_inertia = 5200.0, \
                          cg_to_front = 1.6, cg_to_rear = 1.4, cg_height = 0.5 }\n";

/// The MPC settings of `adapt-load` and its control: the baseline plans on the paper car.
const LOAD_MPC: &str = "model = \"nominal\"\ncollect_model = \"true\"\n";

/// A further test on S1 at the paper's test speed, named `name`, with the table lines `plant`.
fn s1_test(name: &str, plant: &str) -> String {
    format!("\n[[evaluation.tests]]\nname = \"{name}\"\nsection = \"S1\"\nspeed = 10.0\n{plant}")
}

/// The built-in adaptation scenarios, in the order `lpt scenario list` gives them.
pub const NAMES: [&str; 6] = [
    "adapt-wet",
    "adapt-wet-control",
    "adapt-wet-alone",
    "adapt-load",
    "adapt-load-control",
    "adapt-load-alone",
];

/// The TOML of built-in adaptation scenario `name` (from `paper`'s text, named `paper`), or
/// `None` when it is not one.
pub fn adaptation_scenario(paper: &str, name: &str) -> Option<String> {
    let (family, kind) = name.strip_prefix("adapt-")?.split_once('-').unwrap_or((&name[6..], "changed"));
    let (first, second, test, plant, mpc, variants) = match family {
        "wet" => ("dry", "wet", "S1-wet", WET_FRICTION, "", "[\"mpc:adaptive\"]"),
        "load" => {
            ("nominal", "loaded", "S1-loaded", LOADED_CAR, LOAD_MPC, "[\"mpc:true\", \"mpc:adaptive\"]")
        }
        _ => return None,
    };
    let judged = format!("test = \"{test}\"\n");
    let phases = match kind {
        "changed" => phase(first, "") + &phase(second, &(judged + plant)),
        "control" => phase(first, "") + &phase(&format!("{first}-again"), &judged),
        "alone" => phase(second, &(judged + plant)),
        _ => return None,
    };
    let renamed = paper.replacen("name = \"paper\"", &format!("name = \"{name}\""), 1);
    let with_mpc = renamed.replacen("[mpc]\n", &format!("[mpc]\n{mpc}"), 1);
    let with_variants =
        with_mpc.replacen("[evaluation]\n", &format!("[evaluation]\nbaselines = {variants}\n"), 1);
    // The phases go into [tasks] (before [learner], the last table), the test at the end.
    let at = with_variants.find("\n[learner]")?;
    Some(format!("{}\n{phases}{}\n{}", &with_variants[..at], &with_variants[at..], s1_test(test, plant)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;
    use crate::{PAPER_TOML, Scenario};
    use lpt_collect::tasks::plan;
    use lpt_sim::control::mpc::MpcModel;
    use lpt_sim::vehicle::VehicleConfig;

    fn read(name: &str) -> Scenario {
        Scenario::from_toml_str(&adaptation_scenario(PAPER_TOML, name).unwrap(), "adapt.toml").unwrap()
    }

    /// Each is `paper` twice over, the second phase on the changed plant (or, for the control,
    /// the same one), with the test of the second plant; the loaded test car is the phase's.
    #[test]
    fn the_adaptation_scenarios_change_the_plant_in_their_second_phase() {
        let paper = Scenario::paper();
        for name in NAMES {
            let s = read(name);
            let alone = name.ends_with("-alone");
            assert_eq!((s.name.as_str(), s.tasks.phases.len()), (name, if alone { 1 } else { 2 }));
            assert_eq!(
                Scenario {
                    name: "paper".into(),
                    tasks: paper.tasks.clone(),
                    mpc: paper.mpc.clone(),
                    evaluation: paper.evaluation.clone(),
                    ..s.clone()
                },
                paper,
                "{name}: only the stream, the MPC and the tests differ"
            );
            let w = World::new(s.clone()).unwrap();
            let runs = plan(&w);
            let copies = if alone { 1 } else { 2 };
            assert_eq!(runs.len(), copies * plan(&World::new(paper.clone()).unwrap()).len(), "{name}");
            let last = w.phases.last().unwrap();
            let control = name.ends_with("-control");
            let changed = last.road.friction_at(1.0) != 1.0 || last.config.vehicle != paper.vehicle;
            assert_eq!(changed, !control, "{name}");
            assert_eq!(s.evaluation.tests.len(), 1);
            // The last phase is judged on the further test; the first of two on the evaluation.
            assert_eq!(s.tasks.phases.last().unwrap().test.as_ref(), Some(&s.evaluation.tests[0].name));
            assert!(alone || s.tasks.phases[0].test.is_none(), "{name}");
            assert!(s.evaluation.baselines.contains(&"mpc:adaptive".to_string()), "{name}");
        }
        let load = read("adapt-load");
        assert_eq!(load.tasks.phases[1].vehicle.as_ref(), load.evaluation.tests[0].vehicle.as_ref());
        // The preset is the paper's [vehicle]: the loaded car differs in the overrides only.
        let preset = lpt_sim::vehicle::presets::preset("paper-load-sensitive").unwrap();
        assert_eq!(VehicleConfig { preset: None, ..preset }, paper.vehicle);
        assert_eq!(load.tasks.phases[1].vehicle.as_ref().map(|v| v.mass), Some(2600.0));
        assert_eq!(
            (load.mpc.model.clone(), load.mpc.collect_model.clone()),
            (MpcModel::Nominal, Some(MpcModel::True))
        );
        assert_eq!(read("adapt-wet").evaluation.tests[0].friction, Some(0.75));
        // The loaded phase's tag names the overrides only (the preset's -0.0 is the file's 0.0).
        let w = World::new(load).unwrap();
        let tag = plan(&w).last().and_then(|r| r.phase.clone()).unwrap();
        assert_eq!(
            tag.car,
            "cg_height=0.5, cg_to_front=1.6, cg_to_rear=1.4, mass=2600.0, yaw_inertia=5200.0"
        );
        // The built-in list names every adaptation scenario (it cannot be built from NAMES in
        // a const, so the two lists are checked against each other).
        let built_in: Vec<&str> =
            crate::BUILT_IN_NAMES.iter().copied().filter(|n| n.starts_with("adapt-")).collect();
        assert_eq!(built_in, NAMES);
        assert_eq!(adaptation_scenario(PAPER_TOML, "adapt-snow"), None);
        assert_eq!(adaptation_scenario(PAPER_TOML, "adapt-wet-twice"), None);
    }

    /// On the loaded car's test, `mpc` (planning on the paper car) is `mpc:nominal` drive for
    /// drive, and `mpc:true` is another drive: the stale MPC and the one that knows the car.
    #[test]
    fn the_mpc_variants_plan_on_the_car_they_name() {
        let w = World::new(read("adapt-load")).unwrap();
        let test = &w.tests[0].world;
        let drive = |name: &str| test.evaluate_baseline(name).unwrap();
        assert_eq!(drive("mpc"), drive("mpc:nominal"));
        assert_ne!(drive("mpc"), drive("mpc:true"));
        assert_ne!(drive("mpc:true"), drive("mpc:adaptive"));
        assert!(test.baseline("mpc:heavy").is_err());
    }
}
