//! The full-memory rule of every result before the validated rules (now `coverage`).

use super::{FullContext, FullDecision, FullRule, Novel};
use crate::memory::{RejectReason, ReplaceCause};

/// Evict the entry with the highest EVAL (ties: the oldest) if the novel sample's EVAL is
/// strictly lower ([`ReplaceCause::Capacity`]), else reject it ([`RejectReason::Full`]).
///
/// With EVAL = a^2 (eq. 11) this is a ratchet: the largest |a| held can only fall.
#[derive(Clone, Copy, Debug, Default)]
pub struct HighestEval;

impl FullRule for HighestEval {
    fn decide(&self, ctx: &mut FullContext<'_>, novel: &Novel) -> FullDecision {
        let entries = ctx.entries;
        let worst = entries.iter().enumerate().fold(None::<usize>, |best, (p, e)| match best {
            Some(b) if entries[b].eval >= e.eval => best,
            _ => Some(p),
        });
        match worst {
            Some(p) if novel.eval < entries[p].eval => {
                FullDecision::Evict { position: p, cause: ReplaceCause::Capacity }
            }
            _ => FullDecision::Reject(RejectReason::Full { highest: worst.map(|p| entries[p].reference()) }),
        }
    }
}
