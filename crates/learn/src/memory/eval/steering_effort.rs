//! Minimal steering effort, paper eq. 11.

use super::PointEval;
use crate::memory::State;

/// `EVAL(s, a) = ||a||_2^2 = a^2` (eq. 11): of similar samples, keep the one that steers least.
///
/// With noisy labels this prefers the sample whose noise happened to shrink `|a|`, and with a
/// full memory under `memory_full = "highest-eval"` it evicts the largest steering held, task
/// after task (README, "The evaluated memory's rules").
#[derive(Clone, Copy, Debug, Default)]
pub struct SteeringEffort;

impl PointEval for SteeringEffort {
    fn eval(&self, _state: &State, action: f64) -> f64 {
        action * action
    }
}
