//! The continual learner, and only it: the tasks it learns from (relabelled runs, their
//! files), the policy network and its arithmetic, the optimiser, the episodic memory, the
//! gradient projections, the strategies (one file per method in [`strategies`], named by
//! [`strategy::Method`]), the [`learner`] that runs them task after task, the paper's metrics
//! and the policy as a controller. The study around the learner (the experiment protocol,
//! `results.json`, summaries over seeds) is [`crate::study`].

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
