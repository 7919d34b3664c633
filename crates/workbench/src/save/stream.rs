//! The task stream as a save holds it (`#[serde(with = "stream")]` on [`Snapshot::stream`]):
//! the runs as they are, each task without its samples, and every sample of every task in one
//! byte block.
//!
//! Samples are taken in stream order (task 0's train samples, task 0's test samples, task 1's
//! train samples, ...), `n` in all. The block holds `n x 48` bytes: for each of the six fields
//! `f` (`state[0..5]`, then `action`) and each byte `b` (0 = least significant) of the field's
//! IEEE-754 bits, the byte `b` of field `f` of every sample, in sample order:
//! `block[(8 f + b) n + i] = f64::to_le_bytes(field f of sample i)[b]`. So each byte plane of
//! each column is contiguous (the sign and exponent planes are nearly constant and compress to
//! almost nothing; the low mantissa planes hold the noise) and every float, NaN payloads
//! included, comes back bit for bit. When a sample carries history (`learner.inputs`), a second
//! block `history` holds the three history values of every sample in the same layout (`n x 24`
//! bytes); without history it is absent, so a save of the paper's inputs is what it was before
//! history inputs existed. This form is used only in saves: `tasks.json` and the
//! other files that serialise a [`TaskStream`] keep its plain JSON.
//!
//! [`Snapshot::stream`]: super::Snapshot::stream
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use lpt_collect::tasks::{RunRecord, RunSpec, Task, TaskStream};
use lpt_learn::dataset::{Dataset, HISTORY_DIM, History, NO_HISTORY, STATE_DIM, Sample, is_no_history};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::borrow::Cow;

/// Floats per sample: the state, then the action.
const FIELDS: usize = STATE_DIM + 1;
/// Bytes per sample in the block.
const SAMPLE_BYTES: usize = FIELDS * 8;
/// Bytes per sample in the history block.
const HISTORY_BYTES: usize = HISTORY_DIM * 8;

/// A task without its samples: how many train and test samples it has in the block.
#[derive(Serialize, Deserialize)]
struct TaskHead<'a> {
    index: usize,
    run: Cow<'a, RunSpec>,
    train: usize,
    test: usize,
}

/// The stream as saved.
#[derive(Serialize, Deserialize)]
struct CompactStream<'a> {
    runs: Cow<'a, [RunRecord]>,
    tasks: Vec<TaskHead<'a>>,
    samples: Block,
    /// The samples' history in the same layout, `n x 24` bytes (absent when no sample has one:
    /// the paper's inputs, and every save before history inputs existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    history: Option<Block>,
}

/// Bytes written as one binary value (MessagePack `bin`), not as a sequence of numbers.
struct Block(Vec<u8>);

impl Serialize for Block {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(&self.0)
    }
}

impl<'de> Deserialize<'de> for Block {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Block;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a byte block")
            }
            fn visit_bytes<E>(self, v: &[u8]) -> Result<Block, E> {
                Ok(Block(v.to_vec()))
            }
            fn visit_byte_buf<E>(self, v: Vec<u8>) -> Result<Block, E> {
                Ok(Block(v))
            }
        }
        d.deserialize_byte_buf(V)
    }
}

fn fields(s: &Sample) -> [f64; FIELDS] {
    let [a, b, c, d, e] = s.state;
    [a, b, c, d, e, s.action]
}

/// The block of `n` rows of `W` floats each (layout in the module docs).
#[expect(clippy::indexing_slicing, reason = "(8f + b) n + i < 8 W n for i < n: the block's length")]
fn pack<const W: usize>(rows: impl Iterator<Item = [f64; W]>, n: usize) -> Vec<u8> {
    let mut block = vec![0u8; n * W * 8];
    for (i, row) in rows.enumerate() {
        for (f, x) in row.into_iter().enumerate() {
            for (b, byte) in x.to_le_bytes().into_iter().enumerate() {
                block[(8 * f + b) * n + i] = byte;
            }
        }
    }
    block
}

/// The `n` rows of `W` floats of a block (its length checked by the caller).
#[expect(clippy::indexing_slicing, reason = "the caller checked the block holds 8 W n bytes")]
fn unpack<const W: usize>(block: &[u8], n: usize) -> Vec<[f64; W]> {
    (0..n)
        .map(|i| {
            std::array::from_fn(|f| f64::from_le_bytes(std::array::from_fn(|b| block[(8 * f + b) * n + i])))
        })
        .collect()
}

/// A sample of its six fields and its history.
fn sample_of(f: [f64; FIELDS], history: History) -> Sample {
    let [a, b, c, d, e, action] = f;
    Sample { state: [a, b, c, d, e], action, history }
}

pub fn serialize<S: Serializer>(stream: &TaskStream, s: S) -> Result<S::Ok, S::Error> {
    let samples = || stream.tasks.iter().flat_map(|t| t.train.iter().chain(t.test.iter()));
    let n = stream.tasks.iter().map(|t| t.train.len() + t.test.len()).sum();
    let history =
        samples().any(|s| !is_no_history(&s.history)).then(|| Block(pack(samples().map(|s| s.history), n)));
    let compact = CompactStream {
        runs: Cow::Borrowed(&stream.runs),
        tasks: stream
            .tasks
            .iter()
            .map(|t| TaskHead {
                index: t.index,
                run: Cow::Borrowed(&t.run),
                train: t.train.len(),
                test: t.test.len(),
            })
            .collect(),
        samples: Block(pack(samples().map(fields), n)),
        history,
    };
    compact.serialize(s)
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TaskStream, D::Error> {
    let c = CompactStream::deserialize(d)?;
    let n = c
        .tasks
        .iter()
        .try_fold(0usize, |acc, t| acc.checked_add(t.train)?.checked_add(t.test))
        .ok_or_else(|| D::Error::custom("sample counts overflow"))?;
    if n.checked_mul(SAMPLE_BYTES) != Some(c.samples.0.len()) {
        return Err(D::Error::custom(format!(
            "the tasks hold {n} samples, the sample block {} bytes (want {SAMPLE_BYTES} per sample)",
            c.samples.0.len()
        )));
    }
    let histories = match &c.history {
        None => vec![NO_HISTORY; n],
        Some(block) if n.checked_mul(HISTORY_BYTES) == Some(block.0.len()) => {
            unpack::<HISTORY_DIM>(&block.0, n)
        }
        Some(block) => {
            return Err(D::Error::custom(format!(
                "history: the tasks hold {n} samples, the history block {} bytes (want {HISTORY_BYTES} per sample)",
                block.0.len()
            )));
        }
    };
    let mut samples =
        unpack::<FIELDS>(&c.samples.0, n).into_iter().zip(histories).map(|(f, h)| sample_of(f, h));
    let tasks = c
        .tasks
        .into_iter()
        .map(|t| Task {
            index: t.index,
            run: t.run.into_owned(),
            train: Dataset::new(samples.by_ref().take(t.train).collect()),
            test: Dataset::new(samples.by_ref().take(t.test).collect()),
        })
        .collect();
    Ok(TaskStream { runs: c.runs.into_owned(), tasks })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_layout_and_special_floats() {
        let specials = [0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, f64::MIN_POSITIVE / 4.0, f64::MAX];
        let nan = f64::from_bits(0x7ff8_0000_dead_beef);
        let samples = vec![
            Sample::new([1.5, -2.0, 3.0, 4.0, 5.0], 6.0),
            Sample::new([specials[0], specials[1], specials[2], specials[3], specials[4]], nan),
            Sample::new([specials[5], -nan, 1e-310, -1e-320, 7.0], -0.0),
        ];
        let block = pack(samples.iter().map(fields), 3);
        assert_eq!(block.len(), 3 * SAMPLE_BYTES);
        // Byte 7 (sign and exponent) of the state[0] column: 1.5, 0.0, f64::MAX.
        assert_eq!(&block[7 * 3..8 * 3], &[0x3f, 0x00, 0x7f]);
        let back: Vec<Sample> =
            unpack::<FIELDS>(&block, 3).into_iter().map(|f| sample_of(f, NO_HISTORY)).collect();
        let bits = |v: &[Sample]| v.iter().flat_map(|s| fields(s).map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&samples));
    }
}
