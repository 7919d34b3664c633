//! `lpt`, the binary's library: the command-line interface ([`cli`]) and the terminal UI's
//! rendering, keymap and event loop ([`tui`]). The domain lives in the workspace's crates
//! below it (`crates/`), none of which knows the terminal.

pub mod cli;
pub mod tui;
