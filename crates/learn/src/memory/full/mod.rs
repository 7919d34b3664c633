//! What a novel sample (eq. 8: no entry within eta) does when the evaluated memory is full.
//!
//! The paper is silent here, and the rule decides what a full memory holds (README, "The
//! evaluated memory's rules"), so it is the setting `learner.memory_full`, one type per rule
//! behind [`FullRule`]:
//!
//! | name | rule | what the memory becomes |
//! |---|---|---|
//! | `highest-eval` | evict the entry with the highest EVAL anywhere if the sample's is strictly lower | with EVAL = a^2 a ratchet: the largest steering leaves first, task after task |
//! | `balanced` | evict a random entry of the most-represented other task, unless the sample's task holds at least as many | each task holds about `capacity / tasks` entries, as in the random memory |
//! | `coverage` | evict one of the closest pair of entries if the sample lies farther from the memory than they lie from each other | entries spread over the state space (a greedy max-min spacing) |
//!
//! Adding a rule: a file here with a type implementing [`FullRule`], a variant of
//! [`MemoryFull`] and its line in [`MemoryFull::rule`]; or, in another crate, the type there
//! and one call of [`register`]: the scenario then names it
//! `memory_full = { custom = "NAME" }`.

mod balanced;
mod coverage;
mod highest_eval;

pub use balanced::{Balanced, balanced_eviction};
pub use coverage::Coverage;
pub use coverage::Density;
pub use highest_eval::HighestEval;

use std::collections::BTreeMap;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Entry, RejectReason, ReplaceCause, State};
use crate::registry::{Kind, Registered, kind};
use crate::state_index::{Standardised, StateIndex};

/// The novel sample offered to a full memory.
#[derive(Clone, Copy, Debug)]
pub struct Novel {
    /// Its task.
    pub task: usize,
    pub state: State,
    /// Its EVAL score.
    pub eval: f64,
}

/// What the memory shows a [`FullRule`].
pub struct FullContext<'a> {
    /// The entries, in id order (positions index them).
    pub entries: &'a [Entry],
    /// The memory's RNG (the only randomness a rule may use).
    pub rng: &'a mut ChaCha8Rng,
    /// Nearest-neighbour distances of the entries, when the rule asked for them
    /// ([`FullRule::needs_density`]).
    pub density: Option<&'a Density>,
    /// The entries by state (ids as in `entries`, the similarity test's standardised metric):
    /// nearest entries and neighbourhoods without a scan.
    pub index: &'a StateIndex<Standardised>,
}

impl FullContext<'_> {
    /// Entries per task, ascending by task.
    pub fn task_counts(&self) -> BTreeMap<usize, usize> {
        super::task_counts(self.entries)
    }
}

/// A full rule's decision.
#[derive(Clone, Debug, PartialEq)]
pub enum FullDecision {
    /// Evict the entry at `position`; the sample enters.
    Evict { position: usize, cause: ReplaceCause },
    /// The sample does not enter.
    Reject(RejectReason),
}

/// A rule for novel samples offered to a full evaluated memory.
pub trait FullRule: Sync {
    /// Does [`decide`](Self::decide) read [`FullContext::density`]? (It costs a nearest-
    /// neighbour table kept up to date through the update.)
    fn needs_density(&self) -> bool {
        false
    }

    /// The decision for `novel` (nothing within eta of it), the memory being full.
    fn decide(&self, ctx: &mut FullContext<'_>, novel: &Novel) -> FullDecision;
}

/// A full-memory rule registered from outside the crate ([`register`]).
pub type CustomRule = Registered<dyn FullRule>;

kind!(dyn FullRule, "full-memory rule", (Vec::new(), MemoryFull::ALL.iter().map(|r| r.name()).collect()));

/// Register a full-memory rule defined outside this crate under `name`: a scenario then
/// chooses it as `memory_full = { custom = "NAME" }`, and saves name it so. The first rule
/// registered under a name stands (registering the name again returns it); a built-in rule's
/// name, or one not made of lower-case letters, digits and `-`, is refused.
pub fn register(name: &'static str, rule: &'static dyn FullRule) -> Result<MemoryFull, String> {
    <dyn FullRule as Kind>::registry().register(name, rule, |_, _| true).map(MemoryFull::Custom)
}

/// The rules, by the name `learner.memory_full` takes (a registered one as `{ custom = NAME }`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MemoryFull {
    /// [`HighestEval`]: the rule of every result before the validated rules.
    #[default]
    HighestEval,
    /// [`Balanced`].
    Balanced,
    /// [`Coverage`].
    Coverage,
    /// A rule registered with [`register`].
    Custom(CustomRule),
}

impl MemoryFull {
    /// Every built-in rule.
    pub const ALL: [MemoryFull; 3] = [MemoryFull::HighestEval, MemoryFull::Balanced, MemoryFull::Coverage];

    /// The registry: the rule of this choice.
    pub fn rule(self) -> &'static dyn FullRule {
        match self {
            MemoryFull::HighestEval => &HighestEval,
            MemoryFull::Balanced => &Balanced,
            MemoryFull::Coverage => &Coverage,
            MemoryFull::Custom(c) => c.item(),
        }
    }

    /// The name users type.
    pub fn name(self) -> &'static str {
        match self {
            MemoryFull::HighestEval => "highest-eval",
            MemoryFull::Balanced => "balanced",
            MemoryFull::Coverage => "coverage",
            MemoryFull::Custom(c) => c.name(),
        }
    }
}
