//! Rendering tests with `TestBackend`: pane titles and key hints at 80x24 and 160x48, tiny
//! sizes, the help overlay, NO_COLOR, and a real (collected and learned) quick-scenario view.

use super::demo::DemoData;
use super::keymap::KEYMAP;
use super::render::{TOO_SMALL, render};
use super::state::{Pane, UiState};
use super::view_model::{FurtherTest, MethodSeries, Pose, TaskRow, ViewModel};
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
    t.draw(|f| {
        render(f, f.area(), vm, ui);
    })
    .unwrap();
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
        // At 80 columns the table leaves out x_ref so that the counts and the scatter get room.
        &["y_ref", "EVAL", "inserted", "rejected", "per task", "x:"],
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

/// The help opens with the workflow, then lists every binding and the `:` words; at 80x24 it
/// scrolls, and scrolled through it shows every binding.
#[test]
fn help_overlay_lists_every_binding() {
    let vm = ViewModel::default();
    for (w, h) in [(80, 24), (160, 48)] {
        let ui = UiState { show_help: true, ..UiState::default() };
        let t = text(&draw(w, h, &vm, &ui));
        assert!(t.contains("Help"), "{t}");
        assert!(t.contains(super::render::WORKFLOW[0].split_at(20).0), "{w}x{h}: the workflow first:\n{t}");
        let mut seen = t.clone();
        for scroll in 1..40 {
            seen.push_str(&text(&draw(w, h, &vm, &UiState { help_scroll: scroll, ..ui.clone() })));
        }
        for b in KEYMAP {
            let row = format!("{}  {}", b.key.label(), b.help);
            assert!(seen.contains(&row), "{w}x{h}: help misses row `{row}`:\n{seen}");
        }
        assert!(seen.contains("the command line (:)") && seen.contains("stop"), "{seen}");
        insta::assert_snapshot!(format!("help_{w}x{h}"), t);
    }
}

/// The Results overlay at both sizes: every method's B, BWT, F and test, numbers whole.
#[test]
fn the_results_overlay_shows_every_method() {
    let d = demo();
    let mut vm = d.view_model();
    vm.results = vm
        .methods
        .iter()
        .enumerate()
        .map(|(i, m)| super::results::ResultRow {
            method: m.name.clone(),
            learned: m.b.len(),
            b: m.b.last().copied(),
            bwt: Some(1e-4 * (i + 1) as f64),
            forgetting: Some(2e-4),
            b_row: m.b.clone(),
            test: Some((i != 0, (i == 0).then(|| "off-road e_y 2.01 m".to_string()), 0.04, 0.005)),
        })
        .collect();
    for (w, h) in [(80, 24), (160, 48)] {
        let ui = UiState { show_results: true, ..UiState::default() };
        let t = text(&draw(w, h, &vm, &ui));
        assert!(t.contains("Results"), "{t}");
        for m in &vm.methods {
            assert!(t.contains(&m.name), "{w}x{h} misses {}:\n{t}", m.name);
        }
        assert!(t.contains("1.00e-4") && t.contains("FAILED: off-road"), "{w}x{h}:\n{t}");
        insta::assert_snapshot!(format!("results_{w}x{h}"), t);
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
    use lpt_learn::memory::{EpisodicMemory, Eval, MemoryConfig, Selection};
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
    // The table writes them as they are: `1e308`, never a cut `100000` or `-1.00e30`; a random
    // memory (A-GEM's) scores nothing, so its EVAL column says so.
    let t = text(&draw(160, 48, &vm, &UiState::default()));
    assert!(
        t.contains(" 1e308 ") && t.contains("-1e308 ") && t.contains("no EVAL") && t.contains("1.0e154"),
        "{t}"
    );
    let rows: Vec<&str> = t.lines().filter(|l| l.contains("│   1 ")).collect();
    assert_eq!(rows.len(), 3, "{t}");
    assert!(rows.iter().all(|r| !r.contains("100000") && !r.contains("e30 ")), "{rows:?}");
}

#[test]
fn degenerate_data_renders() {
    // NaN errors, one-row traces, a vehicle far off the road, an empty memory.
    let d = demo();
    let mut row = d.mpc[0];
    row.e_y = f64::NAN;
    let rows = [row];
    let mem = lpt_learn::memory::EpisodicMemory::new(*d.memory.config()).unwrap();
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
    use lpt_learn::strategy::Method;
    use lpt_study::experiment::run_method;
    let world = lpt_scenario::world::World::new(lpt_scenario::Scenario::quick()).unwrap();
    let stream = lpt_collect::tasks::collect_first(&world, 3);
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
    use lpt_workbench::{Command, Workbench};
    let mut wb = Workbench::from_scenario(lpt_scenario::Scenario::quick()).unwrap();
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
    use lpt_workbench::{Command, Count, Workbench};
    let mut app = WorkbenchApp::new(Workbench::from_scenario(lpt_scenario::Scenario::quick()).unwrap());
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

/// A long status message is never cut inside a word: after the fields when it fits, else on
/// rows of its own, wrapped at blanks and shortened after a whole word with `…`.
#[test]
fn long_status_messages_wrap_at_words_at_200_and_80_columns() {
    let long = "load refused: saves/tui.json: the snapshot holds 3 learners for 2 methods in its \
                scenario (naive, agem); load a save of the same scenario or start the TUI with \
                --scenario of the save, then press O again to load it";
    let words: Vec<&str> = long.split(' ').collect();
    for (w, h) in [(200, 50), (160, 48), (80, 24)] {
        let vm = ViewModel { message: long.into(), ..ViewModel::default() };
        let t = text(&draw(w, h, &vm, &UiState::default()));
        let rows: Vec<&str> = t.lines().collect();
        let hints = rows.iter().rposition(|r| r.contains("q quit")).expect("hint row");
        let fields = rows.iter().rposition(|r| r.contains("paused")).expect("status row");
        let message: Vec<&str> = rows[fields + 1..hints].iter().map(|r| r.trim()).collect();
        assert!(!message.is_empty() && message.len() <= super::render::MESSAGE_ROWS, "{w}x{h}:\n{t}");
        assert!(!rows[fields].contains("load"), "the message has rows of its own at {w}:\n{t}");
        // Every row is whole words of the message, in order; only the last may end with `…`.
        let mut at = 0;
        for (i, row) in message.iter().enumerate() {
            let row = row.strip_suffix('…').filter(|_| i + 1 == message.len()).unwrap_or(row);
            for word in row.split(' ') {
                assert_eq!(word, words[at], "{w}x{h}: cut word in `{row}`:\n{t}");
                at += 1;
            }
        }
        if at < words.len() {
            assert!(message.last().unwrap().ends_with('…'), "{w}x{h}: shortened without `…`:\n{t}");
        }
        // A short message stays on the status row.
        let vm = ViewModel { message: "collect: ok".into(), ..ViewModel::default() };
        let t = text(&draw(w, h, &vm, &UiState::default()));
        assert!(t.lines().any(|r| r.contains("paused") && r.contains("collect: ok")), "{t}");
    }
    // At 200 columns a message of 120 columns is on the status row, whole.
    let mid = "episode: unknown controller `lqr` (expected one of pp, mpc, naive, agem, agem-me, gem, \
               replay, ewc, joint) ok";
    let vm = ViewModel { message: mid.into(), ..ViewModel::default() };
    let t = text(&draw(200, 50, &vm, &UiState::default()));
    assert!(t.lines().any(|r| r.contains("paused") && r.trim_end().ends_with(mid)), "{t}");
}

/// What a random key session may type after `:`: script commands, valid and not.
/// While work runs, often `stop`.
fn typed_command(rng: &mut impl rand::RngExt, dir: &str, busy: bool) -> String {
    if busy && rng.random_range(0..3) == 0 {
        return "stop".into();
    }
    let valid = [
        "collect 1".to_string(),
        "collect all".into(),
        "learn 1".into(),
        "learn all".into(),
        "evaluate".into(),
        "method naive".into(),
        "method agem".into(),
        "method agem-me".into(),
        "method gem".into(),
        "controller pp".into(),
        "controller mpc".into(),
        "controller agem-me".into(),
        "controller lqr".into(),
        "episode S1 10".into(),
        "episode S2 12 pp".into(),
        "episode S3 7.5 agem".into(),
        "episode S9 10".into(),
        format!("tick {}", rng.random_range(1..200)),
        "run".into(),
        "stop".into(),
        format!("save {dir}/a"),
        format!("load {dir}/a"),
        format!("load {dir}/missing"),
        "assert tasks >= 0".into(),
        "assert B < 1".into(),
        "assert completed".into(),
        "# a comment".into(),
        String::new(),
    ];
    let mut text: Vec<char> = valid[rng.random_range(0..valid.len())].chars().collect();
    // Damage some: a character dropped, replaced or added.
    const JUNK: &[char] = &['x', '1', '0', ' ', '#', '.', '<', '=', '/', '-', 'é', 'S', 'e'];
    for _ in 0..rng.random_range(0..3) {
        let i = rng.random_range(0..=text.len());
        let c = JUNK[rng.random_range(0..JUNK.len())];
        match rng.random_range(0..3) {
            0 if i < text.len() => {
                text.remove(i);
            }
            1 if i < text.len() => text[i] = c,
            _ => text.insert(i, c),
        }
    }
    let line: String = text.into_iter().collect();
    // Saves and loads stay in the test's folder.
    match lpt_workbench::Command::parse(&line) {
        Ok(Some(lpt_workbench::Command::Save(p) | lpt_workbench::Command::Load(p)))
            if !p.starts_with(&format!("{dir}/")) =>
        {
            "bogus".into()
        }
        _ => line,
    }
}

/// Seeded random key sessions (every key of the keymap, unbound keys, `:` commands typed with
/// valid and invalid text then Enter or Esc, resizes down to 1x1) against `TestBackend`: never a
/// panic, and the commands the TUI gave, replayed headless as a script, reach the same state
/// bit for bit. Work advances a fixed budget per frame (not wall-clock time), so a session is
/// the same every run; keys that start long work are rationed.
#[test]
fn random_key_sessions_never_panic_and_replay_as_a_script() {
    use super::app::WorkbenchApp;
    use super::keymap::Action;
    use super::terminal::{AppLike, LoopConfig, ScriptedEvents, run_app_with};
    use crossterm::event::{Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
    use lpt_workbench::{Script, Workbench};
    use rand::{RngExt, SeedableRng};
    use std::time::Duration;

    /// The app with deterministic frames.
    struct Fixed<'a> {
        app: &'a mut WorkbenchApp,
        units: usize,
    }
    impl AppLike for Fixed<'_> {
        fn view_model(&self) -> ViewModel<'_> {
            self.app.view_model()
        }
        fn on_action(&mut self, action: Action) -> bool {
            self.app.on_action(action)
        }
        fn on_tick(&mut self, _budget: Duration) {
            self.app.tick_units(self.units);
        }
        fn on_command_line(&mut self, line: &str) {
            self.app.on_command_line(line)
        }
        fn quit_armed(&self) -> bool {
            self.app.quit_armed()
        }
        fn cancel_quit(&mut self) {
            self.app.cancel_quit()
        }
        fn evaluations(&self) -> usize {
            self.app.evaluations()
        }
    }

    const KEYS: usize = 3000;
    const SIZES: [(u16, u16); 10] =
        [(1, 1), (20, 5), (0, 0), (79, 24), (80, 23), (80, 24), (100, 30), (120, 36), (160, 45), (200, 50)];
    let dir = std::env::temp_dir().join(format!("lpt-tui-keys-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let dir_name = dir.display().to_string();
    let quick = || Workbench::from_scenario(lpt_scenario::Scenario::quick()).unwrap();
    let mut app = WorkbenchApp::new(quick()).with_save_name(&format!("{dir_name}/tui.json"));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
    let mut ui = UiState::default();
    // Keys that start long work (an MPC run, an evaluation, a save), and how many are left.
    let mut rationed: std::collections::HashMap<char, usize> =
        [(' ', 6), ('r', 8), ('e', 8), ('L', 3), ('S', 6), ('O', 6), (':', 400)].into_iter().collect();
    let (mut keys, mut frames) = (0, 0);
    let press = |code: KeyCode, mods: KeyModifiers| Some(Event::Key(KeyEvent::new(code, mods)));
    while keys < KEYS {
        let mut events = Vec::new();
        for _ in 0..rng.random_range(1..10) {
            let roll = rng.random_range(0..100);
            if roll < 15 {
                // A typed command: `:`, some text, maybe a correction, then Enter (or Esc).
                let Some(left) = rationed.get_mut(&':').filter(|left| **left > 0) else { continue };
                *left -= 1;
                events.push(press(KeyCode::Char(':'), KeyModifiers::NONE));
                for c in typed_command(&mut rng, &dir_name, app.wb.busy()).chars() {
                    events.push(press(KeyCode::Char(c), KeyModifiers::NONE));
                }
                if rng.random_range(0..8) == 0 {
                    events.push(press(KeyCode::Backspace, KeyModifiers::NONE));
                }
                let end = if rng.random_range(0..10) == 0 { KeyCode::Esc } else { KeyCode::Enter };
                events.push(press(end, KeyModifiers::NONE));
            } else if roll < 70 {
                let b = KEYMAP[rng.random_range(0..KEYMAP.len())];
                if let KeyCode::Char(c) = b.key.code
                    && let Some(left) = rationed.get_mut(&c)
                {
                    if *left == 0 {
                        continue;
                    }
                    *left -= 1;
                }
                // `:` alone opens the command line: the keys after it are typed into it.
                events.push(press(b.key.code, b.key.mods));
            } else if roll < 80 {
                // Unbound keys, chords and releases.
                let code =
                    [KeyCode::F(5), KeyCode::Home, KeyCode::Char('w'), KeyCode::Char('#'), KeyCode::Enter]
                        [rng.random_range(0..5)];
                let mods =
                    [KeyModifiers::NONE, KeyModifiers::CONTROL, KeyModifiers::ALT][rng.random_range(0..3)];
                let mut ev = KeyEvent::new(code, mods);
                if rng.random_range(0..4) == 0 {
                    ev.kind = KeyEventKind::Release;
                }
                events.push(Some(Event::Key(ev)));
            } else if roll < 88 {
                let (w, h) = SIZES[rng.random_range(0..SIZES.len())];
                terminal.backend_mut().resize(w, h);
                events.push(Some(Event::Resize(w, h)));
            } else {
                events.push(None); // a frame without input: work advances
            }
        }
        keys += events.iter().filter(|e| matches!(e, Some(Event::Key(_)))).count();
        // Once the events are used up the source answers Ctrl-C, which closes an open command
        // line and then quits.
        let mut source = ScriptedEvents::new(events);
        let units =
            if rng.random_range(0..2) == 0 { rng.random_range(1..300) } else { rng.random_range(1..3000) };
        let mut fixed = Fixed { app: &mut app, units };
        run_app_with(&mut terminal, &mut fixed, &mut ui, &mut source, LoopConfig::default()).unwrap();
        frames += source.polls;
        assert!(ui.command_line.is_none());
    }
    while app.wb.busy() {
        app.tick_units(1 << 16);
    }
    let log = app.command_log().script();
    let n = log.lines().count();
    assert!(n > 50, "a session gives the workbench many commands: {n}\n{log}");
    assert!(app.wb.learned() > 0 && !app.wb.runs().is_empty(), "the session did work:\n{log}");
    let script = Script::parse("session.lpt", &log).unwrap();
    let mut replay = quick();
    script.run(&mut replay, None, |_| Ok(())).unwrap_or_else(|e| panic!("{e}\n{log}"));
    assert!(replay.snapshot_bytes() == app.wb.snapshot_bytes(), "the replay differs:\n{log}");
    let _ = std::fs::remove_dir_all(&dir);
    let stopped =
        app.wb.events().iter().filter(|e| matches!(e, lpt_workbench::Event::Stopped { .. })).count();
    eprintln!("{keys} keys, {frames} polls, {n} commands, {stopped} stopped jobs");
}

/// The Tasks pane lists the selected method's further tests after its last task: the error of
/// a completed drive, the kind of failure of another.
#[test]
fn tasks_pane_shows_the_further_tests() {
    let d = demo();
    let mut vm = d.view_model();
    vm.further_tests = vec![
        FurtherTest {
            name: "norisring".into(),
            after_task: 12,
            completed: true,
            max_abs_ey: 0.2134,
            failure: None,
        },
        FurtherTest {
            name: "S1-slow".into(),
            after_task: 12,
            completed: false,
            max_abs_ey: 2.5,
            failure: Some("off-road e_y -2.51 m".into()),
        },
    ];
    for (w, h) in [(80, 24), (160, 48)] {
        let t = text(&draw(w, h, &vm, &UiState { pane: Pane::Tasks, ..UiState::default() }));
        let want = "tests after task 12: norisring 0.213 m | S1-slow off-road";
        assert!(t.contains(want), "{w}x{h}:\n{t}");
    }
    vm.further_tests.clear();
    let t = text(&draw(80, 24, &vm, &UiState { pane: Pane::Tasks, ..UiState::default() }));
    assert!(!t.contains("tests after task"), "{t}");
}

/// A phased stream: every row carries its phase band, the first row of a phase names its car,
/// and a stream without phases has no band column.
#[test]
fn tasks_pane_bands_the_phases_and_names_their_car() {
    let d = demo();
    let mut vm = d.view_model();
    let n = vm.runs.len();
    for (i, r) in vm.runs.iter_mut().enumerate() {
        let (phase, car) = if i < n / 2 { (0, "[vehicle]") } else { (1, "mass=2600.0") };
        r.phase = Some((phase, car.into()));
    }
    let ui = UiState { pane: Pane::Tasks, tasks_scroll: Some(n / 2 - 1), ..UiState::default() };
    let buf = draw(200, 50, &vm, &ui);
    let t = text(&buf);
    assert!(t.contains("· mass=2600.0"), "{t}");
    assert_eq!(t.matches("· mass=2600.0").count(), 1, "only the phase's first row: {t}");
    let bands: Vec<&str> = t.lines().filter(|l| l.contains('▌')).collect();
    assert!(bands.len() >= 5, "{t}");
    // The band of a second-phase row is another colour than a first-phase row's.
    let colour_at = |needle: &str| {
        let y = t.lines().position(|l| l.contains(needle)).unwrap() as u16;
        (0..200).map(|x| &buf[(x, y)]).find(|c| c.symbol() == "▌").unwrap().fg
    };
    let first = vm.runs[n / 2 - 1].label.clone();
    assert_ne!(colour_at(&first), colour_at("· mass=2600.0"));
    for r in vm.runs.iter_mut() {
        r.phase = None;
    }
    assert!(!text(&draw(200, 50, &vm, &ui)).contains('▌'));
}

/// `f` shows the focused pane on the whole screen in the full layout (the Memory pane then has
/// room for its counts and scatter), and `f` again brings every pane back.
#[test]
fn f_shows_the_focused_pane_full_screen() {
    let d = demo();
    let vm = d.view_model();
    let mut ui = UiState { pane: Pane::Memory, ..UiState::default() };
    let every = text(&draw(120, 36, &vm, &ui));
    assert!(every.contains("Tasks:") && every.contains("f: full screen"), "{every}");
    ui.handle(crate::tui::keymap::Action::ToggleMaximise, &vm);
    let one = text(&draw(120, 36, &vm, &ui));
    assert!(!one.contains("Tasks:") && !one.contains("f: full screen"), "{one}");
    assert!(one.contains("x:y_ref"), "the scatter shows: {one}");
    ui.handle(crate::tui::keymap::Action::ToggleMaximise, &vm);
    assert_eq!(text(&draw(120, 36, &vm, &ui)), every);
}

/// At 120x36 the Tasks table's labels keep their profile: `sine` and `constant` runs stay apart
/// in their short forms (`~1:60`, `const`).
#[test]
fn narrow_task_labels_keep_their_profile() {
    let d = demo();
    let vm = d.view_model();
    let ui = UiState { pane: Pane::Tasks, ..UiState::default() };
    let t = text(&draw(120, 36, &vm, &ui));
    let rows: Vec<&str> = t.lines().filter(|l| l.contains("S2@") || l.contains("S3@")).collect();
    assert!(rows.iter().any(|r| r.contains("~1:60")) && rows.iter().any(|r| r.contains("const")), "{t}");
}
