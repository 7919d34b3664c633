//! Generated scenarios: the shipped scenarios mutated by [`crate::common::mutate`] never panic
//! the loader; a refused scenario names its place (`file:line:column: field`); an accepted one
//! builds its world and its test episode.

use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::common::mutate::{apply_two, mutation};

const SHIPPED: [(&str, &str); 3] = [
    ("paper.toml", include_str!("../../scenarios/paper.toml")),
    ("paper-strict.toml", include_str!("../../scenarios/paper-strict.toml")),
    ("quick.toml", include_str!("../../scenarios/quick.toml")),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, rng_seed: RngSeed::Fixed(9), ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_never_panic_and_errors_name_the_place(
        file in 0..SHIPPED.len(), m1 in mutation(), m2 in proptest::option::of(mutation())
    ) {
        let (name, text) = SHIPPED[file];
        let Some(text) = apply_two(text, &m1, m2.as_ref()) else { return Ok(()) };
        match Scenario::from_toml_str(&text, name) {
            Err(e) => {
                let msg = e.to_string();
                let rest = msg.strip_prefix(&format!("{name}:")).unwrap_or("");
                let loc: Vec<&str> = rest.splitn(3, ':').collect();
                prop_assert!(loc.len() == 3 && loc[0].parse::<usize>().is_ok() && loc[1].parse::<usize>().is_ok(),
                    "not located: {msg}");
                prop_assert!(msg.contains("field `"), "no field: {msg}");
            }
            Ok(s) => {
                // A valid scenario builds its world and its test episode.
                let w = World::new(s).map_err(|e| TestCaseError::fail(format!("World::new: {e}")))?;
                prop_assert!(w.episode(w.evaluation_spec()).is_ok());
            }
        }
    }
}
