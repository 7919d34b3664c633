//! Save files: a versioned, checksummed snapshot of the whole workbench.
//!
//! # Format (version 5)
//!
//! ```text
//! lpt-workbench-save 5 <LEN> <DOCLEN> <FNV1A64>\n
//! <payload: LEN bytes, a zlib stream (RFC 1950) of the MessagePack document of a Snapshot>
//! ```
//!
//! The first line is ASCII: the format tag, the version number ([`VERSION`]), the payload length
//! in bytes, the length of the document it inflates to, and the FNV-1a 64-bit hash of the
//! payload (the bytes on disk, i.e. compressed) as 16 lower-case hex digits. A file whose tag,
//! version, lengths or checksum do not match is refused before any of it is decompressed or
//! decoded; so is a zlib stream that is corrupt, truncated (no end of stream), followed by
//! other bytes, or inflating to other than DOCLEN bytes, and a document followed by other
//! bytes.
//!
//! **Decoding budget.** DOCLEN is at most [`MAX_DOCUMENT_BYTES`] (256 MiB; the paper
//! scenario's full save's document is 23.5 MB): a larger one is refused before inflating, and the
//! inflater never writes past DOCLEN, so a small file cannot inflate to gigabytes (a
//! "compression bomb"). Versions 2-4 have no DOCLEN in their header (`<TAG> <V> <LEN>
//! <FNV1A64>`); their inflater stops at [`MAX_DOCUMENT_BYTES`]. Lists in the document are
//! allocated as they are read, never from a declared count (serde's cautious size hints), so
//! the document's size bounds what decoding it allocates.
//!
//! The payload decompresses to the MessagePack (rmp-serde, structs as maps with field names,
//! enums as serde names them) of a [`Snapshot`]; every float is stored as its 8 IEEE-754 bytes,
//! so each one, infinities, NaN payloads and subnormals included, comes back bit for bit. The
//! task stream, the bulk of a save, is stored by the save-only adapter [`stream`]: the runs
//! and the tasks' headers as they are, and all samples in one byte-shuffled block (layout in
//! that module), which deflate compresses far better than the floats one by one. The
//! compression level is [`LEVEL`]; the same snapshot always gives the same bytes.
//!
//! Version 1 (the JSON payload of lpt before compact saves) is refused with a message saying
//! so; re-create such a save with the script that wrote it. Older versions are read and
//! migrated ([`migrate`]), so they load and continue exactly as they were saved:
//! - version 4 is version 5 without DOCLEN in its header (before the bounded decoding budget);
//! - version 3 is version 4 before the evaluated memory's default rules changed (by validation):
//!   it wrote `learner.memory_full`, `memory_offer` and `memory_eval` only where they differed
//!   from the rules of the time, so a missing one reads as that rule (`highest-eval`,
//!   `stream`, `steering-effort`), not as today's default;
//! - version 2 is version 3 before `learner.precision` existed, when every network computed in
//!   `f64`: its scenario's `learner.precision` becomes `f64`, whatever the default is now.
//!
//! Writes are atomic ([`lpt_base::files::write_atomic`]): the bytes go to a temporary file in the destination
//! folder, which is flushed to disk (fsync) and renamed over the destination; a failed write
//! removes the temporary file and leaves the destination as it was, and a process killed
//! mid-write leaves the destination whole (its temporary file is removed by the next save
//! there). Reading a save never writes.
//!
//! A file that decodes is then checked as a whole before it replaces anything
//! ([`Workbench::from_snapshot`](super::Workbench::from_snapshot)).
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use super::event::MethodEvaluation;
use flate2::{Compression, Decompress, FlushDecompress, Status};
use lpt_collect::tasks::TaskStream;
use lpt_learn::config::LearnerConfig;
use lpt_learn::dataset::Policy;
use lpt_learn::learner::Learner;
use lpt_learn::memory::{Eval, MemoryFull, OfferOrder};
use lpt_learn::real::Precision;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_sim::episode::{EpisodeMetrics, EpisodeSpec};
use lpt_study::experiment::MethodResult;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub mod stream;

/// The format tag opening every save.
pub const TAG: &str = "lpt-workbench-save";
/// The format version this build writes and reads.
pub const VERSION: u32 = 5;
/// The older versions this build reads and migrates ([`migrate`]).
pub const MIGRATED_VERSIONS: [u32; 3] = [2, 3, 4];
/// The largest document a save may inflate to (see the module docs' decoding budget).
pub const MAX_DOCUMENT_BYTES: usize = 256 << 20;
/// The zlib compression level of the payload (0-9). Level 1 (deflate's fast, greedy matching):
/// on the paper stream it writes 9.2 MB in about 0.1 s, where level 6 gains 0.6 MB (the sample
/// block's noisy low bytes barely compress at any level) for six times the time.
pub const LEVEL: u32 = 1;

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
    /// Runs collected so far (a prefix of the plan) and the tasks kept from them (stored with
    /// its samples in one block, see [`stream`]).
    #[serde(with = "stream")]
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

pub use lpt_base::seed::fnv1a64;

/// The full file contents for a payload that inflates to `document_len` bytes.
pub fn encode(payload: &[u8], document_len: usize) -> Vec<u8> {
    let mut out =
        format!("{TAG} {VERSION} {} {document_len} {:016x}\n", payload.len(), fnv1a64(payload)).into_bytes();
    out.extend_from_slice(payload);
    out
}

/// A checked header and the payload it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header<'a> {
    /// [`VERSION`] or one of [`MIGRATED_VERSIONS`].
    pub version: u32,
    /// The document's length (version 5 on; at most [`MAX_DOCUMENT_BYTES`]).
    pub document_len: Option<usize>,
    pub payload: &'a [u8],
}

/// Check the header and return the payload. Errors say what is wrong (not the file name).
pub fn decode(bytes: &[u8]) -> Result<&[u8], String> {
    decode_header(bytes).map(|h| h.payload)
}

/// [`decode`], with the format version of the header ([`VERSION`] or one of
/// [`MIGRATED_VERSIONS`]).
pub fn decode_versioned(bytes: &[u8]) -> Result<(u32, &[u8]), String> {
    decode_header(bytes).map(|h| (h.version, h.payload))
}

/// [`decode`], with everything the header states.
pub fn decode_header(bytes: &[u8]) -> Result<Header<'_>, String> {
    let Some(nl) = bytes.iter().take(200).position(|&b| b == b'\n') else {
        return Err(if bytes.is_empty() {
            "empty file, not an lpt workbench save".into()
        } else {
            format!("not an lpt workbench save (no `{TAG}` header line)")
        });
    };
    let (header, payload) = bytes.split_at(nl);
    let payload = payload.get(1..).unwrap_or_default(); // after the newline
    let header = std::str::from_utf8(header).map_err(|_| "not an lpt workbench save (binary header)")?;
    let fields: Vec<&str> = header.split(' ').collect();
    if fields.first() != Some(&TAG) {
        return Err(format!("not an lpt workbench save (header does not start with `{TAG}`)"));
    }
    let version: u32 = fields
        .get(1)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("corrupt header `{header}` (version)"))?;
    let (len, document_len, sum) = match (version >= 5, fields.as_slice()) {
        (true, &[_, _, len, doc, sum]) => (len, Some(doc), sum),
        (false, &[_, _, len, sum]) => (len, None, sum),
        _ => return Err(format!("corrupt header `{header}`")),
    };
    let readable = || {
        let old: Vec<String> = MIGRATED_VERSIONS.iter().map(u32::to_string).collect();
        format!("this lpt reads versions {} and {VERSION}", old.join(", "))
    };
    if version == 1 {
        return Err(format!(
            "a version-1 save, written by an older lpt; {} (re-create it with the script or commands \
             that wrote it)",
            readable()
        ));
    }
    if version != VERSION && !MIGRATED_VERSIONS.contains(&version) {
        return Err(format!("save format version {version} is not supported ({})", readable()));
    }
    let len: usize = len.parse().map_err(|_| format!("corrupt header `{header}` (length)"))?;
    let document_len = match document_len {
        None => None,
        Some(d) => {
            let d: usize = d.parse().map_err(|_| format!("corrupt header `{header}` (document length)"))?;
            if d > MAX_DOCUMENT_BYTES {
                return Err(format!(
                    "the header declares a {d}-byte document, over the {MAX_DOCUMENT_BYTES}-byte decoding budget"
                ));
            }
            Some(d)
        }
    };
    let sum = u64::from_str_radix(sum, 16).map_err(|_| format!("corrupt header `{header}` (checksum)"))?;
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
    Ok(Header { version, document_len, payload })
}

/// The extension of save files (they are binary, see the module docs).
pub const EXTENSION: &str = "lptsave";

/// The folder a save name without a path goes to (created by the first save there).
pub const SAVES_DIR: &str = "saves";

/// Where `save NAME` goes: a name without a path separator is `saves/NAME.lptsave`
/// ([`EXTENSION`] appended unless the name ends in `.lptsave` or `.json`, the extension of
/// saves before it); anything else is used as is.
pub fn resolve(name: &str) -> PathBuf {
    if name.contains('/') || name.contains(std::path::MAIN_SEPARATOR) {
        PathBuf::from(name)
    } else if name.ends_with(&format!(".{EXTENSION}")) || name.ends_with(".json") {
        Path::new(SAVES_DIR).join(name)
    } else {
        Path::new(SAVES_DIR).join(format!("{name}.{EXTENSION}"))
    }
}

/// Where `load NAME` reads: `NAME` itself when it is a file as given (`mine.lptsave` in the
/// current folder); else [`resolve`], or, for a bare name whose `.lptsave` does not exist,
/// `saves/NAME.json` when that exists (a save written before the extension changed).
pub fn resolve_for_load(name: &str) -> PathBuf {
    if Path::new(name).is_file() {
        return PathBuf::from(name);
    }
    let path = resolve(name);
    if path.exists()
        || path.extension().is_some_and(|e| e != EXTENSION)
        || name.ends_with(&format!(".{EXTENSION}"))
    {
        return path;
    }
    let old = path.with_extension("json");
    if old.is_file() { old } else { path }
}

/// The save `load NAME` reads ([`resolve_for_load`]), or, when there is none, an error that
/// says where it looked.
pub fn locate(name: &str) -> Result<PathBuf, String> {
    let path = resolve_for_load(name);
    if path.exists() {
        return Ok(path);
    }
    let mut looked = vec![name.to_string(), path.display().to_string()];
    if path.extension().is_some_and(|e| e == EXTENSION) && !name.ends_with(&format!(".{EXTENSION}")) {
        looked.push(path.with_extension("json").display().to_string());
    }
    looked.dedup();
    Err(format!("{name}: no such save (looked for {})", looked.join(", ")))
}

/// The snapshot's document: its MessagePack, uncompressed (deterministic: equal snapshots
/// give equal bytes).
pub fn document(snapshot: &Snapshot) -> Result<Vec<u8>, String> {
    rmp_serde::to_vec_named(snapshot).map_err(|e| format!("cannot encode the snapshot: {e}"))
}

/// The payload of a save: the document, zlib-compressed at [`LEVEL`].
pub fn payload(snapshot: &Snapshot) -> Result<Vec<u8>, String> {
    compress(&document(snapshot)?)
}

/// A document zlib-compressed at [`LEVEL`].
pub fn compress(doc: &[u8]) -> Result<Vec<u8>, String> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::with_capacity(doc.len() / 3), Compression::new(LEVEL));
    z.write_all(doc).and_then(|()| z.finish()).map_err(|e| format!("cannot compress the snapshot: {e}"))
}

/// The full file contents of a save of `snapshot`.
pub fn to_bytes(snapshot: &Snapshot) -> Result<Vec<u8>, String> {
    let doc = document(snapshot)?;
    if doc.len() > MAX_DOCUMENT_BYTES {
        return Err(format!(
            "the snapshot's document is {} bytes, over the {MAX_DOCUMENT_BYTES}-byte decoding budget",
            doc.len()
        ));
    }
    Ok(encode(&compress(&doc)?, doc.len()))
}

/// Decompress a payload: exactly one complete zlib stream, of at most [`MAX_DOCUMENT_BYTES`].
pub fn inflate(payload: &[u8]) -> Result<Vec<u8>, String> {
    inflate_within(payload, MAX_DOCUMENT_BYTES, None)
}

/// Decompress a payload: exactly one complete zlib stream, refused as soon as it writes more
/// than `limit` bytes (at most one byte past `limit` is ever allocated), and, with `exact`, unless
/// it inflates to exactly that many bytes.
pub fn inflate_within(payload: &[u8], limit: usize, exact: Option<usize>) -> Result<Vec<u8>, String> {
    let limit = exact.map_or(limit, |e| e.min(limit));
    // Deflate inflates at most about 1032:1, so the payload's length bounds the document too.
    let limit = limit.min(payload.len().saturating_mul(1032).saturating_add(1024));
    // Room for one byte past the limit: a stream that fills it goes on beyond the limit.
    let cap = limit.saturating_add(1);
    let mut z = Decompress::new(true);
    let first = exact.unwrap_or_else(|| payload.len().saturating_mul(3).max(1024)).min(cap).max(1);
    let mut out = Vec::with_capacity(first);
    loop {
        if out.len() == out.capacity() {
            out.reserve_exact(out.len().max(1024).min(cap - out.len()));
        }
        let consumed = usize::try_from(z.total_in()).unwrap_or(usize::MAX).min(payload.len());
        let produced = out.len();
        let status = z
            .decompress_vec(payload.get(consumed..).unwrap_or_default(), &mut out, FlushDecompress::None)
            .map_err(|e| format!("corrupt compressed payload ({e})"))?;
        if out.len() > limit {
            return Err(match exact {
                Some(e) => format!("corrupt: the payload inflates to more than the declared {e} bytes"),
                None => format!("the payload inflates to more than the {limit}-byte decoding budget"),
            });
        }
        let consumed_now = usize::try_from(z.total_in()).unwrap_or(usize::MAX);
        match status {
            Status::StreamEnd if exact.is_some_and(|e| e != out.len()) => {
                return Err(format!(
                    "corrupt: the payload inflates to {} bytes, the header declares {}",
                    out.len(),
                    exact.unwrap_or_default()
                ));
            }
            Status::StreamEnd if consumed_now == payload.len() => return Ok(out),
            Status::StreamEnd => {
                return Err(format!(
                    "corrupt: {} bytes after the compressed stream",
                    payload.len().saturating_sub(consumed_now)
                ));
            }
            Status::Ok | Status::BufError => {
                // No progress with room left in the output: the input ended mid-stream.
                if consumed_now == consumed && out.len() == produced && out.len() < out.capacity() {
                    return Err("truncated compressed payload (the stream does not end)".into());
                }
            }
        }
    }
}

/// Decode the file contents of a save (header, checksum, decompression, document). Errors
/// say what is wrong (not the file name).
pub fn from_bytes(bytes: &[u8]) -> Result<Snapshot, String> {
    let Header { version, document_len, payload } = decode_header(bytes)?;
    let doc = inflate_within(payload, MAX_DOCUMENT_BYTES, document_len)?;
    let end = msgpack_value_len(&doc)?;
    if end != doc.len() {
        return Err(format!("corrupt: {} bytes after the document", doc.len() - end));
    }
    let de = &mut rmp_serde::Deserializer::from_read_ref(&doc);
    let snapshot: Snapshot = serde_path_to_error::deserialize(de)
        .map_err(|e| format!("invalid snapshot at `{}`: {}", shorten(&e.path().to_string()), e.inner()))?;
    // Version 4 is version 5 without the document length in its header.
    if version >= 4 {
        return Ok(snapshot);
    }
    let de = &mut rmp_serde::Deserializer::from_read_ref(&doc);
    let written: WrittenRules = serde_path_to_error::deserialize(de)
        .map_err(|e| format!("invalid snapshot at `{}`: {}", shorten(&e.path().to_string()), e.inner()))?;
    Ok(migrate(version, &written, snapshot))
}

/// One open container of the walk in [`msgpack_value_len`].
struct Open {
    map: bool,
    /// Children begun so far (a map's keys and values both count).
    begun: u64,
    /// Children not begun yet.
    left: u64,
    /// The last key begun, when it was a string.
    key: Option<String>,
}

/// A document path as an error names it, at most [`PATH_SEGMENTS`] segments: a deeper one
/// keeps its first and last segments around `...(N more)...`.
pub fn short_path(segments: &[String]) -> String {
    if segments.len() <= PATH_SEGMENTS {
        return segments.concat();
    }
    let (head, tail) = (PATH_SEGMENTS / 2, PATH_SEGMENTS / 2 - 1);
    let hidden = segments.len() - head - tail;
    let first: String = segments.iter().take(head).map(String::as_str).collect();
    let last: String = segments.iter().skip(head + hidden).map(String::as_str).collect();
    format!("{first}...({hidden} more)...{last}")
}

/// The most segments a path in an error shows (see [`short_path`]).
pub const PATH_SEGMENTS: usize = 12;

/// [`short_path`] of a path as `serde_path_to_error` writes it (`a.b[3].c`).
fn shorten(path: &str) -> String {
    if path.split('.').all(str::is_empty) {
        return path.to_string(); // the top: `.` as serde_path_to_error writes it
    }
    let mut segments: Vec<String> = Vec::new();
    for (i, part) in path.split('.').enumerate() {
        let (name, indices) = part.find('[').map_or((part, ""), |at| part.split_at(at));
        if !name.is_empty() {
            segments.push(if i == 0 { name.to_string() } else { format!(".{name}") });
        }
        segments.extend(indices.split_inclusive(']').map(String::from));
    }
    short_path(&segments)
}

/// The length of the first MessagePack value in `doc`, found by walking its markers without
/// decoding anything (every value takes at least its marker byte, so the walk is bounded by
/// `doc`'s length); an error when `doc` ends inside it, naming the path the walk reached
/// (`learners[1].memory.entries[3]`, shortened by [`short_path`]).
pub fn msgpack_value_len(doc: &[u8]) -> Result<usize, String> {
    let mut open: Vec<Open> = Vec::new();
    let path = |open: &[Open]| -> String {
        let segments: Vec<String> = open
            .iter()
            .filter(|o| o.begun > 0) // a container announced, none of its values begun
            .map(|o| {
                let child = o.begun.saturating_sub(1);
                match (o.map, child % 2, &o.key) {
                    (false, _, _) => format!("[{child}]"),
                    (true, 1, Some(k)) => format!(".{k}"),
                    (true, 1, None) => format!("[value {}]", child / 2),
                    (true, _, _) => format!("[key {}]", child / 2),
                }
            })
            .collect();
        let p = short_path(&segments);
        if p.is_empty() { "the top".into() } else { format!("`{}`", p.trim_start_matches('.')) }
    };
    let ends = |open: &[Open]| format!("corrupt: the document ends inside the value at {}", path(open));
    let (mut at, mut pending): (usize, u64) = (0, 1);
    // A big-endian length of `n` bytes at `at`.
    let be = |at: usize, n: usize, open: &[Open]| -> Result<u64, String> {
        let bytes = doc.get(at..at + n).ok_or_else(|| ends(open))?;
        Ok(bytes.iter().fold(0u64, |acc, b| acc << 8 | u64::from(*b)))
    };
    loop {
        while open.last().is_some_and(|o| o.left == 0) {
            open.pop();
        }
        if pending == 0 {
            return Ok(at);
        }
        let key_position = open.last_mut().is_some_and(|o| {
            o.begun += 1;
            o.left -= 1;
            o.map && o.begun % 2 == 1
        });
        let m = *doc.get(at).ok_or_else(|| ends(&open))?;
        at += 1;
        pending -= 1;
        // (bytes of payload to skip, child values that follow)
        let (skip, children): (u64, u64) = match m {
            0x00..=0x7f | 0xe0..=0xff | 0xc0 | 0xc2 | 0xc3 => (0, 0),
            0x80..=0x8f => (0, 2 * u64::from(m & 0x0f)),
            0x90..=0x9f => (0, u64::from(m & 0x0f)),
            0xa0..=0xbf => (u64::from(m & 0x1f), 0),
            0xc4 | 0xd9 => (1 + be(at, 1, &open)?, 0),
            0xc5 | 0xda => (2 + be(at, 2, &open)?, 0),
            0xc6 | 0xdb => (4 + be(at, 4, &open)?, 0),
            0xc7 => (2 + be(at, 1, &open)?, 0),
            0xc8 => (3 + be(at, 2, &open)?, 0),
            0xc9 => (5 + be(at, 4, &open)?, 0),
            0xca | 0xce | 0xd2 => (4, 0),
            0xcb | 0xcf | 0xd3 => (8, 0),
            0xcc | 0xd0 => (1, 0),
            0xcd | 0xd1 => (2, 0),
            0xd4 => (2, 0),
            0xd5 => (3, 0),
            0xd6 => (5, 0),
            0xd7 => (9, 0),
            0xd8 => (17, 0),
            0xdc => (2, be(at, 2, &open)?),
            0xdd => (4, be(at, 4, &open)?),
            0xde => (2, 2 * be(at, 2, &open)?),
            0xdf => (4, 2 * be(at, 4, &open)?),
            0xc1 => {
                return Err(format!(
                    "corrupt: byte {} of the document (at {}) is the reserved marker 0xc1",
                    at - 1,
                    path(&open)
                ));
            }
        };
        let end = usize::try_from(skip).ok().and_then(|s| at.checked_add(s)).filter(|&a| a <= doc.len());
        let end = end.ok_or_else(|| ends(&open))?;
        // A map's string key names the value after it.
        if key_position {
            let text = match m {
                0xa0..=0xbf => doc.get(at..end),
                0xd9 => doc.get(at + 1..end),
                0xda => doc.get(at + 2..end),
                0xdb => doc.get(at + 4..end),
                _ => None,
            };
            if let Some(o) = open.last_mut() {
                o.key = text.map(|t| String::from_utf8_lossy(t).chars().take(40).collect());
            }
        }
        at = end;
        if children > 0 {
            open.push(Open {
                map: matches!(m, 0x80..=0x8f | 0xde | 0xdf),
                begun: 0,
                left: children,
                key: None,
            });
        }
        pending = pending.saturating_add(children);
        // More values announced than bytes left: the document ends inside them.
        if pending > (doc.len() - at) as u64 {
            return Err(ends(&open));
        }
    }
}

/// Which evaluated-memory rules an older document wrote, for [`migrate`]: its scenario's and
/// each learner's configuration (every other field is skipped).
#[derive(Deserialize)]
pub struct WrittenRules {
    scenario: WrittenScenario,
    learners: Vec<WrittenLearner>,
}

#[derive(Deserialize)]
struct WrittenScenario {
    learner: WrittenConfig,
}

#[derive(Deserialize)]
struct WrittenLearner {
    cfg: WrittenConfig,
}

/// A learner configuration's rule keys: present or not.
#[derive(Deserialize)]
struct WrittenConfig {
    memory_full: Option<serde::de::IgnoredAny>,
    memory_offer: Option<serde::de::IgnoredAny>,
    memory_eval: Option<serde::de::IgnoredAny>,
}

impl WrittenConfig {
    /// A rule the document did not write is the rule of its time (the types' `Default`), not
    /// today's default the deserializer filled in.
    fn restore(&self, cfg: &mut LearnerConfig) {
        if self.memory_full.is_none() {
            cfg.memory_full = MemoryFull::default();
        }
        if self.memory_offer.is_none() {
            cfg.memory_offer = OfferOrder::default();
        }
        if self.memory_eval.is_none() {
            cfg.memory_eval = Eval::default();
        }
    }
}

/// A snapshot of an older `version` (2 or 3, see the module docs) as this version: the
/// evaluated memory's rules it did not write become the rules of its time, and a version-2
/// snapshot computes in `f64` (a missing precision reads as today's default; the networks,
/// whose missing precision reads as `f64`, already do).
pub fn migrate(version: u32, written: &WrittenRules, mut snapshot: Snapshot) -> Snapshot {
    written.scenario.learner.restore(&mut snapshot.scenario.learner);
    for (learner, w) in snapshot.learners.iter_mut().zip(&written.learners) {
        w.cfg.restore(&mut learner.cfg);
    }
    if version == 2 {
        snapshot.scenario.learner.precision = Precision::F64;
        for learner in &mut snapshot.learners {
            learner.cfg.precision = Precision::F64;
        }
    }
    snapshot
}

/// Read and check a save file; errors name the file.
pub fn read(path: &Path) -> Result<Snapshot, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    from_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trip_and_refusals() {
        let p = br#"{"a":1}"#;
        let file = encode(p, 30);
        assert!(file.starts_with(b"lpt-workbench-save 5 7 30 "));
        assert_eq!(decode(&file).unwrap(), p);
        assert_eq!(decode_header(&file).unwrap().document_len, Some(30));
        // The decoding budget: a declared document over it is refused before anything is inflated.
        let bomb = encode(p, MAX_DOCUMENT_BYTES + 1);
        assert!(decode(&bomb).unwrap_err().contains("decoding budget"), "{:?}", decode(&bomb));
        assert!(decode(&encode(p, MAX_DOCUMENT_BYTES)).is_ok());
        let e = decode(&file[..file.len() - 1]).unwrap_err();
        assert!(e.starts_with("truncated"), "{e}");
        let mut bad = file.clone();
        *bad.last_mut().unwrap() = b']';
        assert!(decode(&bad).unwrap_err().contains("checksum"));
        let v6 = String::from_utf8(file.clone()).unwrap().replacen(" 5 ", " 6 ", 1);
        assert!(decode(v6.as_bytes()).unwrap_err().contains("version 6 is not supported"));
        for old in MIGRATED_VERSIONS {
            let old_file = as_version(&file, old);
            let h = decode_header(&old_file).unwrap();
            assert_eq!((h.version, h.document_len, h.payload), (old, None, &p[..]));
            // Old headers have four fields, this version's five.
            let five = String::from_utf8(file.clone()).unwrap().replacen(" 5 ", &format!(" {old} "), 1);
            assert!(decode(five.as_bytes()).unwrap_err().contains("corrupt header"));
        }
        assert!(decode(b"").unwrap_err().contains("empty"));
        assert!(decode(b"{\"json\": true}\n").unwrap_err().contains("not an lpt workbench save"));
        let mut extra = file.clone();
        extra.push(b'\n');
        assert!(decode(&extra).unwrap_err().contains("after the declared"));
    }

    /// A file as lpt wrote it before compact saves: header version 1 over the JSON payload.
    fn version_1_file(json: &[u8]) -> Vec<u8> {
        let mut out = format!("{TAG} 1 {} {:016x}\n", json.len(), fnv1a64(json)).into_bytes();
        out.extend_from_slice(json);
        out
    }

    #[test]
    fn version_1_is_refused_by_name() {
        let e = from_bytes(&version_1_file(br#"{"scenario":{}}"#)).unwrap_err();
        assert!(e.starts_with("a version-1 save, written by an older lpt"), "{e}");
        assert!(e.contains("reads versions 2, 3, 4 and 5"), "{e}");
    }

    #[test]
    fn damaged_compressed_payloads_are_refused() {
        let doc: Vec<u8> = (0..20_000u32).flat_map(|i| (i % 251).to_le_bytes()).collect();
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::new(LEVEL));
        z.write_all(&doc).unwrap();
        let zipped = z.finish().unwrap();
        assert_eq!(inflate(&zipped).unwrap(), doc);
        // Every cut, behind a valid header (as if the file had been written that way).
        for cut in 0..zipped.len() {
            let e = inflate(&zipped[..cut]).unwrap_err();
            assert!(e.contains("truncated") || e.contains("corrupt"), "cut {cut}: {e}");
        }
        let mut extra = zipped.clone();
        extra.extend_from_slice(b"xx");
        assert_eq!(inflate(&extra).unwrap_err(), "corrupt: 2 bytes after the compressed stream");
        for i in (0..zipped.len()).step_by(7) {
            let mut flipped = zipped.clone();
            flipped[i] ^= 0x5a;
            // A flipped byte is an error (bad code, distance or Adler-32), never a panic nor a
            // different document (a flip in the padding bits after the last block changes nothing;
            // the header's checksum refuses such a file before this point anyway).
            if let Ok(d) = inflate(&flipped) {
                assert_eq!(d, doc, "flip at {i}");
            }
        }
        // A valid header over garbage: decompression fails with an error.
        assert!(from_bytes(&encode(b"not a zlib stream", 100)).unwrap_err().contains("corrupt compressed"));
        // A valid zlib stream that is not one MessagePack value (its first byte is one).
        let e = from_bytes(&encode(&zipped, doc.len())).unwrap_err();
        assert_eq!(e, format!("corrupt: {} bytes after the document", doc.len() - 1));
        // One that is a value, but not a snapshot.
        let e = from_bytes(&encode(&compress(&[0x2a]).unwrap(), 1)).unwrap_err();
        assert!(e.starts_with("invalid snapshot"), "{e}");
        // The declared length is the length: one byte more or less is refused.
        for declared in [doc.len() - 1, doc.len() + 1] {
            let e = from_bytes(&encode(&zipped, declared)).unwrap_err();
            assert!(e.contains("declare"), "{declared}: {e}");
        }
        // Without a declared length (versions 2-4) the inflater stops at the budget.
        assert_eq!(inflate_within(&zipped, doc.len(), None).unwrap(), doc);
        let e = inflate_within(&zipped, doc.len() - 1, None).unwrap_err();
        assert!(e.contains("decoding budget"), "{e}");
    }

    /// A compression bomb: 1 MB of zeros deflates to about 5 kB (level 1); declared small, or under an
    /// old header with a small budget, it is refused having allocated at most the budget.
    #[test]
    fn a_compression_bomb_is_refused_at_the_budget() {
        let zeros = compress(&vec![0u8; 1 << 20]).unwrap();
        assert!(zeros.len() < 10_000, "{}", zeros.len());
        let e = from_bytes(&encode(&zeros, 4096)).unwrap_err();
        assert!(e.contains("more than the declared 4096 bytes"), "{e}");
        let e = inflate_within(&zeros, 1000, None).unwrap_err();
        assert!(e.contains("1000-byte decoding budget"), "{e}");
    }

    /// The walk over MessagePack markers finds where the first value ends, for every kind of
    /// value rmp writes, and refuses a value cut short or counts beyond the bytes.
    #[test]
    fn msgpack_value_len_finds_the_end_of_the_first_value() {
        let snap = special_snapshot();
        let doc = document(&snap).unwrap();
        assert_eq!(msgpack_value_len(&doc), Ok(doc.len()));
        let mut two = doc.clone();
        two.push(0xc0);
        assert_eq!(msgpack_value_len(&two), Ok(doc.len()));
        for cut in [0, 1, doc.len() / 2, doc.len() - 1] {
            assert!(msgpack_value_len(&doc[..cut]).is_err(), "cut {cut}");
        }
        let values = [
            rmpv::Value::from(-3),
            rmpv::Value::from(u64::MAX),
            rmpv::Value::from(i64::MIN),
            rmpv::Value::from(1.5f32),
            rmpv::Value::from(f64::NAN),
            rmpv::Value::from("x".repeat(40)),
            rmpv::Value::from("y".repeat(300)),
            rmpv::Value::Binary(vec![7; 70_000]),
            rmpv::Value::Ext(3, vec![1; 4]),
            rmpv::Value::Ext(3, vec![1; 5]),
            rmpv::Value::Array((0..20).map(rmpv::Value::from).collect()),
            rmpv::Value::Map(vec![(rmpv::Value::from("k"), rmpv::Value::Nil); 17]),
        ];
        for v in values {
            let mut b = Vec::new();
            rmpv::encode::write_value(&mut b, &v).unwrap();
            assert_eq!(msgpack_value_len(&b), Ok(b.len()), "{v:?}");
        }
        // An array32 announcing 4 billion values in 5 bytes.
        assert!(msgpack_value_len(&[0xdd, 0xff, 0xff, 0xff, 0xff]).is_err());
        assert!(msgpack_value_len(&[0xc1]).unwrap_err().contains("reserved"));
        // A length near 2^32 inside the document names the path the walk reached.
        let v = rmpv::Value::Map(vec![(
            rmpv::Value::from("learners"),
            rmpv::Value::Array(vec![
                rmpv::Value::Nil,
                rmpv::Value::Map(vec![(rmpv::Value::from("memory"), rmpv::Value::Nil)]),
            ]),
        )]);
        let mut b = Vec::new();
        rmpv::encode::write_value(&mut b, &v).unwrap();
        let nil = b.len() - 1;
        b.truncate(nil);
        b.extend([0xdd, 0xff, 0xff, 0xff, 0xfe]);
        let e = msgpack_value_len(&b).unwrap_err();
        assert_eq!(e, "corrupt: the document ends inside the value at `learners[1].memory`");
        // 200,000 nested arrays: the path is cut to its ends.
        let deep: Vec<u8> = std::iter::repeat_n(0x91, 200_000).collect();
        let e = msgpack_value_len(&deep).unwrap_err();
        assert!(e.len() < 200 && e.contains("more)..."), "{} bytes: {e}", e.len());
    }

    /// A path is kept as written up to 12 segments and cut to its ends beyond.
    #[test]
    fn paths_in_errors_are_short() {
        assert_eq!(shorten("learners[1].adam.m[3]"), "learners[1].adam.m[3]");
        assert_eq!(shorten("."), ".");
        let deep = format!("scenario.road{}", "[0]".repeat(1000));
        let cut = shorten(&deep);
        assert_eq!(cut, format!("scenario.road[0][0][0][0]...(991 more)...{}", "[0]".repeat(5)));
    }

    /// A small workbench state with special floats in the stream, a learner and the results.
    fn special_snapshot() -> Snapshot {
        use crate::{Command, Workbench};
        let mut wb = Workbench::new(lpt_scenario::world::World::new(Scenario::quick()).unwrap()).unwrap();
        for c in ["collect 1", "learn 1", "episode S2 7 pp", "tick 5"] {
            wb.execute(Command::parse(c).unwrap().unwrap()).unwrap();
        }
        let mut s = wb.snapshot();
        let specials =
            [-0.0, f64::INFINITY, f64::NEG_INFINITY, 5e-324, f64::from_bits(0x7ff4_0000_0000_beef)];
        let sample = &mut s.stream.tasks[0].train.samples[3];
        sample.state = [specials[0], specials[1], specials[2], specials[3], specials[4]];
        sample.action = -f64::from_bits(0x7ff8_1234_5678_9abc);
        s.learners[0].stats.last_loss = f64::from_bits(0xfff0_0000_0000_0001);
        s.results[0].closed_loop[0].metrics.max_abs_ey = f64::NEG_INFINITY; // a flattened field
        s
    }

    #[test]
    fn a_save_round_trips_bit_for_bit() {
        let s = special_snapshot();
        let file = to_bytes(&s).unwrap();
        let back = from_bytes(&file).unwrap();
        assert_eq!(to_bytes(&back).unwrap(), file, "save, load, save: the same bytes");
        assert_eq!(document(&back).unwrap(), document(&s).unwrap());
        let bits = |x: &Snapshot| {
            let t = &x.stream.tasks[0].train.samples[3];
            (t.state.map(f64::to_bits), t.action.to_bits(), x.learners[0].stats.last_loss.to_bits())
        };
        assert_eq!(bits(&back), bits(&s));
        assert_eq!(back.results[0].closed_loop[0].metrics.max_abs_ey, f64::NEG_INFINITY);
        assert_eq!(back.stream.runs, s.stream.runs);
        assert_eq!(back.stream.tasks[1..], s.stream.tasks[1..]);
        assert_eq!(back.episode, s.episode);
        assert_eq!(back.learned, 1);
    }

    /// `file` (this version) under the header of `version`.
    /// The same payload under a header of `version` (2-4: without the document length).
    fn as_version(file: &[u8], version: u32) -> Vec<u8> {
        let h = decode_header(file).unwrap();
        let header = match version {
            5.. => format!(
                "{TAG} {version} {} {} {:016x}\n",
                h.payload.len(),
                h.document_len.unwrap(),
                fnv1a64(h.payload)
            ),
            _ => format!("{TAG} {version} {} {:016x}\n", h.payload.len(), fnv1a64(h.payload)),
        };
        [header.as_bytes(), h.payload].concat()
    }

    /// A version-2 file (the same payload under a version-2 header) reads with its scenario's
    /// precision set to `f64`, the arithmetic of every version-2 save; version 3 and 4 keep it.
    #[test]
    fn a_version_2_save_is_migrated_to_f64() {
        let s = special_snapshot();
        assert_eq!(s.scenario.learner.precision, lpt_learn::config::DEFAULT_PRECISION);
        assert_eq!(lpt_learn::config::DEFAULT_PRECISION, Precision::F32);
        let file = to_bytes(&s).unwrap();
        let back = from_bytes(&as_version(&file, 2)).unwrap();
        assert_eq!(back.scenario.learner.precision, Precision::F64);
        assert!(!back.learners.is_empty() && back.learners.iter().all(|l| l.cfg.precision == Precision::F64));
        assert_eq!(from_bytes(&file).unwrap().scenario.learner.precision, Precision::F32);
        assert_eq!(from_bytes(&as_version(&file, 3)).unwrap().scenario.learner.precision, Precision::F32);
    }

    /// `snapshot` as version 3 wrote it: the evaluated memory's rule keys left out wherever
    /// they hold the rules of that time.
    fn version_3_file(snapshot: &Snapshot) -> Vec<u8> {
        use rmpv::Value;
        let mut doc = rmpv::decode::read_value(&mut document(snapshot).unwrap().as_slice()).unwrap();
        fn field<'a>(v: &'a mut Value, key: &str) -> &'a mut Value {
            let Value::Map(m) = v else { panic!("{key}: not a map") };
            &mut m.iter_mut().find(|(k, _)| k.as_str() == Some(key)).unwrap().1
        }
        let strip = |cfg: &mut Value| {
            let Value::Map(m) = cfg else { panic!("cfg: not a map") };
            m.retain(|(k, v)| {
                let old = match k.as_str() {
                    Some("memory_full") => "highest-eval",
                    Some("memory_offer") => "stream",
                    Some("memory_eval") => "steering-effort",
                    _ => return true,
                };
                v.as_str() != Some(old)
            });
        };
        strip(field(field(&mut doc, "scenario"), "learner"));
        let Value::Array(learners) = field(&mut doc, "learners") else { panic!("learners") };
        learners.iter_mut().for_each(|l| strip(field(l, "cfg")));
        let mut bytes = Vec::new();
        rmpv::encode::write_value(&mut bytes, &doc).unwrap();
        as_version(&encode(&compress(&bytes).unwrap(), bytes.len()), 3)
    }

    /// A version-3 save reads with the rules it did not write as the rules of its time
    /// (`highest-eval`, `stream`, `steering-effort`), whatever today's defaults; a rule it did
    /// write is kept; version 4 keeps today's defaults.
    #[test]
    fn a_version_3_save_keeps_the_memory_rules_of_its_time() {
        use lpt_learn::config::{DEFAULT_MEMORY_EVAL, DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER};
        use lpt_learn::memory::{Eval, MemoryFull, OfferOrder};
        let rules = |c: &LearnerConfig| (c.memory_full, c.memory_offer, c.memory_eval);
        let old = (MemoryFull::HighestEval, OfferOrder::Stream, Eval::SteeringEffort);
        let mut s = special_snapshot();
        assert_eq!(
            rules(&s.scenario.learner),
            (DEFAULT_MEMORY_FULL, DEFAULT_MEMORY_OFFER, DEFAULT_MEMORY_EVAL)
        );
        assert_ne!(rules(&s.scenario.learner), old);
        let back = from_bytes(&version_3_file(&s)).unwrap();
        assert_eq!(rules(&back.scenario.learner), rules(&s.scenario.learner), "written keys are kept");
        // A version-3 save of the old rules wrote none of them.
        s.scenario.learner.memory_full = MemoryFull::HighestEval;
        s.scenario.learner.memory_offer = OfferOrder::Stream;
        s.scenario.learner.memory_eval = Eval::SteeringEffort;
        for l in &mut s.learners {
            (l.cfg.memory_full, l.cfg.memory_offer, l.cfg.memory_eval) = old;
        }
        let file = version_3_file(&s);
        let doc = inflate(decode(&file).unwrap()).unwrap();
        assert!(!doc.windows(11).any(|w| w == b"memory_full"), "the keys are absent");
        let back = from_bytes(&file).unwrap();
        assert_eq!(rules(&back.scenario.learner), old);
        assert!(!back.learners.is_empty() && back.learners.iter().all(|l| rules(&l.cfg) == old));
        assert_eq!(document(&back).unwrap(), document(&s).unwrap());
        // Version 4 always writes them.
        let v4 = to_bytes(&s).unwrap();
        assert!(inflate(decode(&v4).unwrap()).unwrap().windows(11).any(|w| w == b"memory_full"));
        assert_eq!(document(&from_bytes(&v4).unwrap()).unwrap(), document(&s).unwrap());
    }

    #[test]
    fn names_resolve_into_saves() {
        assert_eq!(resolve("quick"), Path::new("saves/quick.lptsave"));
        assert_eq!(resolve("quick.lptsave"), Path::new("saves/quick.lptsave"));
        assert_eq!(resolve("quick.json"), Path::new("saves/quick.json"));
        assert_eq!(
            resolve_for_load("no-such-save-anywhere"),
            Path::new("saves/no-such-save-anywhere.lptsave")
        );
        assert_eq!(resolve("/tmp/x.sav"), Path::new("/tmp/x.sav"));
        assert_eq!(resolve("./x"), Path::new("./x"));
        // A file named as given loads from where it is; a miss says where it looked.
        let here = format!("lpt-resolve-{}.lptsave", std::process::id());
        std::fs::write(&here, b"x").unwrap();
        assert_eq!(
            (resolve_for_load(&here), locate(&here)),
            (PathBuf::from(&here), Ok(PathBuf::from(&here)))
        );
        std::fs::remove_file(&here).unwrap();
        let e = locate("no-such-save-anywhere").unwrap_err();
        assert_eq!(
            e,
            "no-such-save-anywhere: no such save (looked for no-such-save-anywhere, \
             saves/no-such-save-anywhere.lptsave, saves/no-such-save-anywhere.json)"
        );
    }
}
