//! The continual learner: policy network, optimiser, episodic memory, gradient projections,
//! strategies and the paper's metrics.

pub mod adam;
pub mod check;
pub mod dataset;
pub mod learner;
pub mod memory;
pub mod metrics;
pub mod mlp;
pub mod neighbour_grid;
pub mod policy_controller;
pub mod projection;
pub mod real;
pub mod relabel;
pub mod strategies;
pub mod strategy;
pub mod task_files;
pub mod tasks;
