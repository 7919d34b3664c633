//! Settings for tests and benches: the simulator part of the shipped scenarios, read from
//! their files (`scenarios/quick.toml`, `scenarios/paper.toml`) so that a crate below the
//! scenario can test on the cars and roads every result uses.

use crate::config::SimConfig;
use crate::world::World;

/// `scenarios/quick.toml`.
pub const QUICK_TOML: &str = include_str!("../../../scenarios/quick.toml");
/// `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// The table `key` of a scenario's TOML text, deserialised (panics: test data).
pub fn table<T: serde::de::DeserializeOwned>(toml_text: &str, key: &str) -> T {
    let doc: toml::Table = toml_text.parse().expect("a shipped scenario parses");
    doc.get(key).unwrap_or_else(|| panic!("no `{key}`")).clone().try_into().expect("a valid table")
}

/// The simulator settings of a scenario's TOML text (every table typed in full, no presets).
pub fn sim_config(toml_text: &str) -> SimConfig {
    SimConfig {
        road: table(toml_text, "road"),
        vehicle: table(toml_text, "vehicle"),
        simulation: table(toml_text, "simulation"),
        speed_control: table(toml_text, "speed_control"),
        failure: table(toml_text, "failure"),
        pure_pursuit: table(toml_text, "pure_pursuit"),
        mpc: table(toml_text, "mpc"),
        evaluation: table(toml_text, "evaluation"),
    }
}

/// The quick scenario's simulator settings.
pub fn quick() -> SimConfig {
    sim_config(QUICK_TOML)
}

/// The paper scenario's simulator settings.
pub fn paper() -> SimConfig {
    sim_config(PAPER_TOML)
}

/// The quick scenario's world.
pub fn quick_world() -> World {
    World::new(quick()).expect("the quick scenario builds")
}
