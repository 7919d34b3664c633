//! `lpt run`: execute a workbench script headless (see [`crate::workbench::command`] for the
//! grammar and [`crate::workbench::assert`] for `assert`). One line per event on stdout (JSON
//! lines with `--json`); the first error stops the run with `SCRIPT:LINE: message` (exit 1).

use crate::workbench::{Workbench, parse_script};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Print each event as one JSON object per line.
    #[arg(long)]
    pub json: bool,
    /// The script: one command per line, `#` comments.
    pub script: PathBuf,
}

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let name = a.script.display().to_string();
    let text = std::fs::read_to_string(&a.script).map_err(|e| anyhow::anyhow!("{name}: cannot read: {e}"))?;
    let commands = parse_script(&text).map_err(|e| anyhow::anyhow!("{name}:{}: {}", e.line, e.message))?;
    let world = a.scenario.world()?;
    let mut wb = Workbench::new(world).map_err(anyhow::Error::msg)?;
    let stdout = std::io::stdout();
    let mut printed = 0;
    for (line, cmd) in commands {
        let result = wb.execute(cmd);
        let mut out = stdout.lock();
        for e in wb.events().iter().skip(printed) {
            if a.json {
                writeln!(out, "{}", serde_json::to_string(e)?)?;
            } else {
                writeln!(out, "{e}")?;
            }
        }
        out.flush()?;
        printed = wb.events().len();
        if let Err(e) = result {
            anyhow::bail!("{name}:{line}: {e}");
        }
    }
    Ok(())
}
