//! `lpt export SAVE --method M [--task K] --format onnx|safetensors --out FILE`: a learned
//! policy of a save as ONNX or safetensors ([`lpt_interchange`]), written atomically.

use lpt_interchange::{Format, Origin};
use lpt_learn::dataset::Policy;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_workbench::{Workbench, save};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Save file (a name without `/` means `saves/NAME.lptsave`, or an older `saves/NAME.json`).
    pub save: String,
    /// Method whose policy to export; default: the method selected in the save.
    #[arg(long)]
    pub method: Option<String>,
    /// The policy after this many tasks (1-based; relearned from the save's task stream when it
    /// is fewer than the save has learned); default: the save's policy.
    #[arg(long)]
    pub task: Option<usize>,
    /// Format; default: from the extension of --out (`.onnx`, `.safetensors`).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// File to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: ExportArgs) -> anyhow::Result<()> {
    let format = match a.format.or_else(|| Format::of_path(&a.out)) {
        Some(f) => f,
        None => anyhow::bail!(
            "{}: give --format onnx|safetensors (or an .onnx / .safetensors name)",
            a.out.display()
        ),
    };
    let path = save::locate(&a.save).map_err(anyhow::Error::msg)?;
    let wb = Workbench::load_file(&path).map_err(anyhow::Error::msg)?;
    let method = match &a.method {
        Some(m) => Method::parse(m).map_err(anyhow::Error::msg)?,
        None => wb.selected_method(),
    };
    let t0 = std::time::Instant::now();
    let (policy, tasks) =
        policy_of(&wb, method, a.task).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let origin = Origin { method: method.name().into(), tasks };
    let written = lpt_workbench::export::write_file(&a.out, &policy, format, &wb.world().scenario, &origin)
        .map_err(anyhow::Error::msg)?;
    outln!(
        "{} policy after task {tasks} -> {} ({:?}, {written} bytes, {:.1} ms)",
        method.name(),
        a.out.display(),
        format,
        t0.elapsed().as_secs_f64() * 1e3
    )?;
    Ok(())
}

/// `method`'s policy in `wb` after `task` tasks (default: as learned), and that task count. A
/// task before the save's is relearned from its stream: the learning is deterministic, so it
/// is the policy the workbench had then.
pub fn policy_of(wb: &Workbench, method: Method, task: Option<usize>) -> Result<(Policy, usize), String> {
    let learner = wb.learners().iter().find(|l| l.method == method).ok_or_else(|| {
        let names: Vec<&str> = wb.learners().iter().map(|l| l.method.name()).collect();
        format!("no method `{}` in this save (it has {})", method.name(), names.join(", "))
    })?;
    let learned = learner.learned;
    match task {
        None => Ok((learner.policy.clone(), learned)),
        Some(k) if k == learned => Ok((learner.policy.clone(), learned)),
        Some(k) if k == 0 || k > learned => {
            Err(format!("--task {k}: the save's `{}` has learned tasks 1..={learned}", method.name()))
        }
        Some(k) => {
            let scenario = &wb.world().scenario;
            Ok((Learner::after_tasks(method, &scenario.learner, scenario.seed, wb.tasks(), k).policy, k))
        }
    }
}
