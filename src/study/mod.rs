//! The study around the learner ([`crate::learn`]): the experiment protocol, which has every
//! method learn the task stream and evaluates it after each task, and its `results.json`
//! ([`experiment`]); the fixed controllers it compares against ([`baselines`]); the coverage of the test episode by the training states ([`coverage`]);
//! the controllers' traces ([`trace`]); summaries over seeds ([`summary`]) with their
//! statistics ([`stats`]); and the comparison of two runs paired by seed ([`run_comparison`]).

pub mod baselines;
pub mod coverage;
pub mod experiment;
pub mod further_tests;
pub mod run_comparison;
pub mod stats;
pub mod summary;
pub mod trace;

// The tests of `experiment` name the task stream `super::super::tasks` (from when the study
// lived in `learn`); kept resolving so the move leaves `experiment.rs` as it was.
#[cfg(test)]
use crate::learn::tasks;
