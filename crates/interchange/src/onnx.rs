//! A learned policy as an ONNX model (policies out and in).
//!
//! The graph takes the policy's input in SI units and returns the commanded steering in rad:
//!
//! ```text
//! state [batch, 5] float32  (x_ref, y_ref m; vx, vy m/s; r rad/s)
//!   x_0 = Div(state, state_scales)                     the feature scales
//!   z_l = Gemm(x_l, W_l, b_l, transB = 1) = x_l W_l^T + b_l
//!   x_(l+1) = Tanh(z_l)                                 every layer but the last
//!   steering [batch, 1] = Mul(z_last, action_scale)      rad, positive left, not clamped
//! ```
//!
//! `W_l` is stored `[out, in]` as our [`lpt_learn::mlp::Mlp`] holds it (and PyTorch's
//! `Linear`), as float32 (the parameters rounded to nearest, as the `f32` passes use them).
//! With history inputs (`learner.inputs`, [`lpt_collect::history`]) the state is followed by the
//! history values the policy sees, `[batch, 5 + width]`, and `state_scales` holds their scales
//! too (`lpt.inputs`, `lpt.history_steps` name them).
//!
//! The model's `metadata_props` state the input contract (`lpt.input`, `lpt.output`,
//! `lpt.lookahead`, `lpt.frame`) and where the policy comes from (`lpt.scenario_hash`,
//! `lpt.method`, `lpt.task`, `lpt.seed`, ...).
//!
//! The protobuf is written by hand ([`super::protobuf`], about 60 lines): the model needs six
//! message types and four field kinds, and a protobuf crate would add a code generator (prost
//! with its build script) or a large runtime for that. The reading side is tract's
//! ([`crate::file_policy`]), so what is written here is checked by an independent parser.
//! ONNX IR version 8, default-domain opset 17.

use super::protobuf::Message;
use lpt_learn::dataset::{Policy, STATE_DIM};

/// ONNX IR version written (ONNX 1.10-1.12).
pub const IR_VERSION: i64 = 8;
/// Default-domain operator set written.
pub const OPSET: i64 = 17;
/// The graph's input name.
pub const INPUT: &str = "state";
/// The graph's output name.
pub const OUTPUT: &str = "steering";

/// `TensorProto.DataType.FLOAT`.
const FLOAT: i64 = 1;
/// `AttributeProto.AttributeType.INT`.
const ATTR_INT: i64 = 2;

/// A float32 initializer `name` of shape `dims`.
fn tensor(name: &str, dims: &[usize], values: impl IntoIterator<Item = f32>) -> Message {
    let raw: Vec<u8> = values.into_iter().flat_map(f32::to_le_bytes).collect();
    let mut t = Message::new();
    for d in dims {
        t = t.int(1, *d as i64);
    }
    t.int(2, FLOAT).string(8, name).bytes(9, &raw)
}

/// A node `op(inputs) -> output`, with integer attributes.
fn node(op: &str, inputs: &[&str], output: &str, ints: &[(&str, i64)]) -> Message {
    let mut n = Message::new();
    for i in inputs {
        n = n.string(1, i);
    }
    n = n.string(2, output).string(3, &format!("{op}_{output}")).string(4, op);
    for (name, v) in ints {
        n = n.message(5, &Message::new().string(1, name).int(3, *v).int(20, ATTR_INT));
    }
    n
}

/// A float32 value `[batch, width]` of the graph's interface.
fn value_info(name: &str, width: usize) -> Message {
    let shape = Message::new()
        .message(1, &Message::new().string(2, "batch"))
        .message(1, &Message::new().int(1, width as i64));
    let tensor_type = Message::new().int(1, FLOAT).message(2, &shape);
    Message::new().string(1, name).message(2, &Message::new().message(1, &tensor_type))
}

/// The model of `policy` with `metadata` (key, value) pairs, as ONNX bytes.
pub fn policy_model(policy: &Policy, metadata: &[(String, String)]) -> Vec<u8> {
    let mlp = &policy.mlp;
    let sizes = mlp.sizes();
    let params = mlp.params();
    let scales = policy.scaling.input_scales();
    let width = policy.scaling.input_dim();
    let mut graph = Message::new().string(2, "lpt_policy");
    graph = graph.message(5, &tensor("state_scales", &[width], scales.iter().map(|s| *s as f32)));
    graph = graph.message(5, &tensor("action_scale", &[1], [policy.scaling.action_scale as f32]));
    graph = graph.message(1, &node("Div", &[INPUT, "state_scales"], "x0", &[]));
    let last = mlp.n_layers() - 1;
    for l in 0..=last {
        let (w, b) = mlp.layer_ranges(l);
        let (wn, bn) = (format!("W{l}"), format!("b{l}"));
        graph =
            graph.message(5, &tensor(&wn, &[sizes[l + 1], sizes[l]], params[w].iter().map(|v| *v as f32)));
        graph = graph.message(5, &tensor(&bn, &[sizes[l + 1]], params[b].iter().map(|v| *v as f32)));
        let (x, z) = (format!("x{l}"), format!("z{l}"));
        graph = graph.message(1, &node("Gemm", &[&x, &wn, &bn], &z, &[("transB", 1)]));
        if l < last {
            graph = graph.message(1, &node("Tanh", &[&z], &format!("x{}", l + 1), &[]));
        }
    }
    graph = graph.message(1, &node("Mul", &[&format!("z{last}"), "action_scale"], OUTPUT, &[]));
    graph = graph.message(11, &value_info(INPUT, width)).message(12, &value_info(OUTPUT, 1));
    let mut model = Message::new()
        .int(1, IR_VERSION)
        .string(2, "lpt")
        .string(3, env!("CARGO_PKG_VERSION"))
        .message(7, &graph)
        .message(8, &Message::new().string(1, "").int(2, OPSET));
    for (k, v) in metadata {
        model = model.message(14, &Message::new().string(1, k).string(2, v));
    }
    model.0
}

/// The input contract, as metadata: what the model expects and returns, and from where.
pub fn contract(lookahead: f64) -> Vec<(String, String)> {
    contract_with(lookahead, lpt_collect::history::Inputs::Paper, 0)
}

/// The contract of a policy whose inputs are `inputs` with means over `history_steps` (the
/// paper's inputs: exactly [`contract`]).
pub fn contract_with(
    lookahead: f64,
    inputs: lpt_collect::history::Inputs,
    history_steps: usize,
) -> Vec<(String, String)> {
    let names = [
        "previous command (rad)",
        "yaw-rate value (rad/s; residual: rad/s^2)",
        "lateral-acceleration value (m/s^2)",
    ];
    let input = match inputs.width() {
        0 => "state [batch, 5] float32, SI units: x_ref, y_ref (m), vx, vy (m/s), r (rad/s)".to_string(),
        w => format!(
            "state [batch, {}] float32, SI units: x_ref, y_ref (m), vx, vy (m/s), r (rad/s), then the history of lpt.inputs: {}",
            STATE_DIM + w,
            inputs.slots().iter().map(|&j| names[j]).collect::<Vec<_>>().join(", ")
        ),
    };
    let mut v: Vec<(String, String)> = [
        ("lpt.input", input.as_str()),
        (
            "lpt.frame",
            "x_ref, y_ref: the reference road's point lpt.lookahead m ahead of the CG's projection, in the vehicle frame (x forward, y left, ISO 8855); vx, vy: body-frame velocity of the CG; r: yaw rate, counter-clockwise positive",
        ),
        ("lpt.output", "steering [batch, 1] float32: road-wheel angle command, rad, positive turns left; not clamped (lpt clamps it to the car's max angle)"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .chain(std::iter::once(("lpt.lookahead".to_string(), format!("{lookahead}"))))
    .collect();
    if !inputs.is_paper() {
        v.push(("lpt.inputs".into(), inputs.name().into()));
        v.push(("lpt.history_steps".into(), history_steps.to_string()));
    }
    v
}
