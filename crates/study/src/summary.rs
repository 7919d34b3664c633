//! The summary over seeds (`lpt reproduce`): reads the `results.json` of one experiment per
//! seed, checks that it is complete, and aggregates per method over seeds (mean, standard
//! deviation, 95 % interval, per-seed values) with paired Wilcoxon comparisons between methods.
//!
//! "After task 20" (the paper's converged regime): the closed-loop tests with 1-based task
//! index `k > 20`. A seed with fewer than 21 tasks uses the second half of its tasks instead,
//! `k > floor(T/2)` (see [`late_from`]). "After task 39": the test after 1-based task 39.

use super::stats::{Interval, Wilcoxon, interval95, median, wilcoxon_signed_rank};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

/// The late regime starts after this many tasks (1-based index `> LATE_AFTER`).
pub const LATE_AFTER: usize = 20;
/// The task (1-based) whose closed-loop max |e_y| is reported on its own (and drawn in Fig. 5).
pub const LATE_TASK: usize = 39;
/// The method pairs compared across seeds, when both are present.
pub const PAIRS: [(&str, &str); 2] = [("naive", "agem"), ("agem", "agem-me")];

/// One closed-loop test as `results.json` holds it (other keys are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ClosedLoopEntry {
    pub task: usize,
    pub completed: bool,
    #[serde(default)]
    pub failure: Option<String>,
    pub max_abs_ey: Option<f64>,
    pub mean_abs_ey: Option<f64>,
    /// Share of the test section driven (added by the coverage work; optional).
    #[serde(default)]
    pub coverage: Option<f64>,
}

/// One validation drive as `results.json` holds it (other keys are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ValidationEntry {
    pub completed: bool,
    pub max_abs_ey: Option<f64>,
}

/// The part of `results.json`'s `methods.NAME` that the summary reads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MethodRecord {
    /// `b[k][j]`.
    pub b: Vec<Vec<Option<f64>>>,
    /// `B_k` per task k.
    #[serde(rename = "B")]
    pub b_avg: Vec<Option<f64>>,
    pub bwt: Vec<Option<f64>>,
    pub forgetting: Vec<Option<f64>>,
    pub closed_loop: Vec<ClosedLoopEntry>,
    /// Per task, the scenario's validation drives (absent without any).
    #[serde(default)]
    pub validation: Vec<Vec<ValidationEntry>>,
    /// Per task, what the episodic memory holds against its data (absent without a memory).
    #[serde(default)]
    pub memory: Vec<MemoryRecord>,
    /// Per further test (by name), its record after each task (absent without any).
    #[serde(default)]
    pub tests: BTreeMap<String, Vec<ClosedLoopEntry>>,
}

/// The part of `results.json`'s `methods.NAME.memory[k]` that the summary reads
/// ([`lpt_learn::memory::diagnostics::MemoryDiagnostics`]; other keys are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MemoryRecord {
    pub filled_at: Option<usize>,
    pub abs_action: QuantileRecord,
    pub data_abs_action: QuantileRecord,
    pub coverage_p95: Option<f64>,
    pub label_shrink: Option<f64>,
    pub action_ks_low: Option<f64>,
}

/// Quantiles as `results.json` holds them (`null` where a memory was empty).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct QuantileRecord {
    pub p90: Option<f64>,
    pub max: Option<f64>,
}

/// A baseline's metrics on the evaluation episode.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct BaselineRecord {
    pub completed: bool,
    #[serde(default)]
    pub failure: Option<String>,
    pub max_abs_ey: Option<f64>,
    pub mean_abs_ey: Option<f64>,
}

/// The part of one seed's `results.json` that the summary reads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SeedResults {
    pub scenario: String,
    pub seed: u64,
    pub scenario_hash: String,
    /// Number of kept tasks T.
    pub tasks: usize,
    pub methods_list: Vec<String>,
    pub methods: BTreeMap<String, MethodRecord>,
    pub baselines: BTreeMap<String, BaselineRecord>,
    /// The further tests' names, in the scenario's order (absent without any).
    #[serde(default)]
    pub tests_list: Vec<String>,
    /// Per baseline, its drive on each further test.
    #[serde(default)]
    pub baseline_tests: BTreeMap<String, BTreeMap<String, BaselineRecord>>,
    /// The policy files driven as baselines (`--baseline onnx:FILE`), by key.
    #[serde(default)]
    pub baseline_files: BTreeMap<String, crate::baselines::FileIdentity>,
    /// Per task, its phase's name (absent without phases).
    #[serde(default)]
    pub task_phases: Vec<Option<String>>,
    /// Per phase name, its judging test (`null`: the evaluation; absent without phases).
    #[serde(default)]
    pub phase_tests: BTreeMap<String, Option<String>>,
    /// Per task, its training samples and seconds driven (absent without phases).
    #[serde(default)]
    pub task_samples: Vec<usize>,
    #[serde(default)]
    pub task_seconds: Vec<f64>,
}

impl SeedResults {
    /// Parse a `results.json` text; the error says what is wrong (serde path and message).
    pub fn parse(text: &str) -> Result<Self, String> {
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            if path == "." { e.into_inner().to_string() } else { format!("{path}: {}", e.into_inner()) }
        })
    }

    /// Ok if every method of `methods` is present with all `tasks` entries in `b`, `B`, `bwt`,
    /// `forgetting` and `closed_loop`, and both baselines (`pp`, `mpc`) are present.
    pub fn check_complete(&self, methods: &[String]) -> Result<(), String> {
        let t = self.tasks;
        if t == 0 {
            return Err("no task".into());
        }
        for name in methods {
            let m = self.methods.get(name).ok_or_else(|| format!("method `{name}` missing"))?;
            let lens = [
                ("b", m.b.len()),
                ("B", m.b_avg.len()),
                ("bwt", m.bwt.len()),
                ("forgetting", m.forgetting.len()),
                ("closed_loop", m.closed_loop.len()),
            ];
            if let Some((key, len)) = lens.iter().find(|(_, len)| *len != t) {
                return Err(format!("method `{name}`: `{key}` has {len} of {t} tasks"));
            }
        }
        for b in lpt_scenario::world::BASELINES {
            if !self.baselines.contains_key(b) {
                return Err(format!("baseline `{b}` missing"));
            }
        }
        Ok(())
    }
}

/// The baselines every seed has, `pp` and `mpc` first, then any policy-file baselines
/// (`--baseline`) in name order.
pub fn baseline_names<S: std::borrow::Borrow<SeedInput>>(seeds: &[S]) -> Vec<String> {
    let Some(first) = seeds.first() else { return Vec::new() };
    let builtin = lpt_scenario::world::BASELINES;
    let in_all = |b: &str| seeds.iter().all(|s| s.borrow().results.baselines.contains_key(b));
    let extra = first.borrow().results.baselines.keys().map(String::as_str).filter(|b| !builtin.contains(b));
    builtin.into_iter().chain(extra).filter(|b| in_all(b)).map(String::from).collect()
}

/// `samples_per_second` per method from a `timing.json` text (`methods.NAME.samples_per_second`).
pub fn parse_timing(text: &str) -> Result<BTreeMap<String, f64>, String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let methods = v["methods"].as_object().ok_or("no `methods` object")?;
    Ok(methods.iter().filter_map(|(n, m)| Some((n.clone(), m["samples_per_second"].as_f64()?))).collect())
}

/// One seed's input to the summary: its results and, when timing.json was readable, the
/// training samples/s per method.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedInput {
    pub results: SeedResults,
    pub samples_per_second: Option<BTreeMap<String, f64>>,
}

/// 0-based index of the first "late" closed-loop test of a stream of `tasks` tasks:
/// `LATE_AFTER` (1-based task > 20) when `tasks > LATE_AFTER`, else `floor(tasks / 2)` (the
/// second half, 1-based task > floor(T/2)).
pub fn late_from(tasks: usize) -> usize {
    if tasks > LATE_AFTER { LATE_AFTER } else { tasks / 2 }
}

/// One method's figures on one seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedMetrics {
    /// `B_{T-1}`.
    pub final_b: Option<f64>,
    /// `mean_k BWT_k` over the k where it is defined (k >= 1, 0-based).
    pub mean_bwt: Option<f64>,
    /// `F_{T-1}`.
    pub final_forgetting: Option<f64>,
    /// Late tests and how many completed.
    pub late_tests: usize,
    pub late_completed: usize,
    /// `late_completed / late_tests`.
    pub late_completion_rate: Option<f64>,
    /// Median over the completed late tests of max |e_y| (m).
    pub late_median_max_abs_ey: Option<f64>,
    /// Median over the completed late tests of mean |e_y| (m).
    pub late_median_mean_abs_ey: Option<f64>,
    /// Max |e_y| of the test after task 39 (1-based), when it exists and completed.
    pub max_abs_ey_task39: Option<f64>,
    /// Why `max_abs_ey_task39` is missing.
    pub task39_note: Option<String>,
    /// Median over all late tests that carry a `coverage` number.
    pub late_median_coverage: Option<f64>,
    /// Share of the validation drives after the late tasks that completed (`None` without
    /// validation drives).
    pub late_validation_rate: Option<f64>,
    /// Median max |e_y| of those that completed (m).
    pub late_validation_median_max_abs_ey: Option<f64>,
    /// The memory after the last task (`None` without a memory).
    pub memory: Option<MemoryRecord>,
}

/// [`SeedMetrics`] of one method record over `tasks` tasks (see the module doc for the rules).
pub fn seed_metrics(m: &MethodRecord, tasks: usize) -> SeedMetrics {
    let last = tasks.checked_sub(1);
    let bwt: Vec<f64> = m.bwt.iter().flatten().copied().collect();
    let late = &m.closed_loop[late_from(tasks).min(m.closed_loop.len())..];
    let done: Vec<&ClosedLoopEntry> = late.iter().filter(|c| c.completed).collect();
    let done_values =
        |f: fn(&ClosedLoopEntry) -> Option<f64>| -> Vec<f64> { done.iter().filter_map(|c| f(c)).collect() };
    let coverage: Vec<f64> = late.iter().filter_map(|c| c.coverage).collect();
    let drives: Vec<&ValidationEntry> =
        m.validation.iter().skip(late_from(tasks)).flat_map(|task| task.iter()).collect();
    let drives_done: Vec<f64> = drives.iter().filter(|d| d.completed).filter_map(|d| d.max_abs_ey).collect();
    let drives_completed = drives.iter().filter(|d| d.completed).count();
    let (max_abs_ey_task39, task39_note) = match m.closed_loop.get(LATE_TASK - 1) {
        None => (None, Some(format!("only {tasks} tasks"))),
        Some(c) if !c.completed => {
            (None, Some(format!("failed: {}", c.failure.as_deref().unwrap_or("test not completed"))))
        }
        Some(c) => (c.max_abs_ey, None),
    };
    SeedMetrics {
        final_b: last.and_then(|k| m.b_avg.get(k).copied().flatten()),
        mean_bwt: super::stats::mean(&bwt),
        final_forgetting: last.and_then(|k| m.forgetting.get(k).copied().flatten()),
        late_tests: late.len(),
        late_completed: done.len(),
        late_completion_rate: (!late.is_empty()).then(|| done.len() as f64 / late.len() as f64),
        late_median_max_abs_ey: median(&done_values(|c| c.max_abs_ey)),
        late_median_mean_abs_ey: median(&done_values(|c| c.mean_abs_ey)),
        max_abs_ey_task39,
        task39_note,
        late_median_coverage: median(&coverage),
        late_validation_rate: (!drives.is_empty()).then(|| drives_completed as f64 / drives.len() as f64),
        late_validation_median_max_abs_ey: median(&drives_done),
        memory: last.and_then(|k| m.memory.get(k)).cloned(),
    }
}

/// A quantity over seeds: the per-seed values (in seed order, `null` where undefined) and the
/// [`Interval`] statistics of the defined ones (absent when none is).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metric {
    pub per_seed: Vec<Option<f64>>,
    #[serde(flatten)]
    pub stats: Option<Interval>,
}

impl Metric {
    pub fn new(per_seed: Vec<Option<f64>>) -> Self {
        let defined: Vec<f64> = per_seed.iter().flatten().copied().collect();
        Metric { stats: interval95(&defined), per_seed }
    }
}

/// Closed-loop completion after task 20, per seed and in total.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Completion {
    pub completed_per_seed: Vec<usize>,
    pub tests_per_seed: Vec<usize>,
    pub completed: usize,
    pub tests: usize,
    /// Per-seed completion rate `completed / tests` over seeds.
    pub rate: Metric,
}

/// One method's summary over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodSummary {
    #[serde(rename = "final_B")]
    pub final_b: Metric,
    pub mean_bwt: Metric,
    pub final_forgetting: Metric,
    pub completion_after_20: Completion,
    pub median_max_abs_ey_after_20: Metric,
    pub median_mean_abs_ey_after_20: Metric,
    pub max_abs_ey_after_39: Metric,
    /// Per seed: why the value after task 39 is missing (`null` when present).
    pub max_abs_ey_after_39_notes: Vec<Option<String>>,
    /// Only with validation drives: the share completed after task 20, over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_completion_after_20: Option<Metric>,
    /// Only with validation drives: their median max |e_y| after task 20 (m), over seeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_median_max_abs_ey_after_20: Option<Metric>,
    /// Only when the closed-loop entries carry `coverage`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_coverage_after_20: Option<Metric>,
    /// Only for a method with an episodic memory: what it holds after the last task.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub memory_after_last_task: Option<MemorySummary>,
}

/// What a method's memory holds after the last task, over seeds
/// ([`lpt_learn::memory::diagnostics`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemorySummary {
    /// 1-based task after which the memory was first full (`null`: never full).
    pub filled_at_task: Metric,
    /// 90th percentile and maximum of |a| in memory, and the 90th percentile in the data (rad).
    pub abs_action_p90: Metric,
    pub abs_action_max: Metric,
    pub data_abs_action_p90: Metric,
    /// The data's distance to its nearest entry, 95th percentile (feature scales).
    pub coverage_p95: Metric,
    /// Stored label minus its neighbourhood's mean label, in |a| (rad; < 0: shrunk).
    pub label_shrink: Metric,
    /// One-sided Kolmogorov-Smirnov statistic of |a| (memory holding less steering).
    pub action_ks_low: Metric,
}

/// A baseline over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineSummary {
    pub max_abs_ey: Metric,
    pub mean_abs_ey: Metric,
    pub completed_per_seed: Vec<bool>,
}

/// A paired comparison of two methods over the seeds where both values are defined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub metric: String,
    /// Seeds with both values.
    pub seeds: Vec<u64>,
    /// `a - b` per such seed.
    pub differences: Vec<f64>,
    pub median_difference: Option<f64>,
    /// `null` when every difference is zero.
    pub wilcoxon: Option<Wilcoxon>,
}

/// Training throughput over seeds (wall clock: kept apart from the reproducible figures).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingSummary {
    /// Current-task training samples per second of training time, per method.
    pub samples_per_second: BTreeMap<String, Metric>,
}

/// How "after task 20" was applied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LateRule {
    pub rule: String,
    /// Per seed: the first 1-based task whose test counts as "after task 20".
    pub first_task_per_seed: Vec<usize>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub scenario_hash: String,
    pub seeds: Vec<u64>,
    pub methods: Vec<String>,
    pub tasks_per_seed: Vec<usize>,
    pub after_task_20: LateRule,
    pub per_method: BTreeMap<String, MethodSummary>,
    pub baselines: BTreeMap<String, BaselineSummary>,
    pub comparisons: Vec<Comparison>,
    pub timing: TimingSummary,
    /// The further tests (`[[evaluation.tests]]`), when the scenario has any.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tests: Vec<super::further_tests::TestSummary>,
    /// Per phase of a phased stream, its adaptation ([`super::adaptation`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptation: Option<super::adaptation::AdaptationSummary>,
    /// Per method, after which task every later closed-loop test completed ([`super::readiness`]).
    pub readiness: super::readiness::ReadinessSummary,
}

/// The rule text written into the summary.
pub const LATE_RULE: &str = "tests after 1-based task k > 20; a seed with fewer than 21 tasks uses the \
                             second half of its tasks, k > floor(T/2)";

/// Aggregate `seeds` (sorted by seed here) for `methods`, with the default recovery window.
/// Errors when the inputs disagree (scenario hash), repeat a seed, or lack a method's complete
/// record.
pub fn summarise(seeds: &[SeedInput], methods: &[String]) -> Result<Summary, String> {
    summarise_with(seeds, methods, super::adaptation::DEFAULT_RECOVERY_WINDOW)
}

/// [`summarise`] with recovery window `recovery_window` ([`super::adaptation`]).
pub fn summarise_with(
    seeds: &[SeedInput],
    methods: &[String],
    recovery_window: usize,
) -> Result<Summary, String> {
    let mut seeds: Vec<&SeedInput> = seeds.iter().collect();
    seeds.sort_by_key(|s| s.results.seed);
    let first = &seeds.first().ok_or("no seed to summarise")?.results;
    for w in seeds.windows(2) {
        if w[0].results.seed == w[1].results.seed {
            return Err(format!("seed {} appears twice", w[0].results.seed));
        }
    }
    for s in &seeds {
        let r = &s.results;
        if r.scenario_hash != first.scenario_hash {
            return Err(format!(
                "seed {}: scenario_hash {} differs from seed {}'s {}",
                r.seed, r.scenario_hash, first.seed, first.scenario_hash
            ));
        }
        r.check_complete(methods).map_err(|e| format!("seed {}: {e}", r.seed))?;
        if r.tests_list != first.tests_list {
            return Err(format!(
                "seed {}: further tests {:?} differ from seed {}'s",
                r.seed, r.tests_list, first.seed
            ));
        }
    }
    let tests = super::further_tests::summarise(&seeds, methods)?;
    let adaptation = super::adaptation::summarise(&seeds, methods, recovery_window)?;
    let readiness = super::readiness::summarise(&seeds, methods);
    let per_seed: BTreeMap<&str, Vec<SeedMetrics>> = methods
        .iter()
        .map(|m| {
            (m.as_str(), seeds.iter().map(|s| seed_metrics(&s.results.methods[m], s.results.tasks)).collect())
        })
        .collect();
    let metric =
        |m: &str, f: fn(&SeedMetrics) -> Option<f64>| Metric::new(per_seed[m].iter().map(f).collect());
    let mut per_method = BTreeMap::new();
    for m in methods {
        let rows = &per_seed[m.as_str()];
        let has_coverage = rows.iter().any(|r| r.late_median_coverage.is_some());
        let has_validation = rows.iter().any(|r| r.late_validation_rate.is_some());
        per_method.insert(
            m.clone(),
            MethodSummary {
                final_b: metric(m, |r| r.final_b),
                mean_bwt: metric(m, |r| r.mean_bwt),
                final_forgetting: metric(m, |r| r.final_forgetting),
                completion_after_20: Completion {
                    completed_per_seed: rows.iter().map(|r| r.late_completed).collect(),
                    tests_per_seed: rows.iter().map(|r| r.late_tests).collect(),
                    completed: rows.iter().map(|r| r.late_completed).sum(),
                    tests: rows.iter().map(|r| r.late_tests).sum(),
                    rate: metric(m, |r| r.late_completion_rate),
                },
                median_max_abs_ey_after_20: metric(m, |r| r.late_median_max_abs_ey),
                median_mean_abs_ey_after_20: metric(m, |r| r.late_median_mean_abs_ey),
                max_abs_ey_after_39: metric(m, |r| r.max_abs_ey_task39),
                max_abs_ey_after_39_notes: rows.iter().map(|r| r.task39_note.clone()).collect(),
                median_coverage_after_20: has_coverage.then(|| metric(m, |r| r.late_median_coverage)),
                validation_completion_after_20: has_validation.then(|| metric(m, |r| r.late_validation_rate)),
                validation_median_max_abs_ey_after_20: has_validation
                    .then(|| metric(m, |r| r.late_validation_median_max_abs_ey)),
                memory_after_last_task: rows.iter().any(|r| r.memory.is_some()).then(|| {
                    let mem = |f: fn(&MemoryRecord) -> Option<f64>| {
                        Metric::new(rows.iter().map(|r| r.memory.as_ref().and_then(f)).collect())
                    };
                    MemorySummary {
                        filled_at_task: mem(|r| r.filled_at.map(|t| t as f64 + 1.0)),
                        abs_action_p90: mem(|r| r.abs_action.p90),
                        abs_action_max: mem(|r| r.abs_action.max),
                        data_abs_action_p90: mem(|r| r.data_abs_action.p90),
                        coverage_p95: mem(|r| r.coverage_p95),
                        label_shrink: mem(|r| r.label_shrink),
                        action_ks_low: mem(|r| r.action_ks_low),
                    }
                }),
            },
        );
    }
    let baseline_keys = baseline_names(&seeds);
    for key in &baseline_keys {
        let files: BTreeSet<(u64, &str)> = seeds
            .iter()
            .filter_map(|s| s.results.baseline_files.get(key))
            .map(|f| (f.bytes, f.fnv1a64.as_str()))
            .collect();
        if files.len() > 1 {
            return Err(format!(
                "baseline `{key}` was {} different files across the seeds (baseline_files in results.json): \
                 summarise seeds that drove the same file",
                files.len()
            ));
        }
    }
    let mut baselines = BTreeMap::new();
    for name in baseline_keys {
        let recs: Vec<&BaselineRecord> = seeds.iter().map(|s| &s.results.baselines[&name]).collect();
        baselines.insert(
            name,
            BaselineSummary {
                max_abs_ey: Metric::new(recs.iter().map(|r| r.max_abs_ey).collect()),
                mean_abs_ey: Metric::new(recs.iter().map(|r| r.mean_abs_ey).collect()),
                completed_per_seed: recs.iter().map(|r| r.completed).collect(),
            },
        );
    }
    let seed_ids: Vec<u64> = seeds.iter().map(|s| s.results.seed).collect();
    let mut comparisons = Vec::new();
    for (a, b) in PAIRS {
        if !(per_method.contains_key(a) && per_method.contains_key(b)) {
            continue;
        }
        let (ma, mb) = (&per_method[a], &per_method[b]);
        for (name, xa, xb) in [
            ("final_B", &ma.final_b, &mb.final_b),
            ("mean_bwt", &ma.mean_bwt, &mb.mean_bwt),
            ("completion_rate_after_20", &ma.completion_after_20.rate, &mb.completion_after_20.rate),
            ("median_max_abs_ey_after_20", &ma.median_max_abs_ey_after_20, &mb.median_max_abs_ey_after_20),
        ] {
            comparisons.push(compare(a, b, name, &seed_ids, xa, xb));
        }
    }
    let samples_per_second = methods
        .iter()
        .map(|m| {
            let v =
                seeds.iter().map(|s| s.samples_per_second.as_ref().and_then(|t| t.get(m).copied())).collect();
            (m.clone(), Metric::new(v))
        })
        .collect();
    Ok(Summary {
        scenario: first.scenario.clone(),
        scenario_hash: first.scenario_hash.clone(),
        seeds: seed_ids,
        methods: methods.to_vec(),
        tasks_per_seed: seeds.iter().map(|s| s.results.tasks).collect(),
        after_task_20: LateRule {
            rule: LATE_RULE.into(),
            first_task_per_seed: seeds.iter().map(|s| late_from(s.results.tasks) + 1).collect(),
        },
        per_method,
        baselines,
        comparisons,
        timing: TimingSummary { samples_per_second },
        tests,
        adaptation,
        readiness,
    })
}

/// The paired comparison of `xa` and `xb` over the seeds where both are defined.
pub(crate) fn compare(a: &str, b: &str, metric: &str, seeds: &[u64], xa: &Metric, xb: &Metric) -> Comparison {
    let pairs: Vec<(u64, f64)> = seeds
        .iter()
        .zip(xa.per_seed.iter().zip(&xb.per_seed))
        .filter_map(|(s, (x, y))| Some((*s, (*x)? - (*y)?)))
        .collect();
    let differences: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    Comparison {
        a: a.into(),
        b: b.into(),
        metric: metric.into(),
        seeds: pairs.iter().map(|p| p.0).collect(),
        median_difference: median(&differences),
        wilcoxon: wilcoxon_signed_rank(&differences),
        differences,
    }
}

/// How a number is printed in summary.md.
#[derive(Clone, Copy)]
enum Style {
    /// Scientific, 2 decimals (MSE in rad^2).
    Sci,
    /// Fixed, 3 decimals (metres, rates).
    Fixed,
    /// Thousands (samples/s).
    Kilo,
}

fn num(v: f64, style: Style) -> String {
    match style {
        Style::Sci => format!("{v:.2e}"),
        Style::Fixed => format!("{v:.3}"),
        Style::Kilo => format!("{:.0}k", v / 1e3),
    }
}

/// [`cell`] of an adaptation metric, in the style its name implies (errors in rad^2
/// scientific, counts of samples in thousands, the rest fixed).
pub(crate) fn cell_of(m: &Metric, name: &str) -> String {
    let style = match name {
        "final_B" | "bwt" | "forgetting" | "zero_shot_mse" => Style::Sci,
        "recovery_samples" => Style::Kilo,
        _ => Style::Fixed,
    };
    cell(m, style)
}

/// `mean ± sd [lo, hi] (n)`, or `-` when undefined.
fn cell(m: &Metric, style: Style) -> String {
    let Some(s) = &m.stats else { return "-".into() };
    let mut out = num(s.mean, style);
    if let (Some(sd), Some(lo), Some(hi)) = (s.std, s.ci95_low, s.ci95_high) {
        let _ = write!(out, " ± {} [{}, {}]", num(sd, style), num(lo, style), num(hi, style));
    }
    if s.n < m.per_seed.len() {
        let _ = write!(out, " (n = {})", s.n);
    }
    out
}

impl Summary {
    /// `summary.md`: the tables of the summary for people.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let n = self.seeds.len();
        let seeds: Vec<String> = self.seeds.iter().map(u64::to_string).collect();
        let _ = writeln!(s, "# Reproduction over {n} seeds: scenario `{}`\n", self.scenario);
        let _ = writeln!(
            s,
            "Scenario hash `{}`; seeds {}; tasks per seed {}.\n",
            self.scenario_hash,
            seeds.join(", "),
            self.tasks_per_seed.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
        );
        let first: Vec<String> =
            self.after_task_20.first_task_per_seed.iter().map(usize::to_string).collect();
        let _ = writeln!(
            s,
            "\"After task 20\" = {}; here the counted tests start at task {} (per seed).",
            self.after_task_20.rule,
            first.join(", ")
        );
        let _ = writeln!(
            s,
            "Cells: mean ± standard deviation (n - 1) [95 % interval mean ± t(0.975, n-1) s/sqrt(n)] over \
             seeds; (n = ...) where some seeds have no value.\n"
        );
        let _ = writeln!(s, "| metric | {} |", self.methods.join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(self.methods.len()));
        let row = |s: &mut String, label: &str, f: &dyn Fn(&str, &MethodSummary) -> String| {
            let cells: Vec<String> = self.methods.iter().map(|m| f(m, &self.per_method[m])).collect();
            let _ = writeln!(s, "| {label} | {} |", cells.join(" | "));
        };
        row(&mut s, "final B [rad^2]", &|_, m| cell(&m.final_b, Style::Sci));
        row(&mut s, "mean BWT [rad^2]", &|_, m| cell(&m.mean_bwt, Style::Sci));
        row(&mut s, "final forgetting [rad^2]", &|_, m| cell(&m.final_forgetting, Style::Sci));
        row(&mut s, "closed-loop tests completed after task 20", &|_, m| {
            let c = &m.completion_after_20;
            format!("{}/{}", c.completed, c.tests)
        });
        row(&mut s, "completion rate after task 20", &|_, m| cell(&m.completion_after_20.rate, Style::Fixed));
        row(&mut s, "median max abs(e_y) after 20 [m]", &|_, m| {
            cell(&m.median_max_abs_ey_after_20, Style::Fixed)
        });
        row(&mut s, "median mean abs(e_y) after 20 [m]", &|_, m| {
            cell(&m.median_mean_abs_ey_after_20, Style::Fixed)
        });
        row(&mut s, "max abs(e_y) after task 39 [m]", &|_, m| cell(&m.max_abs_ey_after_39, Style::Fixed));
        if self.per_method.values().any(|m| m.median_coverage_after_20.is_some()) {
            row(&mut s, "median coverage after 20", &|_, m| {
                m.median_coverage_after_20.as_ref().map_or("-".into(), |c| cell(c, Style::Fixed))
            });
        }
        if self.per_method.values().any(|m| m.validation_completion_after_20.is_some()) {
            row(&mut s, "validation drives completed after 20 (rate)", &|_, m| {
                m.validation_completion_after_20.as_ref().map_or("-".into(), |c| cell(c, Style::Fixed))
            });
            row(&mut s, "validation median max abs(e_y) after 20 [m]", &|_, m| {
                m.validation_median_max_abs_ey_after_20.as_ref().map_or("-".into(), |c| cell(c, Style::Fixed))
            });
        }
        if self.per_method.values().any(|m| m.memory_after_last_task.is_some()) {
            let mem_row = |s: &mut String, label: &str, f: fn(&MemorySummary) -> &Metric, style: Style| {
                row(s, label, &|_, m| {
                    m.memory_after_last_task.as_ref().map_or("-".into(), |x| cell(f(x), style))
                })
            };
            mem_row(&mut s, "memory: first full after task", |x| &x.filled_at_task, Style::Fixed);
            mem_row(&mut s, "memory: abs(a) p90 [rad] (last task)", |x| &x.abs_action_p90, Style::Fixed);
            mem_row(&mut s, "data: abs(a) p90 [rad]", |x| &x.data_abs_action_p90, Style::Fixed);
            mem_row(&mut s, "memory: abs(a) max [rad]", |x| &x.abs_action_max, Style::Fixed);
            mem_row(
                &mut s,
                "memory: data's distance to the nearest entry, p95",
                |x| &x.coverage_p95,
                Style::Fixed,
            );
            mem_row(&mut s, "memory: label shrink [rad]", |x| &x.label_shrink, Style::Sci);
            mem_row(&mut s, "memory: one-sided KS of abs(a)", |x| &x.action_ks_low, Style::Fixed);
        }
        let spm = &self.timing.samples_per_second;
        row(&mut s, "training samples/s (wall clock)", &|name, _| cell(&spm[name], Style::Kilo));
        // Why values after task 39 are missing: one line, shortened when it is the same reason
        // for every method and seed.
        let mut notes: Vec<(String, &str)> = Vec::new();
        for m in &self.methods {
            for (seed, note) in self.seeds.iter().zip(&self.per_method[m].max_abs_ey_after_39_notes) {
                if let Some(note) = note {
                    notes.push((format!("{m} seed {seed}"), note));
                }
            }
        }
        if notes.len() == n * self.methods.len() && notes.iter().all(|(_, x)| *x == notes[0].1) {
            let _ = writeln!(s, "\nNo value after task 39 for any method and seed ({}).", notes[0].1);
        } else if !notes.is_empty() {
            let who: Vec<String> = notes.iter().map(|(w, x)| format!("{w} ({x})")).collect();
            let _ = writeln!(s, "\nNo value after task 39: {}.", who.join("; "));
        }
        let _ = writeln!(s, "\n## Baselines (same episode every seed)\n");
        let _ =
            writeln!(s, "| controller | max abs(e_y) [m] mean [min, max] | mean abs(e_y) [m] | completed |");
        let _ = writeln!(s, "|---|---|---|---|");
        for (name, b) in &self.baselines {
            let range = |m: &Metric| {
                m.stats.as_ref().map_or("-".into(), |i| format!("{:.3} [{:.3}, {:.3}]", i.mean, i.min, i.max))
            };
            let done = b.completed_per_seed.iter().filter(|c| **c).count();
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {done}/{} |",
                range(&b.max_abs_ey),
                range(&b.mean_abs_ey),
                n
            );
        }
        s.push_str(&super::further_tests::to_markdown(&self.tests, n));
        if let Some(a) = &self.adaptation {
            s.push_str(&a.to_markdown());
        }
        s.push('\n');
        s.push_str(&self.readiness.to_markdown());
        if !self.comparisons.is_empty() {
            let _ = writeln!(s, "\n## Paired comparisons (Wilcoxon signed-rank, two-sided)\n");
            let _ = writeln!(
                s,
                "Differences a - b per seed; zero differences dropped, ties by average ranks; exact p for \
                 n <= 20, normal approximation beyond.\n"
            );
            let _ = writeln!(s, "| a | b | metric | seeds | median(a - b) | W+ | W- | p | p by |");
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
            for c in &self.comparisons {
                let med = c.median_difference.map_or("-".into(), |d| format!("{d:.3e}"));
                let (wp, wm, p, kind) = match &c.wilcoxon {
                    Some(w) => (
                        format!("{}", w.w_plus),
                        format!("{}", w.w_minus),
                        format!("{:.4}", w.p_value),
                        if w.exact { "exact" } else { "normal" },
                    ),
                    None => ("-".into(), "-".into(), "-".into(), "all equal"),
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {med} | {wp} | {wm} | {p} | {kind} |",
                    c.a,
                    c.b,
                    c.metric,
                    c.seeds.len()
                );
            }
        }
        s
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn entry(task: usize, completed: bool, max: f64) -> ClosedLoopEntry {
        ClosedLoopEntry {
            task,
            completed,
            failure: (!completed).then(|| "off-road".into()),
            max_abs_ey: Some(max),
            mean_abs_ey: Some(max / 4.0),
            coverage: None,
        }
    }

    fn record(t: usize, scale: f64, fail_at: &[usize]) -> MethodRecord {
        MethodRecord {
            b: (0..t).map(|k| vec![Some(scale); k + 1]).collect(),
            b_avg: (0..t).map(|k| Some(scale * (k + 1) as f64)).collect(),
            bwt: (0..t).map(|k| (k > 0).then_some(scale * k as f64)).collect(),
            forgetting: (0..t).map(|k| (k > 0).then_some(scale)).collect(),
            closed_loop: (0..t).map(|k| entry(k, !fail_at.contains(&k), 0.1 * (k + 1) as f64)).collect(),
            validation: Vec::new(),
            memory: Vec::new(),
            tests: BTreeMap::new(),
        }
    }

    pub(crate) fn seed(seed: u64, t: usize, scale: f64) -> SeedInput {
        let base = BaselineRecord {
            completed: true,
            failure: None,
            max_abs_ey: Some(0.04),
            mean_abs_ey: Some(0.005),
        };
        SeedInput {
            results: SeedResults {
                scenario: "s".into(),
                seed,
                scenario_hash: "abc".into(),
                tasks: t,
                methods_list: vec!["naive".into(), "agem".into()],
                methods: [
                    ("naive".to_string(), record(t, scale, &[3])),
                    ("agem".to_string(), record(t, 1.0, &[])),
                ]
                .into(),
                baselines: [("pp".to_string(), base.clone()), ("mpc".to_string(), base)].into(),
                tests_list: Vec::new(),
                baseline_tests: BTreeMap::new(),
                baseline_files: BTreeMap::new(),
                task_phases: Vec::new(),
                phase_tests: BTreeMap::new(),
                task_samples: Vec::new(),
                task_seconds: Vec::new(),
            },
            samples_per_second: Some([("naive".to_string(), 1000.0)].into()),
        }
    }
    /// A further test `road` on seed `s`: the methods' records (naive fails after the last task on
    /// odd seeds) and the baselines' drives (mpc fails on every seed).
    fn with_further_test(mut s: SeedInput) -> SeedInput {
        let t = s.results.tasks;
        let odd = s.results.seed % 2 == 1;
        for (name, m) in s.results.methods.iter_mut() {
            let fail_last = name == "naive" && odd;
            let recs = (0..t).map(|k| entry(k, !(fail_last && k + 1 == t), 0.2)).collect();
            m.tests.insert("road".into(), recs);
        }
        s.results.tests_list = vec!["road".into()];
        let drive = |ok: bool| BaselineRecord {
            completed: ok,
            failure: (!ok).then(|| "sideslip beta 0.31".into()),
            max_abs_ey: Some(0.5),
            mean_abs_ey: Some(0.1),
        };
        s.results.baseline_tests = [
            ("pp".to_string(), [("road".to_string(), drive(true))].into()),
            ("mpc".to_string(), [("road".to_string(), drive(false))].into()),
        ]
        .into();
        s
    }

    #[test]
    fn a_file_baseline_is_summarised_when_every_seed_drove_the_same_file() {
        let file = |hash: &str| crate::baselines::FileIdentity {
            path: "mine.onnx".into(),
            bytes: 100,
            fnv1a64: hash.into(),
        };
        let with_file = |k: u64, hash: &str| {
            let mut s = seed(k, 24, 1.0);
            let rec = s.results.baselines["pp"].clone();
            s.results.baselines.insert("onnx:mine.onnx".into(), rec);
            s.results.baseline_files.insert("onnx:mine.onnx".into(), file(hash));
            s
        };
        let methods = vec!["naive".to_string(), "agem".to_string()];
        let seeds: Vec<SeedInput> = (1..=3).map(|k| with_file(k, "00ff")).collect();
        assert_eq!(baseline_names(&seeds), ["pp", "mpc", "onnx:mine.onnx"]);
        let s = summarise(&seeds, &methods).unwrap();
        assert_eq!(s.baselines["onnx:mine.onnx"].completed_per_seed, [true; 3]);
        assert!(s.to_markdown().contains("| onnx:mine.onnx |"));
        // Not every seed drove it: left out of the summary.
        let mut some = seeds.clone();
        some.push(seed(4, 24, 1.0));
        assert_eq!(baseline_names(&some), ["pp", "mpc"]);
        // Two files under one name: refused.
        let mut mixed = seeds;
        mixed[1] = with_file(2, "0f0f");
        let e = summarise(&mixed, &methods).unwrap_err();
        assert!(e.contains("`onnx:mine.onnx` was 2 different files"), "{e}");
    }

    #[test]
    fn further_tests_are_summarised_per_controller() {
        let seeds: Vec<SeedInput> = (1..=4).map(|k| with_further_test(seed(k, 24, 1.0))).collect();
        let methods = vec!["naive".to_string(), "agem".to_string()];
        let s = summarise(&seeds, &methods).unwrap();
        let t = &s.tests[0];
        assert_eq!(t.name, "road");
        assert_eq!(t.methods["naive"].completed_per_seed, [false, true, false, true]);
        assert_eq!(t.methods["agem"].completed(), 4);
        assert_eq!(t.baselines["mpc"].completed(), 0);
        assert_eq!(t.baselines["pp"].max_abs_ey_completed.per_seed, vec![Some(0.5); 4]);
        // Late completion of naive on an odd seed: 3 of the 4 tests after task 20 completed.
        let late = t.methods["naive"].late_completion_rate.as_ref().unwrap();
        assert_eq!(late.per_seed, vec![Some(0.75), Some(1.0), Some(0.75), Some(1.0)]);
        let md = s.to_markdown();
        assert!(md.contains("| road | naive | 2/4 |"), "{md}");
        assert!(md.contains("| road | mpc | 0/4 | - |") && md.contains("sideslip x4"), "{md}");
        // A seed without the test's records is refused by name.
        let mut bad = seeds.clone();
        bad[2].results.methods.get_mut("agem").unwrap().tests.clear();
        assert!(summarise(&bad, &methods).unwrap_err().contains("lacks test `road`"));
    }

    #[test]
    fn late_rule_switches_below_21_tasks() {
        assert_eq!(late_from(53), 20);
        assert_eq!(late_from(21), 20);
        assert_eq!(late_from(20), 10);
        assert_eq!(late_from(5), 2);
        assert_eq!(late_from(1), 0);
    }

    #[test]
    fn seed_metrics_by_hand() {
        // 4 tasks: late = tasks 3, 4 (0-based 2, 3); task 3 (0-based) failed.
        let m = seed_metrics(&record(4, 2.0, &[3]), 4);
        assert_eq!(m.final_b, Some(8.0));
        // BWT = 2, 4, 6 over k = 1..3: mean 4.
        assert_eq!(m.mean_bwt, Some(4.0));
        assert_eq!(m.final_forgetting, Some(2.0));
        assert_eq!((m.late_tests, m.late_completed, m.late_completion_rate), (2, 1, Some(0.5)));
        assert!((m.late_median_max_abs_ey.unwrap() - 0.3).abs() < 1e-15);
        assert_eq!(m.max_abs_ey_task39, None);
        assert_eq!(m.task39_note.as_deref(), Some("only 4 tasks"));
        // 40 tasks: late = 21..40 (20 tests), the test after task 39 is 0-based 38.
        let m = seed_metrics(&record(40, 1.0, &[25, 38]), 40);
        assert_eq!((m.late_tests, m.late_completed), (20, 18));
        assert_eq!(m.task39_note.as_deref(), Some("failed: off-road"));
        let m = seed_metrics(&record(40, 1.0, &[]), 40);
        assert!((m.max_abs_ey_task39.unwrap() - 3.9).abs() < 1e-12);
    }

    #[test]
    fn validation_drives_are_counted_after_the_late_task() {
        let mut r = record(4, 1.0, &[]);
        let drive = |completed, e| ValidationEntry { completed, max_abs_ey: Some(e) };
        // Late = 0-based tasks 2 and 3: drives (ok 0.1, failed), (ok 0.3, ok 0.2); task 0-1 ignored.
        r.validation = vec![
            vec![drive(false, 9.0), drive(false, 9.0)],
            vec![drive(true, 9.0), drive(true, 9.0)],
            vec![drive(true, 0.1), drive(false, 5.0)],
            vec![drive(true, 0.3), drive(true, 0.2)],
        ];
        let m = seed_metrics(&r, 4);
        assert_eq!(m.late_validation_rate, Some(0.75));
        assert_eq!(m.late_validation_median_max_abs_ey, Some(0.2));
        assert_eq!(seed_metrics(&record(4, 1.0, &[]), 4).late_validation_rate, None);
    }

    /// The memory row is the last task's record, read from `results.json` as written (a
    /// quantile of an empty memory is `null`); filled_at becomes 1-based.
    #[test]
    fn the_memory_after_the_last_task_is_summarised() {
        let rec = |filled: Option<usize>, p90: Option<f64>| MemoryRecord {
            filled_at: filled,
            abs_action: QuantileRecord { p90, max: p90.map(|x| 2.0 * x) },
            data_abs_action: QuantileRecord { p90: Some(0.1), max: Some(0.5) },
            coverage_p95: Some(0.07),
            label_shrink: Some(-0.009),
            action_ks_low: Some(0.8),
        };
        let json = r#"{"filled_at":null,"abs_action":{"p10":null,"p50":null,"p90":null,"max":null},
            "data_abs_action":{"p10":0,"p50":0,"p90":0.1,"max":0.5},"coverage_p95":0.07,
            "label_shrink":-0.009,"action_ks_low":0.8,"size":0}"#;
        assert_eq!(serde_json::from_str::<MemoryRecord>(json).unwrap(), rec(None, None));
        let mut seeds = vec![seed(1, 4, 1.0), seed(2, 4, 1.0)];
        for (s, last) in seeds.iter_mut().zip([rec(Some(1), Some(0.02)), rec(None, Some(0.04))]) {
            let agem = s.results.methods.get_mut("agem").unwrap();
            agem.memory = vec![rec(None, Some(9.0)), rec(None, Some(9.0)), rec(None, Some(9.0)), last];
        }
        let s = summarise(&seeds, &["naive".to_string(), "agem".to_string()]).unwrap();
        assert_eq!(s.per_method["naive"].memory_after_last_task, None);
        let m = s.per_method["agem"].memory_after_last_task.as_ref().unwrap();
        assert_eq!(m.filled_at_task.per_seed, vec![Some(2.0), None]);
        assert_eq!(m.abs_action_p90.per_seed, vec![Some(0.02), Some(0.04)]);
        assert_eq!(m.abs_action_max.per_seed, vec![Some(0.04), Some(0.08)]);
        assert_eq!(m.action_ks_low.stats.unwrap().mean, 0.8);
        let md = s.to_markdown();
        assert!(md.contains("| memory: abs(a) p90 [rad] (last task) | - | 0.030 ± 0.014"), "{md}");
    }

    #[test]
    fn summary_aggregates_and_compares() {
        let seeds = vec![seed(2, 4, 3.0), seed(1, 4, 1.0), seed(3, 4, 2.0)];
        let methods = vec!["naive".to_string(), "agem".to_string()];
        let s = summarise(&seeds, &methods).unwrap();
        assert_eq!(s.seeds, vec![1, 2, 3]);
        let fb = &s.per_method["naive"].final_b;
        // Final B = 4 * scale: 4, 12, 8 in seed order; mean 8, sd 4.
        assert_eq!(fb.per_seed, vec![Some(4.0), Some(12.0), Some(8.0)]);
        let st = fb.stats.unwrap();
        assert_eq!((st.mean, st.std), (8.0, Some(4.0)));
        assert!((st.ci95_high.unwrap() - (8.0 + 4.302_652_73 * 4.0 / 3f64.sqrt())).abs() < 1e-7);
        let c = &s.per_method["naive"].completion_after_20;
        assert_eq!((c.completed, c.tests), (3, 6));
        assert_eq!(s.comparisons.len(), 4);
        let cmp = &s.comparisons[0];
        assert_eq!((cmp.a.as_str(), cmp.b.as_str(), cmp.metric.as_str()), ("naive", "agem", "final_B"));
        // naive - agem final B = 0, 8, 4: the zero is dropped, both positive -> p = 2/4.
        assert_eq!(cmp.differences, vec![0.0, 8.0, 4.0]);
        assert_eq!(cmp.wilcoxon.unwrap().p_value, 0.5);
        assert_eq!(s.timing.samples_per_second["agem"].stats, None);
        let md = s.to_markdown();
        assert!(
            md.contains("| final B [rad^2] |") && md.contains("| mpc |") && md.contains("Wilcoxon"),
            "{md}"
        );
        assert!(md.contains("3/6"), "{md}");
        assert!(md.contains("No value after task 39 for any method and seed (only 4 tasks)."), "{md}");
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["per_method"]["naive"]["final_B"]["mean"], 8.0);
    }

    #[test]
    fn summary_rejects_mismatches() {
        let methods = vec!["naive".to_string()];
        let dup = summarise(&[seed(1, 4, 1.0), seed(1, 4, 1.0)], &methods).unwrap_err();
        assert!(dup.contains("seed 1 appears twice"), "{dup}");
        let mut other = seed(2, 4, 1.0);
        other.results.scenario_hash = "def".into();
        let err = summarise(&[seed(1, 4, 1.0), other], &methods).unwrap_err();
        assert!(err.contains("scenario_hash def"), "{err}");
        let mut short = seed(3, 4, 1.0);
        short.results.methods.get_mut("naive").unwrap().closed_loop.pop();
        let err = summarise(&[short], &methods).unwrap_err();
        assert!(err.contains("`closed_loop` has 3 of 4 tasks"), "{err}");
        let err = summarise(&[seed(1, 4, 1.0)], &["gem".to_string()]).unwrap_err();
        assert!(err.contains("method `gem` missing"), "{err}");
    }

    #[test]
    fn parse_names_the_bad_field() {
        let err = SeedResults::parse(r#"{"scenario": "s", "seed": "x"}"#).unwrap_err();
        assert!(err.contains("seed"), "{err}");
        assert!(SeedResults::parse("{\"scenario\": ").is_err());
        let t = parse_timing(r#"{"methods": {"naive": {"samples_per_second": 5.0}}}"#).unwrap();
        assert_eq!(t["naive"], 5.0);
    }
}
