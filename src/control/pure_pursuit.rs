//! Pure pursuit. (Skeleton.)

use super::{Controller, Observation, SteerDecision};
use crate::scenario::{PurePursuitConfig, VehicleConfig};

/// Pure pursuit from the rear axle: delta = atan(2 L sin(alpha) / Ld), Ld = k v + L0.
#[derive(Debug, Clone)]
pub struct PurePursuit {
    pub cfg: PurePursuitConfig,
    /// Wheelbase L, m.
    pub wheelbase: f64,
    /// CG to rear axle, m.
    pub cg_to_rear: f64,
    /// Steering saturation, rad.
    pub max_steer: f64,
}

impl PurePursuit {
    pub fn new(cfg: &PurePursuitConfig, vehicle: &VehicleConfig) -> Self {
        PurePursuit {
            cfg: cfg.clone(),
            wheelbase: vehicle.cg_to_front + vehicle.cg_to_rear,
            cg_to_rear: vehicle.cg_to_rear,
            max_steer: vehicle.steering.max_angle,
        }
    }
}

impl Controller for PurePursuit {
    fn name(&self) -> &str {
        "pp"
    }
    fn reset(&mut self) {}
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let _ = obs;
        todo!()
    }
}
