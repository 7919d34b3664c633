//! One experiment run and the folder it writes: collect (or read) the stream, have every method
//! of a [`Plan`] learn it beside the baselines, and write `results.json` (deterministic),
//! `timing.json` (wall clock), the CSVs for plotting and the traces of the evaluation episode
//! after one task. `lpt experiment` runs one, `lpt reproduce` one per seed.

use anyhow::Context;
use lpt_base::files::write_atomic;
use lpt_collect::task_files::read_stream;
use lpt_collect::tasks::{TaskStream, collect};
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_sim::episode::EpisodeMetrics;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Mutex;

use crate::baselines::{Baseline, files_json};
use crate::experiment::{MethodResult, MethodTiming, results_json, run_method_observed};
use crate::trace::{self, ControllerTrace};

/// What [`run_experiment`] reports while it runs (called from its worker threads).
pub trait Progress: Sync {
    /// The stream is collected: `tasks` tasks to learn for each of `methods`.
    fn started(&self, tasks: usize, methods: &[Method]);
    /// Method number `i` (in `methods` order) has learned and evaluated one more task.
    fn task_done(&self, i: usize);
    /// Method number `i` is done.
    fn method_done(&self, i: usize);
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {
    fn started(&self, _: usize, _: &[Method]) {}
    fn task_done(&self, _: usize) {}
    fn method_done(&self, _: usize) {}
}

/// What to run and where to write it.
pub struct Plan<'a> {
    pub methods: &'a [Method],
    /// PP, MPC and any policy files ([`crate::baselines::baselines`]).
    pub baselines: &'a [Baseline],
    /// A collection written by `lpt collect`, instead of collecting.
    pub tasks_dir: Option<&'a Path>,
    pub out: &'a Path,
    /// 1-based task after which the traces are written (clamped).
    pub trace_task: usize,
}

/// What an experiment computed (also on disk in `Plan::out`).
pub struct Outcome {
    pub stream: TaskStream,
    pub results: Vec<MethodResult>,
    pub baselines: Vec<(String, EpisodeMetrics)>,
    /// Per baseline, its drive on each further test (by test name).
    pub baseline_tests: Vec<(String, Vec<(String, EpisodeMetrics)>)>,
    /// The text of `results.json`.
    pub results_text: String,
}

impl Outcome {
    /// A warning per method whose memory departed from its data ([`memory_warning`]).
    pub fn warnings(&self) -> Vec<String> {
        self.results.iter().filter_map(memory_warning).collect()
    }
}

/// The body of `lpt experiment`: collect (or read) the stream, run every method of the plan
/// (in parallel on the current rayon pool) with the baselines, and write the folder:
/// `timing.json`, the CSVs, `trace_task_K.csv`, and last, atomically, `results.json` (a stale one
/// is removed first, so a folder with a results.json is always complete).
pub fn run_experiment(world: &World, plan: &Plan, progress: &dyn Progress) -> anyhow::Result<Outcome> {
    let t_start = std::time::Instant::now();
    let seed = world.scenario.seed;
    let methods = plan.methods;
    let t0 = std::time::Instant::now();
    let stream = match plan.tasks_dir {
        Some(dir) => read_stream(dir)?,
        None => collect(world, true),
    };
    let collect_seconds = t0.elapsed().as_secs_f64();
    anyhow::ensure!(!stream.tasks.is_empty(), "the task stream has no kept task");
    let tasks = &stream.tasks;
    let baselines: Vec<(String, EpisodeMetrics)> = plan
        .baselines
        .iter()
        .map(|b| world.evaluate_baseline(&b.spec).map(|m| (b.key.clone(), m)))
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;
    let baseline_tests: Vec<(String, Vec<(String, EpisodeMetrics)>)> = plan
        .baselines
        .iter()
        .map(|b| world.evaluate_baseline_tests(&b.spec).map(|m| (b.key.clone(), m)))
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;
    let trace_k = trace::clamp_task(plan.trace_task, tasks.len());
    let mut traces = trace::baseline_traces(world, plan.baselines).map_err(anyhow::Error::msg)?;

    progress.started(tasks.len(), methods);
    type Run = (MethodResult, MethodTiming, Option<Result<ControllerTrace, String>>);
    // Costliest method first, so the cores finish together; results come back in `methods`'
    // order (the schedule changes no number).
    let order = Method::start_order(methods);
    let mut scheduled: Vec<(usize, Run)> = order
        .par_iter()
        .filter_map(|&i| methods.get(i).map(|m| (i, m)))
        .map(|(i, m)| {
            let policy_trace = Mutex::new(None);
            let (r, _, t) = run_method_observed(world, tasks, *m, seed, &|k, learner| {
                if k + 1 == trace_k {
                    *policy_trace.lock().unwrap_or_else(|e| e.into_inner()) =
                        Some(trace::policy_trace(world, learner));
                }
                progress.task_done(i);
            });
            progress.method_done(i);
            (i, (r, t, policy_trace.into_inner().unwrap_or_else(|e| e.into_inner())))
        })
        .collect();
    scheduled.sort_by_key(|(i, _)| *i);
    let runs: Vec<Run> = scheduled.into_iter().map(|(_, run)| run).collect();
    for (r, _, tr) in &runs {
        let tr =
            tr.clone().with_context(|| format!("{}: no policy after task {trace_k}", r.method.name()))?;
        traces.push(tr.map_err(anyhow::Error::msg)?);
    }
    let results: Vec<MethodResult> = runs.iter().map(|(r, _, _)| r.clone()).collect();

    let out = plan.out;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let results_path = out.join("results.json");
    if results_path.exists() {
        std::fs::remove_file(&results_path)
            .with_context(|| format!("{}: cannot remove the old file", results_path.display()))?;
    }
    let mut doc = results_json(&world.scenario.name, seed, &results, &baselines);
    #[expect(clippy::expect_used, reason = "results_json builds an object")]
    let fields = doc.as_object_mut().expect("results_json is an object");
    fields.insert("scenario_hash".into(), world.scenario.seedless_hash().into());
    fields.insert("tasks".into(), tasks.len().into());
    fields.insert("methods_list".into(), methods.iter().map(|m| m.name()).collect::<Vec<_>>().into());
    if plan.baselines.iter().any(|b| b.file.is_some()) {
        fields.insert("baseline_files".into(), files_json(plan.baselines));
    }
    if tasks.iter().any(|t| t.run.phase.is_some()) {
        let phases: Vec<Option<&str>> =
            tasks.iter().map(|t| t.run.phase.as_ref().map(|p| p.name.as_str())).collect();
        fields.insert("task_phases".into(), serde_json::to_value(phases)?);
        // What recovery after a switch is counted in: training samples and seconds driven.
        let samples: Vec<usize> = tasks.iter().map(|t| t.train.samples.len()).collect();
        let period = world.scenario.simulation.control_period;
        let seconds: Vec<f64> =
            tasks.iter().map(|t| (t.train.samples.len() + t.test.samples.len()) as f64 * period).collect();
        fields.insert("task_samples".into(), samples.into());
        fields.insert("task_seconds".into(), seconds.into());
        // Each phase's judging test (`null`: the evaluation), in the scenario's order.
        let judged: serde_json::Map<String, serde_json::Value> =
            world.scenario.tasks.phases.iter().map(|p| (p.name.clone(), p.test.clone().into())).collect();
        fields.insert("phase_tests".into(), judged.into());
    }
    if let Some(models) = mpc_models_json(&world.scenario.mpc) {
        fields.insert("mpc_models".into(), models);
    }
    if !world.tests.is_empty() {
        let names: Vec<String> = world.tests.iter().map(|t| t.name.clone()).collect();
        fields.insert("tests_list".into(), names.clone().into());
        for (r, name) in results.iter().zip(methods) {
            if let Some(m) = fields.get_mut("methods").and_then(|m| m.get_mut(name.name())) {
                m["tests"] = r.tests_json(&names);
            }
        }
        let by_baseline: serde_json::Map<String, serde_json::Value> = baseline_tests
            .iter()
            .map(|(b, tests)| {
                let t: serde_json::Map<String, serde_json::Value> = tests
                    .iter()
                    .map(|(n, m)| Ok((n.clone(), serde_json::to_value(m)?)))
                    .collect::<serde_json::Result<_>>()?;
                Ok((b.clone(), serde_json::Value::Object(t)))
            })
            .collect::<serde_json::Result<_>>()?;
        fields.insert("baseline_tests".into(), by_baseline.into());
    }
    let text = serde_json::to_string_pretty(&doc)? + "\n";
    let mut timing = serde_json::Map::new();
    for (r, t, _) in &runs {
        timing.insert(r.method.name().into(), serde_json::to_value(t)?);
    }
    let timing = serde_json::json!({
        "collect_seconds": collect_seconds,
        "methods": timing,
        "total_seconds": t_start.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
    });
    write(&out.join("timing.json"), &(serde_json::to_string_pretty(&timing)? + "\n"))?;
    write_csvs(out, &results, &baselines)?;
    write_atomic(&out.join(trace::file_name(trace_k)), trace::to_csv(&traces).as_bytes())
        .map_err(anyhow::Error::msg)?;
    write_atomic(&results_path, text.as_bytes()).map_err(anyhow::Error::msg)?;
    Ok(Outcome { stream, results, baselines, baseline_tests, results_text: text })
}

/// The warning of a memory whose `|a|` departs from its data's
/// ([`lpt_learn::memory::diagnostics`]), if it did after some task.
pub fn memory_warning(r: &MethodResult) -> Option<String> {
    let (k, [two, low], n) = r.memory_departure()?;
    Some(format!(
        "{}: the memory's |a| departs from its data's after task {} (KS D two-sided {two:.2}, memory < data {low:.2}; the limit {}; after {n} of {} tasks): \
         see methods.{}.memory in results.json",
        r.method.name(),
        k + 1,
        lpt_learn::memory::diagnostics::DEPARTS_KS,
        r.memory.len(),
        r.method.name()
    ))
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}

/// `B.csv` (B_k per method), `closed_loop.csv`, and `b_METHOD.csv` (the matrix).
fn write_csvs(
    dir: &Path,
    results: &[MethodResult],
    baselines: &[(String, EpisodeMetrics)],
) -> anyhow::Result<()> {
    let t = results.first().map_or(0, |r| r.b.len());
    let mut b = String::from("k");
    for r in results {
        write!(b, ",{}", r.method.name())?;
    }
    b.push('\n');
    for k in 0..t {
        write!(b, "{}", k + 1)?;
        for r in results {
            write!(b, ",{}", r.b.average_mse(k))?;
        }
        b.push('\n');
    }
    write(&dir.join("B.csv"), &b)?;
    let mut cl =
        String::from("method,task,completed,mean_abs_ey,max_abs_ey,rms_ey,mean_abs_steer_rate,coverage\n");
    for r in results {
        for c in &r.closed_loop {
            let m = &c.metrics;
            writeln!(
                cl,
                "{},{},{},{},{},{},{},{}",
                r.method.name(),
                c.task + 1,
                m.completed,
                m.mean_abs_ey,
                m.max_abs_ey,
                m.rms_ey,
                m.mean_abs_steer_rate,
                c.coverage.map_or(String::new(), |v| v.to_string())
            )?;
        }
    }
    // Baselines learn nothing: their coverage is empty.
    for (name, m) in baselines {
        writeln!(
            cl,
            "{name},,{},{},{},{},{},",
            m.completed, m.mean_abs_ey, m.max_abs_ey, m.rms_ey, m.mean_abs_steer_rate
        )?;
    }
    write(&dir.join("closed_loop.csv"), &cl)?;
    for r in results {
        let mut m = String::new();
        for row in r.b.rows() {
            let cells: Vec<String> = row.iter().map(|x| x.to_string()).collect();
            m.push_str(&cells.join(","));
            m.push('\n');
        }
        write(&dir.join(format!("b_{}.csv", r.method.name())), &m)?;
    }
    Ok(())
}

/// The further tests as `lpt experiment` prints them at the end: each controller's drive (for a method, after the last
/// task) on each test.
pub fn tests_summary(
    world: &World,
    results: &[MethodResult],
    baseline_tests: &[(String, Vec<(String, EpisodeMetrics)>)],
) -> String {
    let mut s = String::new();
    let drive = |m: &EpisodeMetrics| match &m.failure {
        None => format!("{:.3}", m.max_abs_ey),
        Some(f) => format!("failed ({f})"),
    };
    for (i, t) in world.tests.iter().enumerate() {
        let _ = write!(s, "test {}:", t.name);
        for r in results {
            let last = r.tests.last().and_then(|x| x.get(i));
            let _ = write!(s, " {} {}", r.method.name(), last.map_or("-".into(), |c| drive(&c.metrics)));
        }
        for (b, tests) in baseline_tests {
            let _ = write!(s, " | {b} {}", tests.get(i).map_or("-".into(), |(_, m)| drive(m)));
        }
        s.push('\n');
    }
    s
}

/// The table `lpt experiment` prints at the end.
pub fn summary(
    stream: &lpt_collect::tasks::TaskStream,
    results: &[MethodResult],
    baselines: &[(String, EpisodeMetrics)],
) -> String {
    let t = stream.tasks.len();
    let mut s =
        format!("experiment: {} runs, {t} tasks ({} dropped)\n", stream.runs.len(), stream.runs.len() - t);
    // The first column fits the longest name (a policy file's `onnx:NAME` can be long).
    let w = results
        .iter()
        .map(|r| r.method.name().len())
        .chain(baselines.iter().map(|b| b.0.len()))
        .fold(9, usize::max);
    let _ = writeln!(
        s,
        "{:<w$} {:>11} {:>11} {:>11} {:>11} {:>10} {:>12}",
        "method", "B_final", "BWT_final", "F_final", "max|e_y|", "completed", "best max|e_y|"
    );
    for r in results {
        let k = t - 1;
        let last = r.closed_loop.last().map(|c| &c.metrics);
        let done = r.closed_loop.iter().filter(|c| c.metrics.completed).count();
        let best = r
            .closed_loop
            .iter()
            .filter(|c| c.metrics.completed)
            .map(|c| c.metrics.max_abs_ey)
            .fold(f64::INFINITY, f64::min);
        let _ = writeln!(
            s,
            "{:<w$} {:>11.3e} {:>11.3e} {:>11.3e} {:>11} {:>6}/{:<3} {:>12.3}",
            r.method.name(),
            r.b.average_mse(k),
            r.b.backward_transfer(k).unwrap_or(0.0),
            r.b.forgetting(k).unwrap_or(0.0),
            last.map_or("-".into(), |m| if m.completed {
                format!("{:.3}", m.max_abs_ey)
            } else {
                "failed".into()
            }),
            done,
            t,
            best
        );
    }
    for (name, m) in baselines {
        let _ = writeln!(
            s,
            "{name:<w$} {:>11} {:>11} {:>11} {:>11} {:>10}",
            "-",
            "-",
            "-",
            if m.completed { format!("{:.3}", m.max_abs_ey) } else { "failed".into() },
            if m.completed { "yes" } else { "no" }
        );
    }
    for r in results {
        for d in &r.stats.diverged {
            let _ = writeln!(s, "{}: learning diverged on {d}; kept the last good weights", r.method.name());
        }
    }
    s
}

/// `mpc_models` of `results.json`: which car each MPC planned on (`{"baseline": "nominal",
/// "collect": "true"}`), written only when one of them is not the true car, so the files of
/// every scenario without `mpc.model` stay as they were.
pub fn mpc_models_json(mpc: &lpt_sim::control::mpc::MpcConfig) -> Option<serde_json::Value> {
    (!mpc.both_true()).then(
        || serde_json::json!({ "baseline": mpc.model.label(), "collect": mpc.collecting_model().label() }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_sim::control::mpc::{MpcConfig, MpcModel};

    #[test]
    fn results_name_the_mpc_models_only_when_one_is_stale() {
        let truth = lpt_scenario::Scenario::quick().mpc;
        assert_eq!(mpc_models_json(&truth), None);
        let nominal = MpcConfig { model: MpcModel::Nominal, ..truth.clone() };
        assert_eq!(
            mpc_models_json(&nominal),
            Some(serde_json::json!({ "baseline": "nominal", "collect": "nominal" }))
        );
        let collect = MpcConfig { collect_model: Some(MpcModel::Preset("paper".into())), ..truth };
        assert_eq!(
            mpc_models_json(&collect),
            Some(serde_json::json!({ "baseline": "true", "collect": "nominal:paper" }))
        );
    }
}
