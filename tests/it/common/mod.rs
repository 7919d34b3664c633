//! Helpers shared by the end-to-end tests.

pub mod mutate;
pub mod saves;
pub mod scripts;
