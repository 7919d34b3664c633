//! `lpt`'s ground floor, below every subsystem: seed derivation ([`seed`]), the checks every
//! settings type runs on itself ([`settings`]), the checks of restored state ([`check`]) and
//! atomic file writes ([`files`]). Nothing here knows a road, a car or a network.

pub mod check;
pub mod files;
pub mod seed;
pub mod settings;
