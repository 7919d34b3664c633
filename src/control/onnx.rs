//! A policy from a file as a steering controller (issue 20): `onnx:FILE` runs any ONNX model
//! with lpt's input contract through tract (a pure-Rust runtime); `safetensors:FILE` loads a
//! policy's weights ([`crate::interchange::safetensors`]) into the in-process network.
//!
//! The contract ([`crate::interchange::onnx::contract`]): one input `[1, 5]` float32, the
//! state `[x_ref, y_ref, vx, vy, r]` in SI units with the preview point the scenario's
//! `tasks.lookahead` ahead on the reference road in the vehicle frame (exactly what a learned
//! policy sees, [`crate::learn::policy_controller::observed_state`]); one output of one value,
//! the road-wheel angle command in rad, which is clamped to the car's limit. A model that does
//! not fit (other input count or shape, other output size, a non-finite output on a probe
//! state) is refused when it is loaded, with the reason.

use super::{Controller, Observation, SteerDecision};
use crate::learn::dataset::STATE_DIM;
use crate::learn::policy_controller::{PolicyController, observed_state};
use tract_onnx::prelude::*;

/// States a loaded model is tried on: at rest, and driving at 10 m/s in a gentle left turn.
const PROBES: [[f64; STATE_DIM]; 2] = [[0.0; STATE_DIM], [2.0, 0.1, 10.0, 0.05, 0.1]];

type Plan = SimplePlan<TypedFact, Box<dyn TypedOp>, Graph<TypedFact, Box<dyn TypedOp>>>;

/// An ONNX model driving the car.
pub struct OnnxController {
    name: String,
    plan: Plan,
    /// Preview distance, m.
    pub lookahead: f64,
    /// Steering saturation, rad.
    pub max_steer: f64,
}

impl std::fmt::Debug for OnnxController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxController")
            .field("name", &self.name)
            .field("lookahead", &self.lookahead)
            .finish()
    }
}

impl OnnxController {
    /// Load and check the model in `bytes` (`file` names it in errors and in the controller's
    /// name, `onnx:FILE`).
    pub fn from_bytes(bytes: &[u8], file: &str, lookahead: f64, max_steer: f64) -> Result<Self, String> {
        let fail = |what: &str, e: &dyn std::fmt::Display| format!("{file}: {what}: {e}");
        let onnx = tract_onnx::onnx();
        let proto =
            onnx.proto_model_for_read(&mut &bytes[..]).map_err(|e| fail("not a readable ONNX model", &e))?;
        // Non-finite weights are refused by name before tract sees them (it asserts on some).
        for t in proto.graph.iter().flat_map(|g| &g.initializer) {
            let floats: Vec<f64> = match t.data_type {
                1 => t
                    .float_data
                    .iter()
                    .map(|v| f64::from(*v))
                    .chain(
                        t.raw_data
                            .chunks_exact(4)
                            .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]]))),
                    )
                    .collect(),
                11 => t
                    .double_data
                    .iter()
                    .copied()
                    .chain(
                        t.raw_data.chunks_exact(8).map(|c| f64::from_le_bytes(std::array::from_fn(|i| c[i]))),
                    )
                    .collect(),
                _ => Vec::new(),
            };
            if let Some(i) = floats.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "{file}: initializer `{}` value {i} is {}: weights must be finite",
                    t.name, floats[i]
                ));
            }
        }
        // A panic inside tract on a model it cannot handle becomes a refusal.
        let model =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| onnx.model_for_proto_model(&proto)))
                .map_err(|_| format!("{file}: tract failed on this model"))?
                .map_err(|e| fail("not a model tract can run", &e))?;
        let (inputs, outputs) = (model.inputs.len(), model.outputs.len());
        if inputs != 1 || outputs != 1 {
            return Err(format!(
                "{file}: {inputs} inputs and {outputs} outputs; lpt drives a model of one input [1, {STATE_DIM}] float32 (the state) and one output (the steering)"
            ));
        }
        let plan = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            model
                .with_input_fact(0, f32::fact([1, STATE_DIM]).into())
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
        }))
        .map_err(|_| format!("{file}: tract failed on this model"))?
        .map_err(|e| fail(&format!("does not take one input of shape [1, {STATE_DIM}] float32"), &e))?;
        let c = OnnxController { name: format!("onnx:{file}"), plan, lookahead, max_steer };
        for probe in PROBES {
            let out = c.raw(&probe).map_err(|e| format!("{file}: {e}"))?;
            if !out.is_finite() {
                return Err(format!(
                    "{file}: the output on the state {probe:?} is {out}, not a finite steering angle"
                ));
            }
        }
        Ok(c)
    }

    /// Read and check the model at `path`.
    pub fn load(path: &str, lookahead: f64, max_steer: f64) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
        Self::from_bytes(&bytes, path, lookahead, max_steer)
    }

    /// The model's output for `state` (SI units), rad, unclamped.
    pub fn raw(&self, state: &[f64; STATE_DIM]) -> Result<f64, String> {
        let x: Vec<f32> = state.iter().map(|v| *v as f32).collect();
        let input = tract_ndarray::Array2::from_shape_vec((1, STATE_DIM), x).map_err(|e| e.to_string())?;
        let out =
            self.plan.run(tvec!(Tensor::from(input).into())).map_err(|e| format!("inference failed: {e}"))?;
        let view = out
            .first()
            .ok_or("the model returned no output")?
            .to_array_view::<f32>()
            .map_err(|e| format!("output: {e}"))?;
        if view.len() != 1 {
            return Err(format!(
                "the output has {} values (shape {:?}); a steering policy returns one",
                view.len(),
                view.shape()
            ));
        }
        Ok(view.iter().next().map_or(f64::NAN, |v| f64::from(*v)))
    }
}

impl Controller for OnnxController {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self) {}
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let (state, preview) = observed_state(obs.road, self.lookahead, obs.state, obs.projection.s);
        // A run-time failure (never seen after the load check) gives NaN: the episode ends on
        // the non-finite state it leads to.
        let delta = self.raw(&state).unwrap_or(f64::NAN).clamp(-self.max_steer, self.max_steer);
        SteerDecision { delta_cmd: delta, preview: Some(preview), solve: None }
    }
}

/// A safetensors policy file as a controller (`safetensors:FILE`), computing in `precision`.
pub fn safetensors_controller(
    path: &str,
    lookahead: f64,
    max_steer: f64,
    precision: crate::learn::real::Precision,
) -> Result<PolicyController, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
    let mut read = crate::interchange::safetensors::read(&bytes, path)?;
    read.policy.mlp = read.policy.mlp.with_precision(precision);
    Ok(PolicyController { name: format!("safetensors:{path}"), policy: read.policy, lookahead, max_steer })
}
