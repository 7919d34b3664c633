//! The 3-DOF dual-track plant. (Skeleton.)

use crate::scenario::VehicleConfig;

/// Plant state in ISO 8855 axes. `delta` is the road-wheel angle after the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VehicleState {
    pub x: f64,
    pub y: f64,
    pub psi: f64,
    pub vx: f64,
    pub vy: f64,
    pub r: f64,
    pub delta: f64,
}

/// Zero-order-held inputs: steering command (road-wheel angle, rad) and total longitudinal
/// force request (N, positive drives).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInput {
    pub delta_cmd: f64,
    pub force_cmd: f64,
}

/// The plant with its parameters.
#[derive(Debug, Clone)]
pub struct Plant {
    pub cfg: VehicleConfig,
    pub min_slip_speed: f64,
}

impl Plant {
    pub fn new(cfg: &VehicleConfig, min_slip_speed: f64) -> Self {
        Plant {
            cfg: cfg.clone(),
            min_slip_speed,
        }
    }

    /// Time derivative of the state.
    pub fn derivative(&self, s: &VehicleState, u: &PlantInput) -> VehicleState {
        let _ = (s, u);
        todo!()
    }

    /// One RK4 step of length dt.
    pub fn step(&self, s: &mut VehicleState, u: &PlantInput, dt: f64) {
        let _ = (s, u, dt);
        todo!()
    }

    /// Resistive force at speed vx (drag + rolling), N, positive opposing motion.
    pub fn resistance(&self, vx: f64) -> f64 {
        let _ = vx;
        todo!()
    }
}
