//! Save files: a versioned, checksummed snapshot of the whole workbench.
//!
//! # Format
//!
//! ```text
//! lpt-workbench-save <VERSION> <LEN> <FNV1A64>\n
//! <payload: LEN bytes of JSON>
//! ```
//!
//! The first line is ASCII: the format tag, the version number ([`VERSION`]), the payload length
//! in bytes and the FNV-1a 64-bit hash of the payload as 16 lower-case hex digits. The payload
//! is the JSON of a [`Snapshot`] (serde_json with `float_roundtrip`: every float comes back bit
//! for bit). A file whose tag, version, length or checksum does not match is refused before
//! any of it is used.
//!
//! Writes are atomic: the bytes go to a temporary file in the destination folder, which is
//! flushed to disk (fsync) and renamed over the destination; a failed write removes the
//! temporary file and leaves the destination as it was.

use super::event::MethodEvaluation;
use crate::episode::{EpisodeMetrics, EpisodeSpec};
use crate::learn::dataset::Policy;
use crate::learn::experiment::MethodResult;
use crate::learn::learner::Learner;
use crate::learn::strategy::Method;
use crate::learn::tasks::TaskStream;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The format tag opening every save.
pub const TAG: &str = "lpt-workbench-save";
/// The snapshot layout version this build writes and reads.
pub const VERSION: u32 = 1;

/// The current episode as saved: enough to re-simulate it deterministically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSnapshot {
    pub spec: EpisodeSpec,
    /// `pp`, `mpc` or a method name.
    pub controller: String,
    /// The policy driving it (a method's policy as it was when the episode started).
    pub policy: Option<Policy>,
    /// Control steps taken (calls of `Episode::step`, including the one that ended it).
    pub steps: usize,
}

/// Everything the workbench is, apart from running work (saves are taken when idle) and the
/// event log.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Snapshot {
    pub scenario: Scenario,
    /// Runs collected so far (a prefix of the plan) and the tasks kept from them.
    pub stream: TaskStream,
    /// One learner per method of `scenario.learner.methods`: weights, Adam state, memory with
    /// its decision log, RNG states, counters.
    pub learners: Vec<Learner>,
    /// Per method: the b matrix, closed-loop tests, memory sizes.
    pub results: Vec<MethodResult>,
    /// Per method: the last closed-loop test (after `learn` or `evaluate`).
    pub last_test: Vec<Option<EpisodeMetrics>>,
    /// The last `evaluate`, if any.
    pub evaluation: Option<Vec<MethodEvaluation>>,
    /// Tasks learned by every method.
    pub learned: usize,
    pub method: Method,
    pub controller: String,
    pub episode: Option<EpisodeSnapshot>,
}

pub use crate::seed::fnv1a64;

/// The full file contents for a payload.
pub fn encode(payload: &[u8]) -> Vec<u8> {
    let mut out = format!("{TAG} {VERSION} {} {:016x}\n", payload.len(), fnv1a64(payload)).into_bytes();
    out.extend_from_slice(payload);
    out
}

/// Check the header and return the payload. Errors say what is wrong (not the file name).
pub fn decode(bytes: &[u8]) -> Result<&[u8], String> {
    let Some(nl) = bytes.iter().take(200).position(|&b| b == b'\n') else {
        return Err(if bytes.is_empty() {
            "empty file, not an lpt workbench save".into()
        } else {
            format!("not an lpt workbench save (no `{TAG}` header line)")
        });
    };
    let header =
        std::str::from_utf8(&bytes[..nl]).map_err(|_| "not an lpt workbench save (binary header)")?;
    let fields: Vec<&str> = header.split(' ').collect();
    if fields.first() != Some(&TAG) {
        return Err(format!("not an lpt workbench save (header does not start with `{TAG}`)"));
    }
    if fields.len() != 4 {
        return Err(format!("corrupt header `{header}`"));
    }
    let version: u32 = fields[1].parse().map_err(|_| format!("corrupt header `{header}` (version)"))?;
    if version != VERSION {
        return Err(format!(
            "save format version {version} is not supported (this lpt reads version {VERSION})"
        ));
    }
    let len: usize = fields[2].parse().map_err(|_| format!("corrupt header `{header}` (length)"))?;
    let sum =
        u64::from_str_radix(fields[3], 16).map_err(|_| format!("corrupt header `{header}` (checksum)"))?;
    let payload = &bytes[nl + 1..];
    if payload.len() < len {
        return Err(format!(
            "truncated: the header declares {len} payload bytes, the file holds {}",
            payload.len()
        ));
    }
    if payload.len() > len {
        return Err(format!("corrupt: {} bytes after the declared {len}-byte payload", payload.len() - len));
    }
    let actual = fnv1a64(payload);
    if actual != sum {
        return Err(format!("corrupt: checksum {actual:016x} does not match the header's {sum:016x}"));
    }
    Ok(payload)
}

/// Where `save NAME` / `load NAME` go: a name without a path separator is `saves/NAME.json`
/// (`.json` appended unless present); anything else is used as is.
pub fn resolve(name: &str) -> PathBuf {
    if name.contains('/') || name.contains(std::path::MAIN_SEPARATOR) {
        PathBuf::from(name)
    } else if name.ends_with(".json") {
        Path::new("saves").join(name)
    } else {
        Path::new("saves").join(format!("{name}.json"))
    }
}

/// Write `bytes` to `path` atomically (temp file in the same folder, fsync, rename). Creates
/// the folder when missing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create folder: {e}", dir.display()))?;
    let file_name = path
        .file_name()
        .ok_or_else(|| format!("{}: not a file name", path.display()))?
        .to_string_lossy()
        .into_owned();
    let tmp = dir.join(format!(".{file_name}.{}.tmp", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        // Make the rename durable where the platform allows opening a folder.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write: {e}", path.display())
    })
}

/// Serialise a snapshot to the payload.
pub fn payload(snapshot: &impl Serialize) -> Vec<u8> {
    serde_json::to_vec(snapshot).expect("a snapshot serialises")
}

/// Read and check a save file; errors name the file.
pub fn read(path: &Path) -> Result<Snapshot, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let payload = decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let de = &mut serde_json::Deserializer::from_slice(payload);
    serde_path_to_error::deserialize(de)
        .map_err(|e| format!("{}: invalid snapshot at `{}`: {}", path.display(), e.path(), e.inner()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trip_and_refusals() {
        let p = br#"{"a":1}"#;
        let file = encode(p);
        assert_eq!(decode(&file).unwrap(), p);
        let e = decode(&file[..file.len() - 1]).unwrap_err();
        assert!(e.starts_with("truncated"), "{e}");
        let mut bad = file.clone();
        *bad.last_mut().unwrap() = b']';
        assert!(decode(&bad).unwrap_err().contains("checksum"));
        let v2 = String::from_utf8(file.clone()).unwrap().replacen(" 1 ", " 2 ", 1);
        assert!(decode(v2.as_bytes()).unwrap_err().contains("version 2 is not supported"));
        assert!(decode(b"").unwrap_err().contains("empty"));
        assert!(decode(b"{\"json\": true}\n").unwrap_err().contains("not an lpt workbench save"));
        let mut extra = file.clone();
        extra.push(b'\n');
        assert!(decode(&extra).unwrap_err().contains("after the declared"));
    }

    #[test]
    fn names_resolve_into_saves() {
        assert_eq!(resolve("quick"), Path::new("saves/quick.json"));
        assert_eq!(resolve("quick.json"), Path::new("saves/quick.json"));
        assert_eq!(resolve("/tmp/x.sav"), Path::new("/tmp/x.sav"));
        assert_eq!(resolve("./x"), Path::new("./x"));
    }
}
