//! Helpers of the save tests: the tiny scenario `tests/scripts/saves.toml`, a
//! workbench on it driven by script lines, and the place a refused save names.

use lpt::tui::app::WorkbenchApp;
use lpt::tui::terminal::AppLike;
use lpt::tui::{UiState, render};
use lpt_scenario::Scenario;
use lpt_workbench::{Command, Workbench};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

/// The tiny scenario of the save tests (three 40 m tasks, a 5-8-1 network, small memories).
pub const SCENARIO_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scripts/saves.toml");
pub const SCENARIO: &str = include_str!("../../scripts/saves.toml");

/// A fresh workbench on the tiny scenario, collecting serially (in the test's own thread).
pub fn bench() -> Workbench {
    let scenario = Scenario::from_toml_str(SCENARIO, "saves.toml").expect("the tiny scenario is valid");
    let mut wb = Workbench::from_scenario(scenario).expect("it builds");
    wb.set_parallel_collect(false);
    wb
}

/// A command of the script language.
pub fn cmd(line: &str) -> Command {
    Command::parse(line).expect("a valid line").expect("a command")
}

/// Execute script lines; panics (naming the line) on an error.
pub fn exec(wb: &mut Workbench, lines: &[&str]) {
    for l in lines {
        wb.execute(cmd(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
    }
}

/// The place a refused save's error names: the path in `snapshot at `PATH``, when the error
/// has one and it is not empty.
pub fn named_place(error: &str) -> Option<&str> {
    let rest = &error[error.find("snapshot at `")? + "snapshot at `".len()..];
    let path = &rest[..rest.find('`')?];
    (!path.is_empty()).then_some(path)
}

/// One frame of the TUI at 160x48 (every pane, the memory's table and scatter included).
pub fn draw(app: &WorkbenchApp) {
    let mut t = Terminal::new(TestBackend::new(160, 48)).unwrap();
    let vm = app.view_model();
    t.draw(|f| {
        render(f, f.area(), &vm, &UiState::default());
    })
    .unwrap();
}

/// Use a loaded workbench as a person would: a TUI frame, the restored episode run to its
/// end, `learn 1`, `evaluate`, an `agem-me` episode and a few ticks, a frame again. A command
/// may fail (an error is an answer); only a panic is wrong. Returns the workbench.
pub fn use_it(wb: Workbench) -> Workbench {
    let mut app = WorkbenchApp::new(wb);
    app.wb.set_overlays(false);
    draw(&app);
    for line in ["run", "learn 1", "evaluate", "method agem-me", "episode T1 8", "tick 3"] {
        let _ = app.wb.execute(cmd(line));
    }
    draw(&app);
    app.wb
}
