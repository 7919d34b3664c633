//! Task-balanced eviction: the random memory's rule, also offered to the evaluated memory.

use std::collections::BTreeMap;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::{FullContext, FullDecision, FullRule, Novel};
use crate::memory::{Entry, RejectReason, ReplaceCause};

/// Let `m` be the task other than the sample's with the most entries (ties: the lowest task
/// id). If the sample's task holds fewer entries than `m`, a uniformly random entry of `m` is
/// evicted ([`ReplaceCause::Balance`]); else the sample is rejected
/// ([`RejectReason::QuotaReached`]). Each task then holds about `capacity / tasks` entries.
#[derive(Clone, Copy, Debug, Default)]
pub struct Balanced;

impl FullRule for Balanced {
    fn decide(&self, ctx: &mut FullContext<'_>, novel: &Novel) -> FullDecision {
        let counts = ctx.task_counts();
        match balanced_eviction(ctx.entries, &counts, novel.task, ctx.rng) {
            Some((position, _)) => FullDecision::Evict { position, cause: ReplaceCause::Balance },
            None => FullDecision::Reject(RejectReason::QuotaReached),
        }
    }
}

/// The balanced eviction for a sample of `task` (see [`Balanced`]): `(position, its task)` of
/// the entry to evict, or `None` to reject. `counts` are the entries per task. Draws one
/// number from `rng` when it evicts.
pub fn balanced_eviction(
    entries: &[Entry],
    counts: &BTreeMap<usize, usize>,
    task: usize,
    rng: &mut ChaCha8Rng,
) -> Option<(usize, usize)> {
    let own = counts.get(&task).copied().unwrap_or(0);
    let victim_task = counts.iter().filter(|(t, c)| **t != task && **c > 0).fold(
        None::<(usize, usize)>,
        |best, (&t, &c)| match best {
            Some((_, bc)) if bc >= c => best,
            _ => Some((t, c)),
        },
    );
    let (vt, vc) = victim_task.filter(|&(_, vc)| own < vc)?;
    let k = rng.random_range(0..vc);
    let pos = entries
        .iter()
        .enumerate()
        .filter(|(_, e)| e.task == vt)
        .nth(k)
        .map(|(p, _)| p)
        .expect("count matches entries");
    Some((pos, vt))
}
