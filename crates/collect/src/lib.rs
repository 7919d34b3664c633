//! Data collection: the task stream's settings and plan ([`config`], [`tasks`]), the MPC
//! driving runs that make each task's experience, their hindsight relabelling into samples
//! ([`relabel`], [`dataset`]) and the task files of `lpt collect` ([`task_files`]).

pub mod config;
pub mod dataset;
pub mod history;
pub mod relabel;
pub mod task_files;
pub mod tasks;
pub mod testing;
