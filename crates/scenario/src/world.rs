//! A loaded scenario together with its simulator world: what every drive of an experiment
//! needs. [`World`] dereferences to the simulator's [`lpt_sim::world::World`] (road, episodes,
//! drives) and adds what needs the whole scenario: controllers read from files, and the task
//! stream's settings and seed for collection ([`StreamSource`]).

use crate::Scenario;
use lpt_collect::config::TaskStreamConfig;
use lpt_collect::history::HistorySpec;
use lpt_collect::tasks::StreamSource;
use lpt_sim::control::Controller;
use lpt_sim::episode::EpisodeMetrics;
use std::sync::Arc;

pub use lpt_sim::world::{BASELINES, mpc_variant};

/// Scenario plus its simulator world, shared (cheaply cloned) by episodes.
#[derive(Debug, Clone)]
pub struct World {
    pub scenario: Scenario,
    /// The simulator world of the scenario's road and car.
    pub sim: lpt_sim::world::World,
    /// The further tests (`[[evaluation.tests]]`), each a world of its own (its road, its
    /// car) whose evaluation episode is the test; in the scenario's order.
    pub tests: Arc<Vec<TestWorld>>,
    /// Per phase of the task stream (`[[tasks.phases]]`), the simulator world its runs are
    /// driven in: the phase's car on the road with the phase's friction. Empty without phases.
    pub phases: Arc<Vec<lpt_sim::world::World>>,
}

/// One further test, made drivable.
#[derive(Debug, Clone)]
pub struct TestWorld {
    pub name: String,
    pub world: World,
}

impl std::ops::Deref for World {
    type Target = lpt_sim::world::World;
    fn deref(&self) -> &Self::Target {
        &self.sim
    }
}

/// A controller read from a file: `onnx:FILE` or `safetensors:FILE`.
pub fn is_file_controller(name: &str) -> bool {
    ["onnx:", "safetensors:"].iter().any(|p| name.strip_prefix(p).is_some_and(|f| !f.is_empty()))
}

impl World {
    /// Build the road (and each further test's world) of a validated scenario. The error
    /// names the field.
    pub fn new(scenario: Scenario) -> Result<Self, String> {
        let tests = (0..scenario.evaluation.tests.len())
            .map(|i| {
                let (test, name) =
                    scenario.test_scenario(i).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
                let mut world = World::new(test)?;
                world.sim = world.sim.with_mpc_models(&scenario.vehicle);
                Ok(TestWorld { name, world })
            })
            .collect::<Result<Vec<_>, String>>()?;
        let sim = lpt_sim::world::World::new(scenario.sim())?.with_mpc_models(&scenario.vehicle);
        let phases = (0..scenario.tasks.phases.len())
            .map(
                |i| Ok(lpt_sim::world::World::new(scenario.phase_sim(i))?.with_mpc_models(&scenario.vehicle)),
            )
            .collect::<Result<Vec<_>, String>>()?;
        Ok(World { scenario, sim, tests: Arc::new(tests), phases: Arc::new(phases) })
    }

    /// A baseline controller by name: `pp` (pure pursuit), `mpc` (dynamic MPC), or a policy
    /// from a file, `onnx:FILE` or `safetensors:FILE` ([`lpt_interchange::file_policy`]), with
    /// this scenario's preview distance and the car's steering limit.
    pub fn baseline(&self, name: &str) -> Result<Box<dyn Controller>, String> {
        let s = &self.scenario;
        let (lookahead, max_steer) = (s.tasks.lookahead, s.vehicle.steering.max_angle);
        if let Some(path) = name.strip_prefix("onnx:") {
            return Ok(Box::new(lpt_interchange::file_policy::OnnxController::load(
                path,
                lookahead,
                max_steer,
                self.history_spec(),
            )?));
        }
        if let Some(path) = name.strip_prefix("safetensors:") {
            let precision = s.learner.precision;
            return Ok(Box::new(lpt_interchange::file_policy::safetensors_controller(
                path,
                lookahead,
                max_steer,
                precision,
                self.history_spec(),
            )?));
        }
        match name {
            "pp" | "mpc" => self.sim.baseline(name),
            other if other.starts_with("mpc:") => self.sim.baseline(name),
            other => Err(format!(
                "unknown controller `{other}` (expected pp, mpc, mpc:MODEL, onnx:FILE or safetensors:FILE)"
            )),
        }
    }

    /// The history the policy's inputs carry on this world (`learner.inputs`, [`HistorySpec`]):
    /// its residuals are against the scenario's own car (the nominal car), on every test and
    /// phase alike.
    pub fn history_spec(&self) -> HistorySpec {
        let s = &self.scenario;
        let nominal = self.sim.nominal_car.as_ref().unwrap_or(&s.vehicle);
        HistorySpec {
            inputs: s.learner.inputs,
            steps: s.learner.history_steps,
            period: s.simulation.control_period,
            nominal: lpt_sim::vehicle::bicycle::LinearBicycle::from_config(nominal),
        }
    }

    /// Metrics of a baseline on the evaluation episode.
    pub fn evaluate_baseline(&self, name: &str) -> Result<EpisodeMetrics, String> {
        self.evaluate(self.baseline(name)?.as_mut())
    }

    /// Metrics of a baseline on each further test, by test name (the baseline built for the
    /// test's car).
    pub fn evaluate_baseline_tests(&self, name: &str) -> Result<Vec<(String, EpisodeMetrics)>, String> {
        self.tests.iter().map(|t| Ok((t.name.clone(), t.world.evaluate_baseline(name)?))).collect()
    }
}

impl StreamSource for World {
    fn world(&self) -> &lpt_sim::world::World {
        &self.sim
    }
    fn run_world(&self, run: &lpt_collect::tasks::RunSpec) -> &lpt_sim::world::World {
        run.phase.as_ref().and_then(|p| self.phases.get(p.index)).unwrap_or(&self.sim)
    }
    fn stream(&self) -> &TaskStreamConfig {
        &self.scenario.tasks
    }
    fn seed(&self) -> u64 {
        self.scenario.seed
    }
    fn history(&self) -> HistorySpec {
        self.history_spec()
    }
}
