//! `lpt plot`: SVG figures of an experiment's results.json.

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Folder written by `lpt experiment` (holding results.json).
    pub dir: PathBuf,
    /// Where to write B_k.svg and closed_loop.svg (default: the same folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(a: PlotArgs) -> anyhow::Result<()> {
    let out = a.out.unwrap_or_else(|| a.dir.clone());
    lpt_study::report::plot_results(&a.dir.join("results.json"), &out)?;
    outln!("plot: {} and {}", out.join("B_k.svg").display(), out.join("closed_loop.svg").display())?;
    Ok(())
}
