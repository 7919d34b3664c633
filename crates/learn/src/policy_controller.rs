//! The learned policy as a steering controller (paper eq. 1): delta = pi(P_ref, xi).
//!
//! At each control step the preview point is taken on the *reference road* at arc length
//! s + L (s = the CG's projection, L = the scenario's lookahead), expressed in the vehicle frame
//! exactly as in hindsight relabelling, and fed with [vx, vy, r] to the network. The output is
//! clamped to the actuator's steering limit.
//!
//! [`observed_state`] is that network input as a function of the plant state and its
//! projection; [`observed_states`] applies it to every row of an episode's trace (a row holds
//! the state and projection the controller was given at that step), so the states a policy saw
//! can be recomputed for any episode, whoever drove it.

use super::dataset::{Policy, STATE_DIM};
use lpt_collect::history::{HistorySpec, HistoryTracker};
use lpt_collect::relabel::to_vehicle_frame;
use lpt_sim::control::{Controller, Observation, SteerDecision};
use lpt_sim::episode::TraceRow;
use lpt_sim::road::Road;
use lpt_sim::vehicle::VehicleState;

/// The policy's input `[x_ref, y_ref, vx, vy, r]` for plant state `st` projected at arc length
/// `s`, and the preview point (world frame) on the reference road `lookahead` m ahead.
pub fn observed_state(
    road: &Road,
    lookahead: f64,
    st: &VehicleState,
    s: f64,
) -> ([f64; STATE_DIM], [f64; 2]) {
    let p = road.sample(s + lookahead);
    let [x_ref, y_ref] = to_vehicle_frame(st.x, st.y, st.psi, p.x, p.y);
    ([x_ref, y_ref, st.vx, st.vy, st.r], [p.x, p.y])
}

/// The policy's input at every control step of a trace (one per row, in order).
pub fn observed_states(road: &Road, lookahead: f64, trace: &[TraceRow]) -> Vec<[f64; STATE_DIM]> {
    trace.iter().map(|r| observed_state(road, lookahead, &r.state(), r.s).0).collect()
}

/// A policy driving the plant.
#[derive(Debug, Clone)]
pub struct PolicyController {
    pub name: String,
    pub policy: Policy,
    /// Preview distance, m.
    pub lookahead: f64,
    /// Steering saturation, rad.
    pub max_steer: f64,
    /// The history of this drive (`learner.inputs`; none for the paper's inputs), as the
    /// collected samples hold it.
    pub history: HistoryTracker,
}

impl PolicyController {
    /// `policy` steering with preview `lookahead` (m) up to `max_steer` (rad), keeping the
    /// history `history` names.
    pub fn new(name: String, policy: Policy, lookahead: f64, max_steer: f64, history: HistorySpec) -> Self {
        PolicyController { name, policy, lookahead, max_steer, history: HistoryTracker::new(history) }
    }

    /// The network input at this observation: [x_ref, y_ref, vx, vy, r] and the preview point.
    pub fn state(&self, obs: &Observation) -> ([f64; STATE_DIM], [f64; 2]) {
        observed_state(obs.road, self.lookahead, obs.state, obs.projection.s)
    }
}

impl Controller for PolicyController {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self) {
        self.history.reset();
    }
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let (state, preview) = self.state(obs);
        let history = self.history.observe(obs.state);
        let delta = self.policy.predict_with(&state, &history).clamp(-self.max_steer, self.max_steer);
        self.history.commanded(obs.state, delta);
        SteerDecision { delta_cmd: delta, preview: Some(preview), solve: None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_collect::history::Inputs;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Records the states and histories the policy is fed.
    struct Recording(PolicyController, Vec<[f64; STATE_DIM]>, Vec<lpt_collect::history::History>);

    impl Controller for Recording {
        fn name(&self) -> &str {
            self.0.name()
        }
        fn reset(&mut self) {
            self.0.reset();
        }
        fn steer(&mut self, obs: &Observation) -> SteerDecision {
            self.1.push(self.0.state(obs).0);
            self.2.push(self.0.history.clone().observe(obs.state));
            self.0.steer(obs)
        }
    }

    fn spec(world: &lpt_sim::world::World, inputs: Inputs) -> HistorySpec {
        HistorySpec {
            inputs,
            steps: 4,
            period: world.config.simulation.control_period,
            nominal: lpt_sim::vehicle::bicycle::LinearBicycle::from_config(&world.config.vehicle),
        }
    }

    fn recorded_drive(inputs: Inputs) -> (lpt_sim::episode::Episode, Recording) {
        let world = lpt_sim::testing::quick_world();
        let mut cfg = crate::testing::quick();
        cfg.inputs = inputs;
        let policy = Policy::from_config(&cfg, &mut ChaCha8Rng::seed_from_u64(1));
        let ctrl = PolicyController::new(
            "p".into(),
            policy,
            lpt_collect::testing::quick().lookahead,
            world.config.vehicle.steering.max_angle,
            spec(&world, inputs),
        );
        let mut rec = Recording(ctrl, Vec::new(), Vec::new());
        let ep = world.drive(world.evaluation_spec(), &mut rec).unwrap();
        assert!(ep.trace().len() > 10);
        (ep, rec)
    }

    /// The states recomputed from a trace are bit for bit the ones the network was fed.
    #[test]
    fn observed_states_of_a_trace_are_what_the_policy_saw() {
        let (ep, rec) = recorded_drive(Inputs::Paper);
        let from_trace = observed_states(ep.road(), rec.0.lookahead, ep.trace());
        let bits = |v: &[[f64; 5]]| v.iter().map(|s| s.map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&from_trace), bits(&rec.1));
        assert!(rec.2.iter().all(lpt_collect::history::is_no_history));
    }

    /// The history a driving policy sees is what the collection of its trace would give its
    /// samples, bit for bit; and it is not all zero.
    #[test]
    fn the_history_online_is_the_history_of_the_log() {
        let (ep, rec) = recorded_drive(Inputs::Residual);
        let rows: Vec<_> = ep.trace().iter().map(|r| (r.state(), r.delta_cmd)).collect();
        let world = lpt_sim::testing::quick_world();
        let from_log = lpt_collect::history::history_of_log(&rows, &[], &spec(&world, Inputs::Residual));
        let bits =
            |v: &[lpt_collect::history::History]| v.iter().map(|s| s.map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&from_log), bits(&rec.2));
        assert!(rec.2.iter().skip(2).any(|h| h[0] != 0.0 && h[1] != 0.0 && h[2] != 0.0), "{:?}", &rec.2[..4]);
    }
}
