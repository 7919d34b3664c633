//! Display overlays: the baselines (PP and MPC) driven on the current episode's spec next to
//! it, in budget left over by jobs. They are for display only and not part of the saved state.

use super::Workbench;
use lpt_sim::control::Controller;
use lpt_sim::episode::{Episode, EpisodeSpec, TraceRow};

/// A baseline driven on the current episode's spec, for display (not part of the state).
pub struct Overlay {
    pub controller: String,
    episode: Episode,
    driver: Box<dyn Controller>,
}

impl Overlay {
    pub fn trace(&self) -> &[TraceRow] {
        self.episode.trace()
    }
    pub fn is_done(&self) -> bool {
        self.episode.is_done()
    }
}

impl Workbench {
    /// Compute PP and MPC runs of each new episode's spec for display (`overlays()`), in
    /// budget left over by jobs. Off by default (headless runs do not need them).
    pub fn set_overlays(&mut self, on: bool) {
        self.overlays_enabled = on;
        if on {
            self.reset_overlays();
        } else {
            self.overlays.clear();
        }
    }

    pub(super) fn make_overlays(&self, spec: &EpisodeSpec) -> Vec<Overlay> {
        lpt_scenario::world::BASELINES
            .iter()
            .filter_map(|name| {
                let mut driver = self.world.baseline(name).ok()?;
                driver.reset();
                let episode = self.world.episode(spec.clone()).ok()?;
                Some(Overlay { controller: name.to_string(), episode, driver })
            })
            .collect()
    }

    fn reset_overlays(&mut self) {
        self.overlays = match &self.episode {
            Some(e) => self.make_overlays(&e.episode.spec),
            None => Vec::new(),
        };
    }

    pub(super) fn advance_overlays(&mut self, mut budget: usize) {
        for o in &mut self.overlays {
            while budget > 0 && !o.episode.is_done() {
                o.episode.step(o.driver.as_mut());
                budget -= 1;
            }
        }
    }
}
