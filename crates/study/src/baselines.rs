//! The fixed controllers an experiment compares the learners against: pure pursuit and MPC
//! always, and any policy read from a file given with `--baseline onnx:FILE` or
//! `--baseline safetensors:FILE`, driven on the same evaluation episode and further
//! tests and written beside them in `results.json` (`baselines`, `baseline_tests`).
//!
//! A file baseline is keyed by its prefix and file name (`onnx:policy.onnx`), so results from
//! different folders line up; `results.json` records where the file was, its length and its
//! FNV-1a 64 hash under `baseline_files`, and `lpt reproduce` reuses a seed folder only when
//! the same bytes were driven.

use lpt_scenario::world::{BASELINES, World, is_file_controller};

use std::path::Path;

/// One fixed controller of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// Its name in `results.json` and the summaries: `pp`, `mpc`, or `onnx:NAME.onnx`.
    pub key: String,
    /// What [`World::baseline`] builds it from: `pp`, `mpc`, or `onnx:PATH`.
    pub spec: String,
    /// For a policy file: what identifies the bytes that were driven.
    pub file: Option<FileIdentity>,
}

/// A baseline file as it was when the run read it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FileIdentity {
    /// The path as given on the command line.
    pub path: String,
    pub bytes: u64,
    /// FNV-1a 64 of the bytes, 16 hex digits.
    pub fnv1a64: String,
}

impl FileIdentity {
    /// Read `path` and identify it. The error names the file.
    pub fn of(path: &str) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read ({e})"))?;
        Ok(FileIdentity {
            path: path.to_string(),
            bytes: bytes.len() as u64,
            fnv1a64: format!("{:016x}", lpt_base::seed::fnv1a64(&bytes)),
        })
    }
}

/// The built-in baselines, `pp` and `mpc`.
pub fn builtin() -> Vec<Baseline> {
    BASELINES.iter().map(|n| Baseline { key: n.to_string(), spec: n.to_string(), file: None }).collect()
}

/// The baselines of a run: `pp`, `mpc`, the scenario's MPC variants (`evaluation.baselines`,
/// `mpc:MODEL`), then each of `extra` (`mpc:MODEL`, `onnx:FILE` or `safetensors:FILE`) in the
/// order given. Each extra one is loaded once in `world` here, so a file that does not fit the
/// input contract is refused before any learning starts. Refused: another kind of name, a
/// baseline named twice, two files with one key.
pub fn baselines(world: &World, extra: &[String]) -> Result<Vec<Baseline>, String> {
    let mut out = builtin();
    let variant = |spec: &String| Baseline { key: spec.clone(), spec: spec.clone(), file: None };
    out.extend(world.scenario.evaluation.baselines.iter().map(variant));
    for spec in extra {
        if let Some(model) = lpt_scenario::world::mpc_variant(spec) {
            model.map_err(|e| format!("--baseline {e}"))?;
            if out.iter().any(|b| b.key == *spec) {
                return Err(format!("--baseline `{spec}`: already driven"));
            }
            out.push(variant(spec));
            continue;
        }
        if !is_file_controller(spec) {
            return Err(format!(
                "--baseline `{spec}`: expected mpc:MODEL, onnx:FILE or safetensors:FILE (pp and mpc are always driven)"
            ));
        }
        let (prefix, path) = spec.split_once(':').ok_or_else(|| format!("--baseline `{spec}`: no prefix"))?;
        let name = Path::new(path).file_name().map_or(path.into(), |n| n.to_string_lossy().into_owned());
        let key = format!("{prefix}:{name}");
        if let Some(other) = out.iter().find(|b| b.key == key) {
            return Err(format!(
                "--baseline `{spec}`: its name `{key}` is already taken by `{}` (rename one file)",
                other.spec
            ));
        }
        world.baseline(spec).map_err(|e| format!("--baseline `{spec}`: {e}"))?;
        out.push(Baseline { key, spec: spec.clone(), file: Some(FileIdentity::of(path)?) });
    }
    Ok(out)
}

/// `baseline_files` of `results.json`: key -> [`FileIdentity`], for the file baselines only.
pub fn files_json(baselines: &[Baseline]) -> serde_json::Value {
    baselines
        .iter()
        .filter_map(|b| Some((b.key.clone(), serde_json::to_value(b.file.as_ref()?).ok()?)))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_interchange::onnx;
    use lpt_learn::dataset::Policy;
    use lpt_scenario::Scenario;
    use rand::SeedableRng;

    fn world() -> World {
        World::new(Scenario::quick()).unwrap()
    }

    fn onnx_file(dir: &Path, name: &str) -> String {
        let s = Scenario::quick();
        let p = Policy::from_config(&s.learner, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3));
        let path = dir.join(name);
        std::fs::write(&path, onnx::policy_model(&p, &onnx::contract(s.tasks.lookahead))).unwrap();
        path.to_string_lossy().into_owned()
    }

    /// The scenario's MPC variants follow `pp` and `mpc`, then those of the command line;
    /// `mpc:true` drives as `mpc` does (the true model), a bad model or a repeat is refused.
    #[test]
    fn mpc_variants_come_from_the_scenario_and_the_command_line() {
        let mut s = Scenario::quick();
        s.evaluation.baselines = vec!["mpc:nominal".into()];
        let w = World::new(s).unwrap();
        let got = baselines(&w, &["mpc:adaptive".into(), "mpc:true".into()]).unwrap();
        let keys: Vec<&str> = got.iter().map(|b| b.key.as_str()).collect();
        assert_eq!(keys, ["pp", "mpc", "mpc:nominal", "mpc:adaptive", "mpc:true"]);
        assert_eq!(w.evaluate_baseline("mpc:true").unwrap(), w.evaluate_baseline("mpc").unwrap());
        let e = baselines(&w, &["mpc:nominal".into()]).unwrap_err();
        assert!(e.contains("already driven"), "{e}");
        let e = baselines(&w, &["mpc:wrong".into()]).unwrap_err();
        assert!(e.contains("expected \"true\""), "{e}");
    }

    #[test]
    fn pp_and_mpc_come_first_then_files_keyed_by_file_name() {
        let dir = std::env::temp_dir().join(format!("lpt-baselines-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("b")).unwrap();
        let a = onnx_file(&dir, "mine.onnx");
        let b = onnx_file(&dir.join("b"), "mine.onnx");
        let w = world();
        let got = baselines(&w, &[format!("onnx:{a}")]).unwrap();
        let keys: Vec<&str> = got.iter().map(|b| b.key.as_str()).collect();
        assert_eq!(keys, ["pp", "mpc", "onnx:mine.onnx"]);
        let f = got[2].file.as_ref().unwrap();
        assert_eq!(f.bytes, std::fs::metadata(&a).unwrap().len());
        assert_eq!(f.fnv1a64, format!("{:016x}", lpt_base::seed::fnv1a64(&std::fs::read(&a).unwrap())));
        assert_eq!(files_json(&got)["onnx:mine.onnx"]["path"], a.as_str());
        // Same file name twice, another kind of name, a file that is not a model.
        let e = baselines(&w, &[format!("onnx:{a}"), format!("onnx:{b}")]).unwrap_err();
        assert!(e.contains("already taken"), "{e}");
        let e = baselines(&w, &["mpc".into()]).unwrap_err();
        assert!(e.contains("expected mpc:MODEL, onnx:FILE"), "{e}");
        let junk = dir.join("junk.onnx");
        std::fs::write(&junk, b"not a model").unwrap();
        let e = baselines(&w, &[format!("onnx:{}", junk.display())]).unwrap_err();
        assert!(e.starts_with("--baseline `onnx:"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
