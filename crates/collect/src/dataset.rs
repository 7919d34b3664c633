//! Driving experience as supervised data (paper eq. 5): samples, time-ordered sets of them,
//! and the contiguous-block train/test split.

use crate::history::{History, NO_HISTORY};
use serde::{Deserialize, Serialize};

/// Number of state features: `[x_ref, y_ref, vx, vy, r]`.
pub const STATE_DIM: usize = 5;

/// One relabelled sample `(s_k, a_k)`: the preview point `(x_ref, y_ref)` in the vehicle frame
/// (m), the body velocities `vx`, `vy` (m/s), the yaw rate `r` (rad/s), and the commanded
/// steering angle (rad); with history inputs (`learner.inputs`), what the last control steps add
/// ([`crate::history`]; zeros and not written for the paper's inputs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    pub state: [f64; STATE_DIM],
    pub action: f64,
    #[serde(default, skip_serializing_if = "crate::history::is_no_history")]
    pub history: History,
}

impl Sample {
    /// A sample without history (the paper's inputs).
    pub fn new(state: [f64; STATE_DIM], action: f64) -> Self {
        Sample { state, action, history: NO_HISTORY }
    }
}

/// A time-ordered set of samples (one task's log, a train or test part of it, or a memory).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dataset {
    pub samples: Vec<Sample>,
}

impl Dataset {
    pub fn new(samples: Vec<Sample>) -> Self {
        Dataset { samples }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn push(&mut self, s: Sample) {
        self.samples.push(s);
    }

    pub fn iter(&self) -> std::slice::Iter<'_, Sample> {
        self.samples.iter()
    }

    /// The samples at `indices`, in that order.
    pub fn subset(&self, indices: &[usize]) -> Dataset {
        Dataset { samples: indices.iter().map(|&i| self.samples[i]).collect() }
    }

    /// Train and test parts by [`split_blocks`].
    pub fn split(&self, test_fraction: f64, test_blocks: usize) -> (Dataset, Dataset) {
        let (train, test) = split_blocks(self.len(), test_fraction, test_blocks);
        (self.subset(&train), self.subset(&test))
    }

    /// Appends all samples of `other`.
    pub fn extend_from(&mut self, other: &Dataset) {
        self.samples.extend_from_slice(&other.samples);
    }
}

impl FromIterator<Sample> for Dataset {
    fn from_iter<I: IntoIterator<Item = Sample>>(iter: I) -> Self {
        Dataset { samples: iter.into_iter().collect() }
    }
}

/// Train/test split of a time series of `n_samples` by contiguous blocks: the test set is
/// `test_blocks` contiguous blocks, one centred in each of `test_blocks` equal segments of the
/// series, `round(test_fraction * n_samples)` samples in all (sizes differ by at most one).
/// Returns `(train, test)` indices, each ascending; together they are `0..n_samples`.
/// Deterministic. With fewer test samples than blocks, each test sample is its own block.
pub fn split_blocks(n_samples: usize, test_fraction: f64, test_blocks: usize) -> (Vec<usize>, Vec<usize>) {
    let n = n_samples;
    let n_test = if test_fraction.is_finite() {
        ((test_fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n)
    } else {
        0
    };
    let m = test_blocks.min(n_test);
    let mut is_test = vec![false; n];
    for b in 0..m {
        let seg_start = b * n / m;
        let seg_len = (b + 1) * n / m - seg_start;
        let size = ((b + 1) * n_test / m - b * n_test / m).min(seg_len);
        let start = seg_start + (seg_len - size) / 2;
        is_test[start..start + size].fill(true);
    }
    let (mut train, mut test) = (Vec::with_capacity(n - n_test), Vec::with_capacity(n_test));
    for (i, t) in is_test.into_iter().enumerate() {
        if t { test.push(i) } else { train.push(i) }
    }
    (train, test)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Maximal runs of consecutive indices.
    fn runs(idx: &[usize]) -> usize {
        idx.windows(2).filter(|w| w[1] != w[0] + 1).count() + usize::from(!idx.is_empty())
    }

    #[test]
    fn split_blocks_properties() {
        for &(n, f, m) in &[
            (1000, 0.2, 4),
            (1001, 0.2, 5),
            (97, 0.15, 3),
            (10, 0.3, 5),
            (7, 0.5, 1),
            (500, 0.01, 10),
            (3, 0.9, 100),
            (0, 0.2, 4),
        ] {
            let (train, test) = split_blocks(n, f, m);
            assert_eq!(train.len() + test.len(), n, "n {n}");
            assert!((test.len() as f64 - f * n as f64).abs() <= 1.0, "n {n} f {f}");
            let mut all: Vec<usize> = train.iter().chain(&test).copied().collect();
            all.sort_unstable();
            assert_eq!(all, (0..n).collect::<Vec<_>>(), "disjoint and covering");
            assert!(train.windows(2).all(|w| w[0] < w[1]));
            assert!(test.windows(2).all(|w| w[0] < w[1]));
            // Blocks contiguous: at most `m` runs (fewer only when blocks touch), exactly
            // `m` when the test set is a small part of a long series.
            let expected = m.min(test.len());
            assert!(runs(&test) <= expected, "n {n} f {f} m {m}");
            if f <= 0.3 && n >= 10 * m {
                assert_eq!(runs(&test), expected, "n {n} f {f} m {m}");
            }
            assert_eq!(split_blocks(n, f, m), (train, test), "deterministic");
        }
        // Spread through the series: with 4 blocks of 1000, one block in each quarter.
        let (_, test) = split_blocks(1000, 0.2, 4);
        for q in 0..4 {
            let c = test.iter().filter(|&&i| i / 250 == q).count();
            assert_eq!(c, 50);
        }
        assert_eq!(split_blocks(10, 0.0, 3).1, Vec::<usize>::new());
    }
}
