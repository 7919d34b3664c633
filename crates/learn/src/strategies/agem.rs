//! `agem` (the paper's LL-no-ME): A-GEM with a random episodic memory.

use super::{Context, Info, MemoryKind, Strategy};
use crate::projection::agem_project;

/// LL-no-ME: g on the current minibatch and g_ref on `memory_batch` random memory entries
/// (both in one pass); if g . g_ref < 0,
///
/// g <- g - (g . g_ref / g_ref . g_ref) g_ref  (eq. 4),
///
/// on the whole flattened gradient. Memory = a random subset of `memory_per_task` samples per
/// task, per-task quotas kept balanced.
pub struct Agem;

impl Strategy for Agem {
    fn info(&self) -> Info {
        Info { name: "agem", paper_label: "LL-no-ME", relative_cost: 4 }
    }
    fn memory(&self) -> MemoryKind {
        MemoryKind::Random
    }
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        project_against_memory(ctx)
    }
}

/// The A-GEM step (eq. 4) against a random batch of the memory, whatever its selection; the
/// plain gradient while the memory is empty. Returns the current minibatch's loss.
pub(super) fn project_against_memory(ctx: &mut Context<'_>) -> f64 {
    if ctx.memory_len() == 0 {
        return ctx.gradient_of_scratch(false);
    }
    // g and g_ref in one pass: the task batch followed by a random memory batch.
    let n_task = ctx.scratch.samples.len();
    ctx.push_memory_batch();
    let loss = ctx.gradient_pair_of_scratch(n_task);
    if agem_project(&mut ctx.scratch.g, &ctx.scratch.g_ref) {
        ctx.stats.projections += 1;
    }
    loss
}
