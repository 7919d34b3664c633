//! The one keymap table: it decides what a key does ([`action_for`]), draws the help overlay
//! ([`crate::tui::render()`] lists every [`Binding`]) and the status-bar hints ([`hints`]).
//!
//! [`Action`]s are UI-level: the ones for which [`Action::is_ui`] is true change only the view
//! ([`crate::tui::UiState::handle`]); the others are for the application glue, which maps them
//! to workbench commands.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

/// What a key press asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Action {
    // --- workbench actions (for the glue) ---
    /// Play / pause the current episode.
    PlayPause,
    /// One control step of the current episode.
    Step,
    /// Run the current episode to its end.
    RunToEnd,
    /// Collect the next task of the stream.
    NextTask,
    /// Learn the next task (every selected method).
    Learn,
    /// Learn every remaining task.
    LearnAll,
    /// Evaluate (b row, B, BWT, closed-loop test).
    Evaluate,
    /// The autopsy of the ended drive of a method's policy (again: show or close its report).
    Autopsy,
    /// Select the next method.
    CycleMethod,
    /// Select the next controller (pp, mpc, the method's policy).
    CycleController,
    /// Save the workbench.
    Save,
    /// Load the last save.
    Load,
    /// Quit (asks once when learning is unsaved: the application decides).
    Quit,
    /// Stop the running job and drop the queued commands; closes the help when it is shown.
    Stop,
    // --- view actions (handled by UiState) ---
    /// Open the command line: type any script command (`episode S2 12 pp`, `save run1`, ...).
    CommandLine,
    /// Toggle the help overlay.
    Help,
    /// Toggle the Results overlay (B, BWT, F, b row, closed-loop test per method).
    ToggleResults,
    /// Toggle the zoom window around the vehicle (Trace, Steering, Road).
    ToggleZoom,
    /// Show the focused pane on the whole screen (again: every pane).
    ToggleMaximise,
    /// Narrow the zoom window.
    ZoomIn,
    /// Widen the zoom window.
    ZoomOut,
    /// Next pane (compact layout shows one pane; full layout moves the focus).
    NextPane,
    /// Previous pane.
    PrevPane,
    /// Show pane `n` (0-based index into [`crate::tui::Pane::ALL`]).
    ShowPane(u8),
    /// Scroll the memory table up one row.
    ScrollUp,
    /// Scroll the memory table down one row.
    ScrollDown,
    /// Scroll the memory table up one page.
    PageUp,
    /// Scroll the memory table down one page.
    PageDown,
    /// Scroll to the first row.
    Home,
    /// Scroll to the last row.
    End,
    /// Next state axis on the scatter's x axis.
    CycleScatterX,
    /// Next state axis on the scatter's y axis.
    CycleScatterY,
}

impl Action {
    /// True for actions that only change the view ([`crate::tui::UiState::handle`]).
    pub fn is_ui(self) -> bool {
        use Action::*;
        matches!(
            self,
            Help | ToggleResults
                | CommandLine
                | ToggleZoom
                | ToggleMaximise
                | ZoomIn
                | ZoomOut
                | NextPane
                | PrevPane
                | ShowPane(_)
                | ScrollUp
                | ScrollDown
                | PageUp
                | PageDown
                | Home
                | End
                | CycleScatterX
                | CycleScatterY
        )
    }
}

/// A key: code plus the modifiers that must be held. For character keys SHIFT is ignored
/// when matching (the character itself says `L` or `l`; terminals differ in reporting SHIFT).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Key {
    pub code: KeyCode,
    pub mods: KeyModifiers,
}

impl Key {
    /// A plain key.
    pub const fn plain(code: KeyCode) -> Key {
        Key { code, mods: KeyModifiers::NONE }
    }

    /// A character key.
    pub const fn ch(c: char) -> Key {
        Key::plain(KeyCode::Char(c))
    }

    /// Ctrl + character.
    pub const fn ctrl(c: char) -> Key {
        Key { code: KeyCode::Char(c), mods: KeyModifiers::CONTROL }
    }

    /// Does a key event press this key?
    pub fn matches(&self, ev: &KeyEvent) -> bool {
        if ev.kind == KeyEventKind::Release {
            return false;
        }
        let relevant = KeyModifiers::CONTROL | KeyModifiers::ALT;
        match (self.code, ev.code) {
            (KeyCode::Char(a), KeyCode::Char(b)) => {
                let same =
                    a == b || (self.mods.contains(KeyModifiers::CONTROL) && a.eq_ignore_ascii_case(&b));
                same && (ev.modifiers & relevant) == (self.mods & relevant)
            }
            // crossterm reports Shift+Tab as BackTab, sometimes with SHIFT held.
            (KeyCode::BackTab, KeyCode::BackTab) => true,
            (a, b) => a == b && (ev.modifiers & relevant) == (self.mods & relevant),
        }
    }

    /// How the key is written in help and hints (`space`, `L`, `^C`, `tab`, `PgDn`).
    pub fn label(&self) -> String {
        let base = match self.code {
            KeyCode::Char(' ') => "space".to_string(),
            KeyCode::Char(c) => c.to_string(),
            KeyCode::Tab => "tab".into(),
            KeyCode::BackTab => "S-tab".into(),
            KeyCode::Esc => "esc".into(),
            KeyCode::Enter => "enter".into(),
            KeyCode::Up => "up".into(),
            KeyCode::Down => "down".into(),
            KeyCode::Left => "left".into(),
            KeyCode::Right => "right".into(),
            KeyCode::PageUp => "PgUp".into(),
            KeyCode::PageDown => "PgDn".into(),
            KeyCode::Home => "home".into(),
            KeyCode::End => "end".into(),
            KeyCode::F(n) => format!("F{n}"),
            other => format!("{other:?}"),
        };
        if self.mods.contains(KeyModifiers::CONTROL) { format!("^{}", base.to_uppercase()) } else { base }
    }
}

/// One row of the keymap: the key, what it does, and its help text (at most
/// [`HELP_MAX`] characters so the overlay fits 80 columns). `hint` is the short word of the
/// status-bar hint, or `None` to keep the binding out of the hints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    pub key: Key,
    pub action: Action,
    pub help: &'static str,
    pub hint: Option<&'static str>,
}

/// Longest help text (the help overlay uses two columns at 80x24).
pub const HELP_MAX: usize = 26;

const fn b(key: Key, action: Action, help: &'static str, hint: Option<&'static str>) -> Binding {
    Binding { key, action, help, hint }
}

/// Every key binding, in help order. Status-bar hints follow the same order.
pub static KEYMAP: &[Binding] = &[
    b(Key::ch(' '), Action::PlayPause, "play / pause episode", Some("play")),
    b(Key::ch('s'), Action::Step, "single control step", Some("step")),
    b(Key::ch('r'), Action::RunToEnd, "run episode to its end", Some("run")),
    b(Key::ch('n'), Action::NextTask, "collect next task", Some("collect")),
    b(Key::ch('l'), Action::Learn, "learn next task", Some("learn")),
    b(Key::ch('L'), Action::LearnAll, "learn all remaining tasks", Some("all")),
    b(Key::ch('e'), Action::Evaluate, "evaluate (b row, B, BWT)", Some("eval")),
    b(Key::ch('v'), Action::ToggleResults, "results: B, BWT, F, test", Some("results")),
    b(Key::ch('a'), Action::Autopsy, "autopsy of the last drive", None),
    b(Key::ch('m'), Action::CycleMethod, "cycle method", Some("method")),
    b(Key::ch('c'), Action::CycleController, "cycle controller", Some("ctrl")),
    b(Key::ch(':'), Action::CommandLine, "type a script command", None),
    b(Key::ch('S'), Action::Save, "save workbench", None),
    b(Key::ch('O'), Action::Load, "load last save", None),
    b(Key::ch('z'), Action::ToggleZoom, "zoom around vehicle", Some("zoom")),
    b(Key::ch('f'), Action::ToggleMaximise, "focused pane full screen", None),
    b(Key::ch('+'), Action::ZoomIn, "narrow zoom window", None),
    b(Key::ch('-'), Action::ZoomOut, "widen zoom window", None),
    b(Key::plain(KeyCode::Tab), Action::NextPane, "next pane", Some("pane")),
    b(Key::plain(KeyCode::BackTab), Action::PrevPane, "previous pane", None),
    b(Key::ch('1'), Action::ShowPane(0), "show Road pane", None),
    b(Key::ch('2'), Action::ShowPane(1), "show Trace pane", None),
    b(Key::ch('3'), Action::ShowPane(2), "show Steering pane", None),
    b(Key::ch('4'), Action::ShowPane(3), "show Memory pane", None),
    b(Key::ch('5'), Action::ShowPane(4), "show Tasks pane", None),
    b(Key::ch('k'), Action::ScrollUp, "scroll up (Memory, Tasks)", None),
    b(Key::plain(KeyCode::Up), Action::ScrollUp, "scroll up", None),
    b(Key::ch('j'), Action::ScrollDown, "scroll down", None),
    b(Key::plain(KeyCode::Down), Action::ScrollDown, "scroll down", None),
    b(Key::plain(KeyCode::PageUp), Action::PageUp, "page up", None),
    b(Key::plain(KeyCode::PageDown), Action::PageDown, "page down", None),
    b(Key::plain(KeyCode::Home), Action::Home, "first row", None),
    b(Key::plain(KeyCode::End), Action::End, "last row", None),
    b(Key::ch('x'), Action::CycleScatterX, "scatter: next x axis", None),
    b(Key::ch('y'), Action::CycleScatterY, "scatter: next y axis", None),
    b(Key::ch('?'), Action::Help, "toggle this help", Some("help")),
    b(Key::plain(KeyCode::Esc), Action::Stop, "stop job / close help", Some("stop")),
    b(Key::ch('q'), Action::Quit, "quit", Some("quit")),
    b(Key::ctrl('c'), Action::Quit, "quit", None),
];

/// The action a key event asks for, through [`KEYMAP`] (first match wins).
pub fn action_for(ev: &KeyEvent) -> Option<Action> {
    KEYMAP.iter().find(|b| b.key.matches(ev)).map(|b| b.action)
}

/// The bindings of an action, in table order.
pub fn bindings_of(action: Action) -> impl Iterator<Item = &'static Binding> {
    KEYMAP.iter().filter(move |b| b.action == action)
}

/// Status-bar hints: `(key label, word)` of the bindings with a hint, in table order, as many
/// as fit in `width` columns written as `key word key word ...` (one space apart); `? help`
/// and `q quit` are always kept (they come last).
pub fn hint_items(width: usize, busy: bool) -> Vec<(String, &'static str)> {
    let items: Vec<(String, &'static str, Action)> =
        KEYMAP.iter().filter_map(|b| b.hint.map(|h| (b.key.label(), h, b.action))).collect();
    let always = |a: Action| matches!(a, Action::Help | Action::Quit) || (busy && a == Action::Stop);
    let len = |k: &String, h: &str| k.chars().count() + 1 + h.chars().count() + 1;
    let tail: Vec<(String, &'static str)> =
        items.iter().filter(|i| always(i.2)).map(|i| (i.0.clone(), i.1)).collect();
    let mut used: usize = tail.iter().map(|(k, h)| len(k, h)).sum();
    let mut out = Vec::new();
    for (k, h, a) in &items {
        if always(*a) {
            continue;
        }
        if used + len(k, h) > width + 1 {
            break;
        }
        used += len(k, h);
        out.push((k.clone(), *h));
    }
    out.extend(tail);
    out
}

/// [`hint_items`] as one line of text.
pub fn hints(width: usize, busy: bool) -> String {
    hint_items(width, busy).iter().map(|(k, h)| format!("{k} {h}")).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(code: KeyCode, mods: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, mods)
    }

    #[test]
    fn keys_map_to_actions_through_the_table() {
        let cases = [
            (KeyCode::Char(' '), KeyModifiers::NONE, Action::PlayPause),
            (KeyCode::Char('s'), KeyModifiers::NONE, Action::Step),
            (KeyCode::Char('r'), KeyModifiers::NONE, Action::RunToEnd),
            (KeyCode::Char('n'), KeyModifiers::NONE, Action::NextTask),
            (KeyCode::Char('l'), KeyModifiers::NONE, Action::Learn),
            (KeyCode::Char('L'), KeyModifiers::SHIFT, Action::LearnAll),
            (KeyCode::Char('L'), KeyModifiers::NONE, Action::LearnAll),
            (KeyCode::Char('m'), KeyModifiers::NONE, Action::CycleMethod),
            (KeyCode::Char('a'), KeyModifiers::NONE, Action::Autopsy),
            (KeyCode::Char('c'), KeyModifiers::NONE, Action::CycleController),
            (KeyCode::Char('S'), KeyModifiers::SHIFT, Action::Save),
            (KeyCode::Char('O'), KeyModifiers::SHIFT, Action::Load),
            (KeyCode::Char('q'), KeyModifiers::NONE, Action::Quit),
            (KeyCode::Char('c'), KeyModifiers::CONTROL, Action::Quit),
            (KeyCode::Char('?'), KeyModifiers::SHIFT, Action::Help),
            (KeyCode::Char('z'), KeyModifiers::NONE, Action::ToggleZoom),
            (KeyCode::Char('f'), KeyModifiers::NONE, Action::ToggleMaximise),
            (KeyCode::Tab, KeyModifiers::NONE, Action::NextPane),
            (KeyCode::BackTab, KeyModifiers::SHIFT, Action::PrevPane),
            (KeyCode::Down, KeyModifiers::NONE, Action::ScrollDown),
            (KeyCode::Char('k'), KeyModifiers::NONE, Action::ScrollUp),
            (KeyCode::PageDown, KeyModifiers::NONE, Action::PageDown),
            (KeyCode::Char('x'), KeyModifiers::NONE, Action::CycleScatterX),
            (KeyCode::Char('y'), KeyModifiers::NONE, Action::CycleScatterY),
            (KeyCode::Char('4'), KeyModifiers::NONE, Action::ShowPane(3)),
            (KeyCode::Esc, KeyModifiers::NONE, Action::Stop),
        ];
        for (code, mods, want) in cases {
            assert_eq!(action_for(&press(code, mods)), Some(want), "{code:?} {mods:?}");
        }
        // Not bound, a release, a control chord of a plain key.
        assert_eq!(action_for(&press(KeyCode::Char('#'), KeyModifiers::NONE)), None);
        let mut release = press(KeyCode::Char('q'), KeyModifiers::NONE);
        release.kind = KeyEventKind::Release;
        assert_eq!(action_for(&release), None);
        assert_eq!(action_for(&press(KeyCode::Char('s'), KeyModifiers::CONTROL)), None);
        // Lower and upper case are different bindings.
        assert_ne!(
            action_for(&press(KeyCode::Char('l'), KeyModifiers::NONE)),
            action_for(&press(KeyCode::Char('L'), KeyModifiers::NONE))
        );
    }

    #[test]
    fn every_binding_is_reachable_and_fits_the_overlay() {
        for b in KEYMAP {
            let ev = KeyEvent::new(b.key.code, b.key.mods);
            // The first binding of this key in the table decides; no key is bound twice.
            assert_eq!(action_for(&ev), Some(b.action), "{:?}", b.key);
            assert!(b.help.chars().count() <= HELP_MAX, "help too long: {}", b.help);
        }
        for (i, a) in KEYMAP.iter().enumerate() {
            for c in &KEYMAP[i + 1..] {
                assert!(a.key != c.key, "key bound twice: {:?}", a.key);
            }
        }
    }

    #[test]
    fn hints_come_from_the_table_and_keep_help_and_quit() {
        let wide = hints(200, false);
        for b in KEYMAP.iter().filter(|b| b.hint.is_some()) {
            assert!(wide.contains(&format!("{} {}", b.key.label(), b.hint.unwrap())), "{wide}");
        }
        let narrow = hints(30, false);
        assert!(narrow.contains("? help") && narrow.contains("q quit"), "{narrow}");
        assert!(!narrow.contains("esc stop"), "{narrow}");
        assert!(hints(78, false).chars().count() <= 78);
        // While a job runs the stop key is always shown, before quit.
        let busy = hints(30, true);
        assert!(busy.ends_with("? help esc stop q quit"), "{busy}");
        assert!(hints(78, true).chars().count() <= 78);
    }
}
