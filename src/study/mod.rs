//! The study around the learner: the experiment protocol and its `results.json`, coverage of
//! the test episode by the training states, the controllers' traces, summaries over seeds and
//! their statistics, and the comparison of two runs paired by seed.

pub mod coverage;
pub mod experiment;
pub mod run_comparison;
pub mod stats;
pub mod summary;
pub mod trace;

// The tests of `experiment` name the task stream `super::super::tasks` (from when the study
// lived in `learn`); kept resolving so the move leaves `experiment.rs` as it was.
#[cfg(test)]
use crate::learn::tasks;
