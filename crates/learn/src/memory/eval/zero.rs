//! No preference between similar samples.

use super::PointEval;
use crate::memory::State;

/// `EVAL(s, a) = 0`: every sample ties, and ties keep the incumbent, so eq. 9 keeps the first
/// sample seen of each neighbourhood.
#[derive(Clone, Copy, Debug, Default)]
pub struct Zero;

impl PointEval for Zero {
    fn eval(&self, _state: &State, _action: f64) -> f64 {
        0.0
    }
}
