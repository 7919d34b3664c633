//! Readiness: after how many tasks can a learned policy be trusted on a test?
//!
//! For one test's drives after each task `k = 1..T` (1-based):
//!
//! ```text
//! ready_at  = min { k : the drives after tasks k, k+1, ..., T all completed }
//! censored  = ready_at, or T + 1 when the drive after the last task failed ("never")
//! ```
//!
//! Per method and seed, on the evaluation test (`test`), on every test together (`all_tests`:
//! a task counts when the evaluation test and every further test complete), and on each
//! further test. Over seeds: the values, how many never got ready, and the censored value's
//! mean, spread and interval; methods are compared seed by seed on the censored `test`
//! readiness (paired Wilcoxon), so a seed that never got ready ranks last.
//!
//! The predictor is computable before any test drive: the same rule on the validation drives
//! (`[[evaluation.validation]]`, on the training sections; a task counts when every one of its
//! validation drives completes). Per seed `validation - test` (censored both): negative means the
//! validation drives said "ready" before the test was, the costly error. Reported: the share of
//! seeds where it was not early, the mean difference, and the Spearman rank correlation over
//! seeds (ties ranked by their mean rank).

use super::stats::{median, spearman};
use super::summary::{Comparison, Metric, PAIRS, SeedInput, compare};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The first 1-based task after which every drive of `completed` (one per task, in order)
/// completed; `None` when the last one failed or there is none.
pub fn ready_at(completed: &[bool]) -> Option<usize> {
    let failed_last = completed.iter().rposition(|c| !c);
    match failed_last {
        None if completed.is_empty() => None,
        None => Some(1),
        Some(i) if i + 1 == completed.len() => None,
        Some(i) => Some(i + 2),
    }
}

/// `ready_at`, or `tasks + 1` for never.
pub fn censored(ready: Option<usize>, tasks: usize) -> f64 {
    ready.unwrap_or(tasks + 1) as f64
}

/// One record's readiness over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Readiness {
    /// Per seed: the first task after which every later drive completed (`null`: never).
    pub ready_at_per_seed: Vec<Option<usize>>,
    /// Seeds that never got ready.
    pub never: usize,
    /// `ready_at`, never counted as T + 1.
    pub censored: Metric,
    /// Median of `censored` over seeds.
    pub median_censored: Option<f64>,
}

impl Readiness {
    fn of(ready: Vec<Option<usize>>, tasks: &[usize]) -> Self {
        let censored: Vec<f64> = ready.iter().zip(tasks).map(|(r, t)| censored(*r, *t)).collect();
        Readiness {
            never: ready.iter().filter(|r| r.is_none()).count(),
            median_censored: median(&censored),
            censored: Metric::new(censored.into_iter().map(Some).collect()),
            ready_at_per_seed: ready,
        }
    }
}

/// How well the validation drives' readiness predicts the test's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prediction {
    /// Per seed: validation's censored readiness minus the test's (negative: said ready early).
    pub differences: Vec<f64>,
    /// Seeds where validation was not early (difference >= 0), of all.
    pub not_early: usize,
    pub seeds: usize,
    /// Mean of `differences`.
    pub mean_difference: Option<f64>,
    /// Spearman rank correlation of the two over seeds (`null` when either is constant).
    pub spearman: Option<f64>,
}

/// One method's readiness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodReadiness {
    pub test: Readiness,
    /// The evaluation test and every further test together (absent without further tests).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub all_tests: Option<Readiness>,
    /// Per further test.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub further: BTreeMap<String, Readiness>,
    /// On the validation drives, and how it predicts `test` (absent without validation drives).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation: Option<Readiness>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction: Option<Prediction>,
}

/// `summary.json`'s `readiness`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReadinessSummary {
    pub rule: String,
    pub methods: BTreeMap<String, MethodReadiness>,
    /// Method pairs on the censored `test` readiness.
    pub comparisons: Vec<Comparison>,
}

/// The rule text written into the summary.
pub const RULE: &str = "ready_at = the first 1-based task k after which every drive (after tasks k..T) completed; \
                        censored = T + 1 when the drive after the last task failed; validation: the same on the \
                        validation drives (a task counts when all of them complete), compared per seed with the \
                        test's (validation - test < 0: ready too early)";

/// The readiness of `seeds` (sorted by seed) for `methods`; the records are those the summary
/// has already checked complete.
pub fn summarise(seeds: &[&SeedInput], methods: &[String]) -> ReadinessSummary {
    let tasks: Vec<usize> = seeds.iter().map(|s| s.results.tasks).collect();
    let further_names: Vec<String> = seeds.first().map(|s| s.results.tests_list.clone()).unwrap_or_default();
    let mut out = BTreeMap::new();
    for m in methods {
        let records: Vec<_> = seeds.iter().map(|s| &s.results.methods[m]).collect();
        let test_rows: Vec<Vec<bool>> =
            records.iter().map(|r| r.closed_loop.iter().map(|c| c.completed).collect()).collect();
        let test = Readiness::of(test_rows.iter().map(|c| ready_at(c)).collect(), &tasks);
        let further: BTreeMap<String, Readiness> = further_names
            .iter()
            .map(|name| {
                let ready = records
                    .iter()
                    .map(|r| {
                        let rows =
                            r.tests.get(name).map(|v| v.iter().map(|c| c.completed).collect::<Vec<_>>());
                        rows.and_then(|c| ready_at(&c))
                    })
                    .collect();
                (name.clone(), Readiness::of(ready, &tasks))
            })
            .collect();
        let all_tests = (!further_names.is_empty()).then(|| {
            let ready = records
                .iter()
                .zip(&test_rows)
                .map(|(r, test)| {
                    let every: Vec<bool> = (0..test.len())
                        .map(|k| {
                            test[k]
                                && further_names.iter().all(|n| {
                                    r.tests.get(n).and_then(|v| v.get(k)).is_some_and(|c| c.completed)
                                })
                        })
                        .collect();
                    ready_at(&every)
                })
                .collect();
            Readiness::of(ready, &tasks)
        });
        let has_validation = records.iter().any(|r| r.validation.iter().any(|v| !v.is_empty()));
        let validation = has_validation.then(|| {
            let ready = records
                .iter()
                .map(|r| {
                    let rows: Vec<bool> =
                        r.validation.iter().map(|v| v.iter().all(|d| d.completed)).collect();
                    ready_at(&rows)
                })
                .collect();
            Readiness::of(ready, &tasks)
        });
        let prediction = validation.as_ref().map(|v| {
            let pairs: Vec<(f64, f64)> = v
                .censored
                .per_seed
                .iter()
                .zip(&test.censored.per_seed)
                .filter_map(|(a, b)| Some(((*a)?, (*b)?)))
                .collect();
            let differences: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
            let (va, vb): (Vec<f64>, Vec<f64>) = pairs.iter().copied().unzip();
            Prediction {
                not_early: differences.iter().filter(|d| **d >= 0.0).count(),
                seeds: differences.len(),
                mean_difference: super::stats::mean(&differences),
                spearman: spearman(&va, &vb),
                differences,
            }
        });
        out.insert(m.clone(), MethodReadiness { test, all_tests, further, validation, prediction });
    }
    let seed_ids: Vec<u64> = seeds.iter().map(|s| s.results.seed).collect();
    let comparisons = PAIRS
        .iter()
        .filter(|(a, b)| out.contains_key(*a) && out.contains_key(*b))
        .map(|(a, b)| {
            compare(a, b, "ready_at_censored", &seed_ids, &out[*a].test.censored, &out[*b].test.censored)
        })
        .collect();
    ReadinessSummary { rule: RULE.into(), methods: out, comparisons }
}

fn cell(r: &Readiness) -> String {
    let per_seed: Vec<String> =
        r.ready_at_per_seed.iter().map(|v| v.map_or("never".to_string(), |k| k.to_string())).collect();
    format!(
        "{} | {} | {}",
        r.median_censored.map_or("-".into(), |m| format!("{m:.1}")),
        r.never,
        per_seed.join(" ")
    )
}

impl ReadinessSummary {
    /// The Markdown section of `summary.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "## Readiness\n");
        let _ = writeln!(
            s,
            "The first task after which every later drive completed (per seed; never: the drive after the last \
             task failed, counted as T + 1 in the median and the paired tests).\n"
        );
        let _ = writeln!(s, "| method | test | median | never | per seed |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for (m, r) in &self.methods {
            let _ = writeln!(s, "| {m} | evaluation | {} |", cell(&r.test));
            if let Some(all) = &r.all_tests {
                let _ = writeln!(s, "| {m} | every test | {} |", cell(all));
            }
            for (name, f) in &r.further {
                let _ = writeln!(s, "| {m} | {name} | {} |", cell(f));
            }
            if let Some(v) = &r.validation {
                let _ = writeln!(s, "| {m} | validation drives | {} |", cell(v));
            }
        }
        let predictions: Vec<_> =
            self.methods.iter().filter_map(|(m, r)| Some((m, r.prediction.as_ref()?))).collect();
        if !predictions.is_empty() {
            let _ = writeln!(
                s,
                "\nDoes the validation drives' readiness (no test drive needed) predict the test's? Per seed \
                 validation - test; early: validation said ready before the test was.\n"
            );
            let _ = writeln!(s, "| method | not early | mean difference [tasks] | Spearman |");
            let _ = writeln!(s, "|---|---|---|---|");
            for (m, p) in predictions {
                let _ = writeln!(
                    s,
                    "| {m} | {}/{} | {} | {} |",
                    p.not_early,
                    p.seeds,
                    p.mean_difference.map_or("-".into(), |v| format!("{v:+.1}")),
                    p.spearman.map_or("-".into(), |v| format!("{v:.2}"))
                );
            }
        }
        if !self.comparisons.is_empty() {
            let _ = writeln!(s, "\n| a | b | metric | median a - b | p |");
            let _ = writeln!(s, "|---|---|---|---|---|");
            for c in &self.comparisons {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} |",
                    c.a,
                    c.b,
                    c.metric,
                    c.median_difference.map_or("-".into(), |v| format!("{v:+.1}")),
                    c.wilcoxon.as_ref().map_or("-".into(), |w| format!("{:.3}", w.p_value))
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::summary::ValidationEntry;
    use crate::summary::tests::seed;

    /// Four seeds of 24 tasks: naive fails after task 4 (ready at 5), agem never fails but on
    /// seed 4 fails after the last task (never: 25 censored). Agem's validation drives fail up
    /// to task v per seed, v = 2, 6, 1, 24 (ready at 3, 7, 2, never).
    #[test]
    fn readiness_over_seeds_and_its_prediction() {
        let mut seeds: Vec<SeedInput> = (1..=4).map(|k| seed(k, 24, 1.0)).collect();
        seeds[3].results.methods.get_mut("agem").unwrap().closed_loop[23].completed = false;
        for (s, v) in seeds.iter_mut().zip([2, 6, 1, 24]) {
            let agem = s.results.methods.get_mut("agem").unwrap();
            agem.validation = (0..24)
                .map(|k| {
                    vec![
                        ValidationEntry { completed: true, max_abs_ey: Some(0.1) },
                        ValidationEntry { completed: k + 1 > v, max_abs_ey: Some(0.1) },
                    ]
                })
                .collect();
        }
        let refs: Vec<&SeedInput> = seeds.iter().collect();
        let r = summarise(&refs, &["naive".into(), "agem".into()]);
        let naive = &r.methods["naive"];
        assert_eq!(naive.test.ready_at_per_seed, vec![Some(5); 4]);
        assert!(naive.validation.is_none() && naive.prediction.is_none() && naive.all_tests.is_none());
        let agem = &r.methods["agem"];
        assert_eq!(agem.test.ready_at_per_seed, vec![Some(1), Some(1), Some(1), None]);
        assert_eq!((agem.test.never, agem.test.median_censored), (1, Some(1.0)));
        assert_eq!(agem.test.censored.per_seed, vec![Some(1.0), Some(1.0), Some(1.0), Some(25.0)]);
        let v = agem.validation.as_ref().unwrap();
        assert_eq!(v.ready_at_per_seed, vec![Some(3), Some(7), Some(2), None]);
        let p = agem.prediction.as_ref().unwrap();
        assert_eq!(p.differences, vec![2.0, 6.0, 1.0, 0.0]);
        assert_eq!((p.not_early, p.seeds), (4, 4));
        assert_eq!(p.mean_difference, Some(2.25));
        // Ranks of validation (3, 7, 2, 25) = (2, 3, 1, 4) against the test's (1, 1, 1, 25) =
        // (2, 2, 2, 4); deviations from 2.5: (-0.5, 0.5, -1.5, 1.5) and (-0.5, -0.5, -0.5, 1.5):
        // 3 / sqrt(5 * 3).
        assert!((p.spearman.unwrap() - 3.0 / 15f64.sqrt()).abs() < 1e-12, "{p:?}");
        let c = &r.comparisons[0];
        assert_eq!((c.a.as_str(), c.b.as_str(), c.metric.as_str()), ("naive", "agem", "ready_at_censored"));
        assert_eq!(c.differences, vec![4.0, 4.0, 4.0, -20.0]);
        let md = r.to_markdown();
        assert!(md.contains("| agem | evaluation | 1.0 | 1 | 1 1 1 never |"), "{md}");
        assert!(
            md.contains("| agem | 4/4 | +2.2 | 0.77 |") || md.contains("| agem | 4/4 | +2.3 | 0.77 |"),
            "{md}"
        );
    }

    #[test]
    fn ready_at_is_the_first_task_of_the_completed_tail() {
        assert_eq!(ready_at(&[]), None);
        assert_eq!(ready_at(&[true, true, true]), Some(1));
        assert_eq!(ready_at(&[false, true, true]), Some(2));
        assert_eq!(ready_at(&[true, false, true, false, true, true]), Some(5));
        assert_eq!(ready_at(&[true, true, false]), None);
        assert_eq!(censored(None, 3), 4.0);
        assert_eq!(censored(Some(2), 3), 2.0);
    }
}
