//! Policies out of the workbench and in: a learned policy as ONNX ([`onnx`], for inference
//! anywhere) or safetensors ([`safetensors`], weights for PyTorch and JAX), with the input
//! contract and the policy's origin in their metadata, and controllers that drive a policy read
//! from such a file ([`file_policy`]).

pub mod file_policy;
pub mod onnx;
pub mod protobuf;
pub mod safetensors;

use lpt_learn::dataset::Policy;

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

/// `policy` in `format`, with `metadata`.
pub fn encode(policy: &Policy, format: Format, metadata: &[(String, String)]) -> Vec<u8> {
    match format {
        Format::Onnx => onnx::policy_model(policy, metadata),
        Format::Safetensors => safetensors::write(policy, metadata),
    }
}
