//! A loaded scenario together with its built road: what every simulation needs.

use crate::control::Controller;
use crate::control::mpc::Mpc;
use crate::control::pure_pursuit::PurePursuit;
use crate::episode::{Episode, EpisodeMetrics, EpisodeSpec};
use crate::road::Road;
use crate::scenario::Scenario;
use std::sync::Arc;

/// Scenario plus road, shared (cheaply cloned) by episodes.
#[derive(Debug, Clone)]
pub struct World {
    pub scenario: Scenario,
    pub road: Arc<Road>,
    /// The further tests (`[[evaluation.tests]]`), each a world of its own (its road, its
    /// car) whose evaluation episode is the test; in the scenario's order.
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

/// A controller read from a file: `onnx:FILE` or `safetensors:FILE` (issue 20).
pub fn is_file_controller(name: &str) -> bool {
    ["onnx:", "safetensors:"].iter().any(|p| name.strip_prefix(p).is_some_and(|f| !f.is_empty()))
}

impl World {
    /// Build the road of a validated scenario. The error names the field.
    pub fn new(scenario: Scenario) -> Result<Self, String> {
        let road =
            Road::from_config(&scenario.road).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
        let tests = (0..scenario.evaluation.tests.len())
            .map(|i| {
                let (test, name) =
                    scenario.test_scenario(i).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
                Ok(TestWorld { name, world: World::new(test)? })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(World { scenario, road: Arc::new(road), tests: Arc::new(tests) })
    }

    /// A baseline controller by name: `pp` (pure pursuit), `mpc` (dynamic MPC), or a policy
    /// from a file, `onnx:FILE` or `safetensors:FILE` ([`crate::control::onnx`]), with this
    /// scenario's preview distance and the car's steering limit.
    pub fn baseline(&self, name: &str) -> Result<Box<dyn Controller>, String> {
        let s = &self.scenario;
        let (lookahead, max_steer) = (s.tasks.lookahead, s.vehicle.steering.max_angle);
        if let Some(path) = name.strip_prefix("onnx:") {
            return Ok(Box::new(crate::control::onnx::OnnxController::load(path, lookahead, max_steer)?));
        }
        if let Some(path) = name.strip_prefix("safetensors:") {
            let precision = s.learner.precision;
            return Ok(Box::new(crate::control::onnx::safetensors_controller(
                path, lookahead, max_steer, precision,
            )?));
        }
        match name {
            "pp" => Ok(Box::new(PurePursuit::new(&s.pure_pursuit, &s.vehicle))),
            "mpc" => Ok(Box::new(Mpc::new(&s.mpc, &s.vehicle))),
            other => {
                Err(format!("unknown controller `{other}` (expected pp, mpc, onnx:FILE or safetensors:FILE)"))
            }
        }
    }

    /// A new episode of this world.
    pub fn episode(&self, spec: EpisodeSpec) -> Result<Episode, String> {
        Episode::new(&self.scenario, self.road.clone(), spec)
    }

    /// Run one episode to its end with a fresh controller state.
    pub fn drive(&self, spec: EpisodeSpec, controller: &mut dyn Controller) -> Result<Episode, String> {
        let mut ep = self.episode(spec)?;
        controller.reset();
        ep.run(controller);
        Ok(ep)
    }

    /// The scenario's closed-loop test episode (paper: S1 at 10 m/s).
    pub fn evaluation_spec(&self) -> EpisodeSpec {
        let e = &self.scenario.evaluation;
        EpisodeSpec { profile: e.profile.clone(), ..EpisodeSpec::constant(&e.section, e.speed) }
    }

    /// The scenario's validation episodes (from the road centre, undisturbed).
    pub fn validation_specs(&self) -> Vec<EpisodeSpec> {
        self.scenario
            .evaluation
            .validation
            .iter()
            .map(|v| EpisodeSpec { profile: v.profile.clone(), ..EpisodeSpec::constant(&v.section, v.speed) })
            .collect()
    }

    /// Metrics of a baseline on the evaluation episode.
    pub fn evaluate_baseline(&self, name: &str) -> Result<EpisodeMetrics, String> {
        let mut c = self.baseline(name)?;
        Ok(self.drive(self.evaluation_spec(), c.as_mut())?.metrics())
    }

    /// Metrics of a baseline on each further test, by test name (the baseline built for the
    /// test's car).
    pub fn evaluate_baseline_tests(&self, name: &str) -> Result<Vec<(String, EpisodeMetrics)>, String> {
        self.tests.iter().map(|t| Ok((t.name.clone(), t.world.evaluate_baseline(name)?))).collect()
    }
}
