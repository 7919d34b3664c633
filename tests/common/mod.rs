//! Helpers shared by the end-to-end tests. Each test crate compiles its own copy and uses only
//! part of it, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod mutate;
pub mod saves;
pub mod scripts;
