//! The terminal UI: pure render functions over a [`ViewModel`] of plain domain data, one
//! keymap table ([`KEYMAP`]) for keys, help and hints, view-only state ([`UiState`]), and a
//! terminal guard plus an event loop generic over the ratatui backend ([`terminal`]).
//!
//! The workbench never appears here: application glue implements [`AppLike`] (fill a
//! [`ViewModel`], turn non-view [`Action`]s into workbench commands, advance work per frame)
//! and calls [`run_app`].
//!
//! Charts: `B_k` is drawn on a log10 axis (labels `1e-3`, `3e-3` in rad^2), since the curves
//! of different methods differ by orders of magnitude; closed-loop max |e_y| is linear.
//! Trace and Steering share the s window: the episode's section, or +-`zoom_half_width` m
//! around the vehicle in zoom mode (`z`, `+`, `-`); steering is the commanded angle in degrees.

pub mod app;
mod autopsy;
pub mod command_log;
pub mod demo;
pub mod keymap;
pub mod line_editor;
pub mod numbers;
mod panes;
pub mod render;
pub mod report;
pub mod results;
pub mod state;
pub mod terminal;
mod theme;
pub mod view_model;

#[cfg(test)]
mod tests;

pub use keymap::{Action, Binding, KEYMAP, Key, action_for, hints};
pub use render::{LayoutKind, TOO_SMALL, render};
pub use state::{Pane, SCATTER_AXES, UiState, no_color_from_env};
pub use terminal::{AppLike, EventSource, LoopConfig, ScriptedEvents, TerminalGuard, run_app, run_app_with};
pub use view_model::{Job, MethodSeries, Overlay, Pose, TaskRow, TaskStatus, ViewModel};
