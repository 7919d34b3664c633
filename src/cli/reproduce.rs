//! `lpt reproduce`: the experiment over many seeds, each an `lpt experiment` in `OUT/seed_N/`,
//! run in parallel on a pool of `--jobs` threads, resumable, then summarised (`summary.json`,
//! `summary.md`) and drawn (Fig. 3-5). `--merge` summarises seed folders produced anywhere.

use super::experiment::{draw_target, methods_of};
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lpt_base::files::write_atomic;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_study::baselines::{Baseline, baselines};
use lpt_study::run::{Plan, Progress, run_experiment};
use lpt_study::summary::{LATE_TASK, SeedInput, SeedResults, parse_timing, summarise_with};
use lpt_study::trace;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ReproduceArgs {
    /// Scenario file (or a built-in name, see `lpt scenario check --help`); default: paper. With --merge it is only
    /// used to recompute a missing Fig. 5 trace (when its hash matches the folders').
    #[arg(long)]
    pub scenario: Option<String>,
    /// Seeds 1..=N (default 10).
    #[arg(long, value_name = "N", conflicts_with = "seed_list")]
    pub seeds: Option<u64>,
    /// Comma-separated seeds, e.g. `1,2,7`.
    #[arg(long, value_name = "LIST")]
    pub seed_list: Option<String>,
    /// Comma-separated methods; default: the scenario's `learner.methods`.
    #[arg(long, help = super::experiment::methods_help())]
    pub methods: Option<String>,
    /// A further fixed baseline driven on every seed beside PP and MPC: an MPC variant
    /// `mpc:MODEL` (`mpc:adaptive`, `mpc:true`, `mpc:nominal`) or a policy from a file,
    /// `onnx:FILE` or `safetensors:FILE` (repeatable).
    #[arg(long, value_name = "CONTROLLER", conflicts_with = "merge")]
    pub baseline: Vec<String>,
    /// Threads of the pool that runs the seeds and, inside them, the methods (default: cores).
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Fig. 5 shows the traces after this 1-based task (clamped to the last task).
    #[arg(long, value_name = "K", default_value_t = LATE_TASK)]
    pub fig5_task: usize,
    /// Fig. 5 is drawn for this seed (default: the smallest).
    #[arg(long, value_name = "S")]
    pub fig5_seed: Option<u64>,
    /// Summarise existing folders instead of computing: each a seed folder (with results.json)
    /// or a folder of seed_* folders.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["seeds", "seed_list", "methods", "jobs"])]
    pub merge: Vec<PathBuf>,
    /// Output folder (seed folders, summary, figures).
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Phased scenarios: a phase has recovered at the first test that completes with the next
    /// K (summary.json `adaptation`; see docs/results.md, "Adaptation").
    #[arg(long, value_name = "K", default_value_t = lpt_study::adaptation::DEFAULT_RECOVERY_WINDOW)]
    pub recovery_window: usize,
}

pub fn run(a: ReproduceArgs) -> anyhow::Result<()> {
    if a.merge.is_empty() { compute(&a) } else { merge(&a) }
}

/// The seeds of `--seed-list` (comma-separated whole numbers, no repeats) or `--seeds N`
/// (1..=N); default 1..=10.
pub fn seed_list(seeds: Option<u64>, list: Option<&str>) -> anyhow::Result<Vec<u64>> {
    if let Some(text) = list {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim) {
            if part.is_empty() {
                continue;
            }
            let s: u64 = part
                .parse()
                .map_err(|_| anyhow::anyhow!("--seed-list: `{part}` is not a seed (a whole number >= 0)"))?;
            if out.contains(&s) {
                bail!("--seed-list: seed {s} listed twice");
            }
            out.push(s);
        }
        anyhow::ensure!(!out.is_empty(), "--seed-list: no seed given");
        return Ok(out);
    }
    let n = seeds.unwrap_or(10);
    anyhow::ensure!(n >= 1, "--seeds: must be at least 1");
    Ok((1..=n).collect())
}

/// Why a seed folder cannot be reused (or `Ok` when it can): it must be complete for
/// `methods` and have driven the same bytes of every policy-file baseline.
fn check_reusable(
    dir: &Path,
    seed: u64,
    hash: &str,
    methods: &[String],
    baselines: &[Baseline],
) -> Result<(), String> {
    let path = dir.join("results.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read results.json ({e})"))?;
    let r = SeedResults::parse(&text).map_err(|e| format!("results.json is damaged ({e})"))?;
    if r.seed != seed {
        return Err(format!("results.json is for seed {}", r.seed));
    }
    if r.scenario_hash != hash {
        return Err(format!(
            "results.json is for another scenario (hash {}, expected {hash})",
            r.scenario_hash
        ));
    }
    r.check_complete(methods).map_err(|e| format!("results.json is incomplete ({e})"))?;
    for b in baselines {
        let Some(want) = &b.file else { continue };
        match r.baseline_files.get(&b.key) {
            None => return Err(format!("results.json has no baseline `{}`", b.key)),
            Some(had) if (had.bytes, &had.fnv1a64) != (want.bytes, &want.fnv1a64) => {
                return Err(format!("baseline `{}` was another file ({})", b.key, had.path));
            }
            Some(_) => {}
        }
    }
    Ok(())
}

/// One seed folder's `results.json` (required) and `timing.json` (optional: a warning names
/// what is wrong). Errors name the file.
fn read_seed_folder(dir: &Path) -> anyhow::Result<SeedInput> {
    let path = dir.join("results.json");
    if !path.exists() {
        bail!("{}: no results.json", dir.display());
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let results = SeedResults::parse(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a valid results.json: {e}", path.display()))?;
    let timing_path = dir.join("timing.json");
    let samples_per_second =
        match std::fs::read_to_string(&timing_path).map_err(|e| e.to_string()).and_then(|t| parse_timing(&t))
        {
            Ok(t) => Some(t),
            Err(e) => {
                eprintln!(
                    "warning: {}: {e}; samples/s left out for seed {}",
                    timing_path.display(),
                    results.seed
                );
                None
            }
        };
    Ok(SeedInput { results, samples_per_second })
}

/// The shared bar of all seeds: one step per method and task.
struct SeedProgress<'a> {
    bar: &'a ProgressBar,
}

impl Progress for SeedProgress<'_> {
    fn started(&self, tasks: usize, methods: &[Method]) {
        self.bar.inc_length((tasks * methods.len()) as u64);
    }

    fn task_done(&self, _: usize) {
        self.bar.inc(1);
    }

    fn method_done(&self, _: usize) {}
}

fn compute(a: &ReproduceArgs) -> anyhow::Result<()> {
    let t_start = std::time::Instant::now();
    let base = super::load_scenario(a.scenario.as_deref())?;
    let hash = base.seedless_hash();
    let methods = methods_of(a.methods.as_deref(), &base)?;
    let names: Vec<String> = methods.iter().map(|m| m.name().to_string()).collect();
    let seeds = seed_list(a.seeds, a.seed_list.as_deref())?;
    let baselines = {
        let world = World::new(base.clone()).map_err(anyhow::Error::msg)?;
        baselines(&world, &a.baseline).map_err(anyhow::Error::msg)?
    };
    if let Some(f) = a.fig5_seed {
        anyhow::ensure!(seeds.contains(&f), "--fig5-seed {f}: not among the seeds {seeds:?}");
    }
    let jobs = match a.jobs {
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    anyhow::ensure!(jobs >= 1, "--jobs: must be at least 1");
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create", a.out.display()))?;
    let seed_dir = |s: u64| a.out.join(format!("seed_{s}"));

    let mut todo = Vec::new();
    for &s in &seeds {
        let dir = seed_dir(s);
        if !dir.exists() {
            todo.push(s);
            continue;
        }
        match check_reusable(&dir, s, &hash, &names, &baselines) {
            Ok(()) => eprintln!("seed {s}: reused"),
            Err(why) => {
                eprintln!("seed {s}: {}: {why}; recomputing", dir.display());
                let stale = dir.join("results.json");
                if stale.exists() {
                    std::fs::remove_file(&stale)
                        .with_context(|| format!("{}: cannot remove", stale.display()))?;
                }
                todo.push(s);
            }
        }
    }

    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(jobs).build().context("cannot start the thread pool")?;
    let bar = ProgressBar::with_draw_target(Some(0), draw_target(a.quiet));
    #[expect(clippy::expect_used, reason = "a constant template, used by every run")]
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} method-tasks {elapsed} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("{} seeds", todo.len()));
    let outcomes: Vec<anyhow::Result<()>> = pool.install(|| {
        todo.par_iter()
            .map(|&s| {
                let t0 = std::time::Instant::now();
                let world = World::new(Scenario { seed: s, ..base.clone() }).map_err(anyhow::Error::msg)?;
                let plan = Plan {
                    methods: &methods,
                    baselines: &baselines,
                    tasks_dir: None,
                    out: &seed_dir(s),
                    trace_task: a.fig5_task,
                };
                let outcome = run_experiment(&world, &plan, &SeedProgress { bar: &bar })
                    .with_context(|| format!("seed {s}"))?;
                bar.suspend(|| {
                    for warning in outcome.warnings() {
                        eprintln!("warning: {warning}");
                    }
                    eprintln!("seed {s}: computed in {:.1} s", t0.elapsed().as_secs_f64())
                });
                Ok(())
            })
            .collect()
    });
    bar.finish_and_clear();
    for o in outcomes {
        o?;
    }
    let inputs: Vec<(PathBuf, SeedInput)> = seeds
        .iter()
        .map(|&s| Ok((seed_dir(s), read_seed_folder(&seed_dir(s))?)))
        .collect::<anyhow::Result<_>>()?;
    pool.install(|| finish(a, &inputs, &names, Some(&base)))?;
    outln!(
        "reproduce: {} seeds ({} reused, {} computed) in {:.1} s",
        seeds.len(),
        seeds.len() - todo.len(),
        todo.len(),
        t_start.elapsed().as_secs_f64()
    )?;
    Ok(())
}

/// The seed folders named by `--merge` arguments: a folder with results.json, or every seed_*
/// folder inside one (each must hold a results.json).
fn expand(dirs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for d in dirs {
        if d.join("results.json").exists() {
            out.push(d.clone());
            continue;
        }
        let entries =
            std::fs::read_dir(d).with_context(|| format!("{}: cannot read the folder", d.display()))?;
        let mut subs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("seed_")))
            .collect();
        subs.sort();
        if subs.is_empty() {
            bail!("{}: no results.json and no seed_* folders", d.display());
        }
        out.extend(subs);
    }
    Ok(out)
}

/// A seed folder and what it holds.
pub(super) type SeedFolder = (PathBuf, SeedInput);

/// The seed folders under `dirs` (each a seed folder or a folder of `seed_*` folders), read and
/// checked to be one run: the same scenario hash and methods, no seed twice, every record
/// complete. Returns them with the methods.
pub(super) fn load_run(dirs: &[PathBuf]) -> anyhow::Result<(Vec<SeedFolder>, Vec<String>)> {
    let folders = expand(dirs)?;
    let mut inputs = Vec::new();
    for f in folders {
        let input = read_seed_folder(&f)?;
        inputs.push((f, input));
    }
    let Some((f0, first)) = inputs.first().map(|(f, i)| (f, &i.results)) else {
        bail!("no seed folder found");
    };
    let methods = first.methods_list.clone();
    let set0: BTreeSet<&String> = methods.iter().collect();
    let mut seen: BTreeMap<u64, &Path> = BTreeMap::new();
    for (f, input) in &inputs {
        let r = &input.results;
        if r.scenario_hash != first.scenario_hash {
            bail!(
                "{}: scenario_hash {} differs from {}'s {} (produced with another scenario)",
                f.display(),
                r.scenario_hash,
                f0.display(),
                first.scenario_hash
            );
        }
        let set: BTreeSet<&String> = r.methods_list.iter().collect();
        if set != set0 {
            bail!(
                "{}: methods {:?} differ from {}'s {:?}",
                f.display(),
                r.methods_list,
                f0.display(),
                methods
            );
        }
        if let Some(other) = seen.insert(r.seed, f) {
            bail!("seed {} appears twice: {} and {}", r.seed, other.display(), f.display());
        }
        r.check_complete(&methods)
            .map_err(|e| anyhow::anyhow!("{}: results.json is incomplete: {e}", f.display()))?;
    }
    Ok((inputs, methods))
}

fn merge(a: &ReproduceArgs) -> anyhow::Result<()> {
    let (inputs, methods) = load_run(&a.merge)?;
    let Some(first) = inputs.first().map(|(_, i)| &i.results) else { bail!("no seed folder found") };
    let scenario =
        super::load_scenario(a.scenario.as_deref()).ok().filter(|s| s.seedless_hash() == first.scenario_hash);
    finish(a, &inputs, &methods, scenario.as_ref())?;
    outln!("reproduce --merge: {} seed folders", inputs.len())?;
    Ok(())
}

/// Write the summary and the figures into `a.out`. `scenario` (if known, with the folders'
/// hash) allows recomputing a missing Fig. 5 trace.
fn finish(
    a: &ReproduceArgs,
    inputs: &[(PathBuf, SeedInput)],
    methods: &[String],
    scenario: Option<&Scenario>,
) -> anyhow::Result<()> {
    let seeds: Vec<SeedInput> = inputs.iter().map(|(_, i)| i.clone()).collect();
    let summary = summarise_with(&seeds, methods, a.recovery_window).map_err(anyhow::Error::msg)?;
    let out = &a.out;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    write_atomic(&out.join("summary.json"), json.as_bytes()).map_err(anyhow::Error::msg)?;
    write_atomic(&out.join("summary.md"), summary.to_markdown().as_bytes()).map_err(anyhow::Error::msg)?;
    let mut sorted: Vec<&(PathBuf, SeedInput)> = inputs.iter().collect();
    sorted.sort_by_key(|(_, i)| i.results.seed);
    let seeds: Vec<SeedInput> = sorted.iter().map(|(_, i)| i.clone()).collect();
    lpt_study::report::seeds::fig3(&seeds, methods, &out.join("fig3_average_mse.svg"))?;
    lpt_study::report::seeds::fig4(&seeds, methods, &out.join("fig4_max_deviation.svg"))?;
    let tasks = seeds.iter().map(|s| s.results.tasks).max().unwrap_or(1);
    lpt_study::report::seeds::fig_readiness(
        &summary.readiness,
        methods,
        tasks,
        &out.join("fig_readiness.svg"),
    )?;
    // A phased stream: Fig. 4 on each phase's judging test too, the switches marked.
    for test in summary.adaptation.iter().flat_map(|a| &a.phases).filter_map(|p| p.test.as_deref()) {
        let file = lpt_study::report::seeds::fig4_file(test);
        lpt_study::report::seeds::fig4_on(&seeds, methods, Some(test), &out.join(file))?;
    }
    let Some(fig5_seed) = a.fig5_seed.or(summary.seeds.first().copied()) else {
        bail!("no seed to draw Fig. 5 for");
    };
    let Some((dir, input)) = sorted.iter().map(|(d, i)| (d, i)).find(|(_, i)| i.results.seed == fig5_seed)
    else {
        bail!("--fig5-seed {fig5_seed}: not among the seeds {:?}", summary.seeds);
    };
    let k = trace::clamp_task(a.fig5_task, input.results.tasks);
    match fig5_traces(dir, input, k, methods, scenario)? {
        Ok(mut traces) => {
            traces
                .retain(|t| summary.baselines.contains_key(&t.controller) || methods.contains(&t.controller));
            lpt_study::report::seeds::fig5(&traces, methods, fig5_seed, k, &out.join("fig5_tracking.svg"))?
        }
        Err(why) => eprintln!("fig5: not drawn: {why}"),
    }
    Ok(())
}

/// The traces after task `k` of a seed folder: read `trace_task_K.csv`, or when it is missing
/// or unreadable, recompute them (the seed is deterministic) when the scenario is known and
/// write them into the folder. `Ok(Err(why))` when they cannot be had.
fn fig5_traces(
    dir: &Path,
    input: &SeedInput,
    k: usize,
    methods: &[String],
    scenario: Option<&Scenario>,
) -> anyhow::Result<Result<Vec<trace::ControllerTrace>, String>> {
    let path = dir.join(trace::file_name(k));
    let why = match std::fs::read_to_string(&path) {
        Ok(text) => match trace::parse_csv(&text) {
            Ok(t) => return Ok(Ok(t)),
            Err(e) => format!("{}: {e}", path.display()),
        },
        Err(_) => format!("{} is missing", path.display()),
    };
    let Some(base) = scenario else {
        return Ok(Err(format!(
            "{why} and the scenario with hash {} is not known (pass it with --scenario to recompute)",
            input.results.scenario_hash
        )));
    };
    let seed = input.results.seed;
    eprintln!("fig5: {why}; recomputing the traces of seed {seed} after task {k}");
    let world = World::new(Scenario { seed, ..base.clone() }).map_err(anyhow::Error::msg)?;
    let stream = lpt_collect::tasks::collect(&world, true);
    let methods: Vec<Method> =
        methods.iter().map(|m| Method::parse(m)).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
    let traces =
        trace::traces_after_task(&world, &stream.tasks, &methods, seed, k).map_err(anyhow::Error::msg)?;
    write_atomic(&path, trace::to_csv(&traces).as_bytes()).map_err(anyhow::Error::msg)?;
    Ok(Ok(traces))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_parse_or_say_why_not() {
        assert_eq!(seed_list(None, None).unwrap(), (1..=10).collect::<Vec<_>>());
        assert_eq!(seed_list(Some(3), None).unwrap(), vec![1, 2, 3]);
        assert_eq!(seed_list(None, Some("7, 3,1")).unwrap(), vec![7, 3, 1]);
        let err = seed_list(None, Some("1,x")).unwrap_err().to_string();
        assert!(err.contains("`x` is not a seed"), "{err}");
        assert!(seed_list(None, Some(" , ")).unwrap_err().to_string().contains("no seed"));
        assert!(seed_list(None, Some("2,2")).unwrap_err().to_string().contains("twice"));
        assert!(seed_list(Some(0), None).is_err());
    }
}
