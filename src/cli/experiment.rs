//! `lpt experiment`: the paper's protocol for several methods, with baselines, written to a
//! folder ([`lpt_study::run`] is the body, shared with `lpt reproduce`), with progress bars and
//! the summary tables on stderr.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_study::baselines::baselines;
use lpt_study::run::{Plan, Progress, run_experiment, summary, tests_summary};
use std::path::PathBuf;
use std::sync::OnceLock;

/// The help of `--methods`: every method the registry knows, by name.
pub fn methods_help() -> String {
    format!(
        "Comma-separated methods ({}); default: the scenario's `learner.methods`",
        lpt_learn::strategy::Method::names()
    )
}

#[derive(clap::Args, Debug)]
pub struct ExperimentArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Comma-separated methods (the registry's: see `lpt_learn::strategy::Method::all`);
    /// default: the scenario's `learner.methods`.
    #[arg(long, help = methods_help())]
    pub methods: Option<String>,
    /// Reuse a collection written by `lpt collect` instead of collecting.
    #[arg(long, value_name = "DIR")]
    pub tasks: Option<PathBuf>,
    /// Write `trace_task_K.csv`: the evaluation episode of PP, MPC and every policy after task K
    /// (1-based, clamped to the number of tasks).
    #[arg(long, value_name = "K", default_value_t = lpt_study::summary::LATE_TASK)]
    pub trace_task: usize,
    /// A further fixed baseline beside PP and MPC, on the same tests: an MPC variant
    /// `mpc:MODEL` (`mpc:adaptive`, `mpc:true`, `mpc:nominal`) or a policy from a file,
    /// `onnx:FILE` or `safetensors:FILE` (repeatable).
    #[arg(long, value_name = "CONTROLLER")]
    pub baseline: Vec<String>,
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
    let world = a.scenario.world()?;
    let methods = methods_of(a.methods.as_deref(), &world.scenario)?;
    let baselines = baselines(&world, &a.baseline).map_err(anyhow::Error::msg)?;
    let plan = Plan {
        methods: &methods,
        baselines: &baselines,
        tasks_dir: a.tasks.as_deref(),
        out: &a.out,
        trace_task: a.trace_task,
    };
    let bars = Bars { multi: MultiProgress::with_draw_target(draw_target(a.quiet)), bars: OnceLock::new() };
    let outcome = run_experiment(&world, &plan, &bars)?;
    for warning in outcome.warnings() {
        eprintln!("warning: {warning}");
    }
    if a.json {
        out!("{}", outcome.results_text)?;
    }
    eprint!("{}", summary(&outcome.stream, &outcome.results, &outcome.baselines));
    eprint!("{}", tests_summary(&world, &outcome.results, &outcome.baseline_tests));
    Ok(())
}

/// The methods of `--methods TEXT`, or the scenario's `learner.methods` without it.
pub fn methods_of(text: Option<&str>, scenario: &Scenario) -> anyhow::Result<Vec<Method>> {
    match text {
        Some(text) => Method::parse_list(text),
        None => Method::parse_list(&scenario.learner.methods.join(",")),
    }
    .map_err(|e| anyhow::anyhow!("--methods: {e}"))
}

/// Progress bars on stderr, or hidden.
pub fn draw_target(quiet: bool) -> ProgressDrawTarget {
    if quiet { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() }
}

/// One bar per method (`lpt experiment`).
struct Bars {
    multi: MultiProgress,
    bars: OnceLock<Vec<ProgressBar>>,
}

impl Progress for Bars {
    fn started(&self, tasks: usize, methods: &[Method]) {
        #[expect(clippy::expect_used, reason = "a constant template, used by every run")]
        let style = ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} tasks {elapsed}")
            .expect("valid template")
            .progress_chars("=> ");
        let bars = methods
            .iter()
            .map(|m| {
                let b = self.multi.add(ProgressBar::new(tasks as u64));
                b.set_style(style.clone());
                b.set_prefix(m.name());
                b
            })
            .collect();
        let _ = self.bars.set(bars);
    }

    fn task_done(&self, i: usize) {
        if let Some(b) = self.bars.get().and_then(|b| b.get(i)) {
            b.inc(1);
        }
    }

    fn method_done(&self, i: usize) {
        if let Some(b) = self.bars.get().and_then(|b| b.get(i)) {
            b.finish();
        }
    }
}
