//! `agem-me` (the paper's LL-ME): A-GEM with memory evaluation.

use super::{Context, Info, MemoryKind, Strategy, agem};

/// LL-ME: the A-GEM step of [`agem`] (eq. 4: if g . g_ref < 0,
/// g <- g - (g . g_ref / g_ref . g_ref) g_ref, g_ref on a random memory batch), with the
/// memory selected by evaluation (eq. 8-10, `eta` on the scaled states, EVAL = a^2 of eq. 11).
pub struct AgemMe;

impl Strategy for AgemMe {
    fn info(&self) -> Info {
        Info { name: "agem-me", paper_label: "LL-ME", relative_cost: 5 }
    }
    fn memory(&self) -> MemoryKind {
        MemoryKind::Evaluated
    }
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        agem::project_against_memory(ctx)
    }
}
