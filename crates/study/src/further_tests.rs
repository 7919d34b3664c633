//! The further tests (`[[evaluation.tests]]`, other roads and cars) over seeds: for each test, each
//! method's drive after the last task (completed or how it failed, max |e_y|, coverage), its
//! completion rate over the late tests (the [`super::summary::late_from`] rule), and the
//! baselines on the same drive. This is the generalisation table: a policy learned on the
//! scenario's training sections, driven on other sections, roads and cars.

use super::summary::{ClosedLoopEntry, Metric, SeedInput, late_from};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One further test over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TestSummary {
    pub name: String,
    pub methods: BTreeMap<String, DriveSummary>,
    pub baselines: BTreeMap<String, DriveSummary>,
}

/// One controller on one further test over seeds (for a method: its drive after the last task).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveSummary {
    pub completed_per_seed: Vec<bool>,
    /// Max |e_y| of the drives that completed, m (`None` for a seed whose drive failed).
    pub max_abs_ey_completed: Metric,
    /// How each seed's drive ended when it failed.
    pub failure_per_seed: Vec<Option<String>>,
    /// Coverage p95 of the drive (methods only: distance to the nearest training state).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coverage: Option<Metric>,
    /// Completion rate over the late tests (methods only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub late_completion_rate: Option<Metric>,
}

/// One seed's drive of a test.
#[derive(Debug, Clone, PartialEq)]
struct Drive {
    completed: bool,
    max_abs_ey: Option<f64>,
    failure: Option<String>,
    coverage: Option<f64>,
}

impl Drive {
    fn of(c: &ClosedLoopEntry) -> Self {
        Drive {
            completed: c.completed,
            max_abs_ey: c.max_abs_ey,
            failure: c.failure.clone(),
            coverage: c.coverage,
        }
    }
}

impl DriveSummary {
    fn of(drives: &[Drive], late: Option<Metric>) -> Self {
        let has_coverage = drives.iter().any(|d| d.coverage.is_some());
        DriveSummary {
            completed_per_seed: drives.iter().map(|d| d.completed).collect(),
            max_abs_ey_completed: Metric::new(
                drives.iter().map(|d| if d.completed { d.max_abs_ey } else { None }).collect(),
            ),
            failure_per_seed: drives.iter().map(|d| d.failure.clone()).collect(),
            coverage: has_coverage.then(|| Metric::new(drives.iter().map(|d| d.coverage).collect())),
            late_completion_rate: late,
        }
    }

    /// Seeds whose drive completed.
    pub fn completed(&self) -> usize {
        self.completed_per_seed.iter().filter(|c| **c).count()
    }
}

/// The further tests of `seeds` (sorted as given) for `methods`; empty when the scenario has
/// none. Errors when a seed lacks a test's record.
pub fn summarise(seeds: &[&SeedInput], methods: &[String]) -> Result<Vec<TestSummary>, String> {
    let Some(first) = seeds.first() else { return Ok(Vec::new()) };
    let names = &first.results.tests_list;
    names
        .iter()
        .map(|name| {
            let mut by_method = BTreeMap::new();
            for m in methods {
                let mut drives = Vec::new();
                let mut late = Vec::new();
                for s in seeds {
                    let r = &s.results;
                    let records = r
                        .methods
                        .get(m)
                        .and_then(|x| x.tests.get(name))
                        .filter(|t| t.len() == r.tasks)
                        .ok_or_else(|| {
                            format!("seed {}: method `{m}` lacks test `{name}` after each task", r.seed)
                        })?;
                    let last = records.last().ok_or_else(|| format!("seed {}: no task", r.seed))?;
                    drives.push(Drive::of(last));
                    let tail: Vec<&ClosedLoopEntry> = records.iter().skip(late_from(r.tasks)).collect();
                    let done = tail.iter().filter(|c| c.completed).count();
                    late.push((!tail.is_empty()).then(|| done as f64 / tail.len() as f64));
                }
                by_method.insert(m.clone(), DriveSummary::of(&drives, Some(Metric::new(late))));
            }
            let mut baselines = BTreeMap::new();
            for b in super::summary::baseline_names(seeds) {
                let b = b.as_str();
                let drives = seeds
                    .iter()
                    .map(|s| {
                        let rec =
                            s.results.baseline_tests.get(b).and_then(|t| t.get(name)).ok_or_else(|| {
                                format!("seed {}: baseline `{b}` lacks test `{name}`", s.results.seed)
                            })?;
                        Ok(Drive {
                            completed: rec.completed,
                            max_abs_ey: rec.max_abs_ey,
                            failure: rec.failure.clone(),
                            coverage: None,
                        })
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                baselines.insert(b.to_string(), DriveSummary::of(&drives, None));
            }
            Ok(TestSummary { name: name.clone(), methods: by_method, baselines })
        })
        .collect()
}

/// The markdown section of `summary.md`: one row per test and controller.
pub fn to_markdown(tests: &[TestSummary], seeds: usize) -> String {
    let mut s = String::new();
    if tests.is_empty() {
        return s;
    }
    let _ = writeln!(s, "\n## Further tests (`[[evaluation.tests]]`), after the last task\n");
    let _ = writeln!(
        s,
        "Completed drives of {seeds} seeds; max abs(e_y) over the completed ones (median [min, max]); the \
         methods' coverage p95 (median) and late completion rate (mean over seeds); how the failed ones \
         ended.\n"
    );
    let _ = writeln!(
        s,
        "| test | controller | completed | max abs(e_y) [m] | coverage p95 | late completion | failures |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for t in tests {
        for (name, d) in t.methods.iter().chain(&t.baselines) {
            let _ = writeln!(
                s,
                "| {} | {name} | {}/{seeds} | {} | {} | {} | {} |",
                t.name,
                d.completed(),
                median_range(&d.max_abs_ey_completed),
                d.coverage
                    .as_ref()
                    .map_or("-".into(), |c| median_of(c).map_or("-".into(), |m| format!("{m:.2}"))),
                d.late_completion_rate
                    .as_ref()
                    .and_then(|r| r.stats.as_ref())
                    .map_or("-".into(), |i| format!("{:.2}", i.mean)),
                failures(&d.failure_per_seed),
            );
        }
    }
    s
}

/// The median of a metric's defined values.
fn median_of(m: &Metric) -> Option<f64> {
    let v: Vec<f64> = m.per_seed.iter().flatten().copied().collect();
    super::stats::median(&v)
}

/// `median [min, max]`, or `-`.
fn median_range(m: &Metric) -> String {
    match (median_of(m), &m.stats) {
        (Some(med), Some(i)) => format!("{med:.3} [{:.3}, {:.3}]", i.min, i.max),
        _ => "-".into(),
    }
}

/// The failure kinds and how often: `off-road x3, sideslip x1`.
fn failures(per_seed: &[Option<String>]) -> String {
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    for f in per_seed.iter().flatten() {
        let kind = f.split_whitespace().next().unwrap_or(f).to_string();
        *count.entry(kind).or_default() += 1;
    }
    if count.is_empty() {
        return "-".into();
    }
    count.iter().map(|(k, n)| format!("{k} x{n}")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_are_counted_by_kind() {
        let f = [
            Some("off-road e_y 2.10 m".to_string()),
            None,
            Some("off-road e_y -3.00 m".into()),
            Some("sideslip 0.31".into()),
        ];
        assert_eq!(failures(&f), "off-road x2, sideslip x1");
        assert_eq!(failures(&[None, None]), "-");
    }

    #[test]
    fn drive_summary_keeps_failed_seeds_out_of_the_error() {
        let drive = |completed, e, failure: Option<&str>, coverage| Drive {
            completed,
            max_abs_ey: Some(e),
            failure: failure.map(String::from),
            coverage: Some(coverage),
        };
        let d = DriveSummary::of(
            &[
                drive(true, 0.2, None, 1.0),
                drive(false, 2.5, Some("off-road"), 3.0),
                drive(true, 0.4, None, 2.0),
            ],
            None,
        );
        assert_eq!(d.completed(), 2);
        assert_eq!(d.max_abs_ey_completed.per_seed, vec![Some(0.2), None, Some(0.4)]);
        assert_eq!(median_range(&d.max_abs_ey_completed), "0.300 [0.200, 0.400]");
        assert_eq!(median_of(d.coverage.as_ref().unwrap()), Some(2.0));
    }
}
