//! `lpt memory`: export the episodic memory of a save as CSV (entries, and the decision log
//! next to it as `OUT.log.csv`; columns in [`lpt_workbench::export`]), and its
//! diagnostics after every tested task as `OUT.diagnostics.json`
//! ([`lpt_learn::memory::diagnostics`]; an empty list when the save has none).

use anyhow::Context;
use lpt_learn::strategy::Method;
use lpt_workbench::{Workbench, export, save};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct MemoryArgs {
    /// Save file (a name without `/` means `saves/NAME.lptsave`, or an older `saves/NAME.json`).
    pub save: String,
    /// Method whose memory to export; default: the method selected in the save.
    #[arg(long)]
    pub method: Option<String>,
    /// Entries CSV to write; the decision log goes to the same name with `.log.csv`.
    #[arg(long, value_name = "OUT")]
    pub csv: PathBuf,
}

pub fn run(a: MemoryArgs) -> anyhow::Result<()> {
    let path = save::locate(&a.save).map_err(anyhow::Error::msg)?;
    // Loaded as `load` does, so an inconsistent save is refused here too.
    let wb = Workbench::load_file(&path).map_err(anyhow::Error::msg)?;
    let method = match &a.method {
        Some(m) => Method::parse(m).map_err(anyhow::Error::msg)?,
        None => wb.selected_method(),
    };
    let learner = wb.learners().iter().find(|l| l.method == method).ok_or_else(|| {
        let names: Vec<&str> = wb.learners().iter().map(|l| l.method.name()).collect();
        anyhow::anyhow!(
            "{}: no method `{}` in this save (it has {})",
            path.display(),
            method.name(),
            names.join(", ")
        )
    })?;
    let mem = learner
        .memory
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("method `{}` keeps no episodic memory", method.name()))?;
    let log = export::log_path(&a.csv);
    let diagnostics_path = a.csv.with_extension("diagnostics.json");
    let diagnostics = wb.results().iter().find(|r| r.method == method).map_or(&[][..], |r| &r.memory[..]);
    let diagnostics_text = serde_json::to_string_pretty(diagnostics)? + "\n";
    let mut entries = Vec::new();
    export::write_memory_csv(&mut entries, mem)?;
    let mut decisions = Vec::new();
    let n = export::write_log_csv(&mut decisions, mem)?;
    for (p, bytes) in
        [(&a.csv, &entries), (&log, &decisions), (&diagnostics_path, &diagnostics_text.into_bytes())]
    {
        let mut f = std::fs::File::create(p).with_context(|| format!("{}: cannot create", p.display()))?;
        f.write_all(bytes).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    outln!(
        "memory {}: {} entries -> {}; {n} decisions over {} updates -> {}; diagnostics of {} tests -> {}",
        method.name(),
        mem.len(),
        a.csv.display(),
        mem.updates().len(),
        log.display(),
        diagnostics.len(),
        diagnostics_path.display()
    )?;
    if let Some(d) = diagnostics.last() {
        outln!(
            "  |a| median {:.4} rad in memory, {:.4} in the data; one-sided KS {:.2}{}; full since {}",
            d.abs_action.p50,
            d.data_abs_action.p50,
            d.action_ks_low.unwrap_or(f64::NAN),
            if d.departs {
                " (the memory's |a| departs from its data's, by learner.memory_warning)"
            } else {
                ""
            },
            d.filled_at.map_or("-".to_string(), |t| format!("task {t}"))
        )?;
    }
    Ok(())
}
