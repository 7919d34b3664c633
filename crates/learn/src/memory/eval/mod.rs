//! EVAL of eq. 9: the score that decides which member of a similar set `S_k` stays in the
//! evaluated memory (lower is better; eq. 9 keeps the argmin).
//!
//! An [`Evaluator`] scores every offered sample of one task at once, so a score may depend on
//! the task's other samples (as [`LabelDeviation`] does); a pointwise score implements
//! [`PointEval`] and gets [`Evaluator`] from it. An entry keeps the score it was given when it
//! entered. [`Eval`] is the serialisable choice of `learner.memory_eval`, one variant per
//! built-in evaluator, each in its own file; [`Eval::evaluator`] is the registry.
//!
//! Adding an EVAL: a new file here with a type implementing [`Evaluator`] (or [`PointEval`]),
//! a variant of [`Eval`] and its line in [`Eval::evaluator`] and [`Eval::ALL`]; or, in another
//! crate, the type there and one call of [`register`]: the scenario then names it
//! `memory_eval = { custom = "NAME" }`. Any evaluator can also be passed to
//! [`EpisodicMemory::offer_task_with`](super::EpisodicMemory::offer_task_with).

mod label_deviation;
mod steering_effort;
mod zero;

pub use label_deviation::LabelDeviation;
pub use steering_effort::SteeringEffort;
pub use zero::Zero;

use serde::{Deserialize, Serialize};

use super::State;
use crate::registry::{Kind, Registered, kind};

/// What an evaluator may use besides the samples: the memory's similarity test
/// `sum_k (s_k - s'_k)^2 / scales_k^2 <= eta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalContext {
    /// The similarity threshold of eq. 8-10.
    pub eta: f64,
    /// The standardisation of the states (all > 0).
    pub scales: State,
}

/// Scores the offered samples of one task; lower is better.
pub trait Evaluator: Sync {
    /// `EVAL` of every sample of `samples` (one task's offered data, in data order), one score
    /// per sample. A score that is not finite makes the memory reject its sample.
    fn score_task(&self, samples: &[(State, f64)], ctx: &EvalContext) -> Vec<f64>;
}

/// A score of one sample on its own, `EVAL(s, a)`.
pub trait PointEval {
    /// `EVAL(s, a)`.
    fn eval(&self, state: &State, action: f64) -> f64;
}

impl<T: PointEval + Sync> Evaluator for T {
    fn score_task(&self, samples: &[(State, f64)], _ctx: &EvalContext) -> Vec<f64> {
        samples.iter().map(|(s, a)| self.eval(s, *a)).collect()
    }
}

/// An EVAL registered from outside the crate ([`register`]).
pub type CustomEval = Registered<dyn Evaluator>;

kind!(dyn Evaluator, "EVAL", (Vec::new(), Eval::ALL.iter().map(|e| e.name()).collect()));

/// Register an EVAL defined outside this crate under `name`: a scenario then chooses it as
/// `memory_eval = { custom = "NAME" }`, and saves name it so. The first evaluator registered
/// under a name stands; a built-in one's name, or one not made of lower-case letters, digits and
/// `-`, is refused.
pub fn register(name: &'static str, evaluator: &'static dyn Evaluator) -> Result<Eval, String> {
    <dyn Evaluator as Kind>::registry().register(name, evaluator, |_, _| true).map(Eval::Custom)
}

/// The evaluators, by the name `learner.memory_eval` takes (a registered one as
/// `{ custom = NAME }`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Eval {
    /// [`SteeringEffort`]: `a^2`, minimal steering effort (paper eq. 11).
    #[default]
    SteeringEffort,
    /// [`Zero`]: no preference; ties keep the incumbent, so eq. 9 keeps the first sample seen.
    Zero,
    /// [`LabelDeviation`]: the squared distance of a sample's label from the mean label of its
    /// eta-neighbourhood in the task's data (robust to noisy labels).
    LabelDeviation,
    /// An evaluator registered with [`register`].
    Custom(CustomEval),
}

impl Eval {
    /// Every built-in evaluator.
    pub const ALL: [Eval; 3] = [Eval::SteeringEffort, Eval::Zero, Eval::LabelDeviation];

    /// The registry: the evaluator of this choice.
    pub fn evaluator(self) -> &'static dyn Evaluator {
        match self {
            Eval::SteeringEffort => &SteeringEffort,
            Eval::Zero => &Zero,
            Eval::LabelDeviation => &LabelDeviation,
            Eval::Custom(c) => c.item(),
        }
    }

    /// The name users type (`steering-effort`, `zero`, `label-deviation`).
    pub fn name(self) -> &'static str {
        match self {
            Eval::SteeringEffort => "steering-effort",
            Eval::Zero => "zero",
            Eval::LabelDeviation => "label-deviation",
            Eval::Custom(c) => c.name(),
        }
    }
}

impl Evaluator for Eval {
    fn score_task(&self, samples: &[(State, f64)], ctx: &EvalContext) -> Vec<f64> {
        self.evaluator().score_task(samples, ctx)
    }
}
