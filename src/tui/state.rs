//! View-only state: which pane is shown, zoom, scroll, scatter axes, help, NO_COLOR.

use super::keymap::Action;
use super::view_model::ViewModel;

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

/// Zoom window limits (half width, m).
pub const ZOOM_MIN: f64 = 2.5;
pub const ZOOM_MAX: f64 = 160.0;

/// View state, owned by the event loop. Not part of any save.
#[derive(Clone, Debug, PartialEq)]
pub struct UiState {
    /// No colours (NO_COLOR set and non-empty): symbols and modifiers only.
    pub no_color: bool,
    /// The help overlay is shown.
    pub show_help: bool,
    /// Trace, Steering and Road show a window of +-`zoom_half_width` m around the vehicle.
    pub zoom: bool,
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
    /// The command line being typed (`:` opens it; Enter runs it, Esc drops it).
    pub command_line: Option<String>,
}

impl Default for UiState {
    fn default() -> Self {
        UiState {
            no_color: false,
            show_help: false,
            zoom: false,
            zoom_half_width: 20.0,
            pane: Pane::Road,
            memory_scroll: 0,
            scatter_x: 1,
            scatter_y: 5,
            memory_page: 10,
            command_line: None,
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
        let n_mem = vm.memory.map_or(0, |m| m.len());
        let max_scroll = n_mem.saturating_sub(1);
        let page = self.memory_page.max(1);
        match action {
            Action::Help => self.show_help = !self.show_help,
            Action::CommandLine => self.command_line = Some(String::new()),
            Action::Dismiss => self.show_help = false,
            Action::ToggleZoom => self.zoom = !self.zoom,
            Action::ZoomIn => self.zoom_half_width = (self.zoom_half_width / 2.0).max(ZOOM_MIN),
            Action::ZoomOut => self.zoom_half_width = (self.zoom_half_width * 2.0).min(ZOOM_MAX),
            Action::NextPane => self.pane = Pane::ALL[(self.pane.index() + 1) % Pane::ALL.len()],
            Action::PrevPane => {
                self.pane = Pane::ALL[(self.pane.index() + Pane::ALL.len() - 1) % Pane::ALL.len()]
            }
            Action::ShowPane(i) => self.pane = Pane::ALL[(i as usize).min(Pane::ALL.len() - 1)],
            Action::ScrollMemoryUp => {
                self.memory_scroll = self.memory_scroll.min(max_scroll).saturating_sub(1)
            }
            Action::ScrollMemoryDown => self.memory_scroll = (self.memory_scroll + 1).min(max_scroll),
            Action::PageMemoryUp => {
                self.memory_scroll = self.memory_scroll.min(max_scroll).saturating_sub(page)
            }
            Action::PageMemoryDown => self.memory_scroll = (self.memory_scroll + page).min(max_scroll),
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
        ui.handle(Action::PageMemoryDown, &vm);
        ui.handle(Action::ScrollMemoryDown, &vm);
        assert_eq!(ui.memory_scroll, 0);
        ui.handle(Action::ScrollMemoryUp, &vm);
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
}
