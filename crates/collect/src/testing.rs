//! Settings for tests and benches: the quick scenario's task stream.

use crate::config::TaskStreamConfig;

/// The quick scenario's `[tasks]`.
pub fn quick() -> TaskStreamConfig {
    lpt_sim::testing::table(lpt_sim::testing::QUICK_TOML, "tasks")
}

/// The paper scenario's `[tasks]`.
pub fn paper() -> TaskStreamConfig {
    lpt_sim::testing::table(lpt_sim::testing::PAPER_TOML, "tasks")
}

/// The quick scenario's stream in its world: a [`StreamSource`](crate::tasks::StreamSource)
/// for tests.
pub struct QuickStream {
    pub world: lpt_sim::world::World,
    pub stream: TaskStreamConfig,
    pub seed: u64,
}

impl QuickStream {
    /// The quick scenario's world, stream and seed (7).
    pub fn new() -> Self {
        QuickStream { world: lpt_sim::testing::quick_world(), stream: quick(), seed: 7 }
    }
}

impl Default for QuickStream {
    fn default() -> Self {
        Self::new()
    }
}

impl crate::tasks::StreamSource for QuickStream {
    fn world(&self) -> &lpt_sim::world::World {
        &self.world
    }
    fn stream(&self) -> &TaskStreamConfig {
        &self.stream
    }
    fn seed(&self) -> u64 {
        self.seed
    }
}
