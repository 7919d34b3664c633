//! The vehicle: a 3-DOF dual-track plant with magic-formula tyres, its steering actuator,
//! the PI speed controller, and the linear bicycle model used by MPC and the theory tests.

pub mod bicycle;
pub mod plant;
pub mod speed;
pub mod tyre;

pub use plant::{Plant, PlantInput, VehicleState};
