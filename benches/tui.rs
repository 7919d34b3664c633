//! TUI benchmark: one full frame at 160x48 into a `TestBackend` from a realistic view model
//! (a full S1 MPC trace with PP and MPC overlays, 40 tasks, a 2000-entry memory).

use criterion::{Criterion, criterion_group, criterion_main};
use lpt::tui::demo::DemoData;
use lpt::tui::{UiState, render};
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

criterion_group!(benches, frame);
criterion_main!(benches);
