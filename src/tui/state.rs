//! View-only state: which pane is shown, zoom, scroll, scatter axes, help, NO_COLOR.

use super::keymap::Action;
use super::line_editor::LineEditor;
use super::view_model::{ViewModel, follow_first};

/// The panes, in tab order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Pane {
    #[default]
    Road,
    Trace,
    Steering,
    Memory,
    Tasks,
}

impl Pane {
    pub const ALL: [Pane; 5] = [Pane::Road, Pane::Trace, Pane::Steering, Pane::Memory, Pane::Tasks];

    /// The pane's title.
    pub fn title(self) -> &'static str {
        match self {
            Pane::Road => "Road",
            Pane::Trace => "Trace",
            Pane::Steering => "Steering",
            Pane::Memory => "Memory",
            Pane::Tasks => "Tasks",
        }
    }

    pub fn index(self) -> usize {
        Pane::ALL.iter().position(|p| *p == self).unwrap_or(0)
    }
}

/// Names of the scatter axes: the five state components, then action and EVAL.
pub const SCATTER_AXES: [&str; 7] = ["x_ref", "y_ref", "vx", "vy", "r", "action", "EVAL"];

/// `now` moved by a scroll action (`page` rows for PgUp/PgDn), within `0..=max`.
fn scrolled(now: usize, action: Action, page: usize, max: usize) -> usize {
    match action {
        Action::ScrollUp => now.saturating_sub(1),
        Action::ScrollDown => now + 1,
        Action::PageUp => now.saturating_sub(page),
        Action::PageDown => now + page,
        Action::Home => 0,
        Action::End => max,
        _ => now,
    }
    .min(max)
}

/// Most rows the help scrolls (the render clamps to its content).
pub const HELP_SCROLL_MAX: usize = 64;

/// Zoom window limits (half width, m).
pub const ZOOM_MIN: f64 = 2.5;
pub const ZOOM_MAX: f64 = 160.0;

/// View state, owned by the event loop. Not part of any save.
#[derive(Clone, Debug, PartialEq)]
pub struct UiState {
    /// No colours (NO_COLOR set and non-empty): symbols and modifiers only.
    pub no_color: bool,
    /// The help overlay is shown, scrolled by this many rows.
    pub show_help: bool,
    pub help_scroll: usize,
    /// The Results overlay is shown; it opens when the application's evaluation count
    /// changes from `results_seen`.
    pub show_results: bool,
    pub results_seen: usize,
    /// The Autopsy report is shown; it opens when the application's autopsy count changes
    /// from `autopsies_seen`.
    pub show_autopsy: bool,
    pub autopsies_seen: usize,
    /// Trace, Steering and Road show a window of +-`zoom_half_width` m around the vehicle.
    pub zoom: bool,
    /// The focused pane fills the screen in the full layout (as the compact layout shows it).
    pub maximised: bool,
    pub zoom_half_width: f64,
    /// Compact layout: the pane shown. Full layout: the focused pane (highlighted border).
    pub pane: Pane,
    /// First memory row shown.
    pub memory_scroll: usize,
    /// Scatter axes (indices into [`SCATTER_AXES`]).
    pub scatter_x: usize,
    pub scatter_y: usize,
    /// Rows of the memory table at the last render (page size for PgUp/PgDn).
    pub memory_page: usize,
    /// First row of the Tasks table; `None`: it follows the current task.
    pub tasks_scroll: Option<usize>,
    /// Rows of the Tasks table at the last render.
    pub tasks_page: usize,
    /// The command line being typed (`:` opens it; Enter runs it, Esc drops it).
    pub command_line: Option<LineEditor>,
    /// The lines entered on it, oldest first (Up/Down browse them).
    pub history: Vec<String>,
}

impl Default for UiState {
    fn default() -> Self {
        UiState {
            no_color: false,
            show_help: false,
            help_scroll: 0,
            show_results: false,
            results_seen: 0,
            show_autopsy: false,
            autopsies_seen: 0,
            zoom: false,
            maximised: false,
            zoom_half_width: 20.0,
            pane: Pane::Road,
            memory_scroll: 0,
            scatter_x: 1,
            scatter_y: 5,
            memory_page: 10,
            tasks_scroll: None,
            tasks_page: 8,
            command_line: None,
            history: Vec::new(),
        }
    }
}

/// True when the `NO_COLOR` environment variable is set to a non-empty value.
pub fn no_color_from_env() -> bool {
    std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty())
}

impl UiState {
    /// Default state with `no_color` from the environment.
    pub fn from_env() -> UiState {
        UiState { no_color: no_color_from_env(), ..UiState::default() }
    }

    /// Apply a view action; returns `true` when the action was a view action (consumed), so
    /// the caller passes the others on to the application.
    pub fn handle(&mut self, action: Action, vm: &ViewModel) -> bool {
        let scroll_key = matches!(
            action,
            Action::ScrollUp
                | Action::ScrollDown
                | Action::PageUp
                | Action::PageDown
                | Action::Home
                | Action::End
        );
        if self.show_help && scroll_key {
            // Modal: the scroll keys scroll the help (the loop ignores the other keys).
            self.help_scroll = scrolled(self.help_scroll, action, 10, HELP_SCROLL_MAX);
            return true;
        }
        match action {
            Action::Help => {
                self.show_help = !self.show_help;
                self.help_scroll = 0;
            }
            Action::CommandLine => self.command_line = Some(LineEditor::default()),
            Action::Stop if self.show_help => self.show_help = false,
            Action::Stop if self.show_results => self.show_results = false,
            Action::Stop if self.show_autopsy => self.show_autopsy = false,
            // `a` with an autopsy of this episode shows or closes its report; without one the
            // application starts it.
            Action::Autopsy if self.show_autopsy => self.show_autopsy = false,
            Action::Autopsy if vm.autopsy.is_some() => self.show_autopsy = true,
            Action::ToggleResults => self.show_results = !self.show_results,
            Action::ToggleZoom => self.zoom = !self.zoom,
            Action::ToggleMaximise => self.maximised = !self.maximised,
            Action::ZoomIn => self.zoom_half_width = (self.zoom_half_width / 2.0).max(ZOOM_MIN),
            Action::ZoomOut => self.zoom_half_width = (self.zoom_half_width * 2.0).min(ZOOM_MAX),
            Action::NextPane => self.pane = Pane::ALL[(self.pane.index() + 1) % Pane::ALL.len()],
            Action::PrevPane => {
                self.pane = Pane::ALL[(self.pane.index() + Pane::ALL.len() - 1) % Pane::ALL.len()]
            }
            Action::ShowPane(i) => {
                self.pane = Pane::ALL[(i as usize).min(Pane::ALL.len() - 1)];
                if self.pane == Pane::Tasks {
                    self.tasks_scroll = None; // follow the current task again
                }
            }
            // The scroll keys move the Tasks table when it has the focus, else the memory's.
            _ if scroll_key && self.pane == Pane::Tasks => {
                let page = self.tasks_page.max(1);
                let max = vm.runs.len().saturating_sub(page);
                let now = self.tasks_scroll.unwrap_or_else(|| follow_first(&vm.runs, page));
                self.tasks_scroll = Some(scrolled(now, action, page, max));
            }
            _ if scroll_key => {
                let page = self.memory_page.max(1);
                let max = vm.memory.map_or(0, |m| m.len()).saturating_sub(page);
                self.memory_scroll = scrolled(self.memory_scroll.min(max), action, page, max);
            }
            Action::CycleScatterX => self.scatter_x = (self.scatter_x + 1) % SCATTER_AXES.len(),
            Action::CycleScatterY => self.scatter_y = (self.scatter_y + 1) % SCATTER_AXES.len(),
            _ => return false,
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tui::keymap::KEYMAP;

    #[test]
    fn view_actions_are_consumed_and_others_passed_on() {
        let vm = ViewModel::default();
        for b in KEYMAP {
            let mut ui = UiState::default();
            assert_eq!(ui.handle(b.action, &vm), b.action.is_ui(), "{:?}", b.action);
        }
    }

    #[test]
    fn panes_cycle_and_scroll_is_clamped() {
        let vm = ViewModel::default();
        let mut ui = UiState::default();
        for _ in 0..5 {
            ui.handle(Action::NextPane, &vm);
        }
        assert_eq!(ui.pane, Pane::Road);
        ui.handle(Action::PrevPane, &vm);
        assert_eq!(ui.pane, Pane::Tasks);
        ui.handle(Action::ShowPane(1), &vm);
        assert_eq!(ui.pane, Pane::Trace);
        // No memory: scrolling stays at 0.
        ui.handle(Action::PageDown, &vm);
        ui.handle(Action::ScrollDown, &vm);
        assert_eq!(ui.memory_scroll, 0);
        ui.handle(Action::ScrollUp, &vm);
        assert_eq!(ui.memory_scroll, 0);
        ui.handle(Action::ZoomIn, &vm);
        assert_eq!(ui.zoom_half_width, 10.0);
        for _ in 0..10 {
            ui.handle(Action::ZoomOut, &vm);
        }
        assert_eq!(ui.zoom_half_width, ZOOM_MAX);
        for _ in 0..SCATTER_AXES.len() {
            ui.handle(Action::CycleScatterX, &vm);
        }
        assert_eq!(ui.scatter_x, UiState::default().scatter_x);
    }

    /// The memory table scrolls down to its last page and back up from there at once (the
    /// bottom is the last full page, not the last row); Home and End jump.
    #[test]
    fn the_memory_table_scrolls_both_ways_from_the_bottom() {
        let demo = crate::tui::demo::DemoData::new(4, 2, 10);
        let vm = demo.view_model();
        let n = vm.memory.map_or(0, |m| m.len());
        assert!(n > 20, "{n}");
        let mut ui = UiState { pane: Pane::Memory, memory_page: 10, ..UiState::default() };
        ui.handle(Action::End, &vm);
        assert_eq!(ui.memory_scroll, n - 10);
        ui.handle(Action::PageDown, &vm);
        assert_eq!(ui.memory_scroll, n - 10, "no scrolling past the last page");
        ui.handle(Action::ScrollUp, &vm);
        assert_eq!(ui.memory_scroll, n - 11, "up from the bottom moves at once");
        ui.handle(Action::Home, &vm);
        assert_eq!(ui.memory_scroll, 0);
    }

    /// With the Tasks pane focused the scroll keys move its table (from where it followed the
    /// current run), clamped to the last page; `5` makes it follow again; the memory stays.
    #[test]
    fn the_tasks_table_scrolls_when_focused() {
        use crate::tui::view_model::{TaskRow, TaskStatus};
        let mut runs: Vec<TaskRow> = (0..50).map(|i| TaskRow::planned(i, format!("run {i}"))).collect();
        for r in &mut runs[..30] {
            r.status = TaskStatus::Learned;
        }
        let vm = ViewModel { runs, ..ViewModel::default() };
        let mut ui = UiState { pane: Pane::Tasks, tasks_page: 8, ..UiState::default() };
        assert_eq!(follow_first(&vm.runs, 8), 26, "the first planned run, 30, in the middle");
        ui.handle(Action::ScrollDown, &vm);
        assert_eq!(ui.tasks_scroll, Some(27));
        ui.handle(Action::End, &vm);
        assert_eq!(ui.tasks_scroll, Some(42));
        ui.handle(Action::PageUp, &vm);
        assert_eq!(ui.tasks_scroll, Some(34));
        ui.handle(Action::Home, &vm);
        assert_eq!(ui.tasks_scroll, Some(0));
        assert_eq!(ui.memory_scroll, 0);
        ui.handle(Action::ShowPane(4), &vm);
        assert_eq!(ui.tasks_scroll, None);
    }
}
