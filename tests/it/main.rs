//! The end-to-end tests, one binary (one link instead of one per file): each module drives
//! the library's crates or the `lpt` binary as a user or a script would.

mod common;

mod cli;
mod closed_loop;
mod custom_eval;
mod excitation;
mod faults;
mod generated_inputs;
mod generated_saves;
mod generated_scripts;
mod generated_tasks;
mod history_inputs;
mod interrupt;
mod learning;
mod policy_files;
mod regressions;
mod reproduce;
mod resource_bounds;
mod road_files;
mod save_crash;
mod workbench;
