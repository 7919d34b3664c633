//! Steering controllers: a common trait, pure pursuit, and the dynamic MPC (with its online
//! stiffness estimate for `mpc.model = "adaptive"`).
//! The learned policy (in `learn`) implements the same trait.

pub mod adaptive;
pub mod mpc;
pub mod pure_pursuit;

use crate::road::{Projection, Road};
use crate::vehicle::VehicleState;

/// What a controller sees at a control step.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Simulation time, s.
    pub t: f64,
    /// Plant state (including the actuator's road-wheel angle).
    pub state: &'a VehicleState,
    /// The reference road.
    pub road: &'a Road,
    /// The CG projected on the road (s, signed e_y).
    pub projection: Projection,
    /// Heading error psi - road heading at s, wrapped to (-pi, pi].
    pub e_psi: f64,
    /// The previous steering command, rad.
    pub prev_delta_cmd: f64,
    /// Current reference speed, m/s.
    pub speed_ref: f64,
    /// Control period, s.
    pub dt: f64,
}

/// How an optimisation-based controller's solve went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SolveStatus {
    /// The unconstrained minimiser satisfied every constraint: it is the QP's solution.
    ClosedForm,
    /// The QP solver returned Solved.
    Solved,
    /// The solver did not return Solved; the defined fallback was used.
    Fallback,
}

/// Timing and status of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    pub status: SolveStatus,
    /// Wall-clock solve time, microseconds (not part of any deterministic result).
    pub micros: f64,
}

/// A controller's output at one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerDecision {
    /// Steering command (road-wheel angle), rad.
    pub delta_cmd: f64,
    /// The preview / target point the controller used, world frame, if any.
    pub preview: Option<[f64; 2]>,
    /// Solve information for optimisation-based controllers.
    pub solve: Option<SolveInfo>,
}

/// A steering controller, stepped at the control period.
pub trait Controller: Send {
    /// Short name (`pp`, `mpc`, a method name).
    fn name(&self) -> &str;
    /// Forget internal state before a new episode.
    fn reset(&mut self);
    /// Steering decision for this control step.
    fn steer(&mut self, obs: &Observation) -> SteerDecision;
}
