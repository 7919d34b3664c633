//! Adaptation over a phased task stream (`[[tasks.phases]]`): for each phase, each method and
//! seed, what it learned and kept of the phase, how it met the phase's plant at the switch, and
//! how many tasks it took to drive that plant reliably. Read from `results.json`'s
//! `task_phases`, `phase_tests`, `task_samples` and `task_seconds` (written for phased runs
//! only); absent for a stream without phases.
//!
//! Phase `p` holds the tasks `P` (0-based indices, in stream order), its first task `s`; `T`
//! tasks in all; `b[k][j]` the test MSE of task `j` after task `k`; its judging test `tau` (the
//! phase's `test`, else the evaluation), `c_i` whether `tau`'s closed-loop drive after task `i`
//! completed. Per seed:
//! - `final_B = mean_{j in P} b[T-1][j]`; `bwt = mean_{j in P, j < T-1} (b[T-1][j] - b[j][j])`;
//!   `forgetting = mean_{j in P, j < T-1} max(0, b[T-1][j] - min_{j <= l < T-1} b[l][j])`
//!   (eq. 12 and its companions restricted to the phase's tasks, at the end of the stream);
//! - at the switch (`s > 0`): `zero_shot_mse = b[s-1][s]`, the error on the phase's first task
//!   before learning any of it, and `tau`'s drive after task `s-1` (completed, max |e_y|);
//! - recovery with window `k`: the first `i >= s-1` (`i >= 0` for the first phase) with
//!   `c_i = ... = c_{i+k} = 1`; `recovery_tasks = i - s + 1` tasks learned since the switch (0:
//!   it drove the new plant before learning any of it), `recovery_samples` and
//!   `recovery_seconds` the training samples and seconds driven of tasks `s..=i`. None when no
//!   such `i <= T-1-k` exists; `recovery_tasks_censored` then counts `T - s + 1` (one more than
//!   the tasks left), so that a seed that never recovers ranks last in a paired test;
//! - `completion_in_phase`: the share of `c_i`, `i in P`; `late_*`: over the second half of `P`
//!   (its last `ceil(|P|/2)` tasks), the completion and the median max |e_y| of completed drives;
//! - closed-loop forgetting of the plant before: the previous phase's judging test, its
//!   completion over `P` (`old_completion_in_phase`) against over the second half of the
//!   previous phase (`old_completion_before`).

use super::stats::median;
use super::summary::{ClosedLoopEntry, Comparison, MethodRecord, Metric, PAIRS, SeedInput, compare};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The default recovery window `k`: a test completed and the next 3 too.
pub const DEFAULT_RECOVERY_WINDOW: usize = 3;

/// The phases of one seed: names in order of first appearance with their tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseLayout {
    pub name: String,
    /// Its tasks, 0-based, ascending.
    pub tasks: Vec<usize>,
    /// The judging test (`None`: the evaluation).
    pub test: Option<String>,
}

/// The phases of a run from its per-task phase names and judging tests; empty without phases.
pub fn layout(
    task_phases: &[Option<String>],
    phase_tests: &BTreeMap<String, Option<String>>,
) -> Vec<PhaseLayout> {
    let mut out: Vec<PhaseLayout> = Vec::new();
    for (i, name) in task_phases.iter().enumerate() {
        let Some(name) = name else { continue };
        match out.iter_mut().find(|p| p.name == *name) {
            Some(p) => p.tasks.push(i),
            None => out.push(PhaseLayout {
                name: name.clone(),
                tasks: vec![i],
                test: phase_tests.get(name).cloned().flatten(),
            }),
        }
    }
    out
}

/// One method's figures of one phase on one seed (see the module doc).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhaseSeedMetrics {
    pub final_b: Option<f64>,
    pub bwt: Option<f64>,
    pub forgetting: Option<f64>,
    pub zero_shot_mse: Option<f64>,
    pub switch_completed: Option<f64>,
    pub switch_max_abs_ey: Option<f64>,
    pub recovery_tasks: Option<f64>,
    pub recovery_tasks_censored: Option<f64>,
    pub recovery_samples: Option<f64>,
    pub recovery_seconds: Option<f64>,
    pub completion_in_phase: Option<f64>,
    pub late_completion_in_phase: Option<f64>,
    pub late_median_max_abs_ey_in_phase: Option<f64>,
    pub old_completion_in_phase: Option<f64>,
    pub old_completion_before: Option<f64>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = v.collect();
    super::stats::mean(&v)
}

fn rate(drives: &[&ClosedLoopEntry]) -> Option<f64> {
    (!drives.is_empty()).then(|| drives.iter().filter(|c| c.completed).count() as f64 / drives.len() as f64)
}

/// The second half of `tasks` (its last `ceil(n/2)`).
fn second_half(tasks: &[usize]) -> &[usize] {
    &tasks[tasks.len() / 2..]
}

/// The closed-loop record of test `test` (`None`: the evaluation) of a method.
fn drives<'a>(m: &'a MethodRecord, test: Option<&str>) -> Result<&'a [ClosedLoopEntry], String> {
    match test {
        None => Ok(&m.closed_loop),
        Some(t) => m.tests.get(t).map(Vec::as_slice).ok_or_else(|| format!("no record of test `{t}`")),
    }
}

/// The figures of phase `p` of `phases` for method record `m` (the module doc's rules), with
/// the per-task training samples and seconds, and recovery window `k`.
pub fn phase_metrics(
    m: &MethodRecord,
    phases: &[PhaseLayout],
    p: usize,
    samples: &[usize],
    seconds: &[f64],
    k: usize,
) -> Result<PhaseSeedMetrics, String> {
    let phase = &phases[p];
    let t = m.b.len();
    let (Some(&s), Some(last)) = (phase.tasks.first(), t.checked_sub(1)) else {
        return Ok(PhaseSeedMetrics::default());
    };
    let b = |k: usize, j: usize| m.b.get(k).and_then(|r| r.get(j).copied().flatten());
    let before_end: Vec<usize> = phase.tasks.iter().copied().filter(|&j| j < last).collect();
    let c = drives(m, phase.test.as_deref())?;
    let at = |i: usize| c.get(i).ok_or_else(|| format!("test after task {} missing", i + 1));
    let from = s.saturating_sub(1);
    let recovered =
        (from..t.saturating_sub(k)).find(|&i| (i..=i + k).all(|j| c.get(j).is_some_and(|e| e.completed)));
    let in_phase: Vec<&ClosedLoopEntry> = phase.tasks.iter().filter_map(|&i| c.get(i)).collect();
    let late: Vec<&ClosedLoopEntry> = second_half(&phase.tasks).iter().filter_map(|&i| c.get(i)).collect();
    let late_done: Vec<f64> = late.iter().filter(|e| e.completed).filter_map(|e| e.max_abs_ey).collect();
    let (old_in, old_before) = match p.checked_sub(1).map(|q| &phases[q]) {
        None => (None, None),
        Some(prev) => {
            let old = drives(m, prev.test.as_deref())?;
            let pick = |tasks: &[usize]| -> Vec<&ClosedLoopEntry> {
                tasks.iter().filter_map(|&i| old.get(i)).collect()
            };
            (rate(&pick(&phase.tasks)), rate(&pick(second_half(&prev.tasks))))
        }
    };
    let switch = if s > 0 { Some(at(s - 1)?) } else { None };
    // (0.0 + : an empty sum is -0.0.)
    let since = |i: usize, per: &dyn Fn(usize) -> f64| 0.0 + (s..=i).map(per).sum::<f64>();
    Ok(PhaseSeedMetrics {
        final_b: mean(phase.tasks.iter().filter_map(|&j| b(last, j))),
        bwt: mean(before_end.iter().filter_map(|&j| Some(b(last, j)? - b(j, j)?))),
        forgetting: mean(before_end.iter().filter_map(|&j| {
            let best = (j..last).filter_map(|l| b(l, j)).fold(f64::INFINITY, f64::min);
            Some((b(last, j)? - best).max(0.0))
        })),
        zero_shot_mse: if s > 0 { b(s - 1, s) } else { None },
        switch_completed: switch.map(|e| if e.completed { 1.0 } else { 0.0 }),
        switch_max_abs_ey: switch.filter(|e| e.completed).and_then(|e| e.max_abs_ey),
        recovery_tasks: recovered.map(|i| (i + 1 - s) as f64),
        recovery_tasks_censored: Some(recovered.map_or((t - s + 1) as f64, |i| (i + 1 - s) as f64)),
        recovery_samples: recovered.map(|i| since(i, &|j| samples.get(j).copied().unwrap_or(0) as f64)),
        recovery_seconds: recovered.map(|i| since(i, &|j| seconds.get(j).copied().unwrap_or(0.0))),
        completion_in_phase: rate(&in_phase),
        late_completion_in_phase: rate(&late),
        late_median_max_abs_ey_in_phase: median(&late_done),
        old_completion_in_phase: old_in,
        old_completion_before: old_before,
    })
}

/// A metric of [`PhaseSeedMetrics`], by its name in `summary.json`.
type Field = (&'static str, fn(&PhaseSeedMetrics) -> Option<f64>);

/// The metrics over seeds, in order.
pub const FIELDS: [Field; 15] = [
    ("final_B", |x| x.final_b),
    ("bwt", |x| x.bwt),
    ("forgetting", |x| x.forgetting),
    ("zero_shot_mse", |x| x.zero_shot_mse),
    ("switch_completed", |x| x.switch_completed),
    ("switch_max_abs_ey", |x| x.switch_max_abs_ey),
    ("recovery_tasks", |x| x.recovery_tasks),
    ("recovery_tasks_censored", |x| x.recovery_tasks_censored),
    ("recovery_samples", |x| x.recovery_samples),
    ("recovery_seconds", |x| x.recovery_seconds),
    ("completion_in_phase", |x| x.completion_in_phase),
    ("late_completion_in_phase", |x| x.late_completion_in_phase),
    ("late_median_max_abs_ey_in_phase", |x| x.late_median_max_abs_ey_in_phase),
    ("old_completion_in_phase", |x| x.old_completion_in_phase),
    ("old_completion_before", |x| x.old_completion_before),
];

/// The metrics compared between methods (and between runs in `lpt compare`).
pub const COMPARED: [&str; 6] = [
    "recovery_tasks_censored",
    "completion_in_phase",
    "late_median_max_abs_ey_in_phase",
    "zero_shot_mse",
    "bwt",
    "old_completion_in_phase",
];

/// A baseline on a phase's judging test over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineOnTest {
    pub completed_per_seed: Vec<bool>,
    pub max_abs_ey: Metric,
}

/// One phase over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseSummary {
    pub name: String,
    /// Its position in the stream (0-based).
    pub index: usize,
    /// The judging test (`null`: the evaluation).
    pub test: Option<String>,
    /// Per seed: its first task (1-based) and how many tasks it holds.
    pub first_task_per_seed: Vec<usize>,
    pub tasks_per_seed: Vec<usize>,
    /// Per method: metric name -> over seeds ([`FIELDS`]).
    pub methods: BTreeMap<String, BTreeMap<String, Metric>>,
    /// Per method: whether each seed recovered within the stream.
    pub recovered_per_seed: BTreeMap<String, Vec<bool>>,
    /// The baselines on the judging test.
    pub baselines: BTreeMap<String, BaselineOnTest>,
    /// Paired comparisons between methods ([`PAIRS`]) on [`COMPARED`], and of each method's
    /// `late_median_max_abs_ey_in_phase` against each MPC on the judging test.
    pub comparisons: Vec<Comparison>,
}

/// `summary.json`'s `adaptation`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaptationSummary {
    /// The recovery window k.
    pub recovery_window: usize,
    /// The methods, in the scenario's order.
    pub methods: Vec<String>,
    pub rule: String,
    pub phases: Vec<PhaseSummary>,
}

/// The rule text written into the summary.
pub const RULE: &str = "recovery: the first test after task i >= s-1 (s the phase's first task) that completes with \
                        the next k tests; recovery_tasks = i - s + 1, censored at T - s + 1 when none; late = the \
                        second half of the phase's tasks";

/// The adaptation of `seeds` (in the order given) for `methods` with recovery window `k`;
/// `None` when the runs have no phases. Errors when the seeds' phases differ or a record
/// is missing.
pub fn summarise(
    seeds: &[&SeedInput],
    methods: &[String],
    k: usize,
) -> Result<Option<AdaptationSummary>, String> {
    let Some(first) = seeds.first() else { return Ok(None) };
    let layouts: Vec<Vec<PhaseLayout>> =
        seeds.iter().map(|s| layout(&s.results.task_phases, &s.results.phase_tests)).collect();
    let names = |l: &[PhaseLayout]| -> Vec<(String, Option<String>)> {
        l.iter().map(|p| (p.name.clone(), p.test.clone())).collect()
    };
    if layouts[0].is_empty() {
        return Ok(None);
    }
    for (s, l) in seeds.iter().zip(&layouts) {
        if names(l) != names(&layouts[0]) {
            return Err(format!(
                "seed {}: phases {:?} differ from seed {}'s",
                s.results.seed,
                names(l),
                first.results.seed
            ));
        }
    }
    let seed_ids: Vec<u64> = seeds.iter().map(|s| s.results.seed).collect();
    let mut phases = Vec::new();
    for (p, ph) in layouts[0].iter().enumerate() {
        let mut per_method = BTreeMap::new();
        let mut recovered = BTreeMap::new();
        for m in methods {
            let rows: Vec<PhaseSeedMetrics> = seeds
                .iter()
                .zip(&layouts)
                .map(|(s, l)| {
                    let r = &s.results;
                    phase_metrics(&r.methods[m], l, p, &r.task_samples, &r.task_seconds, k)
                        .map_err(|e| format!("seed {}: method `{m}`, phase `{}`: {e}", r.seed, ph.name))
                })
                .collect::<Result<_, _>>()?;
            recovered.insert(m.clone(), rows.iter().map(|r| r.recovery_tasks.is_some()).collect());
            let fields =
                FIELDS.iter().map(|(n, f)| (n.to_string(), Metric::new(rows.iter().map(f).collect())));
            per_method.insert(m.clone(), fields.collect::<BTreeMap<_, _>>());
        }
        let mut baselines = BTreeMap::new();
        for b in super::summary::baseline_names(seeds) {
            let recs: Vec<(bool, Option<f64>)> = seeds
                .iter()
                .map(|s| {
                    let r = &s.results;
                    let rec = match &ph.test {
                        None => r.baselines.get(&b),
                        Some(t) => r.baseline_tests.get(&b).and_then(|x| x.get(t)),
                    };
                    rec.map(|x| (x.completed, x.max_abs_ey.filter(|_| x.completed)))
                        .ok_or_else(|| format!("seed {}: baseline `{b}` lacks the phase's test", r.seed))
                })
                .collect::<Result<_, String>>()?;
            baselines.insert(
                b,
                BaselineOnTest {
                    completed_per_seed: recs.iter().map(|r| r.0).collect(),
                    max_abs_ey: Metric::new(recs.iter().map(|r| r.1).collect()),
                },
            );
        }
        let mut comparisons = Vec::new();
        for (a, b) in PAIRS {
            let (Some(ma), Some(mb)) = (per_method.get(a), per_method.get(b)) else { continue };
            for name in COMPARED {
                let c = compare(a, b, name, &seed_ids, &ma[name], &mb[name]);
                if !c.differences.is_empty() {
                    comparisons.push(c);
                }
            }
        }
        for (m, fields) in &per_method {
            for (b, rec) in baselines.iter().filter(|(b, _)| b.starts_with("mpc")) {
                let name = "late_median_max_abs_ey_in_phase";
                comparisons.push(compare(
                    m,
                    b,
                    &format!("{name} - baseline max_abs_ey"),
                    &seed_ids,
                    &fields[name],
                    &rec.max_abs_ey,
                ));
            }
        }
        phases.push(PhaseSummary {
            name: ph.name.clone(),
            index: p,
            test: ph.test.clone(),
            first_task_per_seed: layouts.iter().map(|l| l[p].tasks.first().map_or(0, |s| s + 1)).collect(),
            tasks_per_seed: layouts.iter().map(|l| l[p].tasks.len()).collect(),
            methods: per_method,
            recovered_per_seed: recovered,
            baselines,
            comparisons,
        });
    }
    Ok(Some(AdaptationSummary { recovery_window: k, methods: methods.to_vec(), rule: RULE.into(), phases }))
}

impl AdaptationSummary {
    /// The section of `summary.md`: per phase a table of methods by metric, the baselines on
    /// its test, and the paired comparisons.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "\n## Adaptation per phase (recovery window k = {})\n", self.recovery_window);
        let _ = writeln!(
            s,
            "Rule: {}. Cells: mean ± sd [95 % interval] over seeds (n = seeds with a value).\n",
            self.rule
        );
        for p in &self.phases {
            let test = p.test.as_deref().unwrap_or("the evaluation");
            let first = p.first_task_per_seed.first().copied().unwrap_or(0);
            let _ =
                writeln!(s, "### Phase {} `{}` (from task {first}; judged on {test})\n", p.index + 1, p.name);
            let methods: Vec<&String> = self.methods.iter().filter(|m| p.methods.contains_key(*m)).collect();
            let _ = writeln!(
                s,
                "| metric | {} |",
                methods.iter().map(|m| m.as_str()).collect::<Vec<_>>().join(" | ")
            );
            let _ = writeln!(s, "|---|{}", "---|".repeat(methods.len()));
            for (name, _) in FIELDS {
                if p.methods.values().all(|f| f[name].stats.is_none()) {
                    continue;
                }
                let cells: Vec<String> =
                    methods.iter().map(|m| super::summary::cell_of(&p.methods[*m][name], name)).collect();
                let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
            }
            let recovered: Vec<String> = methods
                .iter()
                .map(|m| {
                    let r = &p.recovered_per_seed[*m];
                    format!("{}/{}", r.iter().filter(|x| **x).count(), r.len())
                })
                .collect();
            let _ = writeln!(s, "| seeds recovered | {} |", recovered.join(" | "));
            let _ = writeln!(
                s,
                "\nBaselines on {test}: {}.\n",
                p.baselines
                    .iter()
                    .map(|(b, r)| {
                        let done = r.completed_per_seed.iter().filter(|c| **c).count();
                        let ey =
                            r.max_abs_ey.stats.as_ref().map_or("-".into(), |i| format!("{:.3} m", i.mean));
                        format!("{b} {ey} ({done}/{} completed)", r.completed_per_seed.len())
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            );
            if !p.comparisons.is_empty() {
                let _ = writeln!(s, "| a | b | metric | median a - b | pairs | p |");
                let _ = writeln!(s, "|---|---|---|---|---|---|");
                for c in &p.comparisons {
                    let med = c.median_difference.map_or("-".into(), |d| format!("{d:.3e}"));
                    let pv = c.wilcoxon.as_ref().map_or("-".into(), |w| format!("{:.3}", w.p_value));
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {med} | {} | {pv} |",
                        c.a,
                        c.b,
                        c.metric,
                        c.differences.len()
                    );
                }
                s.push('\n');
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::tests::{entry, seed};

    /// `b[k][j] = 0.1 (j + 1) + 0.01 k`: every task's error rises by 0.01 per later task.
    fn rising_b(t: usize) -> Vec<Vec<Option<f64>>> {
        (0..t).map(|k| (0..t).map(|j| Some(0.1 * (j + 1) as f64 + 0.01 * k as f64)).collect()).collect()
    }

    /// Eight tasks, phase `dry` (tasks 0-3, judged on the evaluation) then `wet` (4-7, on test
    /// `wet`); the evaluation completes during `dry` and fails on every second `wet` task, the
    /// `wet` test completes as `wet_completed` says.
    fn phased(s: u64, wet_completed: [bool; 8]) -> SeedInput {
        let mut x = seed(s, 8, 1.0);
        let r = &mut x.results;
        r.task_phases = (0..8).map(|i| Some(if i < 4 { "dry" } else { "wet" }.to_string())).collect();
        r.phase_tests = [("dry".to_string(), None), ("wet".to_string(), Some("wet".to_string()))].into();
        r.task_samples = (0..8).map(|i| 100 + i).collect();
        r.task_seconds = vec![2.5; 8];
        r.tests_list = vec!["wet".into()];
        for m in r.methods.values_mut() {
            m.b = rising_b(8);
            m.closed_loop = (0..8).map(|i| entry(i, i < 4 || i % 2 == 0, 0.1)).collect();
            m.tests
                .insert("wet".into(), (0..8).map(|i| entry(i, wet_completed[i], 0.01 * i as f64)).collect());
        }
        for b in ["pp", "mpc"] {
            let rec = r.baselines[b].clone();
            r.baseline_tests.insert(b.into(), [("wet".to_string(), rec)].into());
        }
        x
    }

    fn wet_metrics(wet: [bool; 8], k: usize) -> PhaseSeedMetrics {
        let x = phased(1, wet);
        let r = &x.results;
        let phases = layout(&r.task_phases, &r.phase_tests);
        phase_metrics(&r.methods["agem"], &phases, 1, &r.task_samples, &r.task_seconds, k).unwrap()
    }

    /// Hand-computed: the phase's B, BWT, forgetting and zero-shot error from `rising_b`, the
    /// recovery counted from the switch, and the old car's completion before and after.
    #[test]
    fn phase_metrics_follow_their_definitions() {
        let (f, t) = (false, true);
        let m = wet_metrics([f, f, f, f, f, t, t, t], 2);
        let close = |a: Option<f64>, b: f64| assert!((a.unwrap() - b).abs() < 1e-12, "{a:?} vs {b}");
        close(m.final_b, 0.72); // mean_{j=4..7} 0.1 (j + 1) + 0.07
        close(m.bwt, 0.02); // mean of 0.03, 0.02, 0.01
        close(m.forgetting, 0.02);
        close(m.zero_shot_mse, 0.53); // b[3][4]
        assert_eq!((m.switch_completed, m.switch_max_abs_ey), (Some(0.0), None));
        // Tests 5, 6, 7 complete: recovered after learning tasks 4 and 5 (two tasks).
        assert_eq!(m.recovery_tasks, Some(2.0));
        assert_eq!((m.recovery_samples, m.recovery_seconds), (Some(209.0), Some(5.0)));
        close(m.completion_in_phase, 0.75);
        close(m.late_completion_in_phase, 1.0);
        close(m.late_median_max_abs_ey_in_phase, 0.065);
        close(m.old_completion_in_phase, 0.5);
        close(m.old_completion_before, 1.0);
        // Driving the new plant before learning any of it: recovery 0, the switch drive counted.
        let m = wet_metrics([f, f, f, t, t, t, f, f], 2);
        assert_eq!(
            (m.recovery_tasks, m.switch_completed, m.switch_max_abs_ey),
            (Some(0.0), Some(1.0), Some(0.03))
        );
        // The window must fit in the stream: k = 3 leaves no i with i + 3 <= 7 all completed.
        let m = wet_metrics([f, f, f, f, f, t, t, t], 3);
        assert_eq!(
            (m.recovery_tasks, m.recovery_tasks_censored, m.recovery_samples),
            (None, Some(5.0), None)
        );
    }

    /// Over seeds: the phases in order with their tests, recovery per seed, the baselines on the
    /// judging test, paired comparisons; a stream without phases has no adaptation section.
    #[test]
    fn the_summary_holds_each_phase_over_seeds() {
        let (f, t) = (false, true);
        let seeds: Vec<SeedInput> = (1..=3).map(|s| phased(s, [f, f, f, f, s == 1, t, t, t])).collect();
        let refs: Vec<&SeedInput> = seeds.iter().collect();
        let methods = vec!["naive".to_string(), "agem".to_string()];
        let a = summarise(&refs, &methods, 2).unwrap().unwrap();
        let names: Vec<(&str, Option<&str>)> =
            a.phases.iter().map(|p| (p.name.as_str(), p.test.as_deref())).collect();
        assert_eq!(names, [("dry", None), ("wet", Some("wet"))]);
        let wet = &a.phases[1];
        assert_eq!(wet.first_task_per_seed, [5, 5, 5]);
        assert_eq!(wet.methods["agem"]["recovery_tasks"].per_seed, [Some(1.0), Some(2.0), Some(2.0)]);
        assert_eq!(wet.recovered_per_seed["naive"], [true, true, true]);
        assert_eq!(wet.baselines["mpc"].completed_per_seed, [true, true, true]);
        assert!(
            wet.comparisons
                .iter()
                .any(|c| c.a == "naive" && c.b == "agem" && c.metric == "recovery_tasks_censored")
        );
        assert!(wet.comparisons.iter().any(|c| c.a == "agem" && c.b == "mpc"));
        assert!(a.to_markdown().contains("### Phase 2 `wet` (from task 5; judged on wet)"));
        // The first phase: recovery from the first test (the evaluation completes from task 1).
        assert_eq!(a.phases[0].methods["agem"]["recovery_tasks"].per_seed, [Some(1.0); 3]);
        let plain: Vec<SeedInput> = (1..=2).map(|s| seed(s, 8, 1.0)).collect();
        assert_eq!(summarise(&plain.iter().collect::<Vec<_>>(), &methods, 2).unwrap(), None);
        // Seeds whose phases differ are refused.
        let mut odd = phased(4, [f; 8]);
        odd.results.phase_tests.insert("wet".into(), None);
        let mixed = [&seeds[0], &odd];
        assert!(summarise(&mixed, &methods, 2).unwrap_err().contains("differ"));
    }
}
