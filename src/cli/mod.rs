//! Command-line interface: `lpt track`, `lpt sim`, `lpt scenario check`, ...
//!
//! Each subcommand lives in its own file; this one holds the argument definitions and the
//! dispatch. Errors print `error: ...` on stderr and exit with code 1 (usage errors: 2; a run
//! ended by Ctrl-C: 130).
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

/// `println!` that gives an error (`cannot write to standard output: ...`) instead of a
/// panic when standard output cannot be written (a full disk, a closed descriptor; a closed
/// pipe ends the process by SIGPIPE first, see `end_quietly_on_closed_pipe`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err(crate::cli::stdout_error)
    }};
}

/// [`outln!`] without the newline.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut stdout = std::io::stdout().lock();
        write!(stdout, $($arg)*).and_then(|()| stdout.flush()).map_err(crate::cli::stdout_error)
    }};
}

mod autopsy;
mod collect;
mod compare;
mod experiment;
mod export;
mod handling;
mod memory;
mod plot;
mod reproduce;
mod run;
mod scenario_check;
mod scenario_import;
mod sim;
pub mod track;
mod tui;
mod tyre;

use clap::{Parser, Subcommand};
use lpt_scenario::Scenario;
use std::path::Path;

#[derive(Parser, Debug)]
#[command(name = "lpt", version, about = "Life-long path-tracking workbench (Gong et al.)")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Drive one section closed loop with a baseline controller and print the tracking metrics.
    Track(track::TrackArgs),
    /// Run the plant open loop with a steering profile and write its states as CSV.
    Sim(sim::SimArgs),
    /// A scenario's tyres: Fy against slip angle at several loads, Ky and mu against load.
    Tyre(tyre::TyreArgs),
    /// The steady-state handling diagram of a scenario's car (and presets) at one speed.
    Handling(handling::HandlingArgs),
    /// Drive the task stream with MPC and write tasks.json plus per-task CSVs.
    Collect(collect::CollectArgs),
    /// Run the continual-learning protocol for several methods and write results.json.
    Experiment(experiment::ExperimentArgs),
    /// The experiment over many seeds (in parallel, resumable) with a summary and figures, or
    /// `--merge` of seed folders produced anywhere.
    Reproduce(reproduce::ReproduceArgs),
    /// Why a closed-loop test of a results folder went as it did: the window before the
    /// failure (or peak), the MPC's command from the same states, the nearest experience, what
    /// each earlier policy knew there, and a verdict.
    Autopsy(autopsy::AutopsyArgs),
    /// Two reproduce runs paired by seed: per method and metric, both means, the median
    /// difference and the exact Wilcoxon signed-rank test (e.g. two settings on the same seeds).
    Compare(compare::CompareArgs),
    /// Execute a workbench script headless: one command per line (collect, learn, evaluate,
    /// method, controller, episode, tick, run, stop, car, save, load, assert, export, autopsy; `#` comments).
    Run(run::RunArgs),
    /// The interactive terminal workbench (also what `lpt` with no arguments opens).
    Tui(tui::TuiArgs),
    /// Export the episodic memory of a save as CSV (entries and decision log).
    Memory(memory::MemoryArgs),
    /// SVG figures (B_k, closed-loop max |e_y|) of an experiment folder.
    Plot(plot::PlotArgs),
    /// Export a learned policy of a save as ONNX or safetensors.
    Export(export::ExportArgs),
    /// Scenario files.
    Scenario {
        #[command(subcommand)]
        action: ScenarioAction,
    },
}

#[derive(Subcommand, Debug)]
pub enum ScenarioAction {
    /// Validate a scenario file and print a summary.
    Check {
        /// Scenario file (or a built-in name: `paper`, `paper-strict`, `paper-highest-eval`, `paper-strict-highest-eval`, each also `-linear`, `quick`, `quick-linear`, `adapt-wet`, `adapt-load`, each also `-control` and `-alone`).
        file: String,
    },
    /// Print a built-in scenario's TOML (to start a file of your own from it).
    Show {
        /// A built-in name (`lpt scenario check` lists them).
        name: String,
    },
    /// Write a complete scenario (the paper's settings) from a road file, with sections
    /// proposed from curvature.
    Import(scenario_import::ImportArgs),
}

/// Entry point; returns the process exit code.
pub fn main() -> i32 {
    end_quietly_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) if e.downcast_ref::<run::Interrupted>().is_some() => {
            eprintln!("{e:#}");
            run::INTERRUPTED_EXIT
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    }
}

/// Restore the default action of `SIGPIPE` (end the process), which the Rust runtime sets to
/// "ignore": then `lpt ... | head` ends like any Unix filter when the reader goes away, instead
/// of panicking in the next `println!`. A file being written is left as on any kill: saves
/// and outputs are written to a temporary file and renamed, so nothing complete is lost.
fn end_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: `signal` with `SIG_DFL` installs no handler code; it runs first thing in `main`,
    // before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The error of a failed write to standard output.
fn stdout_error(e: std::io::Error) -> anyhow::Error {
    anyhow::anyhow!("cannot write to standard output: {e}")
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => tui::run(tui::TuiArgs::default()),
        Some(Command::Tui(a)) => tui::run(a),
        Some(Command::Track(a)) => track::run(a),
        Some(Command::Sim(a)) => sim::run(a),
        Some(Command::Tyre(a)) => tyre::run(a),
        Some(Command::Handling(a)) => handling::run(a),
        Some(Command::Collect(a)) => collect::run(a),
        Some(Command::Experiment(a)) => experiment::run(a),
        Some(Command::Plot(a)) => plot::run(a),
        Some(Command::Export(a)) => export::run(a),
        Some(Command::Reproduce(a)) => reproduce::run(a),
        Some(Command::Compare(a)) => compare::run(a),
        Some(Command::Autopsy(a)) => autopsy::run(a),
        Some(Command::Run(a)) => run::run(a),
        Some(Command::Memory(a)) => memory::run(a),
        Some(Command::Scenario { action: ScenarioAction::Check { file } }) => scenario_check::run(&file),
        Some(Command::Scenario { action: ScenarioAction::Import(a) }) => scenario_import::run(a),
        Some(Command::Scenario { action: ScenarioAction::Show { name } }) => show_built_in(&name),
    }
}

/// Load a scenario: a file path, or the built-in names `paper` (the default), `paper-strict`,
/// `paper-highest-eval` and `paper-strict-highest-eval` (`paper` and `paper-strict` with the
/// evaluated memory's earlier rules) and `quick` ([`lpt_scenario::built_in`]).
///
/// `name` is a path when it names a file, contains a `/` or ends in `.toml`; otherwise it is
/// a built-in name, so a folder called `paper` never shadows the built-in scenario.
pub fn load_scenario(name: Option<&str>) -> anyhow::Result<Scenario> {
    let name = name.unwrap_or("paper");
    let path = Path::new(name);
    if path.is_file()
        || name.contains('/')
        || name.contains(std::path::MAIN_SEPARATOR)
        || name.ends_with(".toml")
    {
        return Ok(Scenario::load(path)?);
    }
    match lpt_scenario::built_in(name) {
        Some((toml, origin)) => Ok(Scenario::from_toml_str(&toml, origin)?),
        None => anyhow::bail!(
            "{name}: no such scenario file (built-in names: {})",
            lpt_scenario::BUILT_IN_NAMES.join(", ")
        ),
    }
}

/// `lpt scenario show NAME`: the TOML of a built-in scenario on stdout.
fn show_built_in(name: &str) -> anyhow::Result<()> {
    match lpt_scenario::built_in(name) {
        Some((toml, _)) => out!("{toml}"),
        None => anyhow::bail!(
            "{name}: not a built-in scenario (built-in names: {})",
            lpt_scenario::BUILT_IN_NAMES.join(", ")
        ),
    }
}

/// Load a scenario and build its world.
pub fn load_world(name: Option<&str>) -> anyhow::Result<lpt_scenario::world::World> {
    ScenarioChoice { scenario: name.map(str::to_string), seed: None }.world()
}

/// The `--scenario F` and `--seed N` options every simulating subcommand takes.
#[derive(clap::Args, Debug, Default)]
pub struct ScenarioChoice {
    /// Scenario file (or a built-in name, see `lpt scenario check --help`); default: `paper`.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl ScenarioChoice {
    /// The chosen scenario, with the seed override applied.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let mut scenario = load_scenario(self.scenario.as_deref())?;
        if let Some(seed) = self.seed {
            scenario.seed = seed;
        }
        Ok(scenario)
    }

    /// The chosen scenario with its road built.
    pub fn world(&self) -> anyhow::Result<lpt_scenario::world::World> {
        let name = self.scenario.as_deref().unwrap_or("paper");
        lpt_scenario::world::World::new(self.load()?).map_err(|e| anyhow::anyhow!("{name}: {e}"))
    }
}
