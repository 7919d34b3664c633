//! `lpt`: a life-long path-tracking workbench.
//!
//! Domain modules ([`scenario`], [`road`], [`vehicle`], [`control`], [`episode`], [`learn`],
//! [`study`]) know nothing of the terminal; the command-line interface lives in [`cli`], the terminal UI's
//! rendering, keymap and event loop in [`tui`].

pub mod cli;
pub mod control;
pub mod episode;
pub mod excitation;
pub mod interchange;
pub mod learn;
pub mod report;
pub mod road;
pub mod scenario;
pub mod seed;
pub mod study;
pub mod tui;
pub mod vehicle;
pub mod workbench;
pub mod world;
