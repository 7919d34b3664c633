//! `lpt experiment`: the paper's protocol for several methods, with baselines, written to a
//! folder (`results.json` deterministic, `timing.json` wall clock, CSVs for plotting).

use crate::learn::experiment::{MethodResult, MethodTiming, results_json, run_method};
use crate::learn::strategy::Method;
use crate::learn::task_files::read_stream;
use crate::learn::tasks::collect;
use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ExperimentArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Comma-separated methods (naive, agem, agem-me, gem, replay, ewc, joint); default: the
    /// scenario's `learner.methods`.
    #[arg(long)]
    pub methods: Option<String>,
    /// Reuse a collection written by `lpt collect` instead of collecting.
    #[arg(long, value_name = "DIR")]
    pub tasks: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Also print results.json on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(a: ExperimentArgs) -> anyhow::Result<()> {
    let t_start = std::time::Instant::now();
    let world = a.scenario.world()?;
    let seed = world.scenario.seed;
    let methods = match &a.methods {
        Some(text) => Method::parse_list(text),
        None => Method::parse_list(&world.scenario.learner.methods.join(",")),
    }
    .map_err(anyhow::Error::msg)?;
    let t0 = std::time::Instant::now();
    let stream = match &a.tasks {
        Some(dir) => read_stream(dir)?,
        None => collect(&world, true),
    };
    let collect_seconds = t0.elapsed().as_secs_f64();
    anyhow::ensure!(!stream.tasks.is_empty(), "the task stream has no kept task");
    let tasks = &stream.tasks;
    let baselines: Vec<(String, crate::episode::EpisodeMetrics)> = ["pp", "mpc"]
        .iter()
        .map(|n| world.evaluate_baseline(n).map(|m| (n.to_string(), m)))
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;

    let multi = MultiProgress::with_draw_target(if a.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    let style = ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} tasks {elapsed}")
        .expect("valid template")
        .progress_chars("=> ");
    let bars: Vec<ProgressBar> = methods
        .iter()
        .map(|m| {
            let b = multi.add(ProgressBar::new(tasks.len() as u64));
            b.set_style(style.clone());
            b.set_prefix(m.name());
            b
        })
        .collect();
    let runs: Vec<(MethodResult, MethodTiming)> = methods
        .par_iter()
        .zip(bars.par_iter())
        .map(|(m, bar)| {
            let (r, _, t) = run_method(&world, tasks, *m, seed, &|_| bar.inc(1));
            bar.finish();
            (r, t)
        })
        .collect();
    let results: Vec<MethodResult> = runs.iter().map(|(r, _)| r.clone()).collect();

    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create", a.out.display()))?;
    let doc = results_json(&world.scenario.name, seed, &results, &baselines);
    let text = serde_json::to_string_pretty(&doc)? + "\n";
    write(&a.out.join("results.json"), &text)?;
    let mut timing = serde_json::Map::new();
    for (r, t) in &runs {
        timing.insert(r.method.name().into(), serde_json::to_value(t)?);
    }
    let timing = serde_json::json!({
        "collect_seconds": collect_seconds,
        "methods": timing,
        "total_seconds": t_start.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
    });
    write(&a.out.join("timing.json"), &(serde_json::to_string_pretty(&timing)? + "\n"))?;
    write_csvs(&a.out, &results, &baselines)?;
    if a.json {
        print!("{text}");
    }
    eprint!("{}", summary(&stream, &results, &baselines));
    Ok(())
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}

/// `B.csv` (B_k per method), `closed_loop.csv`, and `b_METHOD.csv` (the matrix).
fn write_csvs(
    dir: &Path,
    results: &[MethodResult],
    baselines: &[(String, crate::episode::EpisodeMetrics)],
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

/// The table printed at the end.
fn summary(
    stream: &crate::learn::tasks::TaskStream,
    results: &[MethodResult],
    baselines: &[(String, crate::episode::EpisodeMetrics)],
) -> String {
    let t = stream.tasks.len();
    let mut s =
        format!("experiment: {} runs, {t} tasks ({} dropped)\n", stream.runs.len(), stream.runs.len() - t);
    let _ = writeln!(
        s,
        "{:<9} {:>11} {:>11} {:>11} {:>11} {:>10} {:>12}",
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
            "{:<9} {:>11.3e} {:>11.3e} {:>11.3e} {:>11} {:>6}/{:<3} {:>12.3}",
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
            "{name:<9} {:>11} {:>11} {:>11} {:>11} {:>10}",
            "-",
            "-",
            "-",
            if m.completed { format!("{:.3}", m.max_abs_ey) } else { "failed".into() },
            if m.completed { "yes" } else { "no" }
        );
    }
    s
}
