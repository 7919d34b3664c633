//! The continual learner: policy network, optimiser, episodic memory, gradient projections,
//! strategies and the paper's metrics.

pub mod adam;
pub mod dataset;
pub mod memory;
pub mod metrics;
pub mod mlp;
pub mod projection;
