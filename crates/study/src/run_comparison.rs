//! Two runs of `lpt reproduce` side by side: for each method both ran, each metric over the
//! seeds both ran, paired by seed (`A - B` per seed, its median and the two-sided exact
//! Wilcoxon signed-rank test). What `lpt compare` prints: whether a change of setting (the
//! excitation, the arithmetic, ...) changes a result is a statement over seeds, not over one run.

use super::summary::{Comparison, MethodSummary, Metric, Summary, compare};
use serde::Serialize;
use std::fmt::Write as _;

/// A metric of a method's summary, by the name it has in `summary.json`.
type Reader = fn(&MethodSummary) -> Option<&Metric>;

/// The metrics compared, in order.
const METRICS: [(&str, Reader); 11] = [
    ("final_B", |m| Some(&m.final_b)),
    ("mean_bwt", |m| Some(&m.mean_bwt)),
    ("final_forgetting", |m| Some(&m.final_forgetting)),
    ("completion_rate_after_20", |m| Some(&m.completion_after_20.rate)),
    ("median_max_abs_ey_after_20", |m| Some(&m.median_max_abs_ey_after_20)),
    ("max_abs_ey_after_39", |m| Some(&m.max_abs_ey_after_39)),
    ("validation_completion_after_20", |m| m.validation_completion_after_20.as_ref()),
    ("validation_median_max_abs_ey_after_20", |m| m.validation_median_max_abs_ey_after_20.as_ref()),
    ("memory_abs_action_p90", |m| m.memory_after_last_task.as_ref().map(|x| &x.abs_action_p90)),
    ("memory_coverage_p95", |m| m.memory_after_last_task.as_ref().map(|x| &x.coverage_p95)),
    ("memory_action_ks_low", |m| m.memory_after_last_task.as_ref().map(|x| &x.action_ks_low)),
];

/// One metric of one method in runs A and B.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricComparison {
    pub method: String,
    /// Means over the paired seeds where the run has a value (`null` when none has).
    pub mean_a: Option<f64>,
    pub mean_b: Option<f64>,
    /// The paired test; its `a` and `b` are the run labels.
    #[serde(flatten)]
    pub paired: Comparison,
}

impl MetricComparison {
    /// Method `method`'s metric `name`: run A's values (label, per seed) against B's.
    fn of(method: &str, a: (&str, &Metric), b: (&str, &Metric), name: &str, seeds: &[u64]) -> Self {
        MetricComparison {
            method: method.into(),
            mean_a: a.1.stats.as_ref().map(|s| s.mean),
            mean_b: b.1.stats.as_ref().map(|s| s.mean),
            paired: compare(a.0, b.0, name, seeds, a.1, b.1),
        }
    }
}

/// `lpt compare`'s document.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunComparison {
    pub a: RunLabel,
    pub b: RunLabel,
    /// Seeds both runs hold, ascending.
    pub seeds: Vec<u64>,
    pub metrics: Vec<MetricComparison>,
    /// Phased runs: A's last phase against B's last phase, per method and adaptation metric
    /// (a changed plant against its control stream, or against the phase learned alone:
    /// forward transfer). Empty unless both runs have phases.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub adaptation: Vec<MetricComparison>,
}

/// What a run is: its label (the folder given), scenario name and hash.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunLabel {
    pub label: String,
    pub scenario: String,
    pub scenario_hash: String,
}

impl RunLabel {
    fn of(label: &str, s: &Summary) -> Self {
        RunLabel { label: label.into(), scenario: s.scenario.clone(), scenario_hash: s.scenario_hash.clone() }
    }
}

/// The values of `m` (aligned with `from`'s seeds) at `seeds`.
fn at_seeds(m: &Metric, from: &[u64], seeds: &[u64]) -> Metric {
    Metric::new(
        seeds
            .iter()
            .map(|s| from.iter().position(|x| x == s).and_then(|i| m.per_seed.get(i).copied().flatten()))
            .collect(),
    )
}

/// Compare runs `a` and `b` (labels `la`, `lb`) on the seeds and methods both hold. Errors when
/// they share no seed or no method.
pub fn compare_runs(la: &str, a: &Summary, lb: &str, b: &Summary) -> Result<RunComparison, String> {
    let seeds: Vec<u64> = a.seeds.iter().copied().filter(|s| b.seeds.contains(s)).collect();
    if seeds.is_empty() {
        return Err(format!("the runs share no seed (A: {:?}, B: {:?})", a.seeds, b.seeds));
    }
    let methods: Vec<&String> = a.methods.iter().filter(|m| b.per_method.contains_key(*m)).collect();
    if methods.is_empty() {
        return Err(format!("the runs share no method (A: {:?}, B: {:?})", a.methods, b.methods));
    }
    let mut metrics = Vec::new();
    for m in methods {
        let (ma, mb) = (&a.per_method[m], &b.per_method[m]);
        for (name, read) in METRICS {
            let (Some(xa), Some(xb)) = (read(ma), read(mb)) else { continue };
            let (xa, xb) = (at_seeds(xa, &a.seeds, &seeds), at_seeds(xb, &b.seeds, &seeds));
            metrics.push(MetricComparison::of(m, (la, &xa), (lb, &xb), name, &seeds));
        }
        if let (Some(ra), Some(rb)) = (a.readiness.methods.get(m), b.readiness.methods.get(m)) {
            let (xa, xb) = (
                at_seeds(&ra.test.censored, &a.seeds, &seeds),
                at_seeds(&rb.test.censored, &b.seeds, &seeds),
            );
            metrics.push(MetricComparison::of(m, (la, &xa), (lb, &xb), "ready_at_censored", &seeds));
        }
    }
    let adaptation = last_phases(la, a, lb, b, &seeds);
    Ok(RunComparison { a: RunLabel::of(la, a), b: RunLabel::of(lb, b), seeds, metrics, adaptation })
}

/// A's last phase against B's (see [`RunComparison::adaptation`]); the metric is named
/// `PHASE_A/PHASE_B: NAME`.
fn last_phases(la: &str, a: &Summary, lb: &str, b: &Summary, seeds: &[u64]) -> Vec<MetricComparison> {
    let last = |s: &Summary| s.adaptation.as_ref().and_then(|x| x.phases.last().cloned());
    let (Some(pa), Some(pb)) = (last(a), last(b)) else { return Vec::new() };
    let mut out = Vec::new();
    for (m, fa) in &pa.methods {
        let Some(fb) = pb.methods.get(m) else { continue };
        for (name, _) in super::adaptation::FIELDS {
            let (xa, xb) = (at_seeds(&fa[name], &a.seeds, seeds), at_seeds(&fb[name], &b.seeds, seeds));
            if xa.stats.is_none() && xb.stats.is_none() {
                continue;
            }
            let metric = format!("{}/{}: {name}", pa.name, pb.name);
            out.push(MetricComparison::of(m, (la, &xa), (lb, &xb), &metric, seeds));
        }
    }
    out
}

impl RunComparison {
    /// The comparison as a Markdown table (one row per method and metric).
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let seeds: Vec<String> = self.seeds.iter().map(u64::to_string).collect();
        let _ = writeln!(
            s,
            "# A = `{}` (scenario `{}`, hash `{}`) vs B = `{}` (scenario `{}`, hash `{}`)\n",
            self.a.label,
            self.a.scenario,
            self.a.scenario_hash,
            self.b.label,
            self.b.scenario,
            self.b.scenario_hash
        );
        let _ = writeln!(
            s,
            "Paired over seeds {} ({}); difference = A - B per seed; p: two-sided exact Wilcoxon \
             signed-rank (normal approximation above 20 non-zero pairs), `-` when every difference is 0.\n",
            seeds.join(", "),
            self.seeds.len()
        );
        let _ = writeln!(s, "| method | metric | mean A | mean B | median A - B | pairs | A > B | p |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        let num = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4e}"));
        for c in self.metrics.iter().chain(&self.adaptation) {
            let p = &c.paired;
            let above = p.differences.iter().filter(|d| **d > 0.0).count();
            let pv = p.wilcoxon.as_ref().map_or("-".to_string(), |w| format!("{:.3}", w.p_value));
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {above} | {pv} |",
                c.method,
                p.metric,
                num(c.mean_a),
                num(c.mean_b),
                num(p.median_difference),
                p.differences.len()
            );
        }
        s
    }
}
