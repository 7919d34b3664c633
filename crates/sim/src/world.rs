//! The simulator's settings together with their built road: what every drive needs.

use crate::config::SimConfig;
use crate::control::Controller;
use crate::control::mpc::Mpc;
use crate::control::pure_pursuit::PurePursuit;
use crate::episode::{Episode, EpisodeMetrics, EpisodeSpec};
use crate::road::Road;
use std::sync::Arc;

/// Settings plus road, shared (cheaply cloned) by episodes.
#[derive(Debug, Clone)]
pub struct World {
    pub config: SimConfig,
    pub road: Arc<Road>,
    /// The further tests (`[[evaluation.tests]]`), each a world of its own (its road, its
    /// car) whose evaluation episode is the test; in the settings' order.
    pub tests: Arc<Vec<TestWorld>>,
}

/// One further test, made drivable.
#[derive(Debug, Clone)]
pub struct TestWorld {
    pub name: String,
    pub world: World,
}

/// The built-in baseline controllers, by name.
pub const BASELINES: [&str; 2] = ["pp", "mpc"];

impl World {
    /// Build the road (and each further test's world) of checked settings. The error names
    /// the field.
    pub fn new(config: SimConfig) -> Result<Self, String> {
        let tests = (0..config.evaluation.tests.len())
            .map(|i| {
                let (test, name) =
                    config.test_config(i).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
                Ok(TestWorld { name, world: World::new(test)? })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Self::with_tests(config, tests)
    }

    /// Build the road of checked settings, with further tests built by the caller.
    pub fn with_tests(config: SimConfig, tests: Vec<TestWorld>) -> Result<Self, String> {
        let road =
            Road::from_config(&config.road).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
        Ok(World { config, road: Arc::new(road), tests: Arc::new(tests) })
    }

    /// A built-in baseline controller by name: `pp` (pure pursuit) or `mpc` (dynamic MPC),
    /// for this world's car.
    pub fn baseline(&self, name: &str) -> Result<Box<dyn Controller>, String> {
        let s = &self.config;
        match name {
            "pp" => Ok(Box::new(PurePursuit::new(&s.pure_pursuit, &s.vehicle))),
            "mpc" => Ok(Box::new(Mpc::new(&s.mpc, &s.vehicle))),
            other => Err(format!("unknown controller `{other}` (expected pp or mpc)")),
        }
    }

    /// A new episode of this world.
    pub fn episode(&self, spec: EpisodeSpec) -> Result<Episode, String> {
        Episode::new(&self.config, self.road.clone(), spec)
    }

    /// Run one episode to its end with a fresh controller state.
    pub fn drive(&self, spec: EpisodeSpec, controller: &mut dyn Controller) -> Result<Episode, String> {
        let mut ep = self.episode(spec)?;
        controller.reset();
        ep.run(controller);
        Ok(ep)
    }

    /// The closed-loop test episode (paper: S1 at 10 m/s).
    pub fn evaluation_spec(&self) -> EpisodeSpec {
        let e = &self.config.evaluation;
        EpisodeSpec { profile: e.profile.clone(), ..EpisodeSpec::constant(&e.section, e.speed) }
    }

    /// The validation episodes (from the road centre, undisturbed).
    pub fn validation_specs(&self) -> Vec<EpisodeSpec> {
        self.config
            .evaluation
            .validation
            .iter()
            .map(|v| EpisodeSpec { profile: v.profile.clone(), ..EpisodeSpec::constant(&v.section, v.speed) })
            .collect()
    }

    /// Metrics of a built-in baseline on the evaluation episode.
    pub fn evaluate_baseline(&self, name: &str) -> Result<EpisodeMetrics, String> {
        let mut c = self.baseline(name)?;
        Ok(self.drive(self.evaluation_spec(), c.as_mut())?.metrics())
    }
}
