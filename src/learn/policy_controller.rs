//! The learned policy as a steering controller (paper eq. 1): delta = pi(P_ref, xi).
//!
//! At each control step the preview point is taken on the *reference road* at arc length
//! s + L (s = the CG's projection, L = the scenario's lookahead), expressed in the vehicle frame
//! exactly as in hindsight relabelling, and fed with [vx, vy, r] to the network. The output is
//! clamped to the actuator's steering limit.

use super::dataset::Policy;
use super::relabel::to_vehicle_frame;
use crate::control::{Controller, Observation, SteerDecision};

/// A policy driving the plant.
#[derive(Debug, Clone)]
pub struct PolicyController {
    pub name: String,
    pub policy: Policy,
    /// Preview distance, m.
    pub lookahead: f64,
    /// Steering saturation, rad.
    pub max_steer: f64,
}

impl PolicyController {
    /// The network input at this observation: [x_ref, y_ref, vx, vy, r] and the preview point.
    pub fn state(&self, obs: &Observation) -> ([f64; 5], [f64; 2]) {
        let p = obs.road.sample(obs.projection.s + self.lookahead);
        let st = obs.state;
        let [x_ref, y_ref] = to_vehicle_frame(st.x, st.y, st.psi, p.x, p.y);
        ([x_ref, y_ref, st.vx, st.vy, st.r], [p.x, p.y])
    }
}

impl Controller for PolicyController {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self) {}
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let (state, preview) = self.state(obs);
        let delta = self.policy.predict(&state).clamp(-self.max_steer, self.max_steer);
        SteerDecision { delta_cmd: delta, preview: Some(preview), solve: None }
    }
}
