//! TUI benchmark: one full frame at 160x48 into a `TestBackend` from a realistic view model
//! (a full S1 MPC trace with PP and MPC overlays, 40 tasks, a 2000-entry memory); then the
//! frame interval of the TUI loop while `learn all` and while `collect all` run (printed).

use criterion::{Criterion, criterion_group};
use lpt::tui::app::WorkbenchApp;
use lpt::tui::demo::DemoData;
use lpt::tui::terminal::AppLike;
use lpt::tui::{UiState, render};
use lpt_workbench::{Command, Count, Workbench};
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
            terminal
                .draw(|f| {
                    render(f, f.area(), &vm, &ui);
                })
                .unwrap();
        })
    });
    ui.zoom = true;
    c.bench_function("tui_frame_160x48_zoom", |b| {
        b.iter(|| {
            terminal.clear().unwrap();
            terminal
                .draw(|f| {
                    render(f, f.area(), &vm, &ui);
                })
                .unwrap();
        })
    });
}

/// The frame interval while each kind of job runs on the paper scenario, in the loop of
/// `run_app` at 200x50: input (a key every 5th frame: `r`, `s`, `j`, `m`, which the running
/// job makes wait in the queue), a tick with a 20 ms budget, a draw. Prints the median and
/// max frame interval and the longest input handling.
fn frame_intervals_while_jobs_run() {
    let mut wb = Workbench::from_scenario(lpt_scenario::Scenario::paper()).unwrap();
    wb.execute(Command::Collect(Count::N(4))).unwrap();
    let mut app = WorkbenchApp::new(wb);
    app.wb.apply(Command::Learn(Count::All)).unwrap();
    frame_intervals(&mut app, "learning", 2000);
    while app.wb.busy() {
        app.on_tick(std::time::Duration::from_millis(200));
    }
    app.wb.apply(Command::Evaluate).unwrap();
    frame_intervals(&mut app, "evaluating", 2000);
    let mut app = WorkbenchApp::new(Workbench::from_scenario(lpt_scenario::Scenario::paper()).unwrap());
    app.wb
        .apply(Command::Episode { section: "S1".into(), speed: 10.0, controller: Some("mpc".into()) })
        .unwrap();
    app.wb.run_until_idle().unwrap();
    app.wb.apply(Command::Run).unwrap();
    frame_intervals(&mut app, "driving (mpc on S1)", 2000);
    // Collecting the whole stream on the worker pool (as `collect all` in the TUI); also the
    // wall time of the collection, to set beside `lpt collect`'s.
    let mut app = WorkbenchApp::new(Workbench::from_scenario(lpt_scenario::Scenario::paper()).unwrap());
    let t0 = std::time::Instant::now();
    app.wb.apply(Command::Collect(Count::All)).unwrap();
    frame_intervals(&mut app, "collecting", usize::MAX);
    eprintln!(
        "TUI loop collected the paper stream ({} runs) in {:.1} s",
        app.wb.runs().len(),
        t0.elapsed().as_secs_f64()
    );
}

/// Run the `run_app` loop (keys, tick with a 20 ms budget, draw at 200x50) while the job that
/// runs now runs, at most `max_frames` frames; print the median, p99 and max frame interval
/// and the longest key handling.
fn frame_intervals(app: &mut WorkbenchApp, what: &str, max_frames: usize) {
    use lpt::tui::Action;
    let mut terminal = Terminal::new(TestBackend::new(200, 50)).unwrap();
    let ui = UiState::default();
    let keys = [Action::RunToEnd, Action::Step, Action::ScrollDown, Action::CycleMethod];
    let (mut intervals, mut input) = (Vec::new(), Vec::new());
    let mut last = std::time::Instant::now();
    let job =
        |app: &WorkbenchApp| app.wb.activity().map(|a| a.label.split(' ').next().unwrap_or("").to_string());
    let started = job(app);
    while app.wb.busy() && job(app) == started && intervals.len() < max_frames {
        if intervals.len() % 5 == 0 {
            let t = std::time::Instant::now();
            app.on_action(keys[intervals.len() / 5 % keys.len()]);
            input.push(t.elapsed().as_secs_f64() * 1e3);
        }
        app.on_tick(std::time::Duration::from_millis(20));
        let vm = app.view_model();
        terminal
            .draw(|f| {
                render(f, f.area(), &vm, &ui);
            })
            .unwrap();
        let now = std::time::Instant::now();
        intervals.push((now - last).as_secs_f64() * 1e3);
        last = now;
    }
    intervals.sort_by(f64::total_cmp);
    input.sort_by(f64::total_cmp);
    eprintln!(
        "frame interval while {what} at 200x50 ({} frames): median {:.1} ms, p99 {:.1} ms, max {:.1} ms; \
         key handling max {:.2} ms",
        intervals.len(),
        intervals[intervals.len() / 2],
        intervals[intervals.len() * 99 / 100],
        intervals[intervals.len() - 1],
        input.last().copied().unwrap_or(0.0)
    );
}

criterion_group!(benches, frame);

fn main() {
    benches();
    frame_intervals_while_jobs_run();
    Criterion::default().configure_from_args().final_summary();
}
