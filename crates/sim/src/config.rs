//! The simulator's settings as one value: the road, the car, the timing, the speed controller,
//! the failure rules, both baselines' settings and the closed-loop test drives. A scenario holds
//! these beside the collection's and the learner's settings ([`SimConfig`] is its simulator
//! part); each checks itself, and [`SimConfig::check`] checks them in the scenario's order.

use crate::control::mpc::MpcConfig;
use crate::control::pure_pursuit::PurePursuitConfig;
use crate::episode::{FailureConfig, SimulationConfig, check_profile, check_speed};
use crate::road::{Road, RoadConfig, SectionConfig};
use crate::vehicle::VehicleConfig;
use crate::vehicle::speed::SpeedControlConfig;
use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

/// Everything the simulator needs: what a [`crate::world::World`] is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    pub road: RoadConfig,
    pub vehicle: VehicleConfig,
    pub simulation: SimulationConfig,
    pub speed_control: SpeedControlConfig,
    pub failure: FailureConfig,
    pub pure_pursuit: PurePursuitConfig,
    pub mpc: MpcConfig,
    pub evaluation: EvaluationConfig,
}

/// Most further tests (`[[evaluation.tests]]`) a scenario may have.
pub const MAX_TESTS: usize = 64;

/// The closed-loop test episode (paper: S1 at 10 m/s).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EvaluationConfig {
    pub section: String,
    pub speed: f64,
    /// Speed profile name, see [`crate::episode::SpeedProfile`].
    pub profile: String,
    /// Closed-loop validation drives after each task (optional): episodes on the training
    /// sections at speeds and profiles outside the stream, used to choose settings without
    /// looking at the test section.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub validation: Vec<ValidationDrive>,
    /// Further closed-loop tests after each task (`[[evaluation.tests]]`): other
    /// sections, speeds, roads and cars, reported beside the main test above.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tests: Vec<TestDrive>,
    /// MPC variants driven beside `pp` and `mpc` on the evaluation and every further test
    /// (`baselines = ["mpc:adaptive", "mpc:true"]`, see [`crate::world::mpc_variant`]): the
    /// stale, true and adaptive MPC side by side whatever `mpc.model` is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub baselines: Vec<String>,
}

/// One further closed-loop test: a stretch of a road at a speed, with a car.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TestDrive {
    /// Its name in results, summaries and the Tasks pane (unique among the tests).
    pub name: String,
    /// Another road (`road = { source = { csv = "..." } }`, or waypoints); absent: this
    /// scenario's road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road: Option<RoadConfig>,
    /// A section of the test's road, by name ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section: Option<String>,
    /// ... or an arc-length range `[start, end]` of it, m. Neither: the whole road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// Reference speed, m/s.
    pub speed: f64,
    /// Speed profile name, see [`crate::episode::SpeedProfile`] (default `constant`).
    #[serde(default = "constant_profile")]
    pub profile: String,
    /// Another car (a table, or `vehicle = "preset"`); absent: this scenario's car.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleConfig>,
    /// The road's relative friction on this test (over the road's and its sections' own);
    /// absent: the test road's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
}

/// The default speed profile of a test.
fn constant_profile() -> String {
    "constant".into()
}

/// One closed-loop validation episode.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ValidationDrive {
    pub section: String,
    pub speed: f64,
    /// Speed profile name, see [`crate::episode::SpeedProfile`].
    pub profile: String,
}

impl SimConfig {
    /// Range checks of every part, in the order a scenario lists them: road, vehicle,
    /// simulation, speed control, failure, pure pursuit, MPC, evaluation (its validation drives
    /// and further tests, each test built as [`SimConfig::test_config`] builds it).
    pub fn check(&self, c: &mut Checker) {
        self.road.check(c, "road");
        self.vehicle.check(c, "vehicle");
        self.simulation.check(c);
        self.speed_control.check(c);
        self.failure.check(c);
        self.pure_pursuit.check(c);
        self.mpc.check(c);
        let e = &self.evaluation;
        self.road.check_section(c, &e.section, "evaluation.section");
        check_speed(c, e.speed, "evaluation.speed");
        check_profile(c, &e.profile, "evaluation.profile");
        for (i, v) in e.validation.iter().enumerate() {
            self.road.check_section(c, &v.section, &format!("evaluation.validation[{i}].section"));
            check_speed(c, v.speed, &format!("evaluation.validation[{i}].speed"));
            check_profile(c, &v.profile, &format!("evaluation.validation[{i}].profile"));
        }
        for (i, t) in e.tests.iter().enumerate() {
            let field = format!("evaluation.tests[{i}]");
            c.check(!t.name.is_empty(), &format!("{field}.name"), "must not be empty");
            if e.tests.iter().take(i).any(|o| o.name == t.name) {
                c.fail(&format!("{field}.name"), &format!("duplicate test name `{}`", t.name));
            }
            check_speed(c, t.speed, &format!("{field}.speed"));
            check_profile(c, &t.profile, &format!("{field}.profile"));
            if let Some(v) = &t.vehicle {
                v.check(c, &format!("{field}.vehicle"));
            }
            if let Some(f) = t.friction {
                crate::road::check_friction(c, f, &format!("{field}.friction"));
            }
            if !c.failed()
                && let Err((f, m)) = self.test_config(i)
            {
                c.fail(&f, &m);
            }
        }
        c.check(e.tests.len() <= MAX_TESTS, "evaluation.tests", &format!("at most {MAX_TESTS} tests"));
        for (i, b) in e.baselines.iter().enumerate() {
            let field = format!("evaluation.baselines[{i}]");
            match crate::world::mpc_variant(b) {
                None => c.fail(&field, &format!("`{b}`: expected mpc:MODEL (pp and mpc are always driven)")),
                Some(Err(m)) => c.fail(&field, &m),
                Some(Ok(_)) if e.baselines.iter().take(i).any(|o| o == b) => {
                    c.fail(&field, &format!("`{b}` is named twice"))
                }
                Some(Ok(_)) => {}
            }
        }
    }

    /// The settings further test `i` drives: these with the test's road (its stretch added as
    /// a section when it is a range or the whole road) and car, the evaluation the test,
    /// without further tests or validation drives. Also the test's name. Errors name the field.
    pub fn test_config(&self, i: usize) -> Result<(SimConfig, String), (String, String)> {
        let field = format!("evaluation.tests[{i}]");
        let t = self.evaluation.tests.get(i).ok_or_else(|| (field.clone(), "no such test".to_string()))?;
        let mut road = t.road.clone().unwrap_or_else(|| self.road.clone());
        let built = Road::from_config(&road).map_err(|(f, m)| (format!("{field}.{f}"), m))?;
        let section = match (&t.section, t.range) {
            (Some(_), Some(_)) => {
                return Err((format!("{field}.range"), "give a section or a range, not both".into()));
            }
            (Some(name), None) => {
                if built.section(name).is_none() {
                    let known: Vec<&str> = road.sections.iter().map(|s| s.name.as_str()).collect();
                    let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
                    return Err((
                        format!("{field}.section"),
                        format!("unknown section `{name}` of the test's road (known: {known})"),
                    ));
                }
                name.clone()
            }
            (None, range) => {
                let length = built.length();
                let [start, end] = range.unwrap_or([0.0, length]);
                if !(start.is_finite()
                    && end.is_finite()
                    && 0.0 <= start
                    && start < end
                    && end <= length + 1e-9)
                {
                    return Err((
                        format!("{field}.range"),
                        format!(
                            "[{start}, {end}] must satisfy 0 <= start < end <= {length:.3} m (the road's length)"
                        ),
                    ));
                }
                let name = format!("{} (test)", t.name);
                road.sections.retain(|s| s.name != name);
                road.sections.push(SectionConfig {
                    name: name.clone(),
                    start,
                    end: end.min(length),
                    friction: None,
                });
                name
            }
        };
        let evaluation = EvaluationConfig {
            section,
            speed: t.speed,
            profile: t.profile.clone(),
            validation: Vec::new(),
            tests: Vec::new(),
            baselines: Vec::new(),
        };
        if let Some(f) = t.friction {
            road.friction = Some(f);
            road.sections.iter_mut().for_each(|s| s.friction = None);
        }
        let vehicle = t.vehicle.clone().unwrap_or_else(|| self.vehicle.clone());
        Ok((SimConfig { road, vehicle, evaluation, ..self.clone() }, t.name.clone()))
    }
}
