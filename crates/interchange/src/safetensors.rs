//! A learned policy's weights as safetensors, written and read by hand: the format
//! is an 8-byte little-endian header length `N`, `N` bytes of JSON
//! (`{"NAME": {"dtype", "shape", "data_offsets": [begin, end]}, ..., "__metadata__": {..}}`,
//! offsets relative to the data after the header) and the raw little-endian data. Reading it
//! ourselves lets every refusal say where (the byte offset, the tensor's name).
//!
//! Names follow a PyTorch `nn.Sequential(Linear, Tanh, Linear, Tanh, ..., Linear)` held as
//! `layers`: `layers.0.weight` `[out, in]`, `layers.0.bias` `[out]`, `layers.2.weight`, ...
//! (the Linear layers at even indices). Values are F64, the learner's parameters exactly, so
//! a round trip gives the same weights bit for bit. `__metadata__` holds the feature scales,
//! the action scale, the activation and the input contract of [`super::onnx::contract`].

use lpt_learn::dataset::{FeatureScaling, History, Inputs, NO_HISTORY, Policy, STATE_DIM};
use lpt_learn::mlp::Mlp;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

/// Largest header read, bytes.
pub const MAX_HEADER: u64 = 16 * 1024 * 1024;
/// Most parameters a read policy may have.
pub const MAX_PARAMETERS: usize = 10_000_000;

/// The name of Linear layer `l`'s `part` (`weight` or `bias`).
pub fn name(l: usize, part: &str) -> String {
    format!("layers.{}.{part}", 2 * l)
}

/// `policy` with `metadata` as safetensors bytes.
pub fn write(policy: &Policy, metadata: &[(String, String)]) -> Vec<u8> {
    let mlp = &policy.mlp;
    let sizes = mlp.sizes();
    let params = mlp.params();
    let mut header = Map::new();
    let mut data: Vec<u8> = Vec::with_capacity(params.len() * 8);
    let mut meta: BTreeMap<String, String> = metadata.iter().cloned().collect();
    meta.insert("lpt.feature_scales".into(), json!(policy.scaling.state_scales).to_string());
    meta.insert("lpt.action_scale".into(), json!(policy.scaling.action_scale).to_string());
    if !policy.scaling.inputs.is_paper() {
        meta.insert("lpt.inputs".into(), policy.scaling.inputs.name().into());
        meta.insert("lpt.history_scales".into(), json!(policy.scaling.history_scales).to_string());
    }
    meta.insert("lpt.activation".into(), "tanh".into());
    meta.insert("format".into(), "pt".into());
    header.insert("__metadata__".into(), json!(meta));
    for l in 0..mlp.n_layers() {
        let (w, b) = mlp.layer_ranges(l);
        for (part, range, shape) in
            [("weight", w, vec![sizes[l + 1], sizes[l]]), ("bias", b, vec![sizes[l + 1]])]
        {
            let begin = data.len();
            data.extend(params[range].iter().flat_map(|v| v.to_le_bytes()));
            header.insert(
                name(l, part),
                json!({"dtype": "F64", "shape": shape, "data_offsets": [begin, data.len()]}),
            );
        }
    }
    let mut text = Value::Object(header).to_string();
    // The data start 8-byte aligned, as the format's writers do.
    while !(8 + text.len()).is_multiple_of(8) {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(8 + text.len() + data.len());
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(&data);
    out
}

/// A policy read back, with the file's metadata.
#[derive(Debug, Clone)]
pub struct ReadPolicy {
    pub policy: Policy,
    pub metadata: BTreeMap<String, String>,
}

/// Read a policy from safetensors `bytes` (`file` names it in errors): the Linear layers
/// `layers.0`, `layers.2`, ... chained `5 -> ... -> 1`, F64 or F32 values, all finite, and the
/// scales in the metadata.
pub fn read(bytes: &[u8], file: &str) -> Result<ReadPolicy, String> {
    let err = |at: usize, m: String| format!("{file}: byte {at}: {m}");
    let len_bytes: [u8; 8] = bytes
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| err(0, "shorter than the 8-byte header length".into()))?;
    let n = u64::from_le_bytes(len_bytes);
    if n > MAX_HEADER || n > bytes.len() as u64 - 8 {
        return Err(err(0, format!("header length {n} does not fit the file's {} bytes", bytes.len())));
    }
    let n = n as usize;
    let header_bytes = bytes.get(8..8 + n).ok_or_else(|| err(8, "truncated header".into()))?;
    let header: Map<String, Value> =
        serde_json::from_slice(header_bytes).map_err(|e| err(8 + e.column(), format!("header JSON: {e}")))?;
    let data = bytes.get(8 + n..).unwrap_or(&[]);
    let metadata: BTreeMap<String, String> = match header.get("__metadata__") {
        Some(Value::Object(m)) => m
            .iter()
            .map(|(k, v)| (k.clone(), v.as_str().map_or_else(|| v.to_string(), str::to_string)))
            .collect(),
        _ => BTreeMap::new(),
    };
    let inputs = match metadata.get("lpt.inputs") {
        None => Inputs::Paper,
        Some(name) => Inputs::ALL.into_iter().find(|i| i.name() == name).ok_or_else(|| {
            let names: Vec<&str> = Inputs::ALL.iter().map(|i| i.name()).collect();
            format!("{file}: lpt.inputs `{name}` is not one of {}", names.join(", "))
        })?,
    };
    let history_scales: History =
        if inputs.is_paper() { NO_HISTORY } else { meta_json(&metadata, "lpt.history_scales", file)? };
    let mut sizes = vec![STATE_DIM + inputs.width()];
    let mut params = Vec::new();
    let mut l = 0;
    while header.contains_key(&name(l, "weight")) {
        let (w, w_shape) = tensor(&header, data, &name(l, "weight"), 8 + n, file)?;
        let (b, b_shape) = tensor(&header, data, &name(l, "bias"), 8 + n, file)?;
        let n_in = sizes.last().copied().unwrap_or(STATE_DIM);
        let [out, inp] = w_shape[..] else {
            return Err(format!("{file}: {}: shape {w_shape:?} is not [out, in]", name(l, "weight")));
        };
        if inp != n_in || b_shape != [out] {
            return Err(format!(
                "{file}: layer {}: weight {w_shape:?} and bias {b_shape:?} do not follow a layer of {n_in} outputs",
                2 * l
            ));
        }
        params.extend(w);
        params.extend(b);
        if params.len() > MAX_PARAMETERS {
            return Err(format!("{file}: more than {MAX_PARAMETERS} parameters"));
        }
        sizes.push(out);
        l += 1;
    }
    if l == 0 {
        return Err(format!("{file}: no tensor `{}` (a policy's first Linear layer)", name(0, "weight")));
    }
    if sizes.last() != Some(&1) {
        return Err(format!(
            "{file}: the last layer has {:?} outputs, a steering policy has 1",
            sizes.last()
        ));
    }
    let extra: Vec<&String> = header
        .keys()
        .filter(|k| {
            *k != "__metadata__" && !(0..l).any(|i| **k == name(i, "weight") || **k == name(i, "bias"))
        })
        .collect();
    if !extra.is_empty() {
        return Err(format!("{file}: tensors {extra:?} are not part of a 5 -> ... -> 1 tanh MLP"));
    }
    if metadata.get("lpt.activation").is_some_and(|a| a != "tanh") {
        return Err(format!("{file}: activation `{}`: lpt's policies use tanh", metadata["lpt.activation"]));
    }
    let scales: [f64; STATE_DIM] = meta_json(&metadata, "lpt.feature_scales", file)?;
    let action_scale: f64 = meta_json(&metadata, "lpt.action_scale", file)?;
    let history_ok = inputs.slots().iter().all(|&j| history_scales[j].is_finite() && history_scales[j] > 0.0);
    if !(scales.iter().all(|s| s.is_finite() && *s > 0.0)
        && action_scale.is_finite()
        && action_scale > 0.0
        && history_ok)
    {
        return Err(format!(
            "{file}: the scales must be finite and > 0 (lpt.feature_scales {scales:?}, lpt.action_scale {action_scale}, lpt.history_scales {history_scales:?})"
        ));
    }
    let mlp = Mlp::from_params(&sizes, params).map_err(|e| format!("{file}: {e}"))?;
    let scaling = FeatureScaling::new(scales, action_scale).with_history(inputs, history_scales);
    Ok(ReadPolicy { policy: Policy::new(mlp, scaling), metadata })
}

/// A metadata entry parsed as JSON.
fn meta_json<T: serde::de::DeserializeOwned>(
    m: &BTreeMap<String, String>,
    key: &str,
    file: &str,
) -> Result<T, String> {
    let text = m.get(key).ok_or_else(|| format!("{file}: metadata has no `{key}`"))?;
    serde_json::from_str(text).map_err(|e| format!("{file}: metadata `{key}` = {text}: {e}"))
}

/// Tensor `key`'s values (as f64) and shape; `base` is the data's offset in the file.
fn tensor(
    header: &Map<String, Value>,
    data: &[u8],
    key: &str,
    base: usize,
    file: &str,
) -> Result<(Vec<f64>, Vec<usize>), String> {
    let t = header.get(key).ok_or_else(|| format!("{file}: no tensor `{key}`"))?;
    let field = |f: &str| t.get(f).ok_or_else(|| format!("{file}: tensor `{key}` has no `{f}`"));
    let dtype = field("dtype")?.as_str().unwrap_or("");
    let width = match dtype {
        "F64" => 8,
        "F32" => 4,
        other => return Err(format!("{file}: tensor `{key}`: dtype `{other}` (F64 or F32 expected)")),
    };
    let shape: Vec<usize> = serde_json::from_value(field("shape")?.clone())
        .map_err(|e| format!("{file}: tensor `{key}` shape: {e}"))?;
    let [begin, end]: [usize; 2] = serde_json::from_value(field("data_offsets")?.clone())
        .map_err(|e| format!("{file}: tensor `{key}` data_offsets: {e}"))?;
    let count = shape.iter().try_fold(1usize, |a, d| a.checked_mul(*d)).unwrap_or(usize::MAX);
    let raw = data.get(begin..end).ok_or_else(|| {
        format!(
            "{file}: byte {}: tensor `{key}` runs past the end of the file ({} data bytes)",
            base + begin,
            data.len()
        )
    })?;
    if count.checked_mul(width) != Some(raw.len()) {
        return Err(format!(
            "{file}: byte {}: tensor `{key}`: shape {shape:?} of {dtype} needs {} bytes, it has {}",
            base + begin,
            count.saturating_mul(width),
            raw.len()
        ));
    }
    let values: Vec<f64> = if width == 8 {
        raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect()
    } else {
        raw.chunks_exact(4).map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4])))).collect()
    };
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "{file}: byte {}: tensor `{key}` value {i} is {}",
            base + begin + i * width,
            values[i]
        ));
    }
    Ok((values, shape))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn policy() -> Policy {
        let cfg = &lpt_learn::testing::quick();
        Policy::from_config(cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
    }

    #[test]
    fn a_round_trip_keeps_every_weight_bit_for_bit() {
        let p = policy();
        let bytes = write(&p, &[("lpt.method".into(), "agem".into())]);
        let back = read(&bytes, "p.safetensors").unwrap();
        assert_eq!(back.policy.mlp.sizes(), p.mlp.sizes());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(back.policy.mlp.params()), bits(p.mlp.params()));
        assert_eq!(back.policy.scaling, p.scaling);
        assert_eq!(back.metadata["lpt.method"], "agem");
        assert_eq!(u64::from_le_bytes(bytes[..8].try_into().unwrap()) % 8, 0, "data 8-byte aligned");
        // The header a PyTorch reader sees.
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let h: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
        assert_eq!(h["layers.0.weight"]["shape"], json!([64, 5]));
        assert_eq!(h["layers.4.bias"]["shape"], json!([1]));
        assert_eq!(h["layers.2.weight"]["dtype"], "F64");
    }

    #[test]
    fn bad_files_are_refused_with_where() {
        let p = policy();
        let good = write(&p, &[]);
        let refuse = |b: &[u8]| read(b, "x.safetensors").unwrap_err();
        assert!(refuse(&good[..5]).contains("byte 0: shorter"));
        assert!(
            refuse(&good[..good.len() - 10]).contains("runs past the end"),
            "{}",
            refuse(&good[..good.len() - 10])
        );
        let mut huge = good.clone();
        huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(refuse(&huge).contains("does not fit"));
        // A NaN weight: the first value of layers.0.weight.
        let n = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
        let h: Value = serde_json::from_slice(&good[8..8 + n]).unwrap();
        let at = 8 + n + h["layers.0.weight"]["data_offsets"][0].as_u64().unwrap() as usize;
        let mut nan = good.clone();
        nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(
            refuse(&nan).contains(&format!("byte {at}: tensor `layers.0.weight` value 0 is NaN")),
            "{}",
            refuse(&nan)
        );
        // Wrong shapes: a policy with 4 inputs.
        let mut four =
            Policy::from_config(&lpt_learn::testing::quick(), &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        four.mlp = Mlp::from_params(&[4, 3, 1], vec![0.1; 4 * 3 + 3 + 3 + 1]).unwrap();
        assert!(refuse(&write(&four, &[])).contains("do not follow a layer of 5 outputs"));
        let mut garbage = good.clone();
        garbage[8] = b'x';
        assert!(refuse(&garbage).contains("header JSON"));
    }
}
