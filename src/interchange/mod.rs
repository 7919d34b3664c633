//! Policies out of the workbench and in (issue 20): a learned policy as ONNX ([`onnx`], for
//! inference anywhere) or safetensors ([`safetensors`], weights for PyTorch and JAX), with the
//! input contract and the policy's origin in their metadata.

pub mod onnx;
pub mod protobuf;
pub mod safetensors;

use crate::learn::dataset::Policy;
use crate::scenario::Scenario;

/// The two export formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Onnx,
    Safetensors,
}

impl Format {
    /// The format a file name implies (`.onnx`, `.safetensors`).
    pub fn of_path(path: &std::path::Path) -> Option<Format> {
        match path.extension()?.to_str()? {
            "onnx" => Some(Format::Onnx),
            "safetensors" => Some(Format::Safetensors),
            _ => None,
        }
    }
}

/// Where an exported policy comes from, for its metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Origin {
    pub method: String,
    /// Tasks learned (the policy is the one after task `tasks`, 1-based).
    pub tasks: usize,
}

/// The metadata of a policy of `scenario` from `origin`: the input contract, the scenario
/// (name, hash, seed), the method and task, the car's steering limit.
pub fn metadata(scenario: &Scenario, origin: &Origin) -> Vec<(String, String)> {
    let mut m = onnx::contract(scenario.tasks.lookahead);
    m.extend(
        [
            ("lpt.scenario", scenario.name.clone()),
            ("lpt.scenario_hash", scenario.seedless_hash()),
            ("lpt.seed", scenario.seed.to_string()),
            ("lpt.method", origin.method.clone()),
            ("lpt.task", origin.tasks.to_string()),
            ("lpt.max_steer", scenario.vehicle.steering.max_angle.to_string()),
            ("lpt.hidden", format!("{:?}", scenario.learner.hidden)),
        ]
        .map(|(k, v)| (k.to_string(), v)),
    );
    m
}

/// `policy` in `format`, with `metadata`.
pub fn encode(policy: &Policy, format: Format, metadata: &[(String, String)]) -> Vec<u8> {
    match format {
        Format::Onnx => onnx::policy_model(policy, metadata),
        Format::Safetensors => safetensors::write(policy, metadata),
    }
}

/// Write `policy` of `scenario` to `path` in `format` with its [`metadata`], atomically
/// ([`crate::workbench::save::write_atomic`]); the number of bytes written.
pub fn write_file(
    path: &std::path::Path,
    policy: &Policy,
    format: Format,
    scenario: &Scenario,
    origin: &Origin,
) -> Result<usize, String> {
    let bytes = encode(policy, format, &metadata(scenario, origin));
    crate::workbench::save::write_atomic(path, &bytes)?;
    Ok(bytes.len())
}
