//! The study around the learner ([`lpt_learn`]): the experiment protocol, which has every
//! method learn the task stream and evaluates it after each task, and its `results.json`
//! ([`experiment`]); the fixed controllers it compares against ([`baselines`]); the coverage
//! of the test episode by the training states ([`coverage`]); one run and its folder ([`run`]);
//! the controllers' traces ([`trace`]); summaries over seeds ([`summary`]) with their
//! statistics ([`stats`]); the comparison of two runs paired by seed ([`run_comparison`]); and
//! the figures of one experiment and of many seeds ([`report`]); why one drive failed
//! ([`autopsy`]).

pub mod adaptation;
pub mod autopsy;
pub mod baselines;
pub mod coverage;
pub mod experiment;
pub mod further_tests;
pub mod readiness;
pub mod report;
pub mod run;
pub mod run_comparison;
pub mod stats;
pub mod summary;
pub mod trace;
