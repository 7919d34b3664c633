//! `lpt run`: execute a workbench script headless (see [`lpt_workbench::command`] for the
//! grammar and [`lpt_workbench::assert`] for `assert`). One line per event on stdout (JSON
//! lines with `--json`); the first error stops the run with `SCRIPT:LINE: message` (exit 1;
//! `SCRIPT:LINE:COLUMN: message` for a line that does not parse, before anything runs).
//!
//! Ctrl-C (SIGINT) ends the run at the next consistent point, as `stop` would (see
//! [`lpt_workbench::script`]): the `stopped ...` event says what was kept, stderr says
//! `interrupted (Ctrl-C): SCRIPT:LINE: ...`, no later command runs (so no later `save`), and
//! the exit code is [`INTERRUPTED_EXIT`]. A second Ctrl-C exits at once with the same code.

use lpt_workbench::{Script, ScriptFailure, Workbench};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Exit code of a run ended by Ctrl-C (128 + SIGINT, as shells report it).
pub const INTERRUPTED_EXIT: i32 = 130;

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

/// A run ended by Ctrl-C (the message says where); `lpt` exits with [`INTERRUPTED_EXIT`].
#[derive(Debug, thiserror::Error)]
#[error("interrupted (Ctrl-C): {0}")]
pub struct Interrupted(ScriptFailure);

/// Raise the returned flag on SIGINT; a second SIGINT exits the process at once.
fn interrupt_flag() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::SIGINT;
    let flag = Arc::new(AtomicBool::new(false));
    // Registered first, so it sees the flag as the previous SIGINT left it.
    signal_hook::flag::register_conditional_shutdown(SIGINT, INTERRUPTED_EXIT, Arc::clone(&flag))?;
    signal_hook::flag::register(SIGINT, Arc::clone(&flag))?;
    Ok(flag)
}

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let name = a.script.display().to_string();
    let text = std::fs::read_to_string(&a.script).map_err(|e| anyhow::anyhow!("{name}: cannot read: {e}"))?;
    let script = Script::parse(&name, &text)?;
    let world = a.scenario.world()?;
    let mut wb = Workbench::new(world).map_err(anyhow::Error::msg)?;
    let interrupt = interrupt_flag()?;
    let stdout = std::io::stdout();
    let result = script.run(&mut wb, Some(&interrupt), |events| {
        let mut out = stdout.lock();
        for e in events {
            let line =
                if a.json { serde_json::to_string(e).map_err(|e| e.to_string())? } else { e.to_string() };
            writeln!(out, "{line}").map_err(|e| e.to_string())?;
        }
        out.flush().map_err(|e| e.to_string())
    });
    // With --json the failure is an event too (`{"event":"failed","message":"SCRIPT:LINE: ..."}`),
    // so a reader of the stream sees why it ended; stderr still says it.
    if a.json
        && let Err(f @ (ScriptFailure::Command { .. } | ScriptFailure::Interrupted { .. })) = &result
    {
        let event = lpt_workbench::Event::Failed { message: f.to_string() };
        let mut out = stdout.lock();
        let _ = writeln!(out, "{}", serde_json::to_string(&event)?);
        let _ = out.flush();
    }
    match result {
        Ok(()) => Ok(()),
        Err(f @ ScriptFailure::Interrupted { .. }) => Err(Interrupted(f).into()),
        Err(f) => Err(f.into()),
    }
}
