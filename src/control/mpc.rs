//! Dynamic MPC on the linear error-state bicycle model, one clarabel QP per step. (Skeleton.)

use super::{Controller, Observation, SteerDecision};
use crate::scenario::{MpcConfig, VehicleConfig};

/// Dynamic MPC.
pub struct Mpc {
    pub cfg: MpcConfig,
    /// Number of solves that fell back.
    pub fallbacks: usize,
}

impl Mpc {
    pub fn new(cfg: &MpcConfig, vehicle: &VehicleConfig) -> Self {
        let _ = vehicle;
        Mpc {
            cfg: cfg.clone(),
            fallbacks: 0,
        }
    }
}

impl Controller for Mpc {
    fn name(&self) -> &str {
        "mpc"
    }
    fn reset(&mut self) {}
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let _ = obs;
        todo!()
    }
}
