//! `lpt compare A B`: two runs of `lpt reproduce` (or `--merge`d folders) paired by seed, for
//! every method both ran and every metric of the summary ([`lpt_study::run_comparison`]).
//! Prints the Markdown table; `--out FILE` also writes the JSON document.

use super::reproduce::load_run;
use anyhow::Context;
use lpt_base::files::write_atomic;
use lpt_study::run_comparison::compare_runs;
use lpt_study::summary::{SeedInput, summarise_with};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Run A: a folder of seed_* folders (as `lpt reproduce --out` writes) or one seed folder.
    pub a: PathBuf,
    /// Run B, the same kind of folder; seeds are paired with A's.
    pub b: PathBuf,
    /// Also write the comparison as JSON to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Phased runs: a phase has recovered at the first test that completes with the next K
    /// (see docs/results.md, "Adaptation").
    #[arg(long, value_name = "K", default_value_t = lpt_study::adaptation::DEFAULT_RECOVERY_WINDOW)]
    pub recovery_window: usize,
}

/// The summary of the run in `dir`.
fn summary_of(dir: &Path, recovery_window: usize) -> anyhow::Result<lpt_study::summary::Summary> {
    let (inputs, methods) = load_run(&[dir.to_path_buf()])?;
    let seeds: Vec<SeedInput> = inputs.into_iter().map(|(_, i)| i).collect();
    summarise_with(&seeds, &methods, recovery_window).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))
}

pub fn run(a: CompareArgs) -> anyhow::Result<()> {
    let (sa, sb) = (summary_of(&a.a, a.recovery_window)?, summary_of(&a.b, a.recovery_window)?);
    let (la, lb) = (a.a.display().to_string(), a.b.display().to_string());
    let comparison = compare_runs(&la, &sa, &lb, &sb).map_err(anyhow::Error::msg)?;
    out!("{}", comparison.to_markdown())?;
    if let Some(out) = &a.out {
        let json = serde_json::to_string_pretty(&comparison)? + "\n";
        write_atomic(out, json.as_bytes()).map_err(anyhow::Error::msg).with_context(|| "--out")?;
    }
    Ok(())
}
