//! `replay`: experience replay from a random episodic memory.

use super::{Context, Info, MemoryKind, Strategy};

/// Replay: g = d/dtheta of the MSE on the current minibatch joined with `memory_batch` random
/// memory entries (one mean over both); memory = a random subset of `memory_per_task`
/// samples per task.
pub struct Replay;

impl Strategy for Replay {
    fn info(&self) -> Info {
        Info { name: "replay", paper_label: "Replay", relative_cost: 4 }
    }
    fn memory(&self) -> MemoryKind {
        MemoryKind::Random
    }
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        if ctx.memory_len() > 0 {
            ctx.push_memory_batch();
        }
        ctx.gradient_of_scratch(false)
    }
}
