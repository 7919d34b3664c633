//! The learner's view of the collected data: fixed feature scaling, minibatch packing and the
//! policy (network + scaling). The samples themselves are [`lpt_collect::dataset`].

use serde::{Deserialize, Serialize};

pub use lpt_collect::dataset::{Dataset, STATE_DIM, Sample, split_blocks};
pub use lpt_collect::history::{HISTORY_DIM, History, Inputs, NO_HISTORY, is_no_history};

use super::mlp::{Mlp, Workspace};
use crate::config::LearnerConfig;
use lpt_base::check::{Checked, ensure};

/// Fixed physical feature scaling: the network sees `state[i] / state_scales[i]`, then (with
/// history inputs, `learner.inputs`) `history[i] / history_scales[i]` for the first
/// history values `inputs.slots()` names, and predicts `action / action_scale`. Set once from the
/// scenario (`learner.feature_scales`, `learner.history_scales`, `learner.action_scale`) before
/// the first task and stored with the policy; never refitted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureScaling {
    pub state_scales: [f64; STATE_DIM],
    pub action_scale: f64,
    /// Which history the network sees after the state (absent: none, the paper's inputs).
    #[serde(default, skip_serializing_if = "Inputs::is_paper")]
    pub inputs: Inputs,
    /// The history values' scales (absent with the paper's inputs).
    #[serde(default, skip_serializing_if = "is_no_history")]
    pub history_scales: History,
}

/// Most inputs a policy network takes: the state and the widest history.
pub const MAX_INPUTS: usize = STATE_DIM + HISTORY_DIM;

impl FeatureScaling {
    /// The scaling of the paper's five inputs.
    pub fn new(state_scales: [f64; STATE_DIM], action_scale: f64) -> Self {
        FeatureScaling { state_scales, action_scale, inputs: Inputs::Paper, history_scales: NO_HISTORY }
    }

    /// The same with the history `inputs` scaled by `history_scales`.
    pub fn with_history(self, inputs: Inputs, history_scales: History) -> Self {
        let history_scales = if inputs.is_paper() { NO_HISTORY } else { history_scales };
        FeatureScaling { inputs, history_scales, ..self }
    }

    /// The scales of a (validated) learner configuration.
    pub fn from_config(cfg: &LearnerConfig) -> Self {
        Self::new(cfg.feature_scales, cfg.action_scale).with_history(cfg.inputs, cfg.history_scales())
    }

    /// Network inputs: 5 and the history's width.
    pub fn input_dim(&self) -> usize {
        STATE_DIM + self.inputs.width()
    }

    /// The scales of every network input, in order.
    pub fn input_scales(&self) -> Vec<f64> {
        let mut v = self.state_scales.to_vec();
        v.extend(self.inputs.slots().iter().map(|&j| self.history_scales[j]));
        v
    }

    /// The scaled state part of the network input.
    #[inline]
    pub fn scale_state(&self, state: &[f64; STATE_DIM]) -> [f64; STATE_DIM] {
        std::array::from_fn(|i| state[i] / self.state_scales[i])
    }

    /// The network input for a physical state and history: the first [`Self::input_dim`]
    /// values of the array.
    #[inline]
    pub fn scale_input(&self, state: &[f64; STATE_DIM], history: &History) -> [f64; MAX_INPUTS] {
        std::array::from_fn(|i| {
            if i < STATE_DIM {
                state[i] / self.state_scales[i]
            } else {
                let slots = self.inputs.slots();
                slots.get(i - STATE_DIM).map_or(0.0, |&j| history[j] / self.history_scales[j])
            }
        })
    }

    /// Appends the network input of sample `s` to `inputs`.
    #[inline]
    fn push_input(&self, s: &Sample, inputs: &mut Vec<f64>) {
        inputs.extend_from_slice(&self.scale_state(&s.state));
        for &j in self.inputs.slots() {
            inputs.push(s.history[j] / self.history_scales[j]);
        }
    }

    /// Network target for a physical action (rad).
    #[inline]
    pub fn scale_action(&self, action: f64) -> f64 {
        action / self.action_scale
    }

    /// Physical action (rad) for a network output.
    #[inline]
    pub fn unscale_action(&self, y: f64) -> f64 {
        y * self.action_scale
    }

    /// Packs `samples[indices]` into scaled flat buffers: `inputs` (`n x input_dim` row-major) and
    /// `targets` (`n`). The buffers are cleared first and reuse their capacity.
    pub fn pack(&self, samples: &[Sample], indices: &[usize], inputs: &mut Vec<f64>, targets: &mut Vec<f64>) {
        inputs.clear();
        targets.clear();
        for &i in indices {
            let s = &samples[i];
            self.push_input(s, inputs);
            targets.push(self.scale_action(s.action));
        }
    }

    /// Packs every sample of `samples`, in order.
    pub fn pack_all(&self, samples: &[Sample], inputs: &mut Vec<f64>, targets: &mut Vec<f64>) {
        inputs.clear();
        targets.clear();
        for s in samples {
            self.push_input(s, inputs);
            targets.push(self.scale_action(s.action));
        }
    }
}

/// Reusable minibatch buffers (scaled inputs `n x 5` and targets `n`).
#[derive(Debug, Clone, Default)]
pub struct MiniBatch {
    pub inputs: Vec<f64>,
    pub targets: Vec<f64>,
}

impl MiniBatch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Fills the buffers with `data[indices]`, scaled.
    pub fn fill(&mut self, scaling: &FeatureScaling, data: &[Sample], indices: &[usize]) {
        scaling.pack(data, indices, &mut self.inputs, &mut self.targets);
    }

    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }
}

/// The learned steering policy: a network on scaled features plus its fixed scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    pub mlp: Mlp,
    pub scaling: FeatureScaling,
}

/// Samples per chunk when evaluating a dataset (bounds the workspace).
const EVAL_CHUNK: usize = 512;

/// Buffers of [`Policy::mse`], kept per thread (a b row evaluates every task's test set).
#[derive(Default)]
struct EvalBuffers {
    ws: Workspace,
    inputs: Vec<f64>,
    targets: Vec<f64>,
    out: Vec<f64>,
}

thread_local! {
    static EVAL_BUFFERS: std::cell::RefCell<EvalBuffers> = std::cell::RefCell::new(EvalBuffers::default());
}

impl Policy {
    /// # Panics
    /// If the network is not `n -> ... -> 1` with n the scaling's inputs.
    pub fn new(mlp: Mlp, scaling: FeatureScaling) -> Self {
        assert_eq!(mlp.input_dim(), scaling.input_dim(), "policy network input must be the scaling's");
        assert_eq!(mlp.output_dim(), 1, "policy network output must be 1");
        Policy { mlp, scaling }
    }

    /// A freshly initialised `n -> hidden... -> 1` policy (n = 5 and the history's width) from the learner configuration.
    pub fn from_config(cfg: &LearnerConfig, rng: &mut impl rand::Rng) -> Self {
        Self::new(
            Mlp::new(&Self::sizes_of(cfg), rng).with_precision(cfg.precision),
            FeatureScaling::from_config(cfg),
        )
    }

    /// The layer sizes of the configuration's network: `5 + history width, hidden..., 1`.
    pub fn sizes_of(cfg: &LearnerConfig) -> Vec<usize> {
        let mut sizes = vec![STATE_DIM + cfg.inputs.width()];
        sizes.extend_from_slice(&cfg.hidden);
        sizes.push(1);
        sizes
    }

    /// `Ok` when this is a policy of the configuration `cfg` (its network's sizes and its
    /// fixed scaling) with finite weights, else the refusal naming the field under `path`.
    pub fn check_against(&self, cfg: &LearnerConfig, path: &str) -> Checked {
        self.mlp.check_sizes(&Self::sizes_of(cfg), &format!("{path}.mlp"))?;
        ensure(self.mlp.precision() == cfg.precision, || {
            (
                format!("{path}.mlp.precision"),
                format!(
                    "{}, the scenario's learner.precision is {}",
                    self.mlp.precision().name(),
                    cfg.precision.name()
                ),
            )
        })?;
        ensure(self.scaling == FeatureScaling::from_config(cfg), || {
            (
                format!("{path}.scaling"),
                "differs from the scenario's learner.feature_scales and learner.action_scale".into(),
            )
        })?;
        // Learning never keeps non-finite weights (the divergence guard), so a policy holds none.
        let params = self.mlp.params();
        let bad = params.iter().position(|w| !w.is_finite());
        ensure(bad.is_none(), || {
            let i = bad.unwrap_or_default();
            (format!("{path}.mlp.params[{i}]"), format!("{:?}: a policy's weights are finite", params[i]))
        })
    }

    /// Commanded steering (rad) for a physical state without history (the paper's inputs, or
    /// the first step of a drive).
    #[inline]
    pub fn predict(&self, state: &[f64; STATE_DIM]) -> f64 {
        self.predict_with(state, &NO_HISTORY)
    }

    /// Commanded steering (rad) for a physical state and its history.
    #[inline]
    pub fn predict_with(&self, state: &[f64; STATE_DIM], history: &History) -> f64 {
        let x = self.scaling.scale_input(state, history);
        self.scaling.unscale_action(self.mlp.forward_one(&x[..self.scaling.input_dim()]))
    }

    /// Test MSE in physical units (rad^2): `(1/N) sum (predict(s) - a)^2`; 0 for empty data.
    /// This is the `b[k][j]` of the metrics.
    pub fn mse(&self, data: &Dataset) -> f64 {
        if data.is_empty() {
            return 0.0;
        }
        EVAL_BUFFERS.with_borrow_mut(|b| {
            let mut sse = 0.0;
            for chunk in data.samples.chunks(EVAL_CHUNK) {
                self.scaling.pack_all(chunk, &mut b.inputs, &mut b.targets);
                b.out.resize(chunk.len(), 0.0);
                self.mlp.forward_batch_with(&mut b.ws, &b.inputs, &mut b.out);
                for (y, s) in b.out.iter().zip(chunk) {
                    let e = self.scaling.unscale_action(*y) - s.action;
                    sse += e * e;
                }
            }
            sse / data.len() as f64
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adam::Adam;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn scaling_round_trip_and_pack() {
        let sc = FeatureScaling::new([10.0, 2.0, 15.0, 1.0, 0.5], 0.3);
        let s = [4.0, -1.0, 7.5, 0.2, -0.1];
        let x = sc.scale_state(&s);
        assert_eq!(x, [0.4, -0.5, 0.5, 0.2, -0.2]);
        for a in [-0.5, -0.01, 0.0, 0.123, 0.6] {
            assert!((sc.unscale_action(sc.scale_action(a)) - a).abs() <= 1e-16);
        }
        let data = [Sample::new(s, 0.15), Sample::new([1.0; 5], -0.3)];
        let mut batch = MiniBatch::new();
        batch.fill(&sc, &data, &[1, 0, 1]);
        assert_eq!(batch.len(), 3);
        assert_eq!(&batch.inputs[5..10], &x);
        assert_eq!(batch.targets, vec![-1.0, 0.5, -1.0]);
    }

    #[test]
    fn policy_predict_and_mse_are_physical() {
        let sc = FeatureScaling::new([10.0, 2.0, 15.0, 1.0, 0.5], 0.3);
        let mlp = Mlp::new(&[5, 16, 1], &mut ChaCha8Rng::seed_from_u64(5));
        let policy = Policy::new(mlp.clone(), sc);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let data: Dataset = (0..1100)
            .map(|_| Sample {
                state: std::array::from_fn(|_| 3.0 * (rng.random::<f64>() - 0.5)),
                action: 0.2 * (rng.random::<f64>() - 0.5),
                history: NO_HISTORY,
            })
            .collect();
        let s = data.samples[3].state;
        let direct = 0.3 * mlp.forward_one(&sc.scale_state(&s));
        assert!((policy.predict(&s) - direct).abs() < 1e-15);
        let mse: f64 = data.iter().map(|smp| (policy.predict(&smp.state) - smp.action).powi(2)).sum::<f64>()
            / data.len() as f64;
        assert!((policy.mse(&data) - mse).abs() < 1e-12 * mse);
        // = scaled training loss times action_scale^2.
        let (mut xi, mut yi) = (Vec::new(), Vec::new());
        sc.pack_all(&data.samples, &mut xi, &mut yi);
        assert!((mlp.loss(&xi, &yi) * 0.09 - mse).abs() < 1e-12 * mse);
        let json = serde_json::to_string(&policy).unwrap();
        let back: Policy = serde_json::from_str(&json).unwrap();
        assert_eq!(back.scaling, sc);
    }

    /// Trains `[5, 32, 32, 1]` on `0.3 tanh(x0 - x1) + 0.1 x2` with Adam; returns final params
    /// and test MSE.
    fn train_known_function(seed: u64) -> (Vec<f64>, f64) {
        let f = |x: &[f64; 5]| 0.3 * (x[0] - x[1]).tanh() + 0.1 * x[2];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut gen_data = |n: usize| -> Dataset {
            (0..n)
                .map(|_| {
                    let state = std::array::from_fn(|_| 2.0 * rng.random::<f64>() - 1.0);
                    Sample::new(state, f(&state))
                })
                .collect()
        };
        let train = gen_data(2000);
        let test = gen_data(500);
        let sc = FeatureScaling::new([1.0; 5], 1.0);
        let mut policy = Policy::new(Mlp::new(&[5, 32, 32, 1], &mut rng), sc);
        let mut adam = Adam::with_lr(policy.mlp.n_params(), 3e-3);
        let mut grad = vec![0.0; policy.mlp.n_params()];
        let mut batch = MiniBatch::new();
        let mut ws = Workspace::new();
        let mut idx = vec![0usize; 64];
        for _ in 0..3000 {
            for i in idx.iter_mut() {
                *i = rng.random_range(0..train.len());
            }
            batch.fill(&sc, &train.samples, &idx);
            policy.mlp.loss_and_grad_with(&mut ws, &batch.inputs, &batch.targets, &mut grad);
            adam.step(policy.mlp.params_mut(), &grad);
        }
        (policy.mlp.params().to_vec(), policy.mse(&test))
    }

    #[test]
    fn training_learns_a_known_function_deterministically() {
        let (p1, mse1) = train_known_function(11);
        eprintln!("known-function test MSE {mse1:.3e}");
        assert!(mse1 < 1e-3, "test MSE {mse1}");
        let (p2, mse2) = train_known_function(11);
        assert_eq!(p1, p2, "same seed, bitwise same parameters");
        assert_eq!(mse1.to_bits(), mse2.to_bits());
    }

    #[test]
    fn check_against_the_configuration() {
        let cfg = crate::testing::quick();
        let mut p = Policy::from_config(&cfg, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(p.check_against(&cfg, "p"), Ok(()));
        p.mlp.params_mut()[0] = f64::NAN;
        assert_eq!(p.check_against(&cfg, "p").unwrap_err().0, "p.mlp.params[0]", "weights are finite");
        let mut other = cfg.clone();
        other.hidden = vec![64];
        assert_eq!(p.check_against(&other, "p").unwrap_err().0, "p.mlp.sizes");
        other = cfg.clone();
        other.action_scale *= 2.0;
        assert_eq!(p.check_against(&other, "p").unwrap_err().0, "p.scaling");
        other = cfg.clone();
        other.precision = match cfg.precision {
            crate::real::Precision::F32 => crate::real::Precision::F64,
            crate::real::Precision::F64 => crate::real::Precision::F32,
        };
        let e = p.check_against(&other, "p").unwrap_err();
        assert_eq!(e.0, "p.mlp.precision");
        assert!(e.1.contains("f64") && e.1.contains("f32"), "{}", e.1);
        assert_eq!(
            Policy::from_config(&other, &mut ChaCha8Rng::seed_from_u64(3)).check_against(&other, "p"),
            Ok(())
        );
    }
}
