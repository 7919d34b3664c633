//! Tests of the tyre syntax: a tyre preset, a property file (`tir`), a vehicle preset's tyre
//! replaced, and the located refusals.

use super::*;
use lpt_learn::memory::Eval;
use lpt_sim::vehicle::TyreConfig;

/// quick.toml with its `[vehicle]` tables replaced by `vehicle`, as a file in `tests/data`.
fn with_vehicle(vehicle: &str) -> Result<Scenario, ScenarioError> {
    let start = QUICK_TOML.find("[vehicle]").unwrap();
    let end = QUICK_TOML.find("[simulation]").unwrap();
    let text = format!("{}{vehicle}\n{}", &QUICK_TOML[..start], &QUICK_TOML[end..]);
    let file = format!("{}/../../tests/data/scenario.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::from_toml_str(&text, &file)
}

fn pac() -> lpt_sim::vehicle::MagicFormulaTyre {
    lpt_sim::vehicle::tyre::pac2002_sample().in_lpt_convention()
}

#[test]
fn a_tyre_preset_and_a_property_file_give_the_same_tyre() {
    let s = with_vehicle(
        "[vehicle]\npreset = \"commonroad-vw-vanagon\"\n[vehicle.tyre_front]\npreset = \"pac2002-sample\"\n\
         [vehicle.tyre_rear]\ntir = \"tyres/pac2002_sample.tir\"\nlmuy = 0.9\n",
    )
    .unwrap();
    let (TyreConfig::MagicFormula(front), TyreConfig::MagicFormula(rear)) =
        (&s.vehicle.tyre_front, &s.vehicle.tyre_rear)
    else {
        panic!("{:?}", s.vehicle)
    };
    let want = pac();
    assert_eq!((front.pky1, front.pdy2, front.fz0), (want.pky1, want.pdy2, want.fz0));
    assert_eq!(rear.lmuy, 0.9, "the table's field overrides the file's");
    assert!((rear.mu_y(4850.0) - 0.9 * 1.0489).abs() < 1e-12);
    assert!(rear.source.as_deref().is_some_and(|s| s.contains("pac2002_sample.tir")));
    // The rest of the car is the preset's.
    let base = lpt_sim::vehicle::presets::preset("commonroad-vw-vanagon").unwrap();
    assert_eq!(s.vehicle.mass, base.mass);
    // A scenario written out and read back keeps the tyre (no file needed any more).
    let text = toml::to_string(&s).unwrap();
    let again = Scenario::from_toml_str(&text, "again.toml").unwrap();
    assert_eq!(again.vehicle, s.vehicle);
}

#[test]
fn tyre_errors_are_located() {
    let err = |vehicle: &str| with_vehicle(vehicle).unwrap_err().to_string();
    let paper = lpt_sim::vehicle::presets::paper();
    let mut doc = toml::Table::new();
    doc.insert("vehicle".into(), toml::Value::try_from(&paper).unwrap());
    let plain = toml::to_string(&doc).unwrap();
    for (from, to, says) in [
        (
            "[vehicle.tyre_front]\n",
            "[vehicle.tyre_front]\ntir = \"tyres/none.tir\"\n",
            "vehicle.tyre_front.tir",
        ),
        ("[vehicle.tyre_front]\n", "[vehicle.tyre_front]\nmodel = \"brush\"\n", "unknown tyre model `brush`"),
    ] {
        assert!(plain.contains(from), "{plain}");
        let e = err(&plain.replacen(from, to, 1));
        assert!(e.contains(says), "{e}");
    }
    let e =
        err("[vehicle]\npreset = \"paper\"\n[vehicle.tyre_rear]\nmodel = \"magic-formula\"\nfz0 = 4000.0\n");
    assert!(e.contains("vehicle.tyre_rear") && e.contains("missing field `pcy1`"), "{e}");
    assert!(e.contains("scenario.toml:"), "located in the file: {e}");
}

/// `paper` and `paper-strict` drive on the load-sensitive twins of the linear tyres; their
/// `-linear` built-ins are the same scenarios on the linear tyres (the car of every earlier
/// result) with the learner settings validation chose on that plant, everything else equal.
#[test]
fn the_paper_car_on_both_tyres() {
    for name in ["paper", "paper-strict", "paper-highest-eval", "paper-strict-highest-eval"] {
        let read = |n: &str| Scenario::from_toml_str(&built_in(n).unwrap().0, "built-in.toml").unwrap();
        let load_sensitive = read(name);
        let linear = read(&format!("{name}-linear"));
        assert_eq!(linear.vehicle, lpt_sim::vehicle::presets::paper(), "{name}-linear");
        assert_eq!(linear.name, format!("{name}-linear"));
        let highest_eval = name.ends_with("highest-eval");
        let linear_eval = if highest_eval { Eval::SteeringEffort } else { Eval::LabelDeviation };
        assert_eq!((linear.learner.memory_batch, linear.learner.memory_eval), (64, linear_eval), "{name}");
        assert_eq!(load_sensitive.learner.memory_batch, 32, "{name}");
        let learner = LearnerConfig {
            memory_batch: load_sensitive.learner.memory_batch,
            memory_eval: load_sensitive.learner.memory_eval,
            ..linear.learner.clone()
        };
        let renamed = Scenario {
            name: load_sensitive.name.clone(),
            vehicle: load_sensitive.vehicle.clone(),
            learner,
            ..linear
        };
        assert_eq!(
            renamed, load_sensitive,
            "{name}: only the tyres and the validated learner settings differ"
        );
        let v = &load_sensitive.vehicle;
        let l = v.cg_to_front + v.cg_to_rear;
        let g = lpt_sim::vehicle::GRAVITY;
        for (tyre, old, fz) in [
            (&v.tyre_front, &linear_tyre(10.0), v.mass * g * v.cg_to_rear / (2.0 * l)),
            (&v.tyre_rear, &linear_tyre(12.0), v.mass * g * v.cg_to_front / (2.0 * l)),
        ] {
            let TyreConfig::MagicFormula(t) = tyre else { panic!("{name}: {tyre:?}") };
            let twin = old.load_sensitive_at(fz);
            for (got, want) in
                [(t.fz0, twin.fz0), (t.pky1, twin.pky1), (t.pdy2, twin.pdy2), (t.pey2, twin.pey2)]
            {
                assert!((got - want).abs() <= 1e-12 * want.abs(), "{name}: {got} vs {want}");
            }
        }
    }
}

fn linear_tyre(b: f64) -> lpt_sim::vehicle::LinearLoadTyre {
    lpt_sim::vehicle::LinearLoadTyre { b, c: 1.9, e: 0.97, mu: 1.0 }
}
