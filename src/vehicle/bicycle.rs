//! Linear single-track (bicycle) model built from the plant's parameters. (Skeleton.)

use crate::scenario::VehicleConfig;

/// Linear bicycle parameters; axle cornering stiffnesses from the tyre slope at static load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearBicycle {
    pub mass: f64,
    pub yaw_inertia: f64,
    pub a: f64,
    pub b: f64,
    /// Front axle cornering stiffness (both tyres), N/rad.
    pub cf: f64,
    /// Rear axle cornering stiffness (both tyres), N/rad.
    pub cr: f64,
}

impl LinearBicycle {
    pub fn from_config(cfg: &VehicleConfig) -> Self {
        let _ = cfg;
        todo!()
    }
}
