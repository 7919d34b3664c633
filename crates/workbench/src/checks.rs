//! Checks: the value of an assertion [`Metric`] in the current state and the check of an
//! [`Assertion`] (the `assert` command). The grammar of both is in [`assert`](mod@super::assert).

use super::{Assertion, Metric, Result, Workbench, WorkbenchError, assert};
use lpt_learn::strategy::Method;
use lpt_sim::episode::EpisodeMetrics;

impl Workbench {
    /// The value of a metric; `method` `None` = the selected method (and, for tracking metrics,
    /// the current episode when there is one).
    pub fn metric(&self, method: Option<&str>, metric: Metric) -> std::result::Result<f64, String> {
        let i = match method {
            Some(name) => self.method_index(Method::parse(name)?).map_err(|e| e.to_string())?,
            None => self.selected,
        };
        let mname = self.learners[i].method.name();
        let k = self.learned;
        let b = &self.results[i].b;
        let undefined = |what: &str| format!("{mname}.{} is undefined {what}", metric.name());
        Ok(match metric {
            Metric::B if k == 0 => return Err(undefined("before any task is learned")),
            Metric::B => b.average_mse(k - 1),
            Metric::Bwt | Metric::Forgetting if k < 2 => {
                return Err(undefined("before two tasks are learned"));
            }
            Metric::Bwt => b.backward_transfer(k - 1).expect("k >= 1"),
            Metric::Forgetting => b.forgetting(k - 1).expect("k >= 1"),
            Metric::Tasks => self.stream.tasks.len() as f64,
            Metric::Runs => self.stream.runs.len() as f64,
            Metric::Learned => k as f64,
            Metric::MemorySize => self.learners[i].memory.as_ref().map_or(0, |m| m.len()) as f64,
            Metric::Steps => self.episode_steps() as f64,
            Metric::Diverged => self.learners[i].stats.diverged.len() as f64,
            Metric::MaxAbsEy | Metric::MeanAbsEy | Metric::RmsEy => {
                let m = self.tracking_metrics(method)?;
                match metric {
                    Metric::MaxAbsEy => m.max_abs_ey,
                    Metric::MeanAbsEy => m.mean_abs_ey,
                    _ => m.rms_ey,
                }
            }
        })
    }

    /// The closed-loop run `completed` and the tracking metrics refer to.
    fn tracking_metrics(&self, method: Option<&str>) -> std::result::Result<EpisodeMetrics, String> {
        if method.is_none()
            && let Some(e) = &self.episode
        {
            return Ok(e.episode.metrics());
        }
        let i = match method {
            Some(name) => self.method_index(Method::parse(name)?).map_err(|e| e.to_string())?,
            None => self.selected,
        };
        self.last_test[i].clone().ok_or_else(|| {
            format!(
                "no episode and no closed-loop test of `{}` yet (start an `episode`, or `learn` / `evaluate`)",
                self.learners[i].method.name()
            )
        })
    }

    /// Check an assertion: `Ok((text, value))` when it holds.
    pub(super) fn check(&self, a: &Assertion) -> Result<(String, Option<f64>)> {
        let text = a.to_string();
        match a {
            Assertion::Completed { negate, method } => {
                let m = self
                    .tracking_metrics(method.as_deref())
                    .map_err(|e| WorkbenchError::AssertFailed(format!("{text}: {e}")))?;
                if m.completed != *negate {
                    Ok((text, None))
                } else {
                    let why = m.failure.clone().unwrap_or_else(|| "completed".into());
                    Err(WorkbenchError::AssertFailed(format!(
                        "{text}: the run {}",
                        if *negate { "completed".into() } else { format!("did not complete ({why})") }
                    )))
                }
            }
            Assertion::Compare { method, metric, op, value } => {
                let v = self
                    .metric(method.as_deref(), *metric)
                    .map_err(|e| WorkbenchError::AssertFailed(format!("{text}: {e}")))?;
                if op.holds(v, *value) {
                    Ok((text, Some(v)))
                } else {
                    let name = assert::operand_name(method.as_deref(), *metric);
                    Err(WorkbenchError::AssertFailed(format!("{text}: {name} = {v:?}")))
                }
            }
            Assertion::Relate { method, metric, op, other_method, other } => {
                let fail = |e: String| WorkbenchError::AssertFailed(format!("{text}: {e}"));
                let v = self.metric(method.as_deref(), *metric).map_err(fail)?;
                let w = self.metric(other_method.as_deref(), *other).map_err(fail)?;
                if op.holds(v, w) {
                    Ok((text, Some(v)))
                } else {
                    Err(WorkbenchError::AssertFailed(format!(
                        "{text}: {} = {v:?}, {} = {w:?}",
                        assert::operand_name(method.as_deref(), *metric),
                        assert::operand_name(other_method.as_deref(), *other)
                    )))
                }
            }
        }
    }
}
