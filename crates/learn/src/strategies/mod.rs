//! The continual-learning strategies: one file per method, each a small type implementing
//! [`Strategy`], and the registry [`strategy`] that maps a [`Method`] to it.
//!
//! The [`Learner`](super::learner::Learner) runs the loop that every method shares (draw the
//! minibatch, check the step for divergence, take the Adam step, offer the task to the memory)
//! and asks the method's strategy at the points where methods differ, in the spirit of
//! Mammoth's `observe` and Avalanche's plugins:
//!
//! | hook | asked | default |
//! |---|---|---|
//! | [`Strategy::memory`] | by `Learner::new`: which episodic memory to keep | none |
//! | [`Strategy::pool`] | by `begin_task`: the tasks minibatches are drawn from | the task |
//! | [`Strategy::gradient`] | every step, minibatch drawn: the loss and the gradient to apply | plain |
//! | [`Strategy::after_task`] | after a task learned to its end and offered to the memory | nothing |
//! | [`Strategy::keeps_state`] | by `check_restored`: whether a save holds the method's state | no |
//!
//! Names, paper labels and relative costs ([`Method::name`], ...) come from [`Strategy::info`].
//!
//! # Adding a method
//!
//! A method is one file with a type implementing [`Strategy`] (its doc comment the update
//! rule it implements) and one registry line:
//!
//! - inside this crate: `strategies/NAME.rs`, declared below with `mod NAME;`, and its line in
//!   [`IN_CRATE`];
//! - in another crate: the same type there, and one call of
//!   [`register`](crate::strategy::register) before the scenario is loaded (the example crate
//!   `examples/sgd-clip` does this and runs its method beside A-GEM).
//!
//! Either way the method is then named like the built-in ones everywhere (scenario files,
//! `--methods`, results, saves), reads its settings from its own table
//! `[learner.method_settings.NAME]` ([`Context::settings`], checked by
//! [`Strategy::check_settings`]) and keeps its state across tasks in the learner's `state`
//! slot ([`Context::state_mut`], saved with the learner and checked on load by
//! [`Strategy::check_state`]). The seven methods of the first releases are variants of
//! [`Method`] and are saved by variant name (EWC's state is the learner's `ewc` field); the
//! save format keeps them so.

mod agem;
mod agem_me;
mod ewc;
mod gem;
mod joint;
mod naive;
mod replay;

pub(crate) use ewc::EwcAnchor;

use super::dataset::{Policy, Sample};
use super::learner::{LearnerStats, Scratch};
use super::memory::EpisodicMemory;
use super::strategy::Method;
use crate::config::LearnerConfig;
use lpt_base::settings::Checker;
use lpt_collect::tasks::Task;
use rand_chacha::ChaCha8Rng;

/// Methods of this crate beyond the seven of [`Method`]'s variants, one line each: they are
/// named and saved like registered ones ([`Method::Custom`]).
pub static IN_CRATE: &[&'static dyn Strategy] = &[];

/// The strategy of `method` (the registry: one line per method).
pub fn strategy(method: Method) -> &'static dyn Strategy {
    match method {
        Method::Custom(c) => c.item(),
        Method::Naive => &naive::Naive,
        Method::Agem => &agem::Agem,
        Method::AgemMe => &agem_me::AgemMe,
        Method::Gem => &gem::Gem,
        Method::Replay => &replay::Replay,
        Method::Ewc => &ewc::Ewc,
        Method::Joint => &joint::Joint,
    }
}

/// The episodic memory a method keeps (built by the learner from its configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryKind {
    /// No memory.
    None,
    /// A seeded random subset of `memory_per_task` samples per task (A-GEM's "LL-no-ME").
    Random,
    /// Memory evaluation with `eta` on the feature scales (eq. 8-11, "LL-ME").
    Evaluated,
}

/// The tasks whose training samples a task's minibatches are drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pool {
    /// The task being learned only.
    CurrentTask,
    /// Every task seen so far, the current one included (tasks whose learning diverged left
    /// out).
    TasksSoFar,
}

/// What users and reports call a method, and what it costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Info {
    /// The name users type, e.g. `agem-me` (also the seed label of the method's learner and
    /// memory).
    pub name: &'static str,
    /// The paper's label where it has one, else the method's common name.
    pub paper_label: &'static str,
    /// A rough training cost relative to naive (see [`Method::relative_cost`]).
    pub relative_cost: u32,
}

/// A continual-learning method: what it does where methods differ (see the module docs).
pub trait Strategy: Sync {
    /// The method's name, paper label and cost.
    fn info(&self) -> Info;

    /// The episodic memory the method keeps.
    fn memory(&self) -> MemoryKind {
        MemoryKind::None
    }

    /// The tasks a task's minibatches are drawn from.
    fn pool(&self) -> Pool {
        Pool::CurrentTask
    }

    /// One step's loss (scaled units) and the gradient to apply, left in the context's `g`.
    /// The step's minibatch is in the context's samples. May use the memory, draw from the
    /// learner's generator and count projections; the learner checks the result for
    /// divergence and takes the Adam step.
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        ctx.gradient_of_scratch(false)
    }

    /// After `task` was learned to its end (not after a diverging step), once the memory took
    /// its data.
    fn after_task(&self, _ctx: &mut Context<'_>, _task: &Task) {}

    /// Whether a learner of this method that offered `offered_tasks` tasks to its memory and
    /// strategy (see `Learner::offered_tasks`) holds the method's saved state (the learner's
    /// `ewc` field): what `Learner::check_restored` expects of a save.
    fn keeps_state(&self, _offered_tasks: usize) -> bool {
        false
    }

    /// Check the method's settings, the table `[learner.method_settings.NAME]` (`None` when
    /// the scenario has none), naming a bad value under `path`. By default a method takes no
    /// settings.
    fn check_settings(&self, settings: Option<&toml::Table>, c: &mut Checker, path: &str) {
        if settings.is_some() {
            c.fail(path, &format!("method `{}` takes no settings", self.info().name));
        }
    }

    /// Check what the method would store for a network of `network_parameters` over
    /// `planned_runs` tasks (GEM's gradients), failing `learner.methods` when it is too much.
    fn check_resources(&self, _network_parameters: usize, _planned_runs: usize, _c: &mut Checker) {}

    /// Whether `state`, the learner's `state` slot restored from a save after
    /// `offered_tasks` tasks, is state this method could have left there ([`Context::state_mut`]);
    /// the error says what is wrong. By default a method keeps none.
    fn check_state(&self, state: Option<&serde_json::Value>, _offered_tasks: usize) -> Result<(), String> {
        match state {
            None => Ok(()),
            Some(_) => Err(format!("state for method `{}`, which keeps none", self.info().name)),
        }
    }
}

/// What of the learner a strategy's hooks see: its configuration, policy, memory, generator,
/// counters, the method's settings and state, and the reusable buffers (with the gradient
/// helpers below).
pub struct Context<'a> {
    pub(crate) cfg: &'a LearnerConfig,
    pub(crate) policy: &'a Policy,
    pub(crate) memory: Option<&'a EpisodicMemory>,
    pub(crate) rng: &'a mut ChaCha8Rng,
    pub(crate) stats: &'a mut LearnerStats,
    pub(crate) ewc: &'a mut Option<EwcAnchor>,
    pub(crate) scratch: &'a mut Scratch,
    pub(crate) settings: Option<&'a toml::Table>,
    pub(crate) state: &'a mut Option<serde_json::Value>,
}

impl Context<'_> {
    /// The learner's settings (`[learner]`).
    pub fn config(&self) -> &LearnerConfig {
        self.cfg
    }

    /// The policy being trained (its weights as they are before this step).
    pub fn policy(&self) -> &Policy {
        self.policy
    }

    /// The episodic memory, for a method that keeps one ([`Strategy::memory`]).
    pub fn memory(&self) -> Option<&EpisodicMemory> {
        self.memory
    }

    /// The learner's generator: the only randomness a method may use (seeded per method).
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        self.rng
    }

    /// Count one projected step in the learner's statistics (`projections` of the results).
    pub fn count_projection(&mut self) {
        self.stats.projections += 1;
    }

    /// The method's settings: its table `[learner.method_settings.NAME]`, if the scenario
    /// has one.
    pub fn settings(&self) -> Option<&toml::Table> {
        self.settings
    }

    /// The method's state across tasks, saved with the learner (`None` until the method
    /// keeps some; checked on load by [`Strategy::check_state`]).
    pub fn state_mut(&mut self) -> &mut Option<serde_json::Value> {
        self.state
    }

    /// The step's samples: the minibatch, then whatever the method appended.
    pub fn samples(&self) -> &[Sample] {
        &self.scratch.samples
    }

    /// The step's samples, to append to (e.g. memory entries) before a gradient helper.
    pub fn samples_mut(&mut self) -> &mut Vec<Sample> {
        &mut self.scratch.samples
    }

    /// The gradient to apply (left by a gradient helper, changed by the method).
    pub fn g_mut(&mut self) -> &mut Vec<f64> {
        &mut self.scratch.g
    }

    /// The second gradient (left by the helpers when asked for a reference gradient).
    pub fn g_ref(&self) -> &[f64] {
        &self.scratch.g_ref
    }

    /// Entries in the memory (0 without one).
    pub fn memory_len(&self) -> usize {
        self.memory.map_or(0, |m| m.len())
    }

    /// Append a random batch of `memory_batch` memory entries to the samples.
    pub fn push_memory_batch(&mut self) {
        let mem = self.memory.expect("memory method");
        let pos = mem.sample_batch(self.cfg.memory_batch, self.rng);
        self.push_memory_samples(&pos);
    }

    /// Append memory entries at `positions` to the samples.
    pub fn push_memory_samples(&mut self, positions: &[usize]) {
        let mem = self.memory.expect("memory method");
        for &p in positions {
            let e = mem.entry(p);
            self.scratch.samples.push(Sample { state: e.state, action: e.action, history: e.history });
        }
    }

    /// Loss and gradient (into `g_ref` if `out_is_ref`, else `g`) of the MSE on the samples,
    /// scaled units.
    pub fn gradient_of_scratch(&mut self, out_is_ref: bool) -> f64 {
        let sc = &mut *self.scratch;
        self.policy.scaling.pack_all(&sc.samples, &mut sc.inputs, &mut sc.targets);
        let n = self.policy.mlp.n_params();
        let out = if out_is_ref { &mut sc.g_ref } else { &mut sc.g };
        out.resize(n, 0.0);
        self.policy.mlp.loss_and_grad_with(&mut sc.ws, &sc.inputs, &sc.targets, out)
    }

    /// Loss of the first `n_first` samples, their gradient into `g` and the gradient of the
    /// rest into `g_ref` (bit for bit two [`Self::gradient_of_scratch`]).
    pub fn gradient_pair_of_scratch(&mut self, n_first: usize) -> f64 {
        let sc = &mut *self.scratch;
        self.policy.scaling.pack_all(&sc.samples, &mut sc.inputs, &mut sc.targets);
        let n = self.policy.mlp.n_params();
        sc.g.resize(n, 0.0);
        sc.g_ref.resize(n, 0.0);
        let mlp = &self.policy.mlp;
        mlp.loss_and_grad_pair_with(&mut sc.ws, &sc.inputs, &sc.targets, n_first, &mut sc.g, &mut sc.g_ref).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The registry gives every method the strategy of its own name, and the names stay those
    /// saves and scenario files use.
    #[test]
    fn every_method_has_its_strategy() {
        let names: Vec<&str> = Method::BUILT_IN.iter().map(|&m| strategy(m).info().name).collect();
        assert_eq!(names, ["naive", "agem", "agem-me", "gem", "replay", "ewc", "joint"]);
        for m in Method::BUILT_IN {
            assert_eq!(Method::parse(strategy(m).info().name), Ok(m));
        }
    }
}
