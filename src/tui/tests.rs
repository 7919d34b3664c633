//! Rendering tests with `TestBackend`: pane titles and key hints at 80x24 and 160x48, tiny
//! sizes, the help overlay, NO_COLOR, and a real (collected and learned) quick-scenario view.

use super::demo::DemoData;
use super::keymap::KEYMAP;
use super::render::{TOO_SMALL, render};
use super::state::{Pane, UiState};
use super::view_model::{MethodSeries, Pose, TaskRow, ViewModel};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::style::Color;
use std::sync::OnceLock;

/// Demo data is built once (it drives two S1 episodes).
fn demo() -> &'static DemoData {
    static D: OnceLock<DemoData> = OnceLock::new();
    D.get_or_init(|| DemoData::new(40, 12, 50))
}

fn draw(w: u16, h: u16, vm: &ViewModel, ui: &UiState) -> Buffer {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| render(f, f.area(), vm, ui)).unwrap();
    t.backend().buffer().clone()
}

/// The buffer as lines of text.
fn text(buf: &Buffer) -> String {
    super::render::buffer_text(buf)
}

const TITLES: [&str; 5] = ["Road", "Trace", "Steering", "Memory", "Tasks"];
const HINTS: [&str; 4] = ["space play", "s step", "? help", "q quit"];

fn assert_titles_and_hints(t: &str) {
    for title in TITLES {
        assert!(t.contains(title), "missing pane title {title}:\n{t}");
    }
    for h in HINTS {
        assert!(t.contains(h), "missing hint {h}:\n{t}");
    }
}

#[test]
fn fresh_view_model_renders_every_title_and_hint() {
    let vm = ViewModel::default();
    for (w, h) in [(80, 24), (160, 48)] {
        let t = text(&draw(w, h, &vm, &UiState::default()));
        assert_titles_and_hints(&t);
        assert!(t.contains(if w == 80 { "task 0/0" } else { "task 0 of 0" }), "{t}");
        assert!(t.contains("no tasks collected yet") || w == 80, "{t}");
        insta::assert_snapshot!(format!("fresh_{w}x{h}"), t);
    }
}

#[test]
fn full_view_model_renders_every_title_hint_and_data_at_160x48() {
    let d = demo();
    let vm = d.view_model();
    let t = text(&draw(160, 48, &vm, &UiState::default()));
    assert_titles_and_hints(&t);
    for s in [
        "quick",
        "agem-me",
        "task 12 of",
        "learning task 12",
        "45%",
        "S1",
        "x_ref",
        "EVAL",
        "B_k",
        "max|e_y|",
        "learned",
        "dropped",
        "inserted",
        "replaced",
        "rejected",
        "per task",
    ] {
        assert!(t.contains(s), "missing {s}:\n{t}");
    }
    insta::assert_snapshot!("full_160x48", t);
}

#[test]
fn compact_layout_reaches_every_pane_at_80x24() {
    let d = demo();
    let vm = d.view_model();
    let mut ui = UiState::default();
    let expect: [&[&str]; 5] = [
        &["S1", "car"],
        &["e_y [m]", "reference", "mpc"],
        &["steer [deg]", "pp"],
        &["x_ref", "EVAL", "inserted", "per task"],
        &["B_k", "max|e_y|", "learned", "agem-me"],
    ];
    for (i, pane) in Pane::ALL.iter().enumerate() {
        ui.pane = *pane;
        let t = text(&draw(80, 24, &vm, &ui));
        assert_titles_and_hints(&t);
        for s in expect[i] {
            assert!(t.contains(s), "pane {pane:?} missing {s}:\n{t}");
        }
        insta::assert_snapshot!(format!("compact_80x24_{}", pane.title()), t);
    }
}

#[test]
fn tiny_frames_never_panic_and_say_too_small() {
    let d = demo();
    let vm = d.view_model();
    for (w, h) in [(0, 0), (1, 1), (20, 5), (79, 24), (80, 23), (0, 30), (200, 1)] {
        for help in [false, true] {
            let ui = UiState { show_help: help, ..UiState::default() };
            let buf = draw(w, h, &vm, &ui);
            if w >= 40 && h >= 1 {
                assert!(text(&buf).contains(TOO_SMALL), "{w}x{h}:\n{}", text(&buf));
            }
        }
    }
    let t = text(&draw(20, 5, &vm, &UiState::default()));
    assert!(t.contains("terminal too") && t.contains("small"), "{t}");
}

#[test]
fn help_overlay_lists_every_binding() {
    let vm = ViewModel::default();
    for (w, h) in [(80, 24), (160, 48)] {
        let ui = UiState { show_help: true, ..UiState::default() };
        let t = text(&draw(w, h, &vm, &ui));
        assert!(t.contains("Help"), "{t}");
        for b in KEYMAP {
            assert!(t.contains(b.help), "{w}x{h}: help misses `{}`:\n{t}", b.help);
            let row = format!("{}  {}", b.key.label(), b.help);
            assert!(t.contains(&row), "{w}x{h}: help misses row `{row}`:\n{t}");
        }
        if w == 80 {
            insta::assert_snapshot!("help_80x24", t);
        }
    }
}

#[test]
fn no_color_leaves_every_cell_uncoloured() {
    let d = demo();
    let vm = d.view_model();
    for zoom in [false, true] {
        for pane in Pane::ALL {
            for (w, h) in [(80, 24), (160, 48)] {
                let ui = UiState {
                    no_color: true,
                    zoom,
                    pane,
                    show_help: pane == Pane::Tasks,
                    ..UiState::default()
                };
                let buf = draw(w, h, &vm, &ui);
                for c in buf.content() {
                    assert!(
                        c.fg == Color::Reset && c.bg == Color::Reset,
                        "{w}x{h} {pane:?}: coloured cell {c:?}"
                    );
                }
            }
        }
    }
    let ui = UiState { no_color: true, ..UiState::default() };
    insta::assert_snapshot!("no_color_160x48", text(&draw(160, 48, &vm, &ui)));
    // With colours on, something is coloured.
    let buf = draw(160, 48, &vm, &UiState::default());
    assert!(buf.content().iter().any(|c| c.fg != Color::Reset));
}

#[test]
fn zoom_and_scroll_change_the_view() {
    let d = demo();
    let vm = d.view_model();
    let plain = text(&draw(160, 48, &vm, &UiState::default()));
    let ui = UiState { zoom: true, memory_scroll: 100, scatter_x: 2, ..UiState::default() };
    let zoomed = text(&draw(160, 48, &vm, &ui));
    assert!(zoomed.contains("zoom +-20 m"), "{zoomed}");
    assert!(zoomed.contains("rows 101-"), "{zoomed}");
    assert!(zoomed.contains("x:vx y:action"), "{zoomed}");
    assert_ne!(plain, zoomed);
    // Scrolling past the end shows the last page.
    let ui = UiState { memory_scroll: 1_000_000, ..UiState::default() };
    let end = text(&draw(160, 48, &vm, &ui));
    assert!(end.contains("of 2000"), "{end}");
    assert!(end.contains("-2000 of 2000"), "{end}");
}

#[test]
fn extreme_memory_values_render() {
    // A loaded save may hold any finite value: memory states and EVAL scores at +-1e308 (the
    // canvas's span times its cell count once overflowed a cell position) and B_k at 1e308.
    use crate::learn::memory::{EpisodicMemory, Eval, MemoryConfig, Selection};
    let mut mem = EpisodicMemory::new(MemoryConfig {
        capacity: 10,
        selection: Selection::Random { per_task: 10 },
        eval: Eval::SteeringEffort,
        seed: 1,
    })
    .unwrap();
    let data =
        [([1e308, 0.0, 0.0, 0.0, 0.0], 1e154), ([-1e308, -1e308, 1.0, 0.0, 5e-324], -0.0), ([0.0; 5], 1e-3)];
    mem.offer_task(0, data.as_slice());
    assert_eq!(mem.len(), 3);
    let vm = ViewModel {
        methods: vec![MethodSeries {
            name: "x".into(),
            b: vec![1e308, -1e308],
            max_abs_ey: vec![1e308, f64::MIN_POSITIVE],
            completed: vec![true, false],
        }],
        method: "x".into(),
        memory: Some(&mem),
        ..ViewModel::default()
    };
    for pane in Pane::ALL {
        for (scatter_x, scatter_y) in [(0, 1), (0, 6), (5, 6)] {
            let ui = UiState { pane, scatter_x, scatter_y, ..UiState::default() };
            draw(80, 24, &vm, &ui);
            draw(160, 48, &vm, &ui);
        }
    }
}

#[test]
fn degenerate_data_renders() {
    // NaN errors, one-row traces, a vehicle far off the road, an empty memory.
    let d = demo();
    let mut row = d.mpc[0];
    row.e_y = f64::NAN;
    let rows = [row];
    let mem = crate::learn::memory::EpisodicMemory::new(*d.memory.config()).unwrap();
    let vm = ViewModel {
        road: Some(&d.road),
        trace: &rows,
        vehicle: Some(Pose { x: 1e6, y: -1e6, psi: 1.0, s: -5.0 }),
        preview: Some((f64::NAN, 0.0)),
        runs: vec![TaskRow::planned(0, "S2@6 constant".into())],
        methods: vec![MethodSeries {
            name: "x".into(),
            b: vec![0.0, f64::INFINITY, -1.0],
            max_abs_ey: vec![f64::NAN],
            completed: vec![],
        }],
        method: "x".into(),
        memory: Some(&mem),
        ..ViewModel::default()
    };
    for zoom in [false, true] {
        for pane in Pane::ALL {
            let ui = UiState { zoom, pane, ..UiState::default() };
            draw(80, 24, &vm, &ui);
            draw(160, 48, &vm, &ui);
        }
    }
}

#[test]
fn real_quick_scenario_after_learning_renders() {
    use crate::learn::experiment::run_method;
    use crate::learn::strategy::Method;
    let world = crate::world::World::new(crate::scenario::Scenario::quick()).unwrap();
    let stream = crate::learn::tasks::collect_first(&world, 3);
    let (result, learner, _) = run_method(&world, &stream.tasks, Method::AgemMe, 1, &|_| {});
    let eval = world.evaluation_spec();
    let mut mpc = world.baseline("mpc").unwrap();
    let ep = world.drive(eval, mpc.as_mut()).unwrap();
    let vm = ViewModel {
        scenario: world.scenario.name.clone(),
        method: "agem-me".into(),
        controller: "mpc".into(),
        tasks_learned: learner.learned,
        tasks_total: stream.tasks.len(),
        road: Some(&world.road),
        trace: ep.trace(),
        runs: TaskRow::of_stream(&stream, learner.learned),
        methods: vec![MethodSeries::of_result(&result)],
        memory: learner.memory.as_ref(),
        ..ViewModel::default()
    };
    assert_eq!(vm.methods[0].b.len(), stream.tasks.len());
    let t = text(&draw(160, 48, &vm, &UiState::default()));
    assert_titles_and_hints(&t);
    assert!(t.contains("learned") && t.contains("x_ref"), "{t}");
    let t = text(&draw(80, 24, &vm, &UiState { pane: Pane::Memory, ..UiState::default() }));
    assert!(t.contains("inserted"), "{t}");
}

/// The Memory scatter overlays the current episode's states as a policy sees them, with the
/// coverage of a learned policy's episode (the number `lpt experiment` records for the same
/// policy and episode); a baseline's episode is shown too, named by its controller.
#[test]
fn memory_scatter_overlays_the_episode_states() {
    use super::app::WorkbenchApp;
    use super::terminal::AppLike;
    use crate::workbench::{Command, Workbench};
    let mut wb = Workbench::from_scenario(crate::scenario::Scenario::quick()).unwrap();
    let eval = wb.scenario().evaluation.clone();
    let episode = format!("episode {} {} agem-me", eval.section, eval.speed);
    for line in ["collect 2", "learn 2", "method agem-me", &episode, "run"] {
        wb.execute(Command::parse(line).unwrap().unwrap()).unwrap();
    }
    let cov = wb.episode_coverage().expect("a learned policy's episode");
    // The evaluation episode of the policy just tested: the recorded coverage.
    let rec = wb.selected_result().closed_loop.last().unwrap();
    assert_eq!((rec.coverage, rec.coverage_max), (Some(cov.p95), Some(cov.max)));
    assert_eq!(cov.steps, wb.episode_trace().len());
    let mut app = WorkbenchApp::new(wb);
    let vm = app.view_model();
    assert_eq!(vm.episode_states.points.len(), vm.trace.len());
    assert!(vm.episode_states.policy);
    assert_eq!(vm.episode_states.coverage, Some(cov.p95));
    let legend = format!("episode states (coverage p95 = {:.2})", cov.p95);
    let ui = UiState { pane: Pane::Memory, ..UiState::default() };
    let big = text(&draw(200, 50, &vm, &ui));
    assert!(big.contains(&legend), "{big}");
    let small = text(&draw(80, 24, &vm, &ui));
    // Wrapped in the narrow side column: every word is there.
    for w in legend.split(' ') {
        assert!(small.contains(w), "{w}:\n{small}");
    }
    insta::assert_snapshot!("memory_episode_states_80x24", small);
    insta::assert_snapshot!("memory_episode_states_200x50", big);
    // The episode's points are drawn in their own colour.
    let buf = draw(200, 50, &vm, &ui);
    assert!(buf.content().iter().any(|c| c.fg == Color::White
        && c.symbol().starts_with(|ch: char| ('\u{2800}'..='\u{28ff}').contains(&ch))));
    // EVAL axis: no state to draw there, and the legend says so.
    let t = text(&draw(200, 50, &vm, &UiState { scatter_y: 6, ..ui.clone() }));
    assert!(t.contains("episode states (not on the EVAL axis)"), "{t}");
    // A baseline's episode: the states, no coverage.
    for line in ["controller mpc", &format!("episode {} {}", eval.section, eval.speed), "tick 200"] {
        app.wb.execute(Command::parse(line).unwrap().unwrap()).unwrap();
    }
    assert_eq!(app.wb.episode_coverage(), None);
    let vm = app.view_model();
    assert_eq!((vm.episode_states.points.len(), vm.episode_states.policy), (200, false));
    let t = text(&draw(200, 50, &vm, &ui));
    assert!(t.contains("episode states (mpc)"), "{t}");
    assert!(!t.contains("coverage p95"), "{t}");
}

/// A newcomer's `L` with nothing collected is told which key to press, and a workbench error
/// that names its command already is not prefixed twice.
#[test]
fn learn_before_collect_names_the_key_and_messages_are_not_doubled() {
    use super::app::WorkbenchApp;
    use super::keymap::Action;
    use crate::workbench::{Command, Count, Workbench};
    let mut app = WorkbenchApp::new(Workbench::from_scenario(crate::scenario::Scenario::quick()).unwrap());
    for cmd in app.commands_for(Action::LearnAll) {
        app.apply(cmd);
    }
    assert!(app.message.contains("press n"), "{}", app.message);
    assert!(!app.message.contains("learn: learn"), "{}", app.message);
    app.apply(Command::Collect(Count::N(1)));
    while app.wb.busy() {
        app.wb.advance(1 << 20);
    }
    app.apply(Command::Learn(Count::N(5)));
    assert!(app.message.starts_with("learn 5: only"), "{}", app.message);
}
