//! Continual-learning metrics over the error matrix `b[k][j]`: the test MSE (rad^2) on task `j`
//! after learning task `k`. Tasks are 0-based here (the paper's eq. 12 is 1-based). Row `k` must
//! hold at least tasks `0..=k`; longer rows (tasks not learned yet) carry forward transfer.
//!
//! All quantities are errors, so lower is better and the sign convention is stated per metric:
//! - average MSE (eq. 12): `B_k = 1/(k+1) sum_{j<=k} b[k][j]`;
//! - backward transfer: `BWT_k = mean_{j<k} (b[k][j] - b[j][j])`, POSITIVE = forgetting (the error
//!   on old tasks went up), negative = learning later tasks helped earlier ones;
//! - forgetting: `F_k = mean_{j<k} (b[k][j] - min_{j<=l<k} b[l][j])^+`, the rise above the best
//!   error seen before, clamped at 0 per task (the same as taking the minimum over `j<=l<=k`),
//!   so `F_k >= 0`;
//! - forward transfer: `FWT_k = mean_{1<=j<=k} (b[j-1][j] - b_init[j])` against the untrained
//!   network's errors `b_init`; NEGATIVE = earlier tasks helped (lower error before training).
//!
//! BWT, F and FWT are undefined for `k = 0` and returned as `None` (JSON cannot hold NaN).

use lpt_base::check::{Checked, ensure};
use serde::{Deserialize, Serialize};

fn check_row(b: &[Vec<f64>], k: usize) {
    assert!(k < b.len(), "metrics: no row {k} (have {})", b.len());
    assert!(b[k].len() > k, "metrics: row {k} has {} entries, needs tasks 0..={k}", b[k].len());
}

/// `B_k = 1/(k+1) sum_{j<=k} b[k][j]` (paper eq. 12, 0-based).
///
/// # Panics
/// If row `k` is missing or shorter than `k + 1`.
pub fn average_mse(b: &[Vec<f64>], k: usize) -> f64 {
    check_row(b, k);
    b[k][..=k].iter().sum::<f64>() / (k + 1) as f64
}

/// `BWT_k = mean_{j<k} (b[k][j] - b[j][j])`; positive = forgetting. `None` for `k = 0`.
pub fn backward_transfer(b: &[Vec<f64>], k: usize) -> Option<f64> {
    check_row(b, k);
    if k == 0 {
        return None;
    }
    let s: f64 = (0..k).map(|j| b[k][j] - b[j][j]).sum();
    Some(s / k as f64)
}

/// `F_k = mean_{j<k} max(0, b[k][j] - min_{j<=l<k} b[l][j])`; `>= 0`. `None` for `k = 0`.
pub fn forgetting(b: &[Vec<f64>], k: usize) -> Option<f64> {
    check_row(b, k);
    if k == 0 {
        return None;
    }
    let s: f64 = (0..k)
        .map(|j| {
            let best = (j..k).map(|l| b[l][j]).fold(f64::INFINITY, f64::min);
            (b[k][j] - best).max(0.0)
        })
        .sum();
    Some(s / k as f64)
}

/// `FWT_k = mean_{1<=j<=k} (b[j-1][j] - initial[j])`; negative = positive transfer. `None` for
/// `k = 0`.
///
/// # Panics
/// If a row `j - 1` lacks task `j`, or `initial` is shorter than `k + 1`.
pub fn forward_transfer(b: &[Vec<f64>], initial: &[f64], k: usize) -> Option<f64> {
    check_row(b, k);
    if k == 0 {
        return None;
    }
    let s: f64 = (1..=k).map(|j| b[j - 1][j] - initial[j]).sum();
    Some(s / k as f64)
}

/// The metrics after learning task `k`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskMetrics {
    pub k: usize,
    pub average_mse: f64,
    pub backward_transfer: Option<f64>,
    pub forgetting: Option<f64>,
    pub forward_transfer: Option<f64>,
}

/// The matrix `b[k][j]`, grown one row per learned task, with the optional row of the untrained
/// network's errors for forward transfer.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsMatrix {
    rows: Vec<Vec<f64>>,
    initial: Option<Vec<f64>>,
}

impl MetricsMatrix {
    pub fn new() -> Self {
        Self::default()
    }

    /// `Ok` when the matrix is one of `learned` tasks learned from a stream of `n_tasks`: one
    /// row per learned task, row `k` holding tasks `0..=k` and at most `n_tasks` (a row has
    /// the tasks collected when it was measured, so rows never shorten), the initial row at
    /// most `n_tasks` long. Else the refusal naming the field under `path`. Values are not
    /// looked at (a diverged policy's errors are NaN).
    pub fn check(&self, learned: usize, n_tasks: usize, path: &str) -> Checked {
        ensure(self.rows.len() == learned, || {
            (format!("{path}.rows"), format!("{} rows for {learned} learned tasks", self.rows.len()))
        })?;
        let mut shortest = 0;
        for (k, row) in self.rows.iter().enumerate() {
            let n = row.len();
            ensure(n > k && n <= n_tasks && n >= shortest, || {
                (
                    format!("{path}.rows[{k}]"),
                    format!(
                        "{n} entries; row {k} holds {} to {n_tasks} (of {n_tasks} tasks)",
                        shortest.max(k + 1)
                    ),
                )
            })?;
            shortest = n;
        }
        let init = self.initial.as_ref().map_or(0, Vec::len);
        ensure(init <= n_tasks, || (format!("{path}.initial"), format!("{init} entries for {n_tasks} tasks")))
    }

    /// Errors of the network before any learning (`b_init[j]`).
    pub fn set_initial(&mut self, initial: Vec<f64>) {
        self.initial = Some(initial);
    }

    pub fn initial(&self) -> Option<&[f64]> {
        self.initial.as_deref()
    }

    /// Appends row `k = self.len()`: the test errors on tasks `0, 1, ...` after learning task `k`.
    ///
    /// # Panics
    /// If the row lacks task `k`.
    pub fn push_row(&mut self, row: Vec<f64>) {
        let k = self.rows.len();
        assert!(
            row.len() > k,
            "MetricsMatrix::push_row: row {k} has {} entries, needs tasks 0..={k}",
            row.len()
        );
        self.rows.push(row);
    }

    /// Number of learned tasks (rows).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    pub fn rows(&self) -> &[Vec<f64>] {
        &self.rows
    }

    /// `b[k][j]`, if present.
    pub fn get(&self, k: usize, j: usize) -> Option<f64> {
        self.rows.get(k)?.get(j).copied()
    }

    pub fn average_mse(&self, k: usize) -> f64 {
        average_mse(&self.rows, k)
    }

    pub fn backward_transfer(&self, k: usize) -> Option<f64> {
        backward_transfer(&self.rows, k)
    }

    pub fn forgetting(&self, k: usize) -> Option<f64> {
        forgetting(&self.rows, k)
    }

    /// `None` without an initial row, for `k = 0`, or when some `b[j-1][j]` is missing.
    pub fn forward_transfer(&self, k: usize) -> Option<f64> {
        let init = self.initial.as_deref()?;
        if init.len() <= k || (1..=k).any(|j| self.rows[j - 1].len() <= j) {
            return None;
        }
        forward_transfer(&self.rows, init, k)
    }

    /// All metrics after task `k`.
    pub fn summary(&self, k: usize) -> TaskMetrics {
        TaskMetrics {
            k,
            average_mse: self.average_mse(k),
            backward_transfer: self.backward_transfer(k),
            forgetting: self.forgetting(k),
            forward_transfer: self.forward_transfer(k),
        }
    }

    /// [`MetricsMatrix::summary`] for every learned task.
    pub fn summaries(&self) -> Vec<TaskMetrics> {
        (0..self.len()).map(|k| self.summary(k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// b = | 1.0  5.0  6.0  |   untrained: [4.0, 6.0, 7.0]
    ///     | 0.8  0.5  4.0  |
    ///     | 3.0  1.5  0.25 |
    fn matrix() -> MetricsMatrix {
        let mut m = MetricsMatrix::new();
        m.set_initial(vec![4.0, 6.0, 7.0]);
        m.push_row(vec![1.0, 5.0, 6.0]);
        m.push_row(vec![0.8, 0.5, 4.0]);
        m.push_row(vec![3.0, 1.5, 0.25]);
        m
    }

    #[test]
    fn hand_computed_three_by_three() {
        let m = matrix();
        // B_0 = 1.0; B_1 = (0.8 + 0.5) / 2 = 0.65; B_2 = (3.0 + 1.5 + 0.25) / 3 = 4.75 / 3.
        assert!(close(m.average_mse(0), 1.0));
        assert!(close(m.average_mse(1), 0.65));
        assert!(close(m.average_mse(2), 4.75 / 3.0));
        // BWT_1 = 0.8 - 1.0 = -0.2 (task 1 helped task 0);
        // BWT_2 = ((3.0 - 1.0) + (1.5 - 0.5)) / 2 = 1.5.
        assert_eq!(m.backward_transfer(0), None);
        assert!(close(m.backward_transfer(1).unwrap(), -0.2));
        assert!(close(m.backward_transfer(2).unwrap(), 1.5));
        // F_1 = max(0, 0.8 - 1.0) = 0;
        // F_2 = (max(0, 3.0 - min(1.0, 0.8)) + max(0, 1.5 - 0.5)) / 2 = (2.2 + 1.0) / 2 = 1.6.
        assert_eq!(m.forgetting(0), None);
        assert!(close(m.forgetting(1).unwrap(), 0.0));
        assert!(close(m.forgetting(2).unwrap(), 1.6));
        // FWT_1 = 5.0 - 6.0 = -1; FWT_2 = ((5.0 - 6.0) + (4.0 - 7.0)) / 2 = -2.
        assert_eq!(m.forward_transfer(0), None);
        assert!(close(m.forward_transfer(1).unwrap(), -1.0));
        assert!(close(m.forward_transfer(2).unwrap(), -2.0));
        let s = m.summary(2);
        assert!(close(s.forgetting.unwrap(), 1.6));
        assert_eq!(m.summaries().len(), 3);
        assert_eq!(m.get(1, 2), Some(4.0));
        assert_eq!(m.get(3, 0), None);
    }

    #[test]
    fn free_functions_on_lower_triangular_rows() {
        // Rows only up to the diagonal: no forward-transfer entries.
        let b = vec![vec![2.0], vec![3.0, 1.0]];
        assert!(close(average_mse(&b, 1), 2.0));
        assert!(close(backward_transfer(&b, 1).unwrap(), 1.0));
        assert!(close(forgetting(&b, 1).unwrap(), 1.0));
        let mut m = MetricsMatrix::new();
        m.set_initial(vec![9.0, 9.0]);
        m.push_row(vec![2.0]);
        m.push_row(vec![3.0, 1.0]);
        assert_eq!(m.forward_transfer(1), None);
    }

    #[test]
    #[should_panic(expected = "needs tasks")]
    fn short_row_is_rejected() {
        let mut m = MetricsMatrix::new();
        m.push_row(vec![1.0]);
        m.push_row(vec![1.0]);
    }

    #[test]
    fn serde_round_trip() {
        let m = matrix();
        let json = serde_json::to_string(&m).unwrap();
        let back: MetricsMatrix = serde_json::from_str(&json).unwrap();
        assert_eq!(back, m);
        let s = serde_json::to_string(&m.summary(0)).unwrap();
        assert!(s.contains("\"backward_transfer\":null"), "{s}");
    }

    #[test]
    fn check_names_the_row() {
        let m = matrix();
        assert_eq!(m.check(3, 3, "b"), Ok(()));
        assert_eq!(m.check(3, 5, "b"), Ok(()), "rows shorter than the stream: tasks collected later");
        assert_eq!(m.check(2, 3, "b").unwrap_err().0, "b.rows");
        assert_eq!(m.check(3, 2, "b").unwrap_err().0, "b.rows[0]");
        let mut short = MetricsMatrix::new();
        short.rows = vec![vec![1.0, 2.0], vec![f64::NAN]];
        assert_eq!(short.check(2, 2, "b").unwrap_err().0, "b.rows[1]", "row 1 needs tasks 0 and 1");
        short.rows = vec![vec![1.0, 2.0, 3.0], vec![1.0, 2.0]];
        assert_eq!(short.check(2, 3, "b").unwrap_err().0, "b.rows[1]", "rows never shorten");
        // NaN errors (a diverged policy) are values.
        short.rows = vec![vec![f64::NAN], vec![f64::NAN, f64::INFINITY]];
        assert_eq!(short.check(2, 2, "b"), Ok(()));
        short.initial = Some(vec![0.0; 3]);
        assert_eq!(short.check(2, 2, "b").unwrap_err().0, "b.initial");
    }
}
