//! Settings for tests and benches: the shipped scenarios' `[learner]`.

use crate::config::LearnerConfig;

/// The quick scenario's `[learner]`.
pub fn quick() -> LearnerConfig {
    lpt_sim::testing::table(lpt_sim::testing::QUICK_TOML, "learner")
}

/// The paper scenario's `[learner]`.
pub fn paper() -> LearnerConfig {
    lpt_sim::testing::table(lpt_sim::testing::PAPER_TOML, "learner")
}
