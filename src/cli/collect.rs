//! `lpt collect`: drive the task stream with MPC and write it to a folder.

use lpt_collect::task_files::write_stream;
use lpt_collect::tasks::collect;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Output folder (tasks.json and task_NNN_{train,test}.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Drive the runs one after another instead of in parallel (same result).
    #[arg(long)]
    pub serial: bool,
}

pub fn run(a: CollectArgs) -> anyhow::Result<()> {
    let world = a.scenario.world()?;
    let t0 = std::time::Instant::now();
    let stream = collect(&world, !a.serial);
    write_stream(&a.out, &stream)?;
    let kept = stream.tasks.len();
    outln!(
        "collect: {} runs, {kept} kept, {} dropped, {} samples, {:.1} s -> {}",
        stream.runs.len(),
        stream.runs.len() - kept,
        stream.tasks.iter().map(|t| t.train.len() + t.test.len()).sum::<usize>(),
        t0.elapsed().as_secs_f64(),
        a.out.display()
    )?;
    for r in stream.runs.iter().filter(|r| !r.kept) {
        outln!(
            "  dropped run {:>3} {}@{} {}: {}",
            r.spec.id,
            r.spec.section,
            r.spec.speed,
            r.spec.profile,
            r.reason.as_deref().unwrap_or("?")
        )?;
    }
    Ok(())
}
