//! The learner's settings (`[learner]` of a scenario) and their checks.

use crate::memory::{Eval, MemoryFull, OfferOrder};
use crate::real::Precision;
use lpt_base::settings::Checker;
use lpt_collect::dataset::STATE_DIM;
use lpt_collect::history::{DEFAULT_HISTORY_STEPS, History, Inputs, MAX_HISTORY_STEPS, NO_HISTORY};
use serde::{Deserialize, Serialize};

/// Resource bounds of the learner ([`LearnerConfig::check_size`]; the paper scenario's figures in
/// parentheses). Hidden layers of the policy (paper: 2).
pub const MAX_LAYERS: usize = 16;

/// Parameters of the policy network (paper: 4,609): with Adam's two moments and EWC's Fisher and
/// anchor, five copies of 8 bytes each.
pub const MAX_PARAMETERS: usize = 1_000_000;

/// Policy and continual-learning settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    /// Hidden layer widths of the MLP (paper: [64, 64]).
    pub hidden: Vec<usize>,
    /// Epochs over each task's training set.
    pub epochs: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Episodic memory capacity (samples).
    pub memory_capacity: usize,
    /// Samples offered to the memory per task (random quota for `agem`, `replay`, `gem`).
    pub memory_per_task: usize,
    /// Memory minibatch size for g_ref / replay.
    pub memory_batch: usize,
    /// Similarity threshold eta of eq. 8-10 (squared distance of standardised states). A
    /// larger eta merges more samples into one entry, so the evaluated memory fills later.
    pub eta: f64,
    /// The evaluated memory (`agem-me`): what a novel sample does when the memory is full,
    /// `"highest-eval"`, `"balanced"` or `"coverage"` ([`crate::memory::full`]).
    /// Optional, default [`DEFAULT_MEMORY_FULL`] (chosen by validation, README "The evaluated
    /// memory's rules"); always serialised, so results of different rules never share a
    /// scenario hash.
    #[serde(default = "default_memory_full")]
    pub memory_full: MemoryFull,
    /// The evaluated memory: the order a task's samples are offered in, `"stream"` (data
    /// order) or `"shuffled"` (seeded) ([`crate::memory::offer`]). Optional, default
    /// [`DEFAULT_MEMORY_OFFER`]; always serialised.
    #[serde(default = "default_memory_offer")]
    pub memory_offer: OfferOrder,
    /// The evaluated memory: at most this many samples of a task are offered (a seeded
    /// subset); absent: all of them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory_offer_quota: Option<usize>,
    /// The evaluated memory's EVAL of eq. 9: `"steering-effort"` (eq. 11, a^2), `"zero"` or
    /// `"label-deviation"` ([`crate::memory::eval`]). Optional, default
    /// [`DEFAULT_MEMORY_EVAL`]; always serialised.
    #[serde(default = "default_memory_eval")]
    pub memory_eval: Eval,
    /// Which departure of the memory's |a| from its data warns: `"less-steering"` (the
    /// default: the memory holds less steering than its data, one-sided KS) or `"either"`
    /// (two-sided KS) ([`crate::memory::diagnostics`]). Changes no learning, only the
    /// diagnostics' `departs` and the warning.
    #[serde(default, skip_serializing_if = "crate::memory::diagnostics::MemoryWarning::is_default")]
    pub memory_warning: crate::memory::diagnostics::MemoryWarning,
    /// EWC penalty weight lambda.
    pub ewc_lambda: f64,
    /// GEM margin (gamma >= 0 in the dual QP).
    pub gem_margin: f64,
    /// Physical feature scales [x_ref, y_ref, vx, vy, r] and action scale: x / scale.
    pub feature_scales: [f64; 5],
    /// Action scale, rad: the network predicts delta / action_scale.
    pub action_scale: f64,
    /// Methods run by `lpt experiment` when `--methods` is not given.
    pub methods: Vec<String>,
    /// The settings of methods that read their own (`[learner.method_settings.NAME]`, checked
    /// by the method's [`Strategy::check_settings`](crate::strategies::Strategy::check_settings)).
    /// Optional; not serialised when empty, so a scenario without it keeps its hash.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub method_settings: std::collections::BTreeMap<String, toml::Table>,
    /// A training step diverges when its loss exceeds this factor times the task's reference
    /// loss (or is not finite): the step is not applied and learning of the task ends
    /// ([`crate::learner`], "Divergence"). Optional, default
    /// [`DEFAULT_DIVERGENCE_FACTOR`], in [1, 1e300]; not serialised at its default, so the
    /// scenario hash of a scenario without it is what it was before the setting existed.
    #[serde(default = "default_divergence_factor", skip_serializing_if = "is_default_divergence_factor")]
    pub divergence_factor: f64,
    /// The arithmetic of the network's forward and backward passes, `"f32"` or `"f64"`
    /// ([`crate::real`]: `f32` passes with `f64` master weights). Optional, default
    /// [`DEFAULT_PRECISION`] (`"f32"`, chosen by validation: docs/results.md, "The arithmetic: f32 or f64");
    /// `"f64"` computes every result as before the setting existed. Always serialised, so
    /// results of the two never share a scenario hash.
    #[serde(default = "default_precision")]
    pub precision: Precision,
    /// What the policy sees beyond the paper's five features: `"paper"` (nothing, the
    /// default), `"steer"`, `"measured"`, `"residual"` or `"residual-only"` ([`lpt_collect::history`]). The
    /// collected samples carry it, so it is also a setting of the task stream. Not serialised
    /// at its default, so a scenario without it keeps its hash.
    #[serde(default, skip_serializing_if = "Inputs::is_paper")]
    pub inputs: Inputs,
    /// The history's means run over this many control steps (`"measured"`, `"residual"`).
    /// Optional, default [`DEFAULT_HISTORY_STEPS`]; not serialised at its default.
    #[serde(default = "default_history_steps", skip_serializing_if = "is_default_history_steps")]
    pub history_steps: usize,
    /// Scales of the three history values (the previous command, rad; the yaw-rate value,
    /// rad/s, or for `"residual"` the yaw-acceleration residual, rad/s^2; the
    /// lateral-acceleration value, m/s^2): the network sees `h / scale`. Optional;
    /// absent: [`LearnerConfig::history_scales`] derives them.
    #[serde(default, rename = "history_scales", skip_serializing_if = "Option::is_none")]
    pub history_scales_given: Option<History>,
}

fn default_history_steps() -> usize {
    DEFAULT_HISTORY_STEPS
}

fn is_default_history_steps(v: &usize) -> bool {
    *v == DEFAULT_HISTORY_STEPS
}

/// The default scale of a lateral acceleration, m/s^2 (half a g).
pub const DEFAULT_AY_SCALE: f64 = 5.0;
/// The default scale of the lateral-acceleration residual, m/s^2 (a twentieth of a g).
pub const DEFAULT_AY_RESIDUAL_SCALE: f64 = 0.5;
/// The default scale of the yaw-acceleration residual, rad/s^2 (about the lateral one over a
/// car's wheelbase).
pub const DEFAULT_YAW_ACCEL_RESIDUAL_SCALE: f64 = 0.2;

/// The default `learner.divergence_factor`: six orders of magnitude above the reference loss.
pub const DEFAULT_DIVERGENCE_FACTOR: f64 = 1e6;

/// The default `learner.precision`.
pub const DEFAULT_PRECISION: Precision = Precision::F32;

/// The default `learner.memory_full`, chosen by the pre-registered validation of the evaluated
/// memory's rules (`benches/results/memory-rules/`). The types' own `Default` is the earlier rule
/// (`highest-eval`), what a save written before the setting existed holds.
pub const DEFAULT_MEMORY_FULL: MemoryFull = MemoryFull::Coverage;

/// The default `learner.memory_offer` (validated with [`DEFAULT_MEMORY_FULL`]).
pub const DEFAULT_MEMORY_OFFER: OfferOrder = OfferOrder::Shuffled;

/// The default `learner.memory_eval` (validated with [`DEFAULT_MEMORY_FULL`]; on the linear-in-load
/// tyres the same validation chose `label-deviation`, which the `-linear` built-ins keep).
pub const DEFAULT_MEMORY_EVAL: Eval = Eval::SteeringEffort;

fn default_memory_full() -> MemoryFull {
    DEFAULT_MEMORY_FULL
}

fn default_memory_offer() -> OfferOrder {
    DEFAULT_MEMORY_OFFER
}

fn default_memory_eval() -> Eval {
    DEFAULT_MEMORY_EVAL
}

fn default_precision() -> Precision {
    DEFAULT_PRECISION
}

fn default_divergence_factor() -> f64 {
    DEFAULT_DIVERGENCE_FACTOR
}

fn is_default_divergence_factor(v: &f64) -> bool {
    v.to_bits() == DEFAULT_DIVERGENCE_FACTOR.to_bits()
}

impl LearnerConfig {
    /// Range checks under `[learner]`; every method must be listed once and be known to
    /// `method` (the registry's parser, [`crate::strategy::Method::parse`], which returns the
    /// error naming the known ones).
    pub fn check<T>(&self, c: &mut Checker, method: impl Fn(&str) -> Result<T, String>) {
        let l = self;
        c.check(
            !l.hidden.is_empty() && l.hidden.iter().all(|h| (1..=4096).contains(h)),
            "learner.hidden",
            "needs 1 or more widths in 1..=4096",
        );
        c.check((1..=10_000).contains(&l.epochs), "learner.epochs", "must be in 1..=10000");
        c.check((1..=1_000_000).contains(&l.batch_size), "learner.batch_size", "must be in 1..=1000000");
        c.range(l.learning_rate, 1e-8, 1.0, "learner.learning_rate");
        c.check(l.memory_capacity >= 1, "learner.memory_capacity", "must be >= 1");
        c.check(l.memory_per_task >= 1, "learner.memory_per_task", "must be >= 1");
        c.check(l.memory_offer_quota.is_none_or(|q| q >= 1), "learner.memory_offer_quota", "must be >= 1");
        c.check(l.memory_batch >= 1, "learner.memory_batch", "must be >= 1");
        c.range(l.eta, 0.0, 1e6, "learner.eta");
        c.range(l.ewc_lambda, 0.0, 1e9, "learner.ewc_lambda");
        c.range(l.gem_margin, 0.0, 10.0, "learner.gem_margin");
        for (i, sc) in l.feature_scales.iter().enumerate() {
            c.range(*sc, 1e-6, 1e6, &format!("learner.feature_scales[{i}]"));
        }
        c.range(l.action_scale, 1e-6, 10.0, "learner.action_scale");
        c.check(!l.methods.is_empty(), "learner.methods", "needs at least one method");
        for (i, name) in l.methods.iter().enumerate() {
            let field = format!("learner.methods[{i}]");
            match method(name) {
                Err(e) => c.fail(&field, &e),
                Ok(_) if l.methods.iter().take(i).any(|m| m == name) => {
                    c.fail(&field, &format!("method `{name}` listed twice"))
                }
                Ok(_) => {}
            }
        }
        c.range(l.divergence_factor, 1.0, 1e300, "learner.divergence_factor");
        c.check(
            (1..=MAX_HISTORY_STEPS).contains(&l.history_steps),
            "learner.history_steps",
            &format!("must be in 1..={MAX_HISTORY_STEPS}"),
        );
        if let Some(scales) = &l.history_scales_given {
            for (i, sc) in scales.iter().enumerate() {
                c.range(*sc, 1e-6, 1e6, &format!("learner.history_scales[{i}]"));
            }
        }
    }

    /// The history values' scales: `learner.history_scales` when given, else the action scale
    /// for the previous command and, for `"measured"`, the yaw rate's feature scale and
    /// [`DEFAULT_AY_SCALE`]; for `"residual"` and `"residual-only"` [`DEFAULT_YAW_ACCEL_RESIDUAL_SCALE`] and
    /// [`DEFAULT_AY_RESIDUAL_SCALE`].
    /// All zero with the paper's inputs.
    pub fn history_scales(&self) -> History {
        if self.inputs.is_paper() {
            return NO_HISTORY;
        }
        if let Some(given) = self.history_scales_given {
            return given;
        }
        let (r, ay) = (self.feature_scales[4], DEFAULT_AY_SCALE);
        match self.inputs {
            Inputs::Residual | Inputs::ResidualOnly => {
                [self.action_scale, DEFAULT_YAW_ACCEL_RESIDUAL_SCALE, DEFAULT_AY_RESIDUAL_SCALE]
            }
            _ => [self.action_scale, r, ay],
        }
    }

    /// The bounds on the network's size ([`MAX_LAYERS`], [`MAX_PARAMETERS`]).
    pub fn check_size(&self, c: &mut Checker) {
        let l = self;
        c.check(
            l.hidden.len() <= MAX_LAYERS,
            "learner.hidden",
            &format!("{} hidden layers, at most {MAX_LAYERS}", l.hidden.len()),
        );
        let params = self.network_parameters();
        c.check(
            params <= MAX_PARAMETERS,
            "learner.hidden",
            &format!("a network of {params} parameters, at most {MAX_PARAMETERS}"),
        );
    }

    /// Parameters of the policy network: `sum (n_in + 1) n_out` over its layers, from the
    /// inputs (5 and the history's width) through `hidden` to the action (1); saturating.
    pub fn network_parameters(&self) -> usize {
        let mut sizes = vec![STATE_DIM + self.inputs.width()];
        sizes.extend(&self.hidden);
        sizes.push(1);
        sizes.iter().zip(sizes.iter().skip(1)).fold(0usize, |acc, (&n_in, &n_out)| {
            acc.saturating_add(n_in.saturating_add(1).saturating_mul(n_out))
        })
    }
}
