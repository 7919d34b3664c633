//! A policy from a file as a steering controller: `onnx:FILE` runs any ONNX model
//! with lpt's input contract through tract (a pure-Rust runtime); `safetensors:FILE` loads a
//! policy's weights ([`crate::safetensors`]) into the in-process network.
//!
//! The contract ([`crate::onnx::contract`]): one input `[1, 5]` float32, the
//! state `[x_ref, y_ref, vx, vy, r]` in SI units with the preview point the scenario's
//! `tasks.lookahead` ahead on the reference road in the vehicle frame (exactly what a learned
//! policy sees, [`lpt_learn::policy_controller::observed_state`]); one output of one value,
//! the road-wheel angle command in rad, which is clamped to the car's limit. A model that does
//! not fit (other input count, declared type or shape, other output size, a non-finite weight
//! or a non-finite output on a probe state) is refused when it is loaded, with the reason.

use lpt_collect::history::{History, HistorySpec, HistoryTracker, NO_HISTORY};
use lpt_learn::dataset::STATE_DIM;
use lpt_learn::policy_controller::{PolicyController, observed_state};
use lpt_sim::control::{Controller, Observation, SteerDecision};
use tract_onnx::prelude::*;

/// States a loaded model is tried on: at rest, and driving at 10 m/s in a gentle left turn.
const PROBES: [[f64; STATE_DIM]; 2] = [[0.0; STATE_DIM], [2.0, 0.1, 10.0, 0.05, 0.1]];

type Plan = SimplePlan<TypedFact, Box<dyn TypedOp>, Graph<TypedFact, Box<dyn TypedOp>>>;

/// An ONNX model driving the car.
pub struct OnnxController {
    name: String,
    plan: Plan,
    /// The history fed after the state (`learner.inputs`: the model takes `5 + width` inputs).
    history: HistoryTracker,
    inputs: usize,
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
        Self::from_bytes_with(bytes, file, lookahead, max_steer, HistorySpec::none())
    }

    /// The same for a model that takes the history `history` names after the state
    /// (`[1, 5 + width]`, the width of `learner.inputs`).
    pub fn from_bytes_with(
        bytes: &[u8],
        file: &str,
        lookahead: f64,
        max_steer: f64,
        history: HistorySpec,
    ) -> Result<Self, String> {
        let width = STATE_DIM + history.inputs.width();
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
        if let Some(graph) = &proto.graph {
            check_declared_input(graph, width).map_err(|e| format!("{file}: {e}"))?;
        }
        // A panic inside tract on a model it cannot handle becomes a refusal.
        let model =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| onnx.model_for_proto_model(&proto)))
                .map_err(|_| format!("{file}: tract failed on this model"))?
                .map_err(|e| fail("not a model tract can run", &e))?;
        let (inputs, outputs) = (model.inputs.len(), model.outputs.len());
        if inputs != 1 || outputs != 1 {
            return Err(format!(
                "{file}: {inputs} inputs and {outputs} outputs; lpt drives a model of one input [1, {width}] float32 (the state) and one output (the steering)"
            ));
        }
        let plan = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            model
                .with_input_fact(0, f32::fact([1, width]).into())
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
        }))
        .map_err(|_| format!("{file}: tract failed on this model"))?
        .map_err(|e| fail(&format!("does not take one input of shape [1, {width}] float32"), &e))?;
        let c = OnnxController {
            name: format!("onnx:{file}"),
            plan,
            history: HistoryTracker::new(history),
            inputs: width,
            lookahead,
            max_steer,
        };
        for probe in PROBES {
            let out = c.raw_with(&probe, &NO_HISTORY).map_err(|e| format!("{file}: {e}"))?;
            if !out.is_finite() {
                return Err(format!(
                    "{file}: the output on the state {probe:?} is {out}, not a finite steering angle"
                ));
            }
        }
        Ok(c)
    }

    /// Read and check the model at `path`, which takes the history `history` names.
    pub fn load(path: &str, lookahead: f64, max_steer: f64, history: HistorySpec) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
        Self::from_bytes_with(&bytes, path, lookahead, max_steer, history)
    }

    /// The model's output for `state` (SI units) without history, rad, unclamped.
    pub fn raw(&self, state: &[f64; STATE_DIM]) -> Result<f64, String> {
        self.raw_with(state, &NO_HISTORY)
    }

    /// The model's output for `state` and the values of `history` its inputs see, rad, unclamped.
    pub fn raw_with(&self, state: &[f64; STATE_DIM], history: &History) -> Result<f64, String> {
        let seen = self.history.inputs().slots().iter().filter_map(|&j| history.get(j));
        let x: Vec<f32> = state.iter().chain(seen).map(|v| *v as f32).collect();
        let input = tract_ndarray::Array2::from_shape_vec((1, self.inputs), x).map_err(|e| e.to_string())?;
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

/// The model's own declaration of its input, where it makes one: the graph inputs that are not
/// initializers must be one float32 tensor (ONNX data type 1) of rank 2 whose dimensions, where
/// fixed, are 1 (the batch: lpt feeds one state per control step) and `width` (the state, 5,
/// and the history of `learner.inputs`). Without this a model declaring `[1, 6]` whose graph
/// happens to run on 5 columns would be driven.
fn check_declared_input(graph: &tract_onnx::pb::GraphProto, width: usize) -> Result<(), String> {
    use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
    use tract_onnx::pb::type_proto::Value as Type;
    let weights: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let inputs: Vec<_> = graph.input.iter().filter(|i| !weights.contains(i.name.as_str())).collect();
    let [input] = inputs.as_slice() else {
        return Err(format!(
            "{} inputs; lpt drives a model of one input [1, {width}] float32 (the state)",
            inputs.len()
        ));
    };
    let Some(Type::TensorType(t)) = input.r#type.as_ref().and_then(|t| t.value.as_ref()) else {
        return Ok(());
    };
    if t.elem_type != 1 {
        return Err(format!(
            "input `{}` has ONNX data type {}; lpt gives float32 (data type 1)",
            input.name, t.elem_type
        ));
    }
    let Some(shape) = &t.shape else { return Ok(()) };
    let dims: Vec<String> = shape
        .dim
        .iter()
        .map(|d| match &d.value {
            Some(Dim::DimValue(v)) => v.to_string(),
            Some(Dim::DimParam(p)) => p.clone(),
            None => "?".into(),
        })
        .collect();
    let fixed = |i: usize| match shape.dim.get(i).and_then(|d| d.value.as_ref()) {
        Some(Dim::DimValue(v)) => Some(*v),
        _ => None,
    };
    let fits =
        dims.len() == 2 && fixed(0).is_none_or(|b| b == 1) && fixed(1).is_none_or(|n| n == width as i64);
    if !fits {
        let names = if width == STATE_DIM { "" } else { " and the history of learner.inputs" };
        return Err(format!(
            "input `{}` is declared [{}]; lpt gives [1, {width}] (batch 1 or symbolic, then x_ref, y_ref, vx, vy, r{names})",
            input.name,
            dims.join(", ")
        ));
    }
    Ok(())
}

impl Controller for OnnxController {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self) {
        self.history.reset();
    }
    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let (state, preview) = observed_state(obs.road, self.lookahead, obs.state, obs.projection.s);
        let history = self.history.observe(obs.state);
        // A run-time failure (never seen after the load check) gives NaN: the episode ends on
        // the non-finite state it leads to.
        let delta =
            self.raw_with(&state, &history).unwrap_or(f64::NAN).clamp(-self.max_steer, self.max_steer);
        self.history.commanded(obs.state, delta);
        SteerDecision { delta_cmd: delta, preview: Some(preview), solve: None }
    }
}

/// A safetensors policy file as a controller (`safetensors:FILE`), computing in `precision`;
/// the history its inputs name (its `lpt.inputs`) is kept as `history` says (the scenario's
/// history steps and nominal car).
pub fn safetensors_controller(
    path: &str,
    lookahead: f64,
    max_steer: f64,
    precision: lpt_learn::real::Precision,
    history: HistorySpec,
) -> Result<PolicyController, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
    let mut read = crate::safetensors::read(&bytes, path)?;
    read.policy.mlp = read.policy.mlp.with_precision(precision);
    let history = HistorySpec { inputs: read.policy.scaling.inputs, ..history };
    Ok(PolicyController::new(format!("safetensors:{path}"), read.policy, lookahead, max_steer, history))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::onnx::policy_model;
    use lpt_learn::dataset::Policy;
    use rand::SeedableRng;
    use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
    use tract_onnx::pb::type_proto::Value as Type;

    fn graph() -> tract_onnx::pb::GraphProto {
        let p =
            Policy::from_config(&lpt_learn::testing::quick(), &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        let bytes = policy_model(&p, &[]);
        tract_onnx::onnx().proto_model_for_read(&mut &bytes[..]).unwrap().graph.unwrap()
    }

    fn tensor_type(g: &mut tract_onnx::pb::GraphProto) -> &mut tract_onnx::pb::type_proto::Tensor {
        match g.input[0].r#type.as_mut().unwrap().value.as_mut().unwrap() {
            Type::TensorType(t) => t,
        }
    }

    #[test]
    fn the_declared_input_must_be_one_float32_state_of_five() {
        assert_eq!(check_declared_input(&graph(), STATE_DIM), Ok(()));
        // The batch fixed at 1 fits; at 8, or the state declared with 6 columns, does not.
        for (at, v, fits) in [(0, 1, true), (0, 8, false), (1, 6, false)] {
            let mut g = graph();
            tensor_type(&mut g).shape.as_mut().unwrap().dim[at].value = Some(Dim::DimValue(v));
            let got = check_declared_input(&g, STATE_DIM);
            assert_eq!(got.is_ok(), fits, "dim {at} = {v}: {got:?}");
            if !fits {
                assert!(got.unwrap_err().contains("lpt gives [1, 5]"));
            }
        }
        let mut g = graph();
        tensor_type(&mut g).shape.as_mut().unwrap().dim.pop();
        assert!(check_declared_input(&g, STATE_DIM).unwrap_err().contains("is declared [batch]"));
        let mut g = graph();
        tensor_type(&mut g).elem_type = 11;
        assert!(check_declared_input(&g, STATE_DIM).unwrap_err().contains("data type 11"));
        // An initializer listed among the inputs (older exporters) is not an input.
        let mut g = graph();
        let mut w = g.input[0].clone();
        w.name = g.initializer[0].name.clone();
        g.input.push(w.clone());
        assert_eq!(check_declared_input(&g, STATE_DIM), Ok(()));
        w.name = "second".into();
        g.input.push(w);
        assert!(check_declared_input(&g, STATE_DIM).unwrap_err().starts_with("2 inputs"));
        // No declared type: tract's own analysis decides.
        let mut g = graph();
        g.input[0].r#type = None;
        assert_eq!(check_declared_input(&g, STATE_DIM), Ok(()));
    }
}
