//! The simulator's settings together with their built road: what every drive needs.

use crate::config::SimConfig;
use crate::control::Controller;
use crate::control::mpc::{Mpc, MpcModel};
use crate::control::pure_pursuit::PurePursuit;
use crate::episode::{Episode, EpisodeMetrics, EpisodeSpec};
use crate::road::Road;
use crate::vehicle::VehicleConfig;
use std::sync::Arc;

/// Settings plus road, shared (cheaply cloned) by episodes. (A further test's world is built
/// from [`SimConfig::test_config`]; the scenario's world keeps them.)
#[derive(Debug, Clone)]
pub struct World {
    pub config: SimConfig,
    pub road: Arc<Road>,
    /// What the baseline MPC plans on (`mpc.model`).
    pub mpc_plan: MpcPlan,
    /// What the collecting MPC plans on (`mpc.collect_model`, else `mpc.model`).
    pub collect_mpc_plan: MpcPlan,
    /// The car `nominal` names (the scenario's `[vehicle]`; `None`: this world's car), for the
    /// MPC variants driven as baselines (`mpc:MODEL`).
    pub nominal_car: Option<VehicleConfig>,
}

/// The car an MPC plans on, resolved from an [`MpcModel`] for one world.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MpcPlan {
    /// The car of its model when it is not the world's car (`None`: the true car).
    pub car: Option<VehicleConfig>,
    /// Whether it estimates the axle stiffnesses online from `car` as the prior.
    pub adaptive: bool,
}

impl MpcPlan {
    /// The plan of `model`, `nominal` (and the adaptive model's prior) being `nominal_car`.
    pub fn of(model: &MpcModel, nominal_car: &VehicleConfig) -> Self {
        match model {
            MpcModel::True => MpcPlan::default(),
            MpcModel::Nominal => MpcPlan { car: Some(nominal_car.clone()), adaptive: false },
            MpcModel::Preset(name) => MpcPlan { car: crate::vehicle::presets::preset(name), adaptive: false },
            MpcModel::Adaptive(None) => MpcPlan { car: Some(nominal_car.clone()), adaptive: true },
            MpcModel::Adaptive(Some(name)) => {
                MpcPlan { car: crate::vehicle::presets::preset(name), adaptive: true }
            }
        }
    }

    /// The MPC of this plan in `world`.
    fn build(&self, world: &World) -> Mpc {
        let s = &world.config;
        let car = self.car.as_ref().unwrap_or(&s.vehicle);
        if self.adaptive { Mpc::adaptive(&s.mpc, car) } else { Mpc::new(&s.mpc, car) }
    }
}

/// The built-in baseline controllers, by name.
pub const BASELINES: [&str; 2] = ["pp", "mpc"];

/// An MPC variant driven as a further baseline: `mpc:MODEL` (`mpc:adaptive`, `mpc:true`,
/// `mpc:nominal:PRESET`, ...), the MPC planning on the [`MpcModel`] `MODEL` names whatever
/// `mpc.model` says. `None` when `name` is not of that form; the error when `MODEL` is not a model.
pub fn mpc_variant(name: &str) -> Option<Result<MpcModel, String>> {
    let model = name.strip_prefix("mpc:")?;
    Some(MpcModel::try_from(model.to_string()).map_err(|e| format!("`{name}`: {e}")))
}

impl World {
    /// Build the road of checked settings. The error names the field.
    pub fn new(config: SimConfig) -> Result<Self, String> {
        let road =
            Road::from_config(&config.road).map_err(|(field, msg)| format!("field `{field}`: {msg}"))?;
        Ok(World {
            config,
            road: Arc::new(road),
            mpc_plan: MpcPlan::default(),
            collect_mpc_plan: MpcPlan::default(),
            nominal_car: None,
        })
    }

    /// This world with its MPCs planning on the cars `mpc.model` and `mpc.collect_model` name,
    /// `nominal` (and the adaptive model's prior) being `nominal_car` (the scenario's `[vehicle]`).
    pub fn with_mpc_models(mut self, nominal_car: &VehicleConfig) -> Self {
        let mpc = &self.config.mpc;
        self.mpc_plan = MpcPlan::of(&mpc.model, nominal_car);
        self.collect_mpc_plan = MpcPlan::of(mpc.collecting_model(), nominal_car);
        self.nominal_car = Some(nominal_car.clone());
        self
    }

    /// The MPC that collects the task stream, planning on what `mpc.collect_model` (else
    /// `mpc.model`) names.
    pub fn collecting_mpc(&self) -> Box<dyn Controller> {
        Box::new(self.collect_mpc_plan.build(self))
    }

    /// A built-in baseline controller by name: `pp` (pure pursuit) or `mpc` (dynamic MPC),
    /// for this world's car (the MPC planning on the car `mpc.model` names), or an MPC variant
    /// `mpc:MODEL` ([`mpc_variant`]).
    pub fn baseline(&self, name: &str) -> Result<Box<dyn Controller>, String> {
        let s = &self.config;
        if let Some(model) = mpc_variant(name) {
            let plan = MpcPlan::of(&model?, self.nominal_car.as_ref().unwrap_or(&s.vehicle));
            return Ok(Box::new(plan.build(self)));
        }
        match name {
            "pp" => Ok(Box::new(PurePursuit::new(&s.pure_pursuit, &s.vehicle))),
            "mpc" => Ok(Box::new(self.mpc_plan.build(self))),
            other => Err(format!("unknown controller `{other}` (expected pp, mpc or mpc:MODEL)")),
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

    /// Metrics of `controller` on the evaluation episode (from a fresh controller state).
    pub fn evaluate(&self, controller: &mut dyn Controller) -> Result<EpisodeMetrics, String> {
        Ok(self.drive(self.evaluation_spec(), controller)?.metrics())
    }
}
