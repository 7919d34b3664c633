//! TUI benchmark: one full frame at 160x48 into a `TestBackend` from a realistic view model
//! (a full S1 MPC trace with PP and MPC overlays, 40 tasks, a 2000-entry memory); then the
//! frame interval of the TUI loop while `learn all` and while `collect all` run (printed).

use criterion::{Criterion, criterion_group};
use lpt::tui::app::WorkbenchApp;
use lpt::tui::demo::DemoData;
use lpt::tui::terminal::AppLike;
use lpt::tui::{UiState, render};
use lpt::workbench::{Command, Count, Workbench};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn frame(c: &mut Criterion) {
    let data = DemoData::new(40, 20, 50);
    let mut vm = data.view_model();
    vm.trace = &data.mpc;
    assert_eq!(vm.memory.map(|m| m.len()), Some(2000));
    let mut terminal = Terminal::new(TestBackend::new(160, 48)).unwrap();
    let mut ui = UiState::default();
    c.bench_function("tui_frame_160x48", |b| {
        b.iter(|| {
            // A fresh buffer each time: force a full redraw, not a diff of an identical frame.
            terminal.clear().unwrap();
            terminal.draw(|f| render(f, f.area(), &vm, &ui)).unwrap();
        })
    });
    ui.zoom = true;
    c.bench_function("tui_frame_160x48_zoom", |b| {
        b.iter(|| {
            terminal.clear().unwrap();
            terminal.draw(|f| render(f, f.area(), &vm, &ui)).unwrap();
        })
    });
}

/// The frame interval while learning runs: the loop of `run_app` (tick with a 20 ms budget,
/// then draw) on the paper scenario with `learn all` in progress. Prints median and max.
fn frame_interval_while_learning() {
    let mut wb = Workbench::from_scenario(lpt::scenario::Scenario::paper()).unwrap();
    wb.execute(Command::Collect(Count::N(4))).unwrap();
    let mut app = WorkbenchApp::new(wb);
    app.wb.apply(Command::Learn(Count::All)).unwrap();
    frame_intervals(&mut app, "learning", 2000);
}

/// The same loop while the workbench collects the whole paper stream on the worker pool (as
/// `collect all` in the TUI); also prints the wall time of the collection, to set beside
/// `lpt collect`'s.
fn frame_interval_while_collecting() {
    let wb = Workbench::from_scenario(lpt::scenario::Scenario::paper()).unwrap();
    let mut app = WorkbenchApp::new(wb);
    let t0 = std::time::Instant::now();
    app.wb.apply(Command::Collect(Count::All)).unwrap();
    frame_intervals(&mut app, "collecting", usize::MAX);
    eprintln!(
        "TUI loop collected the paper stream ({} runs) in {:.1} s",
        app.wb.runs().len(),
        t0.elapsed().as_secs_f64()
    );
}

/// Run the `run_app` loop (tick with a 20 ms budget, then draw at 160x48) while work runs, at
/// most `max_frames` frames; print the median, p99 and max frame interval.
fn frame_intervals(app: &mut WorkbenchApp, what: &str, max_frames: usize) {
    let mut terminal = Terminal::new(TestBackend::new(160, 48)).unwrap();
    let ui = UiState::default();
    let mut intervals = Vec::new();
    let mut last = std::time::Instant::now();
    while app.wb.busy() && intervals.len() < max_frames {
        app.on_tick(std::time::Duration::from_millis(20));
        let vm = app.view_model();
        terminal.draw(|f| render(f, f.area(), &vm, &ui)).unwrap();
        let now = std::time::Instant::now();
        intervals.push((now - last).as_secs_f64() * 1e3);
        last = now;
    }
    intervals.sort_by(f64::total_cmp);
    eprintln!(
        "frame interval while {what} ({} frames): median {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        intervals.len(),
        intervals[intervals.len() / 2],
        intervals[intervals.len() * 99 / 100],
        intervals[intervals.len() - 1]
    );
}

criterion_group!(benches, frame);

fn main() {
    benches();
    frame_interval_while_learning();
    frame_interval_while_collecting();
    Criterion::default().configure_from_args().final_summary();
}
