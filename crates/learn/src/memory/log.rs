//! The decision log: what happened to each offered sample ([`Decision`], with its
//! [`ReplaceCause`] or [`RejectReason`]), and one [`Update`] per offered task with its
//! [`Counts`].

use serde::{Deserialize, Serialize};

use super::EntryRef;

/// Why an evicting insertion happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplaceCause {
    /// Eq. 9: the new sample has the lowest EVAL in `S_k`; its similar entries leave.
    Similar,
    /// Novel sample, memory full: it displaced the entry with the highest EVAL.
    Capacity,
    /// Memory full: it displaced a random entry of the most-represented task (the random
    /// memory, and the evaluated one under `memory_full = "balanced"`).
    Balance,
    /// Evaluated memory full (`memory_full = "coverage"`): it lies farther from the memory
    /// than the closest pair of entries, one of which it displaced.
    Coverage,
}

/// Why an offered sample did not enter the memory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum RejectReason {
    /// Eq. 9: an old similar entry (`by`) has an EVAL lower than or equal to the sample's. The
    /// other similar entries of `S_k` (`collapsed`) were evicted in favour of `by`.
    Dominated {
        /// The surviving entry.
        by: EntryRef,
        /// Entries evicted because `by` was better (may be empty).
        collapsed: Vec<EntryRef>,
    },
    /// Novel sample, memory full, and its EVAL is not lower than the highest EVAL in memory
    /// (`highest`; `None` when the capacity is 0).
    Full {
        /// The entry with the highest EVAL.
        highest: Option<EntryRef>,
    },
    /// Memory full (random, or evaluated under `memory_full = "balanced"`) and the sample's
    /// task already holds at least as many entries as any other task.
    QuotaReached,
    /// Evaluated memory full (`memory_full = "coverage"`) and the sample lies no farther from
    /// its nearest entry (`nearest`; `None` when the capacity is 0) than the closest pair of
    /// entries from each other.
    Crowded {
        /// The entry nearest to the sample.
        nearest: Option<EntryRef>,
    },
    /// Non-finite state or action.
    NonFinite,
}

/// What happened to one offered sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "decision")]
pub enum Decision {
    /// The sample entered without evicting anything.
    Inserted {
        /// The new entry.
        entry: EntryRef,
    },
    /// The sample entered and evicted `evicted` (the sample is the evictor).
    Replaced {
        /// The new entry (the evictor).
        entry: EntryRef,
        /// Why it could evict.
        cause: ReplaceCause,
        /// Entries it evicted (at least one).
        evicted: Vec<EntryRef>,
    },
    /// The sample did not enter.
    Rejected {
        /// Task of the sample.
        task: usize,
        /// Index of the sample in the task's training data.
        sample: usize,
        /// Why, or by whom.
        reason: RejectReason,
    },
}

impl Decision {
    /// Task of the offered sample.
    pub fn task(&self) -> usize {
        match self {
            Decision::Inserted { entry } | Decision::Replaced { entry, .. } => entry.task,
            Decision::Rejected { task, .. } => *task,
        }
    }

    /// Index of the offered sample in its task's training data.
    pub fn sample(&self) -> usize {
        match self {
            Decision::Inserted { entry } | Decision::Replaced { entry, .. } => entry.sample,
            Decision::Rejected { sample, .. } => *sample,
        }
    }

    /// Every eviction this decision caused, as `(evictor, evicted)`. The evictor is the new
    /// entry for [`Decision::Replaced`] and the surviving old entry for a dominated rejection.
    pub fn evictions(&self) -> Vec<(EntryRef, EntryRef)> {
        match self {
            Decision::Replaced { entry, evicted, .. } => evicted.iter().map(|e| (*entry, *e)).collect(),
            Decision::Rejected { reason: RejectReason::Dominated { by, collapsed }, .. } => {
                collapsed.iter().map(|e| (*by, *e)).collect()
            }
            _ => Vec::new(),
        }
    }

    /// Every entry the decision names: the new entry, the entries it evicted, the dominating
    /// or highest entry and the collapsed ones.
    pub(super) fn refs(&self) -> Vec<&EntryRef> {
        match self {
            Decision::Inserted { entry } => vec![entry],
            Decision::Replaced { entry, evicted, .. } => std::iter::once(entry).chain(evicted).collect(),
            Decision::Rejected { reason: RejectReason::Dominated { by, collapsed }, .. } => {
                std::iter::once(by).chain(collapsed).collect()
            }
            Decision::Rejected { reason: RejectReason::Full { highest }, .. } => highest.iter().collect(),
            Decision::Rejected { reason: RejectReason::Crowded { nearest }, .. } => nearest.iter().collect(),
            Decision::Rejected { .. } => Vec::new(),
        }
    }

    /// Whether the decision was taken by a full memory's rule (a capacity, balance or coverage
    /// eviction; a full, quota or crowded rejection).
    pub fn met_a_full_memory(&self) -> bool {
        matches!(
            self,
            Decision::Replaced {
                cause: ReplaceCause::Capacity | ReplaceCause::Balance | ReplaceCause::Coverage,
                ..
            } | Decision::Rejected {
                reason: RejectReason::Full { .. } | RejectReason::QuotaReached | RejectReason::Crowded { .. },
                ..
            }
        )
    }

    pub(crate) fn n_evicted(&self) -> usize {
        match self {
            Decision::Replaced { evicted, .. } => evicted.len(),
            Decision::Rejected { reason: RejectReason::Dominated { collapsed, .. }, .. } => collapsed.len(),
            _ => 0,
        }
    }
}

/// Counts of one update (or summed over updates).
///
/// `inserted + replaced + rejected == offered`; `evicted` counts entries that left the memory
/// (a replacing sample may evict several; a dominated rejection may collapse others).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// Samples offered to the memory (all of the task's data for evaluated memory, the random
    /// subset for random memory).
    pub offered: usize,
    /// Offered samples that entered without evicting.
    pub inserted: usize,
    /// Offered samples that entered by evicting at least one entry.
    pub replaced: usize,
    /// Offered samples that did not enter.
    pub rejected: usize,
    /// Entries evicted.
    pub evicted: usize,
}

impl Counts {
    pub(super) fn add(&mut self, d: &Decision) {
        self.offered += 1;
        match d {
            Decision::Inserted { .. } => self.inserted += 1,
            Decision::Replaced { .. } => self.replaced += 1,
            Decision::Rejected { .. } => self.rejected += 1,
        }
        self.evicted += d.n_evicted();
    }

    pub(super) fn merge(&mut self, o: &Counts) {
        self.offered += o.offered;
        self.inserted += o.inserted;
        self.replaced += o.replaced;
        self.rejected += o.rejected;
        self.evicted += o.evicted;
    }
}

/// The memory update after one learned task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Update {
    /// The task offered.
    pub task: usize,
    /// Number of samples in the task's data.
    pub available: usize,
    /// Summary of `decisions`.
    pub counts: Counts,
    /// One decision per offered sample, in the order they were taken.
    pub decisions: Vec<Decision>,
    /// Memory size after the update.
    pub len_after: usize,
}
