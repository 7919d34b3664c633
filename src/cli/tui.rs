//! `lpt tui` (and `lpt` with no arguments): the interactive workbench in the terminal.

use crate::tui::app::WorkbenchApp;
use crate::tui::terminal::{TerminalGuard, install_panic_hook, run_app};
use lpt_workbench::{Command, Workbench};

#[derive(clap::Args, Debug, Default)]
pub struct TuiArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Start from a snapshot (`saves/NAME.lptsave` or a path). With `--scenario`, the save must
    /// hold that scenario.
    #[arg(long, value_name = "SAVE")]
    pub load: Option<String>,
}

pub fn run(a: TuiArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let world = a.scenario.world()?;
    let world_scenario = world.scenario.clone();
    let mut wb = Workbench::new(world).map_err(anyhow::Error::msg)?;
    if let Some(save) = a.load {
        wb.execute(Command::Load(save.clone()))?;
        let asked = &world_scenario;
        if a.scenario.scenario.is_some() && asked.seedless_hash() != wb.scenario().seedless_hash() {
            anyhow::bail!(
                "{save} holds scenario `{}` (hash {}), not the `{}` (hash {}) that --scenario names: \
                 leave out --scenario to run the save's own",
                wb.scenario().name,
                wb.scenario().seedless_hash(),
                asked.name,
                asked.seedless_hash()
            );
        }
    }
    // After the inputs are checked, so their errors are the same with or without a terminal.
    anyhow::ensure!(
        std::io::stdout().is_terminal() && std::io::stdin().is_terminal(),
        "the terminal workbench needs a terminal (stdin/stdout are not a TTY); \
         for headless use run a script: lpt run SCRIPT (see lpt --help)"
    );
    let mut app = WorkbenchApp::new(wb);
    install_panic_hook();
    // Restored on quit, on error (before the error is printed) and on panic.
    TerminalGuard::enter()?.run(|terminal| run_app(terminal, &mut app))
}
