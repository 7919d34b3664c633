//! Tests of the scenario syntax for other roads: road files (`[road] source`), vehicle presets and
//! further tests (`[[evaluation.tests]]`).

use super::*;

/// quick.toml with its `[road]` table (waypoints and sections) replaced by `road`.
fn quick_with_road(road: &str) -> String {
    let start = QUICK_TOML.find("[road]").unwrap();
    let end = QUICK_TOML.find("[vehicle]").unwrap();
    format!("{}{road}\n{}", &QUICK_TOML[..start], &QUICK_TOML[end..])
}

/// A scenario "file" in `tests/data`, so its road paths are relative to that folder.
fn in_data(text: &str) -> Result<Scenario, ScenarioError> {
    let file = format!("{}/../../tests/data/scenario.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::from_toml_str(text, &file)
}

const XODR_ROAD: &str = r#"[road]
source = { xodr = "xodr/esmini_curves.xodr" }
[[road.sections]]
name = "S1"
start = 0.0
end = 300.0
[[road.sections]]
name = "S2"
start = 300.0
end = 700.0
[[road.sections]]
name = "S3"
start = 700.0
end = 1100.0
"#;

#[test]
fn an_opendrive_source_becomes_waypoints_and_widths() {
    let s = in_data(&quick_with_road(XODR_ROAD)).unwrap();
    assert!(s.road.waypoints.len() > 1000, "one point per metre of a 1150 m road");
    let widths = s.road.widths.as_ref().unwrap();
    assert_eq!(widths.len(), s.road.waypoints.len());
    let world = crate::world::World::new(s.clone()).unwrap();
    // Lane -1 of esmini's curves: its own half width to the right (and the border lanes are
    // not driving), its half width plus lane 1 to the left.
    let [right, left] = world.road.drivable(150.0).unwrap();
    assert!(right > 1.0 && right < 3.0 && left > right, "{right} {left}");
    // The resolved scenario (as in a save) drives the same road without the file.
    let back: Scenario = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert_eq!(back, s);
    back.validate().unwrap();
}

#[test]
fn a_closed_centre_line_source_reads_its_lap() {
    let road = r#"[road]
source = { csv = "tracks/Norisring.csv", closed = true }
sections = [{ name = "S1", start = 0.0, end = 500.0 }, { name = "S2", start = 500.0, end = 1200.0 }, { name = "S3", start = 1200.0, end = 2200.0 }]
"#;
    let s = in_data(&quick_with_road(road)).unwrap();
    let world = crate::world::World::new(s).unwrap();
    assert!((world.road.length() - 2306.0).abs() < 20.0, "lap plus closing overlap: {}", world.road.length());
    assert!(world.road.drivable(100.0).is_some());
}

#[test]
fn road_source_errors_name_the_field_and_the_road_file() {
    let both = quick_with_road(
        &XODR_ROAD
            .replace("[road]\n", "[road]\nwaypoints = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]\n"),
    );
    let e = in_data(&both).unwrap_err().to_string();
    assert!(e.contains("field `road.source`") && e.contains("not both"), "{e}");
    let missing = quick_with_road(&XODR_ROAD.replace("esmini_curves", "nowhere"));
    let e = in_data(&missing).unwrap_err().to_string();
    let line = missing[..missing.find("source = ").unwrap()].lines().count() + 1;
    assert!(e.contains("nowhere.xodr: cannot read") && e.contains(&format!("scenario.toml:{line}:")), "{e}");
    let bad_lane =
        quick_with_road(&XODR_ROAD.replace("esmini_curves.xodr\"", "esmini_curves.xodr\", lane = 7"));
    let e = in_data(&bad_lane).unwrap_err().to_string();
    assert!(e.contains("esmini_curves.xodr:") && e.contains("lane"), "{e}");
    let beyond = quick_with_road(&XODR_ROAD.replace("end = 1100.0", "end = 5000.0"));
    let e = in_data(&beyond).unwrap_err().to_string();
    assert!(e.contains("road.sections[2].end") && e.contains("beyond road length"), "{e}");
}

#[test]
fn a_malformed_road_file_is_refused_with_its_location() {
    let dir = std::env::temp_dir().join(format!("lpt-road-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.xodr"), "<OpenDRIVE>\n<road id=\"1\" length=\"10\">\n<planView>\n<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"x\" length=\"10\"><line/></geometry>\n</planView></road></OpenDRIVE>\n").unwrap();
    std::fs::write(dir.join("bad.csv"), "x,y\n0,0\n1,zero\n").unwrap();
    let file = dir.join("s.toml").display().to_string();
    let xodr = quick_with_road(&XODR_ROAD.replace("xodr/esmini_curves.xodr", "bad.xodr"));
    let e = Scenario::from_toml_str(&xodr, &file).unwrap_err().to_string();
    assert!(e.contains("bad.xodr:4:") && e.contains("`hdg`"), "{e}");
    let csv = quick_with_road(&XODR_ROAD.replace("xodr = \"xodr/esmini_curves.xodr\"", "csv = \"bad.csv\""));
    let e = Scenario::from_toml_str(&csv, &file).unwrap_err().to_string();
    assert!(e.contains("bad.csv:3:"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn typed_widths_are_checked() {
    let mut s = Scenario::quick();
    s.road.widths = Some(vec![[1.0, 1.0]; s.road.waypoints.len() - 1]);
    assert_eq!(s.validate().unwrap_err().0, "road.widths");
    let mut w = vec![[1.5, 2.0]; s.road.waypoints.len()];
    w[3] = [f64::NAN, 1.0];
    s.road.widths = Some(w);
    assert_eq!(s.validate().unwrap_err().0, "road.widths[3]");
}

/// quick.toml without its `[vehicle]` tables, and `vehicle = "name"` at the top level.
fn quick_with_named_vehicle(name: &str) -> String {
    let start = QUICK_TOML.find("[vehicle]").unwrap();
    let end = QUICK_TOML.find("[simulation]").unwrap();
    let text = format!("{}{}", &QUICK_TOML[..start], &QUICK_TOML[end..]);
    text.replacen("seed = ", &format!("vehicle = \"{name}\"\nseed = "), 1)
}

#[test]
fn vehicle_presets_expand_with_overrides() {
    let s = Scenario::from_toml_str(&quick_with_named_vehicle("commonroad-bmw-320i"), "q.toml").unwrap();
    assert_eq!(s.vehicle, lpt_sim::vehicle::presets::preset("commonroad-bmw-320i").unwrap());
    let over = QUICK_TOML.replace("[vehicle]\n", "[vehicle]\npreset = \"commonroad-ford-escort\"\n");
    let s = Scenario::from_toml_str(&over, "q.toml").unwrap();
    // The typed fields of quick.toml win over the preset's; the preset is remembered.
    assert_eq!(
        s.vehicle,
        VehicleConfig { preset: Some("commonroad-ford-escort".into()), ..Scenario::quick().vehicle }
    );
    let unknown = QUICK_TOML.replace("[vehicle]\n", "[vehicle]\npreset = \"tesla\"\n");
    let e = Scenario::from_toml_str(&unknown, "q.toml").unwrap_err().to_string();
    assert!(e.contains("unknown vehicle preset `tesla`") && e.contains("commonroad-bmw-320i"), "{e}");
    let line = QUICK_TOML[..QUICK_TOML.find("[vehicle]").unwrap()].lines().count() + 1;
    assert!(e.starts_with(&format!("q.toml:{line}:")), "located at [vehicle]: {e}");
    let e = Scenario::from_toml_str(&quick_with_named_vehicle("bus"), "q.toml").unwrap_err().to_string();
    assert!(e.contains("field `vehicle`") && e.contains("`bus`"), "{e}");
}

/// One partial preset: `[vehicle] preset = .. mass = ..` with a nested tyre override.
#[test]
fn a_preset_table_with_nested_overrides() {
    let start = QUICK_TOML.find("[vehicle]").unwrap();
    let end = QUICK_TOML.find("[simulation]").unwrap();
    let text = format!(
        "{}[vehicle]\npreset = \"commonroad-vw-vanagon\"\nmass = 1700.0\n[vehicle.tyre_front]\nmu = 0.8\n\n{}",
        &QUICK_TOML[..start],
        &QUICK_TOML[end..]
    );
    let s = Scenario::from_toml_str(&text, "q.toml").unwrap();
    let base = lpt_sim::vehicle::presets::preset("commonroad-vw-vanagon").unwrap();
    assert_eq!(s.vehicle.mass, 1700.0);
    use lpt_sim::vehicle::TyreConfig::LinearLoad;
    let (LinearLoad(front), LinearLoad(base_front)) = (&s.vehicle.tyre_front, &base.tyre_front) else {
        panic!("the preset's tyre is linear in the load")
    };
    assert_eq!(front.mu, 0.8);
    assert_eq!(front.b, base_front.b);
    assert_eq!(s.vehicle.yaw_inertia, base.yaw_inertia);
}

#[test]
fn further_tests_are_checked_and_built() {
    let with = |body: &str| format!("{QUICK_TOML}\n[[evaluation.tests]]\n{body}\n");
    let s = in_data(&with(
        "name = \"curves\"\nroad = { source = { xodr = \"xodr/esmini_curves.xodr\" } }\nrange = [100.0, 400.0]\nspeed = 8.0\nvehicle = \"commonroad-ford-escort\"",
    ))
    .unwrap();
    let (test, name) = s.test_scenario(0).unwrap();
    assert_eq!(name, "curves");
    assert_eq!(test.evaluation.section, "curves (test)");
    assert_eq!(test.vehicle.preset.as_deref(), Some("commonroad-ford-escort"));
    let world = crate::world::World::new(s).unwrap();
    assert_eq!(world.tests.len(), 1);
    let sec = world.tests[0].world.road.section("curves (test)").unwrap();
    assert_eq!((sec.start, sec.end), (100.0, 400.0));
    for (body, field, words) in [
        (
            "name = \"a\"\nsection = \"S9\"\nspeed = 8.0",
            "evaluation.tests[0].section",
            "unknown section `S9`",
        ),
        ("name = \"a\"\nrange = [0.0, 1e5]\nspeed = 8.0", "evaluation.tests[0].range", "road's length"),
        (
            "name = \"a\"\nsection = \"S1\"\nrange = [0.0, 10.0]\nspeed = 8.0",
            "evaluation.tests[0].range",
            "not both",
        ),
        ("name = \"a\"\nsection = \"S1\"\nspeed = 99.0", "evaluation.tests[0].speed", "out of range"),
        ("name = \"\"\nsection = \"S1\"\nspeed = 8.0", "evaluation.tests[0].name", "empty"),
        (
            "name = \"a\"\nsection = \"S1\"\nspeed = 8.0\nvehicle = \"bus\"",
            "evaluation.tests[0].vehicle",
            "unknown vehicle preset",
        ),
    ] {
        let e = in_data(&with(body)).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{field}`")) && e.contains(words), "{body}: {e}");
    }
    let twice = with(
        "name = \"a\"\nsection = \"S1\"\nspeed = 8.0\n\n[[evaluation.tests]]\nname = \"a\"\nsection = \"S1\"\nspeed = 9.0",
    );
    let e = in_data(&twice).unwrap_err().to_string();
    assert!(e.contains("evaluation.tests[1].name") && e.contains("duplicate"), "{e}");
}

/// The new optional keys leave the hashes of existing scenarios alone, so results and saves
/// of earlier sessions stay comparable (`paper-strict-highest-eval`'s was measured on
/// results.json files written before road files, vehicle presets and further tests existed):
/// the `-linear` built-ins, under the names they had, are those scenarios.
#[test]
fn scenarios_without_the_new_keys_keep_their_hashes() {
    let hash = |name: &str, as_name: &str| {
        let (toml, _) = built_in(name).unwrap();
        let s = Scenario::from_toml_str(&toml, "p.toml").unwrap();
        Scenario { name: as_name.into(), ..s }.seedless_hash()
    };
    assert_eq!(hash("paper-strict-highest-eval-linear", "paper-strict-highest-eval"), "bfb129219fed9e10");
    assert_eq!(hash("paper-linear", "paper"), "23a7b1a707193207");
}
