//! The episode being driven by hand (`episode`, `tick`, `run`): the [`CurrentEpisode`] with
//! its controller, how a controller is chosen by name (a baseline, or a method's policy) and
//! checked, and how an episode is started.

use super::{Result, Workbench, invalid};
use lpt_learn::dataset::Policy;
use lpt_learn::strategy::Method;
use lpt_sim::control::Controller;
use lpt_sim::episode::{Episode, EpisodeSpec};
use lpt_study::experiment::policy_controller;

/// The episode being driven, with its controller.
pub(super) struct CurrentEpisode {
    pub(super) controller_name: String,
    /// The policy of a method controller, as it was when the episode started (saved).
    pub(super) policy: Option<Policy>,
    controller: Box<dyn Controller>,
    pub(super) episode: Episode,
    /// Calls of `Episode::step` made (the last one may have ended it).
    pub(super) steps: usize,
}

impl CurrentEpisode {
    /// One control step; `true` when the episode has ended (before or by this step).
    pub(super) fn step(&mut self) -> bool {
        if self.episode.is_done() {
            return true;
        }
        self.steps += 1;
        self.episode.step(self.controller.as_mut())
    }
}

impl Workbench {
    pub(super) fn check_controller(&self, name: &str) -> Result<()> {
        if lpt_scenario::world::BASELINES.contains(&name) {
            return Ok(());
        }
        if lpt_scenario::world::is_file_controller(name) {
            // Loaded (and its model checked) now, so a bad file is refused by name.
            return self.world.baseline(name).map(|_| ()).map_err(invalid);
        }
        match Method::parse(name) {
            Ok(m) => self.method_index(m).map(|_| ()),
            Err(_) => Err(invalid(format!(
                "unknown controller `{name}` (expected one of {})",
                self.controller_names().join(", ")
            ))),
        }
    }

    /// A controller by name; a method's controller uses `policy` when given (a saved episode),
    /// else the method's current policy.
    pub(super) fn make_controller(
        &self,
        name: &str,
        policy: Option<Policy>,
    ) -> Result<(Box<dyn Controller>, Option<Policy>)> {
        if lpt_scenario::world::BASELINES.contains(&name) || lpt_scenario::world::is_file_controller(name) {
            return Ok((self.world.baseline(name).map_err(invalid)?, None));
        }
        let m = Method::parse(name).map_err(invalid)?;
        let learner = &self.learners[self.method_index(m)?];
        let mut c = policy_controller(&self.world, learner);
        if let Some(p) = policy {
            c.policy = p;
        }
        let p = c.policy.clone();
        Ok((Box::new(c), Some(p)))
    }

    pub(super) fn start_episode(
        &mut self,
        spec: EpisodeSpec,
        name: String,
        mut controller: Box<dyn Controller>,
        policy: Option<Policy>,
    ) -> Result<CurrentEpisode> {
        let episode = self.world.episode(spec).map_err(|e| invalid(format!("episode: {e}")))?;
        controller.reset();
        let cur = CurrentEpisode { controller_name: name, policy, controller, episode, steps: 0 };
        self.overlays.clear();
        self.autopsy = None;
        if self.overlays_enabled {
            self.overlays = self.make_overlays(&cur.episode.spec);
        }
        Ok(cur)
    }
}
