//! The vehicle: a 3-DOF dual-track plant with magic-formula tyres, its steering actuator,
//! the PI speed controller, and the linear bicycle model used by MPC and the theory tests.
//!
//! Conventions: SI units, radians, ISO 8855 axes (x forward, y left, z up; yaw
//! counter-clockwise positive). A positive steering angle turns left and gives a positive yaw
//! rate.

pub mod bicycle;
mod config;
pub mod handling;
pub mod open_loop;
pub mod plant;
pub mod presets;
pub mod speed;
pub mod tir;
pub mod tyre;

pub use config::{SteeringConfig, VehicleConfig};
pub use tyre::{LinearLoadTyre, MagicFormulaTyre, TyreConfig};

pub use bicycle::LinearBicycle;
pub use open_loop::{OpenLoopRow, SteerProfile, simulate_open_loop};
pub use plant::{Plant, PlantInput, VehicleState, WheelForces};
pub use speed::SpeedController;

/// Gravitational acceleration used throughout the vehicle model, m/s^2.
pub const GRAVITY: f64 = 9.81;
