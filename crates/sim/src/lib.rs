//! The simulator: the reference road ([`road`]), the 3-DOF dual-track vehicle with
//! magic-formula tyres ([`vehicle`]), the baseline controllers, pure pursuit and a dynamic MPC
//! ([`control`]), closed-loop episodes ([`episode`]), the excitation of collection runs
//! ([`excitation`]), and the [`world`] that drives them. Each part owns its settings and their
//! checks; [`config::SimConfig`] holds them together.

pub mod config;
pub mod control;
pub mod episode;
pub mod excitation;
pub mod road;
pub mod testing;
pub mod vehicle;
pub mod world;
