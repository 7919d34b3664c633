//! The continual learner, and only it: the policy network and its arithmetic, the optimiser,
//! the episodic memory, the gradient projections, the strategies (one file per method in
//! [`strategies`], named by [`strategy::Method`]), the [`learner`] that runs them task after
//! task, the paper's metrics and the policy as a controller. It learns from the tasks that
//! `lpt_collect` makes; the study around it (the experiment protocol, `results.json`, summaries
//! over seeds) is `lpt_study`.

pub mod adam;
pub mod config;
pub mod dataset;
pub mod learner;
pub mod memory;
pub mod metrics;
pub mod mlp;
pub mod policy_controller;
pub mod projection;
pub mod real;
pub mod registry;
pub mod state_index;
pub mod strategies;
pub mod strategy;
pub mod testing;
