//! Scenario files: every setting of an experiment in one TOML document, assembled from the
//! settings each subsystem owns (the simulator's [`SimConfig`], the task stream's
//! [`TaskStreamConfig`], the learner's [`LearnerConfig`]), and the [`world`] built from it.
//!
//! A scenario is loaded with [`Scenario::from_toml_str`] (or [`Scenario::load`]). Unknown keys
//! are rejected, every value is range-checked, and every error names the file, the
//! `line:column` and the dotted field path (for example `vehicle.tyre.mu`). The schema is
//! documented field by field in `scenarios/README.md`.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI
//! gate); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use serde::{Deserialize, Serialize};

pub mod adaptation;
pub mod world;

use lpt_base::settings::Checker;
use lpt_collect::config::TaskStreamConfig;
use lpt_learn::config::LearnerConfig;
use lpt_learn::strategy::Method;
use lpt_sim::config::{EvaluationConfig, SimConfig};
use lpt_sim::control::mpc::MpcConfig;
use lpt_sim::control::pure_pursuit::PurePursuitConfig;
use lpt_sim::episode::{FailureConfig, SimulationConfig};
use lpt_sim::road::{RoadConfig, SectionConfig};
use lpt_sim::vehicle::VehicleConfig;
use lpt_sim::vehicle::speed::SpeedControlConfig;
use std::path::Path;

/// The built-in default scenario (`scenarios/paper.toml`), embedded so `lpt` works anywhere.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");
/// The paper's experiment under its strict protocol (`scenarios/paper-strict.toml`): no
/// excitation beyond the initial lateral offsets.
pub const PAPER_STRICT_TOML: &str = include_str!("../../../scenarios/paper-strict.toml");
/// The small scenario used by fast tests (`scenarios/quick.toml`).
pub const QUICK_TOML: &str = include_str!("../../../scenarios/quick.toml");

/// The evaluated memory's rules of every result before the validated rules, written out.
pub const HIGHEST_EVAL_RULES: &str =
    "memory_full = \"highest-eval\"\nmemory_offer = \"stream\"\nmemory_eval = \"steering-effort\"\n";

/// The names of the built-in scenarios, in [`built_in`]'s order.
pub const BUILT_IN_NAMES: [&str; 16] = [
    "paper",
    "paper-strict",
    "paper-highest-eval",
    "paper-strict-highest-eval",
    "paper-linear",
    "paper-strict-linear",
    "paper-highest-eval-linear",
    "paper-strict-highest-eval-linear",
    "quick",
    "quick-linear",
    "adapt-wet",
    "adapt-wet-control",
    "adapt-wet-alone",
    "adapt-load",
    "adapt-load-control",
    "adapt-load-alone",
];

/// The linear-in-load tyres of the paper's car, as every result before the load-sensitive
/// tyres used them: the `-linear` built-ins put them back.
pub const PAPER_LINEAR_TYRES: &str = "[vehicle.tyre_front]
b = 10.0
c = 1.9
e = 0.97
mu = 1.0

[vehicle.tyre_rear]
b = 12.0
c = 1.9
e = 0.97
mu = 1.0

";

/// The learner's settings that validation chose on the linear-in-load tyres where it chose
/// otherwise on the load-sensitive ones (docs/results.md, "Choosing settings by validation").
pub const LINEAR_PLANT_LEARNER: &str = "memory_batch = 64\nmemory_eval = \"label-deviation\"\n";

/// `toml` (a scenario named `name`) renamed `new_name`, on the plant of every result before the
/// load-sensitive tyres: its tyre tables (from `[vehicle.tyre_front]` to `[vehicle.steering]`,
/// and the comment above them) replaced by [`PAPER_LINEAR_TYRES`], and its learner settings
/// [`LINEAR_PLANT_LEARNER`] (appended, `[learner]` being the last table, as in every shipped
/// scenario).
pub fn with_linear_tyres(toml: &str, name: &str, new_name: &str) -> String {
    let renamed = toml.replacen(&format!("name = \"{name}\""), &format!("name = \"{new_name}\""), 1);
    let start =
        renamed.find("# Load-sensitive magic-formula tyres").or_else(|| renamed.find("[vehicle.tyre_front]"));
    let linear = match (start, renamed.find("[vehicle.steering]")) {
        (Some(a), Some(b)) if a < b => format!("{}{PAPER_LINEAR_TYRES}{}", &renamed[..a], &renamed[b..]),
        _ => renamed,
    };
    let is_learner_key = |line: &str| {
        let key = line.split('=').next().unwrap_or("").trim();
        matches!(key, "memory_batch" | "memory_eval")
    };
    let mut out: String = linear.lines().filter(|l| !is_learner_key(l)).flat_map(|l| [l, "\n"]).collect();
    out.push_str(LINEAR_PLANT_LEARNER);
    out
}

/// A built-in scenario by name: its TOML and where it comes from (for error messages).
/// `paper-highest-eval` and `paper-strict-highest-eval` are `paper` and `paper-strict` with the
/// evaluated memory's rules of every result before the validated ones ([`HIGHEST_EVAL_RULES`]), so that
/// verdict stays reproducible.
pub fn built_in(name: &str) -> Option<(std::borrow::Cow<'static, str>, &'static str)> {
    Some(match name {
        "paper" => (PAPER_TOML.into(), "scenarios/paper.toml (built in)"),
        "paper-strict" => (PAPER_STRICT_TOML.into(), "scenarios/paper-strict.toml (built in)"),
        "quick" => (QUICK_TOML.into(), "scenarios/quick.toml (built in)"),
        "quick-linear" => (
            with_linear_tyres(QUICK_TOML, "quick", name).into(),
            "scenarios/quick.toml on the linear-in-load tyres (built in)",
        ),
        "paper-highest-eval" => (
            with_highest_eval_rules(PAPER_TOML, "paper", name).into(),
            "scenarios/paper.toml + the evaluated memory's earlier rules (built in)",
        ),
        "paper-strict-highest-eval" => (
            with_highest_eval_rules(PAPER_STRICT_TOML, "paper-strict", name).into(),
            "scenarios/paper-strict.toml + the evaluated memory's earlier rules (built in)",
        ),
        "paper-linear" => (
            with_linear_tyres(PAPER_TOML, "paper", name).into(),
            "scenarios/paper.toml on the linear-in-load tyres (built in)",
        ),
        "paper-strict-linear" => (
            with_linear_tyres(PAPER_STRICT_TOML, "paper-strict", name).into(),
            "scenarios/paper-strict.toml on the linear-in-load tyres (built in)",
        ),
        "paper-highest-eval-linear" => (
            with_highest_eval_rules(&with_linear_tyres(PAPER_TOML, "paper", name), name, name).into(),
            "scenarios/paper.toml + the evaluated memory's earlier rules, on the linear-in-load tyres (built in)",
        ),
        "paper-strict-highest-eval-linear" => (
            with_highest_eval_rules(&with_linear_tyres(PAPER_STRICT_TOML, "paper-strict", name), name, name)
                .into(),
            "scenarios/paper-strict.toml + the evaluated memory's earlier rules, on the linear-in-load tyres (built in)",
        ),
        n if adaptation::NAMES.contains(&n) => (
            adaptation::adaptation_scenario(PAPER_TOML, name)?.into(),
            "scenarios/paper.toml with phases of its stream on a changed plant (built in, crates/scenario/src/adaptation.rs)",
        ),
        _ => return None,
    })
}

/// `toml` (a scenario named `name`) renamed `new_name`, with its evaluated-memory rules
/// replaced by [`HIGHEST_EVAL_RULES`]. `[learner]` must be its last table (as in every shipped
/// scenario), so the keys appended land in it.
pub fn with_highest_eval_rules(toml: &str, name: &str, new_name: &str) -> String {
    let renamed = toml.replacen(&format!("name = \"{name}\""), &format!("name = \"{new_name}\""), 1);
    let is_rule = |line: &str| {
        let key = line.split('=').next().unwrap_or("").trim();
        matches!(key, "memory_full" | "memory_offer" | "memory_eval")
    };
    let mut out: String = renamed.lines().filter(|l| !is_rule(l)).flat_map(|l| [l, "\n"]).collect();
    out.push_str(HIGHEST_EVAL_RULES);
    out
}

/// A whole experiment: road, vehicle, controllers, episodes, task stream, learner, seed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, reported in results.
    pub name: String,
    /// Master seed: every random number of an experiment derives from it.
    pub seed: u64,
    pub road: RoadConfig,
    pub vehicle: VehicleConfig,
    pub simulation: SimulationConfig,
    pub speed_control: SpeedControlConfig,
    pub failure: FailureConfig,
    pub pure_pursuit: PurePursuitConfig,
    pub mpc: MpcConfig,
    pub evaluation: EvaluationConfig,
    pub tasks: TaskStreamConfig,
    pub learner: LearnerConfig,
}

/// A scenario error that names where it is: file, line, column and field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: field `{field}`: {message}")]
    Invalid { file: String, line: usize, column: usize, field: String, message: String },
}

impl Scenario {
    /// The embedded default scenario (`scenarios/paper.toml`).
    pub fn paper() -> Self {
        #[expect(clippy::expect_used, reason = "the embedded file is tested (scenario::tests)")]
        Self::from_toml_str(PAPER_TOML, "scenarios/paper.toml").expect("embedded paper.toml is valid")
    }

    /// The embedded quick scenario (`scenarios/quick.toml`).
    pub fn quick() -> Self {
        #[expect(clippy::expect_used, reason = "the embedded file is tested (scenario::tests)")]
        Self::from_toml_str(QUICK_TOML, "scenarios/quick.toml").expect("embedded quick.toml is valid")
    }

    /// The quick scenario on the linear-in-load tyres of every result before the load-sensitive
    /// ones (the built-in `quick-linear`).
    pub fn quick_linear() -> Self {
        let toml = with_linear_tyres(QUICK_TOML, "quick", "quick-linear");
        #[expect(clippy::expect_used, reason = "the embedded file is tested (scenario::tests)")]
        Self::from_toml_str(&toml, "scenarios/quick.toml").expect("embedded quick.toml is valid")
    }

    /// Seed-independent fingerprint of the scenario: FNV-1a 64 ([`lpt_base::seed::fnv1a64`]) of
    /// the canonical `serde_json` serialisation (fields in declaration order) of a copy with
    /// `seed = 0`, as 16 lower-case hex digits. Two experiments are comparable across seeds
    /// when their hashes are equal.
    pub fn seedless_hash(&self) -> String {
        let canonical = Scenario { seed: 0, ..self.clone() };
        #[expect(clippy::expect_used, reason = "plain data with string keys always serialises")]
        let json = serde_json::to_string(&canonical).expect("a scenario serialises");
        format!("{:016x}", lpt_base::seed::fnv1a64(json.as_bytes()))
    }

    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Io { file: file.clone(), source })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate TOML text; `file` names the source in errors, and road files
    /// (`source`) are read relative to its folder. Vehicle presets are expanded first.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let invalid = |field: &str, message: String| {
            let (line, column) = locate_field(text, field);
            ScenarioError::Invalid { file: file.to_string(), line, column, field: field.to_string(), message }
        };
        let mut scenario = Self::parse(text, file)?;
        let base = Path::new(file).parent().unwrap_or(Path::new(""));
        lpt_sim::road::source::resolve(&mut scenario.road, base).map_err(|m| invalid("road.source", m))?;
        for (i, t) in scenario.evaluation.tests.iter_mut().enumerate() {
            if let Some(road) = &mut t.road {
                lpt_sim::road::source::resolve(road, base)
                    .map_err(|m| invalid(&format!("evaluation.tests[{i}].road.source"), m))?;
            }
        }
        scenario.validate().map_err(|(field, message)| invalid(&field, message))?;
        Ok(scenario)
    }

    /// Deserialise TOML text (presets expanded), without reading road files or validating.
    fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let deserializer = toml::Deserializer::parse(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ScenarioError::Invalid {
                file: file.to_string(),
                line,
                column,
                field: "(syntax)".into(),
                message: e.message().trim().to_string(),
            }
        })?;
        let located = |e: serde_path_to_error::Error<toml::de::Error>| {
            let field = e.path().to_string();
            let inner = e.inner();
            let (line, column) = match inner.span() {
                Some(s) => line_col(text, s.start),
                None => locate_field(text, &field),
            };
            ScenarioError::Invalid {
                file: file.to_string(),
                line,
                column,
                field,
                message: inner.message().trim().to_string(),
            }
        };
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError::Invalid {
            file: file.to_string(),
            line: 1,
            column: 1,
            field: "(syntax)".into(),
            message: e.message().trim().to_string(),
        })?;
        let folder = Path::new(file).parent().unwrap_or(Path::new(""));
        let expanded = expand_presets(&mut table, folder).map_err(|(field, message)| {
            let (line, column) = locate_field(text, &field);
            ScenarioError::Invalid { file: file.to_string(), line, column, field, message }
        })?;
        if expanded {
            // Spans are gone with the expansion: errors are located by their field's name.
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(located)
        } else {
            serde_path_to_error::deserialize(deserializer).map_err(located)
        }
    }

    /// Range checks: each subsystem's settings check themselves, in the order the scenario
    /// lists them ([`SimConfig::check`], [`TaskStreamConfig::check`],
    /// [`LearnerConfig::check`]), then the bounds on what they multiply to (the plan's size,
    /// the network's, GEM's store), so that `lpt scenario check` refuses what `lpt run` could
    /// not allocate. Returns the dotted field path and a message for the first bad value.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut c = Checker::default();
        self.sim().check(&mut c);
        self.tasks.check(&mut c, &self.road, self.simulation.control_period);
        self.learner.check(&mut c, Method::parse);
        for (i, ph) in self.tasks.phases.iter().enumerate() {
            if let Some(test) = &ph.test
                && !self.evaluation.tests.iter().any(|t| t.name == *test)
            {
                let known: Vec<&str> = self.evaluation.tests.iter().map(|t| t.name.as_str()).collect();
                let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
                c.fail(&format!("tasks.phases[{i}].test"), &format!("no test `{test}` (the tests: {known})"));
            }
        }
        if !c.failed() {
            self.check_method_settings(&mut c);
        }
        if !c.failed() {
            self.learner.check_size(&mut c);
            self.tasks.check_size(&mut c, &self.road, self.simulation.control_period);
            let (params, runs) = (self.network_parameters(), self.planned_runs());
            for m in self.learner.methods.iter().filter_map(|name| Method::parse(name).ok()) {
                m.strategy().check_resources(params, runs, &mut c);
            }
        }
        c.done()
    }

    /// Each method's settings (`[learner.method_settings.NAME]`), checked by its strategy:
    /// those of every listed method (also when it has none) and of every table given, whose
    /// name must be a method's.
    fn check_method_settings(&self, c: &mut Checker) {
        let l = &self.learner;
        let named = l.methods.iter().chain(l.method_settings.keys().filter(|k| !l.methods.contains(k)));
        for name in named {
            let field = format!("learner.method_settings.{name}");
            match Method::parse(name) {
                Ok(m) => m.strategy().check_settings(l.method_settings.get(name), c, &field),
                Err(e) => c.fail(&field, &e),
            }
        }
    }

    /// The simulator's part of the scenario as phase `i` of the task stream drives it: the
    /// phase's car (or the scenario's) on the road with the phase's friction. Without such a
    /// phase, [`Scenario::sim`].
    pub fn phase_sim(&self, i: usize) -> SimConfig {
        let mut sim = self.sim();
        if let Some(phase) = self.tasks.phases.get(i) {
            sim.road = phase.road(&self.road);
            if let Some(v) = &phase.vehicle {
                sim.vehicle = v.clone();
            }
        }
        sim
    }

    /// The simulator's part of the scenario.
    pub fn sim(&self) -> SimConfig {
        SimConfig {
            road: self.road.clone(),
            vehicle: self.vehicle.clone(),
            simulation: self.simulation.clone(),
            speed_control: self.speed_control.clone(),
            failure: self.failure.clone(),
            pure_pursuit: self.pure_pursuit.clone(),
            mpc: self.mpc.clone(),
            evaluation: self.evaluation.clone(),
        }
    }

    /// Parameters of the policy network ([`LearnerConfig::network_parameters`]).
    pub fn network_parameters(&self) -> usize {
        self.learner.network_parameters()
    }

    /// Runs the task plan holds ([`TaskStreamConfig::planned_runs`]).
    pub fn planned_runs(&self) -> usize {
        self.tasks.planned_runs()
    }

    /// Samples the task plan makes at its reference speeds
    /// ([`TaskStreamConfig::planned_samples`]).
    pub fn planned_samples(&self) -> f64 {
        self.tasks.planned_samples(&self.road, self.simulation.control_period)
    }

    /// The section with this name.
    pub fn section(&self, name: &str) -> Option<&SectionConfig> {
        self.road.section(name)
    }

    /// The scenario further test `i` drives: this one with the test's road, car and evaluation
    /// ([`SimConfig::test_config`]), without further tests or validation drives. Also the
    /// test's name. Errors name the field.
    pub fn test_scenario(&self, i: usize) -> Result<(Scenario, String), (String, String)> {
        let (sim, name) = self.sim().test_config(i)?;
        let SimConfig { road, vehicle, evaluation, .. } = sim;
        Ok((Scenario { road, vehicle, evaluation, ..self.clone() }, name))
    }
}

/// Expand vehicle presets in place: `vehicle = "name"`, or a `vehicle` table with
/// `preset = "name"` and fields that override the preset's (tables merged key by key), at the
/// top level and in each `[[evaluation.tests]]`; then tyre tables that name a property file
/// (`tir = "FILE"`, read relative to `folder`). A tyre table of the overrides that names its
/// own `model`, `preset` or `tir` replaces the preset's tyre instead of merging into it.
/// Returns whether anything was expanded; an unknown name is an error on its field.
fn expand_presets(doc: &mut toml::Table, folder: &Path) -> Result<bool, (String, String)> {
    let mut expanded = expand_vehicle(doc, "vehicle", folder)?;
    if let Some(toml::Value::Table(evaluation)) = doc.get_mut("evaluation")
        && let Some(toml::Value::Array(tests)) = evaluation.get_mut("tests")
    {
        for (i, t) in tests.iter_mut().enumerate() {
            if let toml::Value::Table(t) = t {
                expanded |= expand_vehicle(t, &format!("evaluation.tests[{i}].vehicle"), folder)?;
            }
        }
    }
    let base = doc.get("vehicle").cloned();
    if let Some(toml::Value::Table(tasks)) = doc.get_mut("tasks")
        && let Some(toml::Value::Array(phases)) = tasks.get_mut("phases")
    {
        for (i, p) in phases.iter_mut().enumerate() {
            if let toml::Value::Table(p) = p {
                let field = format!("tasks.phases[{i}].vehicle");
                expanded |= overlay_on_base(p, base.as_ref());
                expanded |= expand_vehicle(p, &field, folder)?;
            }
        }
    }
    Ok(expanded)
}

/// A phase's `vehicle` table without a `preset` is a set of overrides of the scenario's
/// `[vehicle]` (`base`): replace it by `base` with them merged in (a tyre table that chooses
/// its own tyre replaces the base's). Returns whether it did.
fn overlay_on_base(table: &mut toml::Table, base: Option<&toml::Value>) -> bool {
    let (Some(toml::Value::Table(overrides)), Some(base)) = (table.get("vehicle"), base) else {
        return false;
    };
    if overrides.contains_key("preset") {
        return false;
    }
    let mut value = base.clone();
    if let Some(b) = value.as_table_mut() {
        b.remove("preset");
        for name in TYRES {
            if overrides.get(name).is_some_and(chooses_its_tyre) {
                b.remove(name);
            }
        }
    }
    merge(&mut value, toml::Value::Table(overrides.clone()));
    table.insert("vehicle".into(), value);
    true
}

/// The tyre tables of a vehicle table.
const TYRES: [&str; 2] = ["tyre_front", "tyre_rear"];

/// Whether a tyre table chooses its own tyre (`model`, `preset` or `tir`) rather than adjusting
/// the one it overrides.
fn chooses_its_tyre(t: &toml::Value) -> bool {
    t.as_table().is_some_and(|t| ["model", "preset", "tir"].iter().any(|k| t.contains_key(*k)))
}

/// Replace the tyre tables of `vehicle` that name a `.tir` file by the file's magic-formula
/// tyre, the table's other fields overriding it. `field` names the vehicle in errors.
fn expand_tir(vehicle: &mut toml::Table, field: &str, folder: &Path) -> Result<bool, (String, String)> {
    let mut expanded = false;
    for name in TYRES {
        let Some(toml::Value::Table(t)) = vehicle.get(name) else { continue };
        let Some(tir) = t.get("tir") else { continue };
        let at = format!("{field}.{name}.tir");
        let Some(path) = tir.as_str() else { return Err((at, "must be a file name".into())) };
        let full = folder.join(path);
        let text = std::fs::read_to_string(&full)
            .map_err(|e| (at.clone(), format!("{}: cannot read: {e}", full.display())))?;
        let tyre = lpt_sim::vehicle::tir::read_tir(&text, path).map_err(|m| (at.clone(), m))?;
        let mut overrides = t.clone();
        overrides.remove("tir");
        let mut value = toml::Value::try_from(lpt_sim::vehicle::TyreConfig::MagicFormula(tyre))
            .map_err(|e| (at.clone(), e.to_string()))?;
        merge(&mut value, toml::Value::Table(overrides));
        vehicle.insert(name.into(), value);
        expanded = true;
    }
    Ok(expanded)
}

/// [`expand_presets`] for the `vehicle` key of one table; `field` names it in errors.
fn expand_vehicle(table: &mut toml::Table, field: &str, folder: &Path) -> Result<bool, (String, String)> {
    let (name, overrides) = match table.get_mut("vehicle") {
        Some(toml::Value::String(name)) => (name.clone(), toml::Table::new()),
        Some(toml::Value::Table(t)) => match t.get("preset") {
            Some(toml::Value::String(name)) => (name.clone(), t.clone()),
            Some(_) => return Err((format!("{field}.preset"), "must be a preset name".into())),
            None => return expand_tir(t, field, folder),
        },
        _ => return Ok(false),
    };
    let Some(preset) = lpt_sim::vehicle::presets::preset(&name) else {
        let known = lpt_sim::vehicle::presets::names();
        return Err((field.to_string(), format!("unknown vehicle preset `{name}` (known: {known})")));
    };
    let mut value = toml::Value::try_from(preset).map_err(|e| (field.to_string(), e.to_string()))?;
    if let Some(base) = value.as_table_mut() {
        for name in TYRES {
            if overrides.get(name).is_some_and(chooses_its_tyre) {
                base.remove(name);
            }
        }
    }
    merge(&mut value, toml::Value::Table(overrides));
    if let Some(vehicle) = value.as_table_mut() {
        expand_tir(vehicle, field, folder)?;
    }
    table.insert("vehicle".into(), value);
    Ok(true)
}

/// Overlay `over` on `base`: tables key by key (recursively), any other value replaces.
fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
    (line, column)
}

/// Split a dotted field path such as `road.sections[2].end` into segments `road`, `sections[2]`, `end`.
fn path_segments(path: &str) -> Vec<String> {
    path.split('.').filter(|s| !s.is_empty()).map(str::to_string).collect()
}

/// Segment without its index: `sections[2]` -> `sections`.
fn base_name(seg: &str) -> &str {
    seg.split('[').next().unwrap_or(seg)
}

/// Find the line and column of a field in TOML text by following table headers and keys.
///
/// Handles `[table]`, `[[array.of.tables]]` (counting elements) and `key = value` lines, which is
/// what scenario files use. Returns the best (longest) match, or (1, 1).
fn locate_field(text: &str, field: &str) -> (usize, usize) {
    let want = path_segments(field);
    let mut table: Vec<String> = Vec::new();
    let mut array_counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut best: (usize, (usize, usize)) = (0, (1, 1));
    let score = |have: &[String]| -> usize {
        let mut n = 0;
        for (h, w) in have.iter().zip(want.iter()) {
            if h == w || (!h.contains('[') && h == base_name(w)) {
                n += 1;
            } else {
                return 0;
            }
        }
        if n == have.len() { n } else { 0 }
    };
    // Open brackets of a multi-line value: its continuation lines are not table headers.
    let mut value_depth = 0usize;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let indent = raw.len() - raw.trim_start().len();
        if value_depth > 0 {
            value_depth = bracket_depth(line, value_depth);
            continue;
        }
        if line.starts_with("[[") {
            let name = line.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string();
            let count = array_counts.entry(name.clone()).or_insert(0);
            let mut segs = path_segments(&name);
            if let Some(last) = segs.last_mut() {
                *last = format!("{last}[{count}]");
            }
            *count += 1;
            table = segs;
            let s = score(&table);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
            }
        } else if line.starts_with('[') {
            let name = line.trim_start_matches('[').split(']').next().unwrap_or("").trim();
            table = path_segments(name);
            let s = score(&table);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
            }
        } else if let Some((key, _)) = line.split_once('=') {
            let key = key.trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                continue;
            }
            value_depth = bracket_depth(line.split_once('=').map_or("", |kv| kv.1), 0);
            let mut have = table.clone();
            have.extend(path_segments(key));
            let s = score(&have);
            if s > best.0 {
                best = (s, (i + 1, indent + 1));
                // `key = [ ... ]` holding the wanted element `key[j]`: point at the element.
                let element = want.get(have.len() - 1).and_then(|w| array_index(w));
                if s == have.len()
                    && let Some(j) = element
                    && let Some(at) = locate_array_element(text, i, j)
                {
                    best = (s + 1, at);
                }
            }
        }
    }
    best.1
}

/// Bracket depth after `line`, starting from `depth` (strings and comments skipped).
fn bracket_depth(line: &str, mut depth: usize) -> usize {
    let mut in_string = false;
    for ch in line.chars() {
        match ch {
            '"' => in_string = !in_string,
            '#' if !in_string => break,
            '[' if !in_string => depth += 1,
            ']' if !in_string => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    depth
}

/// The index of a path segment such as `waypoints[3]`.
fn array_index(seg: &str) -> Option<usize> {
    seg.split_once('[')?.1.strip_suffix(']')?.parse().ok()
}

/// 1-based line and column of element `index` of the inline array that is the value of the
/// `key = [...]` on 0-based line `line` (which may span lines, nest arrays and hold comments
/// and strings); `None` when there are fewer elements.
fn locate_array_element(text: &str, line: usize, index: usize) -> Option<(usize, usize)> {
    let start: usize = text.split_inclusive('\n').take(line).map(str::len).sum();
    let rest = &text[start..];
    let open = rest.find('=')? + rest[rest.find('=')?..].find('[')?;
    let (mut depth, mut element, mut in_string, mut in_comment) = (0usize, 0usize, false, false);
    let mut waiting = false; // at depth 1, before the next element's first character
    for (off, ch) in rest[open..].char_indices() {
        if in_comment {
            in_comment = ch != '\n';
            continue;
        }
        if in_string {
            in_string = ch != '"';
            continue;
        }
        if waiting && !ch.is_whitespace() && ch != ',' && ch != '#' && ch != ']' {
            if element == index {
                return Some(line_col(text, start + open + off));
            }
            waiting = false;
        }
        match ch {
            '#' => in_comment = true,
            '"' => in_string = true,
            '[' => {
                depth += 1;
                waiting |= depth == 1;
            }
            ']' if depth == 1 => return None,
            ']' => depth -= 1,
            ',' if depth == 1 => {
                element += 1;
                waiting = true;
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod phase_tests;
#[cfg(test)]
mod road_tests;
#[cfg(test)]
mod tyre_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_collect::config::{MAX_PLANNED_SAMPLES, TaskEntry};
    use lpt_learn::config::{
        DEFAULT_DIVERGENCE_FACTOR, DEFAULT_MEMORY_EVAL, DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER,
        DEFAULT_PRECISION, MAX_LAYERS,
    };
    use lpt_learn::memory::{Eval, MemoryFull, OfferOrder};
    use lpt_learn::real::Precision;
    use lpt_sim::episode::SPEED_RANGE;
    use lpt_sim::excitation::ExcitationConfig;

    /// Each width and count has its range; their products are bounded too, and the refusal
    /// names the field and both numbers (the paper scenario sits far inside every bound).
    #[test]
    fn resource_products_are_bounded() {
        let p = Scenario::paper();
        assert_eq!(p.network_parameters(), 4609);
        assert_eq!(p.planned_runs(), 54);
        let samples = p.planned_samples();
        assert!(samples > 5e4 && samples < MAX_PLANNED_SAMPLES as f64 / 5.0, "{samples}");
        let refusal = |f: &dyn Fn(&mut Scenario)| {
            let mut s = Scenario::quick();
            f(&mut s);
            s.validate().unwrap_err()
        };
        let (field, why) = refusal(&|s| s.learner.hidden = vec![4096; 3]);
        assert_eq!(field, "learner.hidden");
        assert!(why.contains("parameters, at most 1000000"), "{why}");
        let (field, why) = refusal(&|s| s.learner.hidden = vec![4; MAX_LAYERS + 1]);
        assert_eq!((field.as_str(), why.as_str()), ("learner.hidden", "17 hidden layers, at most 16"));
        let (field, why) = refusal(&|s| {
            let e = s.tasks.entries[0].clone();
            s.tasks.entries = vec![TaskEntry { repetitions: 1000, ..e }; 11];
        });
        assert_eq!(field, "tasks.entries");
        assert!(why.contains("planned runs, at most 10000") || why.contains("samples planned"), "{why}");
        // Many samples from few runs: a slow run on a long section at a short control period.
        let (field, why) = refusal(&|s| {
            s.simulation.control_period = s.simulation.dt;
            for e in &mut s.tasks.entries {
                e.speeds = vec![SPEED_RANGE[0]];
                e.repetitions = 200;
            }
        });
        assert_eq!(field, "tasks.entries");
        assert!(why.contains("samples planned"), "{why}");
        let (field, why) = refusal(&|s| {
            s.learner.methods.push("gem".into());
            s.learner.hidden = vec![700, 700];
            s.tasks.entries[0].repetitions = 120;
        });
        assert_eq!(field, "learner.methods", "{why}");
        // A scenario file names the file and line of the field.
        let text = QUICK_TOML.replace("repetitions = 1\n", "repetitions = 1000\n");
        let e = Scenario::from_toml_str(&text, "big.toml").unwrap_err().to_string();
        assert!(e.contains("big.toml:") && e.contains("tasks.entries"), "{e}");
    }

    /// An element of an inline array is located at its first character, across lines,
    /// nested arrays, comments and strings with commas.
    /// The built-in `paper-highest-eval` (and its strict twin) is `paper` but for its name and
    /// the evaluated memory's earlier rules; `paper` states the defaults; a scenario
    /// without the keys gets the defaults; a bad value of each setting is refused by name.
    #[test]
    fn paper_highest_eval_and_the_memory_settings() {
        for (base, old_name) in
            [("paper", "paper-highest-eval"), ("paper-strict", "paper-strict-highest-eval")]
        {
            let (toml, _) = built_in(old_name).unwrap();
            let old = Scenario::from_toml_str(&toml, "p.toml").unwrap();
            assert_eq!(old.name, old_name);
            let l = &old.learner;
            assert_eq!(
                (l.memory_full, l.memory_offer, l.memory_eval),
                (MemoryFull::HighestEval, OfferOrder::Stream, Eval::SteeringEffort)
            );
            assert_eq!(l.memory_offer_quota, None);
            let new = Scenario::from_toml_str(&built_in(base).unwrap().0, "p.toml").unwrap();
            assert_eq!(
                (new.learner.memory_full, new.learner.memory_offer, new.learner.memory_eval),
                (DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER, DEFAULT_MEMORY_EVAL)
            );
            assert_eq!(
                LearnerConfig {
                    memory_full: new.learner.memory_full,
                    memory_offer: new.learner.memory_offer,
                    memory_eval: new.learner.memory_eval,
                    ..l.clone()
                },
                new.learner
            );
            assert_eq!(Scenario { name: new.name.clone(), learner: new.learner.clone(), ..old }, new);
        }
        assert_eq!(
            (DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER, DEFAULT_MEMORY_EVAL),
            (MemoryFull::Coverage, OfferOrder::Shuffled, Eval::SteeringEffort)
        );
        // Without the keys: the defaults.
        let bare = with_highest_eval_rules(PAPER_TOML, "paper", "bare").replace(HIGHEST_EVAL_RULES, "");
        assert!(!bare.contains("memory_full") && !bare.contains("memory_eval"));
        let s = Scenario::from_toml_str(&bare, "p.toml").unwrap();
        assert_eq!(Scenario::paper().learner, s.learner);
        let no_rules = with_highest_eval_rules(PAPER_TOML, "paper", "paper").replace(HIGHEST_EVAL_RULES, "");
        for (key, bad) in [
            ("memory_full", "\"newest\""),
            ("memory_offer", "\"random\""),
            ("memory_eval", "\"a4\""),
            ("memory_offer_quota", "0"),
        ] {
            let text = format!("{no_rules}{key} = {bad}\n");
            let e = Scenario::from_toml_str(&text, "p.toml").unwrap_err().to_string();
            assert!(e.contains(&format!("learner.{key}")), "{key}: {e}");
        }
        let text = format!("{no_rules}memory_offer_quota = 300\nmemory_full = \"balanced\"\n");
        let s = Scenario::from_toml_str(&text, "p.toml").unwrap();
        assert_eq!((s.learner.memory_offer_quota, s.learner.memory_full), (Some(300), MemoryFull::Balanced));
    }

    #[test]
    fn array_elements_are_located() {
        let text =
            "[a]\nw = [\n  [0.0, 1.0], # one, two\n  [2.0,\n 3.0], [4.0, 5.0]]\np = [\"x,y\", \"z\"]\n";
        assert_eq!(locate_array_element(text, 1, 0), Some((3, 3)));
        assert_eq!(locate_array_element(text, 1, 1), Some((4, 3)));
        assert_eq!(locate_array_element(text, 1, 2), Some((5, 8)));
        assert_eq!(locate_array_element(text, 1, 3), None);
        assert_eq!(locate_array_element(text, 5, 1), Some((6, 13)));
        assert_eq!(locate_field(text, "a.w[2]"), (5, 8));
        assert_eq!(locate_field(text, "a.p[1]"), (6, 13));
    }

    /// The excitation table is optional (absent = the strict protocol), range-checked, and its
    /// errors are located like any other field's.
    #[test]
    fn excitation_is_optional_checked_and_located() {
        let strict = Scenario::from_toml_str(PAPER_STRICT_TOML, "paper-strict.toml").unwrap();
        assert_eq!(strict.tasks.excitation, ExcitationConfig::default());
        let with = |body: &str| format!("{PAPER_STRICT_TOML}\n[tasks.excitation]\n{body}\n");
        let ok = Scenario::from_toml_str(&with("noise_std = 0.02\nkick_interval = 3.0"), "x.toml").unwrap();
        assert_eq!((ok.tasks.excitation.noise_std, ok.tasks.excitation.kick_interval), (0.02, 3.0));
        assert_eq!(ok.tasks.excitation.noise_bandwidth, 1.0, "absent fields take their defaults");
        let lines = PAPER_STRICT_TOML.lines().count();
        for (body, field, needle) in [
            ("noise_std = 0.9", "tasks.excitation.noise_std", "out of range"),
            ("kick_interval = 0.05", "tasks.excitation.kick_interval", "must be 0"),
            ("kick_lateral = -1.0", "tasks.excitation.kick_lateral", "out of range"),
            ("noise_bandwidth = 40.0", "tasks.excitation.noise_bandwidth", "out of range"),
            ("initial_heading = nan", "tasks.excitation.initial_heading", "out of range"),
            ("bogus = 1", "tasks.excitation.bogus", "unknown field"),
        ] {
            let e = Scenario::from_toml_str(&with(body), "x.toml").unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(needle), "{body}: {e}");
            assert!(e.starts_with(&format!("x.toml:{}:", lines + 3)), "{body}: {e}");
        }
        let bad = format!(
            "{PAPER_STRICT_TOML}\n[[evaluation.validation]]\nsection = \"S9\"\nspeed = 3.0\nprofile = \"constant\"\n"
        );
        let e = Scenario::from_toml_str(&bad, "x.toml").unwrap_err().to_string();
        assert!(e.contains("evaluation.validation[0].section") && e.contains("unknown section"), "{e}");
        for (list, needle) in [
            ("[\"pp\"]", "expected mpc:MODEL"),
            ("[\"mpc:wet\"]", "expected \"true\""),
            ("[\"mpc:nominal:nope\"]", "unknown vehicle preset"),
            ("[\"mpc:true\", \"mpc:true\"]", "named twice"),
        ] {
            let bad = PAPER_STRICT_TOML.replacen(
                "[evaluation]\n",
                &format!("[evaluation]\nbaselines = {list}\n"),
                1,
            );
            let e = Scenario::from_toml_str(&bad, "x.toml").unwrap_err().to_string();
            assert!(e.contains("evaluation.baselines[") && e.contains(needle), "{list}: {e}");
        }
        let good =
            PAPER_STRICT_TOML.replacen("[evaluation]\n", "[evaluation]\nbaselines = [\"mpc:adaptive\"]\n", 1);
        assert_eq!(Scenario::from_toml_str(&good, "x.toml").unwrap().evaluation.baselines, ["mpc:adaptive"]);
    }

    #[test]
    fn method_names_are_checked_where_written() {
        let mut s = Scenario::quick();
        s.learner.methods = vec!["naive".into(), "ewc".into(), "naive".into()];
        let (field, message) = s.validate().unwrap_err();
        assert_eq!((field.as_str(), message.as_str()), ("learner.methods[2]", "method `naive` listed twice"));
        s.learner.methods = vec!["SGD".into()];
        let (field, message) = s.validate().unwrap_err();
        assert_eq!(field, "learner.methods[0]");
        assert!(message.starts_with("unknown method `SGD`"), "{message}");
    }

    #[test]
    fn embedded_scenarios_are_valid() {
        let p = Scenario::paper();
        assert_eq!(p.name, "paper");
        let q = Scenario::quick();
        assert_eq!(q.name, "quick");
    }

    #[test]
    fn seedless_hash_ignores_only_the_seed() {
        let q = Scenario::quick();
        let h = q.seedless_hash();
        assert_eq!(h.len(), 16);
        assert_eq!(Scenario { seed: 12345, ..q.clone() }.seedless_hash(), h);
        let mut other = q.clone();
        other.learner.epochs += 1;
        assert_ne!(other.seedless_hash(), h);
        assert_ne!(Scenario::paper().seedless_hash(), h);
    }

    /// `learner.divergence_factor` is optional: absent, it is the default and the scenario
    /// serialises (and hashes) as without the setting; set, it is kept and hashed; out of
    /// range, it is refused by name.
    #[test]
    fn divergence_factor_defaults_without_changing_the_hash() {
        let q = Scenario::quick();
        assert_eq!(q.learner.divergence_factor, DEFAULT_DIVERGENCE_FACTOR);
        assert!(!serde_json::to_string(&q).unwrap().contains("divergence_factor"));
        let text = QUICK_TOML.replacen("[learner]\n", "[learner]\ndivergence_factor = 1e3\n", 1);
        let set = Scenario::from_toml_str(&text, "q.toml").unwrap();
        assert_eq!(set.learner.divergence_factor, 1e3);
        assert_ne!(set.seedless_hash(), q.seedless_hash());
        let back: Scenario = serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
        let bad = QUICK_TOML.replacen("[learner]\n", "[learner]\ndivergence_factor = 0.5\n", 1);
        let err = Scenario::from_toml_str(&bad, "q.toml").unwrap_err().to_string();
        assert!(err.contains("learner.divergence_factor"), "{err}");
    }

    /// `learner.precision`: absent it is [`DEFAULT_PRECISION`]; it is always serialised, so
    /// `f32` and `f64` scenarios never share a hash; other names are refused with the field's
    /// place.
    #[test]
    fn precision_parses_defaults_and_enters_the_hash() {
        let q = Scenario::quick();
        let absent =
            Scenario::from_toml_str(&QUICK_TOML.replace("precision = \"f32\"\n", ""), "q.toml").unwrap();
        assert_eq!(absent.learner.precision, DEFAULT_PRECISION);
        let text = QUICK_TOML.replace("precision = \"f32\"", "precision = \"f64\"");
        let f64_set = Scenario::from_toml_str(&text, "q.toml").unwrap();
        assert_eq!(f64_set.learner.precision, Precision::F64);
        assert_ne!(f64_set.seedless_hash(), q.seedless_hash());
        assert!(serde_json::to_string(&q).unwrap().contains(r#""precision":"f32""#));
        let back: Scenario = serde_json::from_str(&serde_json::to_string(&f64_set).unwrap()).unwrap();
        assert_eq!(back, f64_set);
        let bad = QUICK_TOML.replace("precision = \"f32\"", "precision = \"f16\"");
        let err = Scenario::from_toml_str(&bad, "q.toml").unwrap_err().to_string();
        assert!(err.contains("q.toml:") && err.contains("learner.precision"), "{err}");
    }

    /// `learner.inputs` (and `history_steps`, `history_scales`): absent, the paper's inputs and
    /// the hash of before; set, kept, hashed and a wider network; bad values refused by name.
    #[test]
    fn history_inputs_parse_default_and_enter_the_hash() {
        let q = Scenario::quick();
        assert!(q.learner.inputs.is_paper());
        let json = serde_json::to_string(&q).unwrap();
        assert!(!json.contains("inputs") && !json.contains("history"), "{json}");
        let text =
            QUICK_TOML.replacen("[learner]\n", "[learner]\ninputs = \"residual\"\nhistory_steps = 3\n", 1);
        let set = Scenario::from_toml_str(&text, "q.toml").unwrap();
        assert_eq!(
            (set.learner.inputs, set.learner.history_steps),
            (lpt_collect::history::Inputs::Residual, 3)
        );
        assert_ne!(set.seedless_hash(), q.seedless_hash());
        assert_eq!(lpt_learn::dataset::Policy::sizes_of(&set.learner)[0], 8);
        let back: Scenario = serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
        assert_eq!(set.learner.history_scales(), [set.learner.action_scale, 0.2, 0.5]);
        for (line, field) in [
            ("inputs = \"future\"", "learner.inputs"),
            ("history_steps = 0", "learner.history_steps"),
            ("history_scales = [1.0, 0.0, 1.0]", "learner.history_scales[1]"),
        ] {
            let bad = QUICK_TOML.replacen("[learner]\n", &format!("[learner]\n{line}\n"), 1);
            let err = Scenario::from_toml_str(&bad, "q.toml").unwrap_err().to_string();
            assert!(err.contains("q.toml:") && err.contains(field), "{line}: {err}");
        }
    }

    #[test]
    fn unknown_key_names_line_and_field() {
        let text = PAPER_TOML.replace("[vehicle.tyre_front]\n", "[vehicle.tyre_front]\nbogus = 1.0\n");
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("bogus"), "{err}");
        assert!(err.starts_with("x.toml:"), "{err}");
        let line = text.lines().position(|l| l.starts_with("bogus")).unwrap() + 1;
        assert!(err.contains(&format!(":{line}:")), "{err} (expected line {line})");
    }

    #[test]
    fn out_of_range_value_names_line_and_field() {
        let text = PAPER_TOML.replacen("pdy1 = 1.0", "pdy1 = -3.0", 1);
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        let line = text.lines().position(|l| l.trim_start().starts_with("pdy1 = -3.0")).unwrap() + 1;
        assert!(err.contains("vehicle.tyre_front.pdy1"), "{err}");
        assert!(err.contains(&format!("x.toml:{line}:")), "{err} (expected line {line})");
    }

    #[test]
    fn syntax_error_names_line() {
        let text = "name = \"x\"\nseed = = 3\n";
        let err = Scenario::from_toml_str(text, "bad.toml").unwrap_err().to_string();
        assert!(err.starts_with("bad.toml:2:"), "{err}");
    }

    #[test]
    fn wrong_type_names_field() {
        let text = PAPER_TOML.replacen("seed = ", "seed = \"abc\" #", 1);
        let err = Scenario::from_toml_str(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("`seed`"), "{err}");
    }

    #[test]
    fn array_table_fields_are_located() {
        let text = "[a]\nx = 1\n[[a.s]]\nend = 1\n[[a.s]]\nend = 2\n";
        assert_eq!(locate_field(text, "a.s[1].end"), (6, 1));
        assert_eq!(locate_field(text, "a.x"), (2, 1));
    }
}
