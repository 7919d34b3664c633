//! Terminal safety and the event loop.
//!
//! [`TerminalGuard::enter`] switches to raw mode and the alternate screen and installs a panic
//! hook that restores the terminal before the panic message is printed; dropping the guard
//! restores it too. So quitting, returning an error and panicking all leave a usable shell.
//! [`restore`] is idempotent (it only undoes what [`setup`] did). In raw mode Ctrl-C is not a
//! signal but a key, which the keymap binds to quit (so it restores the terminal as `q` does).
//!
//! [`run_app`] is the main loop, generic over the ratatui backend and the event source, so
//! tests drive it with `TestBackend` and [`ScriptedEvents`]. Each turn: draw one frame, wait
//! for input up to the frame interval, handle every pending event (keys through the keymap,
//! view actions by [`UiState::handle`], the rest by [`AppLike::on_action`]; resizes redraw),
//! then give the application one bounded slice of work ([`AppLike::on_tick`]).

use super::keymap::{Action, action_for};
use super::line_editor::{Edit, remember};
use super::render::{Rendered, render};
use super::state::UiState;
use super::view_model::ViewModel;
use lpt_workbench::Command;
use ratatui::Terminal;
use ratatui::backend::{Backend, CrosstermBackend};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyModifiers};
use ratatui::crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::crossterm::{cursor, execute};
use std::collections::VecDeque;
use std::io::{self, Stdout};
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Raw mode and the alternate screen are on (set by [`setup`], cleared by [`restore`]).
static ACTIVE: AtomicBool = AtomicBool::new(false);

/// Enter raw mode and the alternate screen, hide the cursor. On failure nothing stays changed.
pub fn setup() -> io::Result<()> {
    enable_raw_mode()?;
    ACTIVE.store(true, Ordering::SeqCst);
    if let Err(e) = execute!(io::stdout(), EnterAlternateScreen, cursor::Hide) {
        let _ = restore();
        return Err(e);
    }
    Ok(())
}

/// Leave the alternate screen and raw mode, show the cursor. A no-op unless [`setup`] ran.
pub fn restore() -> io::Result<()> {
    if !ACTIVE.swap(false, Ordering::SeqCst) {
        return Ok(());
    }
    let raw = disable_raw_mode();
    let screen = execute!(io::stdout(), LeaveAlternateScreen, cursor::Show);
    raw.and(screen)
}

/// Is the terminal currently set up by [`setup`]?
pub fn is_active() -> bool {
    ACTIVE.load(Ordering::SeqCst)
}

/// Install (once per process) a panic hook that restores the terminal, then runs the hook
/// that was installed before (which prints the panic).
pub fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let _ = restore();
            previous(info);
        }));
    });
}

/// The terminal in TUI mode; restored when dropped (quit, error return, unwinding panic).
/// Generic over the backend so the restore on every way out is tested with a `TestBackend`
/// ([`TerminalGuard::with_restore`]).
pub struct TerminalGuard<B: Backend = CrosstermBackend<Stdout>> {
    terminal: Terminal<B>,
    restore: fn() -> io::Result<()>,
}

impl TerminalGuard {
    /// Install the panic hook, set the terminal up and wrap stdout in a ratatui terminal.
    pub fn enter() -> io::Result<TerminalGuard> {
        install_panic_hook();
        setup()?;
        match Terminal::new(CrosstermBackend::new(io::stdout())) {
            Ok(terminal) => Ok(TerminalGuard { terminal, restore }),
            Err(e) => {
                let _ = restore();
                Err(e)
            }
        }
    }
}

impl<B: Backend> TerminalGuard<B> {
    /// A guard over `terminal` that calls `restore` once when dropped ([`enter`](Self::enter)
    /// uses [`restore`]).
    pub fn with_restore(terminal: Terminal<B>, restore: fn() -> io::Result<()>) -> Self {
        TerminalGuard { terminal, restore }
    }

    pub fn terminal(&mut self) -> &mut Terminal<B> {
        &mut self.terminal
    }

    /// Run `body` (the event loop: [`run_app`], [`run_app_with`]) on the guarded terminal,
    /// consuming the guard: the terminal is restored before this returns, whether the user quit
    /// or `body` failed (its error is returned after the restore), and while a panic unwinds.
    pub fn run<T>(mut self, body: impl FnOnce(&mut Terminal<B>) -> anyhow::Result<T>) -> anyhow::Result<T> {
        body(&mut self.terminal)
    }
}

impl<B: Backend> Drop for TerminalGuard<B> {
    fn drop(&mut self) {
        let _ = (self.restore)();
    }
}

/// What the event loop needs from the application.
pub trait AppLike {
    /// What to draw now.
    fn view_model(&self) -> ViewModel<'_>;
    /// A non-view action (see [`Action::is_ui`]); return `true` to quit ([`Action::Quit`] may
    /// ask first, see [`quit_armed`](Self::quit_armed)).
    fn on_action(&mut self, action: Action) -> bool;
    /// The application asked "quit?" (unsaved work): `y` then quits, as a second `q` does.
    fn quit_armed(&self) -> bool {
        false
    }
    /// Any other key withdraws that question.
    fn cancel_quit(&mut self) {}
    /// Evaluations finished so far: the Results overlay opens when the count changes.
    fn evaluations(&self) -> usize {
        0
    }
    /// Autopsies finished so far: the Autopsy report opens when the count changes.
    fn autopsies(&self) -> usize {
        0
    }
    /// Advance running work by about `budget` of wall-clock time (called once per frame).
    fn on_tick(&mut self, budget: Duration);
    /// A line typed on the command line (`:`), in the script vocabulary (`help`, `q` and
    /// `quit` are the loop's own).
    fn on_command_line(&mut self, _line: &str) {}
    /// What Tab completes on the command line.
    fn completion_words(&self) -> Vec<String> {
        Command::WORDS.iter().map(|w| w.to_string()).collect()
    }
}

/// Edit the open command line with a key; `Some(line)` when Enter submits it (it then joins
/// the history).
pub fn edit_command_line(ui: &mut UiState, key: &KeyEvent, words: &[String]) -> Option<String> {
    let editor = ui.command_line.as_mut()?;
    match editor.key(key, &ui.history, words) {
        Edit::Typing => None,
        Edit::Cancel => {
            ui.command_line = None;
            None
        }
        Edit::Submit(line) => {
            ui.command_line = None;
            remember(&mut ui.history, &line);
            Some(line)
        }
    }
}

/// Where input comes from.
pub trait EventSource {
    /// The next event, waiting at most `timeout`; `None` when none arrived in time.
    fn next_event(&mut self, timeout: Duration) -> io::Result<Option<Event>>;
}

/// The real terminal's events (crossterm poll + read).
#[derive(Debug, Default)]
pub struct CrosstermEvents;

impl EventSource for CrosstermEvents {
    fn next_event(&mut self, timeout: Duration) -> io::Result<Option<Event>> {
        if event::poll(timeout)? { event::read().map(Some) } else { Ok(None) }
    }
}

/// A fixed script of events for tests: `None` items are polls that time out (the loop then
/// ticks). When the script is used up it answers Ctrl-C (which closes an open command line,
/// then quits, asking first when the application does), so a loop driven by it ends.
#[derive(Debug, Default)]
pub struct ScriptedEvents {
    events: VecDeque<Option<Event>>,
    /// Polls answered so far.
    pub polls: usize,
}

impl ScriptedEvents {
    pub fn new(events: impl IntoIterator<Item = Option<Event>>) -> ScriptedEvents {
        ScriptedEvents { events: events.into_iter().collect(), polls: 0 }
    }

    /// A script of plain key presses, one per poll.
    pub fn keys(codes: impl IntoIterator<Item = KeyCode>) -> ScriptedEvents {
        ScriptedEvents::new(codes.into_iter().map(|c| Some(Event::Key(KeyEvent::new(c, KeyModifiers::NONE)))))
    }
}

impl EventSource for ScriptedEvents {
    fn next_event(&mut self, _timeout: Duration) -> io::Result<Option<Event>> {
        self.polls += 1;
        Ok(self
            .events
            .pop_front()
            .unwrap_or_else(|| Some(Event::Key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)))))
    }
}

/// Timing of the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopConfig {
    /// Longest wait for input before the next tick and frame (~30 frames/s).
    pub frame: Duration,
    /// Work budget handed to [`AppLike::on_tick`] per frame.
    pub tick_budget: Duration,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig { frame: Duration::from_millis(33), tick_budget: Duration::from_millis(20) }
    }
}

/// Run the TUI on `terminal` with the real terminal's events, NO_COLOR from the environment
/// and the default timing, until the user quits.
pub fn run_app<B: Backend>(terminal: &mut Terminal<B>, app: &mut impl AppLike) -> anyhow::Result<()>
where
    B::Error: Send + Sync + 'static,
{
    run_app_with(terminal, app, &mut UiState::from_env(), &mut CrosstermEvents, LoopConfig::default())
}

/// [`run_app`] with an explicit view state, event source and timing.
pub fn run_app_with<B: Backend, A: AppLike, E: EventSource>(
    terminal: &mut Terminal<B>,
    app: &mut A,
    ui: &mut UiState,
    events: &mut E,
    cfg: LoopConfig,
) -> anyhow::Result<()>
where
    B::Error: Send + Sync + 'static,
{
    loop {
        let mut rendered = Rendered::default();
        let mut too_small = false;
        terminal.draw(|f| {
            let vm = app.view_model();
            too_small = super::render::LayoutKind::of(f.area()) == super::render::LayoutKind::TooSmall;
            rendered = render(f, f.area(), &vm, ui);
        })?;
        // Page sizes for the scroll keys, as drawn.
        ui.memory_page = rendered.memory_rows.unwrap_or(ui.memory_page);
        ui.tasks_page = rendered.tasks_rows.unwrap_or(ui.tasks_page);
        let mut timeout = cfg.frame;
        while let Some(ev) = events.next_event(timeout)? {
            timeout = Duration::ZERO;
            match ev {
                // Too small to show anything: only quit acts (nothing happens unseen).
                Event::Key(k)
                    if too_small
                        && action_for(&k) == Some(Action::Quit)
                        && dispatch(Action::Quit, app, ui) =>
                {
                    return Ok(());
                }
                Event::Key(_) if too_small => {}
                Event::Key(k) if ui.command_line.is_some() => {
                    if k.kind == crossterm::event::KeyEventKind::Release {
                        continue;
                    }
                    let words = if k.code == KeyCode::Tab { app.completion_words() } else { Vec::new() };
                    match edit_command_line(ui, &k, &words).as_deref().map(str::trim) {
                        Some("help") => ui.show_help = true,
                        Some("q" | "quit") if dispatch(Action::Quit, app, ui) => return Ok(()),
                        Some("q" | "quit") => {}
                        Some(line) => app.on_command_line(line),
                        None => {}
                    }
                }
                Event::Key(k) if app.quit_armed() && k.code == KeyCode::Char('y') => return Ok(()),
                Event::Key(k) => match action_for(&k) {
                    Some(a) if dispatch(a, app, ui) => return Ok(()),
                    Some(_) => {}
                    // A key bound to nothing still withdraws the quit question.
                    None => app.cancel_quit(),
                },
                // The next draw fills the new size; autoresize clears the old content.
                Event::Resize(..) => terminal.autoresize()?,
                _ => {}
            }
        }
        app.on_tick(cfg.tick_budget);
        let n = app.evaluations();
        if n != ui.results_seen {
            ui.results_seen = n;
            ui.show_results = true;
        }
        let n = app.autopsies();
        if n != ui.autopsies_seen {
            ui.autopsies_seen = n;
            ui.show_autopsy = true;
            // The memory table scrolls to the first entry the autopsy marks.
            let vm = app.view_model();
            if let Some(first) = super::autopsy::first_marked(&vm) {
                ui.memory_scroll = first.saturating_sub(1);
            }
        }
    }
}

/// Route one action; `true` means quit.
pub fn dispatch(action: Action, app: &mut impl AppLike, ui: &mut UiState) -> bool {
    if action != Action::Quit {
        app.cancel_quit();
    }
    // The help is modal: behind it only the keys that close it (and quit) do anything.
    use Action::{Help, PageDown, PageUp, Quit, ScrollDown, ScrollUp, Stop};
    let behind_help = matches!(action, Help | Stop | Quit | ScrollUp | ScrollDown | PageUp | PageDown);
    if ui.show_help && !behind_help {
        return false;
    }
    let consumed = {
        let vm = app.view_model();
        ui.handle(action, &vm)
    };
    if consumed {
        return false;
    }
    app.on_action(action)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::backend::TestBackend;

    #[derive(Default)]
    struct FakeApp {
        actions: Vec<Action>,
        ticks: usize,
    }

    impl AppLike for FakeApp {
        fn view_model(&self) -> ViewModel<'_> {
            ViewModel {
                scenario: "fake".into(),
                message: format!("{} actions {} ticks", self.actions.len(), self.ticks),
                ..ViewModel::default()
            }
        }
        fn on_action(&mut self, action: Action) -> bool {
            self.actions.push(action);
            action == Action::Quit
        }
        fn on_tick(&mut self, _budget: Duration) {
            self.ticks += 1;
        }
    }

    fn key(c: char) -> Option<Event> {
        Some(Event::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)))
    }

    #[test]
    fn loop_routes_actions_ticks_redraws_on_resize_and_quits() {
        let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
        let mut app = FakeApp::default();
        let mut ui = UiState::default();
        let esc = Some(Event::Key(KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE)));
        let mut events = ScriptedEvents::new([
            key('l'),
            None,
            key('?'), // view action: help
            key('z'), // the help is modal: ignored
            Some(Event::Resize(100, 30)),
            None,
            esc, // closes the help
            key('z'),
            key('m'),
            None,
            key('q'),
            key('n'), // never reached
        ]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert_eq!(app.actions, vec![Action::Learn, Action::CycleMethod, Action::Quit]);
        assert!(!ui.show_help && ui.zoom);
        assert_eq!(app.ticks, 3);
        assert_eq!(events.polls, 11);
    }

    /// In a frame too small to show anything only quit acts: `?` and `l` at 60x20 do nothing,
    /// and after resizing back the keys act again.
    #[test]
    fn keys_do_nothing_unseen_in_a_frame_too_small() {
        let mut terminal = Terminal::new(TestBackend::new(60, 20)).unwrap();
        let (mut app, mut ui) = (FakeApp::default(), UiState::default());
        let mut events = ScriptedEvents::new([key('?'), key('l'), None, key('q')]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert!(!ui.show_help);
        assert_eq!(app.actions, vec![Action::Quit]);
        terminal.backend_mut().resize(80, 24);
        let mut events = ScriptedEvents::new([None, key('l'), key('q')]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert_eq!(app.actions, vec![Action::Quit, Action::Learn, Action::Quit]);
    }

    /// `:help` opens the help, `:q` quits; the line joins the history.
    #[test]
    fn the_command_line_knows_help_and_quit() {
        let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
        let (mut app, mut ui) = (FakeApp::default(), UiState::default());
        let enter = Some(Event::Key(KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE)));
        let mut events =
            ScriptedEvents::new([key(':'), key('h'), key('e'), key('l'), key('p'), enter.clone(), None]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert!(ui.show_help);
        assert!(format!("{}", terminal.backend()).contains("Help"));
        ui.show_help = false;
        let mut events = ScriptedEvents::new([key(':'), key('q'), enter, key('n')]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert_eq!(events.polls, 3);
        assert_eq!(ui.history, ["help", "q"]);
    }

    /// Events that fail, as a terminal that went away.
    struct BrokenEvents;

    impl EventSource for BrokenEvents {
        fn next_event(&mut self, _timeout: Duration) -> io::Result<Option<Event>> {
            Err(io::Error::other("the terminal went away"))
        }
    }

    /// An app that panics on its first action.
    struct PanickingApp;

    impl AppLike for PanickingApp {
        fn view_model(&self) -> ViewModel<'_> {
            ViewModel::default()
        }
        fn on_action(&mut self, _action: Action) -> bool {
            panic!("the app failed");
        }
        fn on_tick(&mut self, _budget: Duration) {}
    }

    static RESTORES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

    fn counting_restore() -> io::Result<()> {
        RESTORES.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }

    /// The guard restores the terminal exactly once on each way out of the loop: an error
    /// (returned after the restore), a panic unwinding through it, a quit. (That `restore`
    /// really leaves raw mode and the alternate screen needs a terminal: see `restore`.)
    #[test]
    fn the_guard_restores_on_error_panic_and_quit() {
        let guard = || {
            TerminalGuard::with_restore(Terminal::new(TestBackend::new(80, 24)).unwrap(), counting_restore)
        };
        let cfg = LoopConfig::default();
        let mut ui = UiState::default();
        let err = guard().run(|t| run_app_with(t, &mut FakeApp::default(), &mut ui, &mut BrokenEvents, cfg));
        assert!(err.unwrap_err().to_string().contains("went away"));
        assert_eq!(RESTORES.load(Ordering::SeqCst), 1, "restored on the error return");
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut events = ScriptedEvents::new([key('n')]);
            guard().run(|t| run_app_with(t, &mut PanickingApp, &mut UiState::default(), &mut events, cfg))
        }));
        assert!(panicked.is_err());
        assert_eq!(RESTORES.load(Ordering::SeqCst), 2, "restored while the panic unwound");
        let mut events = ScriptedEvents::new([key('q')]);
        guard().run(|t| run_app_with(t, &mut FakeApp::default(), &mut ui, &mut events, cfg)).unwrap();
        assert_eq!(RESTORES.load(Ordering::SeqCst), 3, "restored on quit");
    }

    #[test]
    fn exhausted_script_quits_and_restore_without_setup_is_a_no_op() {
        let mut terminal = Terminal::new(TestBackend::new(1, 1)).unwrap();
        let mut app = FakeApp::default();
        let mut events = ScriptedEvents::default();
        run_app_with(&mut terminal, &mut app, &mut UiState::default(), &mut events, LoopConfig::default())
            .unwrap();
        assert_eq!(app.actions, vec![Action::Quit]);
        assert!(!is_active());
        restore().unwrap();
        assert!(!is_active());
    }
}
