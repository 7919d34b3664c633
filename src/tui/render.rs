//! The frame: layout, status bar, help overlay, "terminal too small".
//!
//! Layouts (chosen from the frame size, see [`LayoutKind::of`]):
//!
//! - **full** (>= 120x36): Road | Trace over Steering on top; Memory | Tasks below; a two-line
//!   status bar. The focused pane (tab / shift-tab / 1-5) has a double border.
//! - **compact** (>= 80x24): a tab bar naming every pane, the selected pane on the whole
//!   screen (tab / shift-tab / 1-5 switch), the status bar.
//! - below 80x24: the message "terminal too small (need 80x24)" and nothing else.
//!
//! NO_COLOR ([`UiState::no_color`]): no cell gets a colour; series are told apart by glyphs
//! (digits for methods, the controller's initial for baselines) and the legends say which.

use super::keymap::{HELP_MAX, KEYMAP, hint_items};
use super::panes;
use super::state::{Pane, UiState};
use super::view_model::ViewModel;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, BorderType, Clear, Paragraph, Tabs, Wrap};

/// Smallest usable frame.
pub const MIN_WIDTH: u16 = 80;
pub const MIN_HEIGHT: u16 = 24;
/// Smallest frame for the full layout.
pub const FULL_WIDTH: u16 = 120;
pub const FULL_HEIGHT: u16 = 36;

/// The message shown below [`MIN_WIDTH`] x [`MIN_HEIGHT`].
pub const TOO_SMALL: &str = "terminal too small (need 80x24)";

/// Which layout a frame size gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutKind {
    TooSmall,
    Compact,
    Full,
}

impl LayoutKind {
    pub fn of(area: Rect) -> LayoutKind {
        if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
            LayoutKind::TooSmall
        } else if area.width >= FULL_WIDTH && area.height >= FULL_HEIGHT {
            LayoutKind::Full
        } else {
            LayoutKind::Compact
        }
    }
}

/// Series colours (methods, sections, memory tasks), cycled.
pub(crate) const PALETTE: [Color; 8] = [
    Color::Cyan,
    Color::Yellow,
    Color::Green,
    Color::Magenta,
    Color::LightBlue,
    Color::LightRed,
    Color::LightGreen,
    Color::LightMagenta,
];

/// Colours, or none of them (NO_COLOR).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Theme {
    pub mono: bool,
}

impl Theme {
    /// `c`, or the terminal default in mono.
    pub fn c(self, c: Color) -> Color {
        if self.mono { Color::Reset } else { c }
    }

    /// Foreground style (none in mono).
    pub fn fg(self, c: Color) -> Style {
        if self.mono { Style::new() } else { Style::new().fg(c) }
    }

    /// Colour of series `i`.
    pub fn series(self, i: usize) -> Color {
        self.c(PALETTE[i % PALETTE.len()])
    }

    /// Marker of series `i`: `default` in colour, the glyph `g` in mono.
    pub fn marker(self, default: Marker, g: char) -> Marker {
        if self.mono { Marker::Custom(g) } else { default }
    }

    /// A pane's border block; the focused pane is bold with a double border.
    pub fn pane_block<'a>(self, title: Line<'a>, focused: bool) -> Block<'a> {
        let b = Block::bordered().title(title);
        if focused {
            b.border_type(BorderType::Double)
                .border_style(self.fg(Color::Yellow).add_modifier(Modifier::BOLD))
        } else {
            b.border_style(self.fg(Color::DarkGray))
        }
    }

    /// Emphasis: a colour, or bold in mono.
    pub fn em(self, c: Color) -> Style {
        if self.mono { Style::new().add_modifier(Modifier::BOLD) } else { Style::new().fg(c) }
    }
}

/// Glyph for series `i` in mono (`1`..`9`, then letters).
pub(crate) fn series_glyph(i: usize) -> char {
    const G: &[u8] = b"123456789abcdefghijklmnopqrstuvwxyz";
    G[i % G.len()] as char
}

/// The text of a rendered buffer, one line per row (for tests and captures).
pub fn buffer_text(buf: &ratatui::buffer::Buffer) -> String {
    let mut s = String::with_capacity(buf.content().len() + buf.area.height as usize);
    for y in buf.area.top()..buf.area.bottom() {
        for x in buf.area.left()..buf.area.right() {
            s.push_str(buf[(x, y)].symbol());
        }
        s.push('\n');
    }
    s
}

/// Render the whole UI into `area` of `frame`. Never panics, whatever the size.
pub fn render(frame: &mut Frame, area: Rect, vm: &ViewModel, ui: &UiState) {
    let theme = Theme { mono: ui.no_color };
    match LayoutKind::of(area) {
        LayoutKind::TooSmall => {
            render_too_small(frame, area);
            return;
        }
        LayoutKind::Compact => {
            let [tabs, main, status] =
                Layout::vertical([Constraint::Length(1), Constraint::Min(0), Constraint::Length(2)])
                    .areas(area);
            render_tabs(frame, tabs, ui, theme);
            render_pane(frame, main, ui.pane, vm, ui, theme, false);
            render_status(frame, status, vm, ui, theme);
        }
        LayoutKind::Full => {
            let [main, status] = Layout::vertical([Constraint::Min(0), Constraint::Length(2)]).areas(area);
            let [top, bottom] =
                Layout::vertical([Constraint::Percentage(54), Constraint::Percentage(46)]).areas(main);
            let [road, plots] =
                Layout::horizontal([Constraint::Percentage(40), Constraint::Percentage(60)]).areas(top);
            let [trace, steering] =
                Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(plots);
            let [memory, tasks] =
                Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(bottom);
            for (pane, r) in [
                (Pane::Road, road),
                (Pane::Trace, trace),
                (Pane::Steering, steering),
                (Pane::Memory, memory),
                (Pane::Tasks, tasks),
            ] {
                render_pane(frame, r, pane, vm, ui, theme, ui.pane == pane);
            }
            render_status(frame, status, vm, ui, theme);
        }
    }
    if ui.show_help {
        render_help(frame, area, theme);
    }
}

fn render_pane(
    frame: &mut Frame,
    area: Rect,
    pane: Pane,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
) {
    match pane {
        Pane::Road => panes::road(frame, area, vm, ui, theme, focused),
        Pane::Trace => panes::trace(frame, area, vm, ui, theme, focused),
        Pane::Steering => panes::steering(frame, area, vm, ui, theme, focused),
        Pane::Memory => panes::memory(frame, area, vm, ui, theme, focused),
        Pane::Tasks => panes::tasks(frame, area, vm, theme, focused),
    }
}

fn render_too_small(frame: &mut Frame, area: Rect) {
    if area.is_empty() {
        return;
    }
    let text =
        vec![Line::from(TOO_SMALL), Line::from(format!("(now {}x{}; q quits)", area.width, area.height))];
    frame.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), area);
}

fn render_tabs(frame: &mut Frame, area: Rect, ui: &UiState, theme: Theme) {
    let titles: Vec<String> =
        Pane::ALL.iter().enumerate().map(|(i, p)| format!("{} {}", i + 1, p.title())).collect();
    let hl = if theme.mono {
        Style::new().add_modifier(Modifier::REVERSED | Modifier::BOLD)
    } else {
        Style::new().fg(Color::Black).bg(Color::Yellow).add_modifier(Modifier::BOLD)
    };
    let tabs = Tabs::new(titles).select(ui.pane.index()).highlight_style(hl).divider("|");
    frame.render_widget(tabs, area);
}

/// A text progress bar `[#####-----] 45%`.
fn progress_bar(p: f64, width: usize) -> String {
    let p = if p.is_finite() { p.clamp(0.0, 1.0) } else { 0.0 };
    let full = (p * width as f64).round() as usize;
    format!("[{}{}] {:>3.0}%", "#".repeat(full), "-".repeat(width - full), p * 100.0)
}

fn render_status(frame: &mut Frame, area: Rect, vm: &ViewModel, ui: &UiState, theme: Theme) {
    let [line1, line2] = Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(area);
    let dash = |s: &str| if s.is_empty() { "-".to_string() } else { s.to_string() };
    let sep = Span::styled(" | ", theme.fg(Color::DarkGray));
    // Narrow frames: short labels, and a running job before the time so it stays visible.
    let short = area.width < FULL_WIDTH;
    let job = vm.job.as_ref().map(|job| {
        let mut s = job.label.clone();
        if let Some(p) = job.progress {
            s.push(' ');
            s.push_str(&progress_bar(p, 10));
        }
        Span::styled(s, theme.em(Color::Yellow))
    });
    let mut spans =
        vec![Span::styled(format!(" {}", dash(&vm.scenario)), theme.em(Color::Cyan)), sep.clone()];
    if short {
        spans.push(Span::raw(format!("{} | {}", dash(&vm.method), dash(&vm.controller))));
        spans.push(sep.clone());
        spans.push(Span::raw(format!("task {}/{}", vm.tasks_learned, vm.tasks_total)));
        if let Some(j) = job.clone() {
            spans.push(sep.clone());
            spans.push(j);
        }
    } else {
        spans.push(Span::raw(format!("method {}", dash(&vm.method))));
        spans.push(sep.clone());
        spans.push(Span::raw(format!("ctrl {}", dash(&vm.controller))));
        spans.push(sep.clone());
        spans.push(Span::raw(format!("task {} of {}", vm.tasks_learned, vm.tasks_total)));
    }
    spans.push(sep.clone());
    spans.push(Span::raw(format!("t {:.2} s", vm.sim_time)));
    spans.push(sep.clone());
    spans.push(Span::styled(
        if vm.playing { "playing" } else { "paused" },
        if vm.playing { theme.em(Color::Green) } else { Style::new() },
    ));
    if let (false, Some(j)) = (short, job) {
        spans.push(sep.clone());
        spans.push(j);
    }
    if !vm.message.is_empty() {
        spans.push(sep);
        spans.push(Span::raw(vm.message.clone()));
    }
    let bar_style = if theme.mono { Style::new().add_modifier(Modifier::REVERSED) } else { Style::new() };
    frame.render_widget(Paragraph::new(Line::from(spans)).style(bar_style), line1);
    if let Some(line) = &ui.command_line {
        let prompt = Line::from(vec![
            Span::styled(" :", theme.em(Color::Yellow).add_modifier(Modifier::BOLD)),
            Span::raw(format!("{line}_")),
            Span::styled("   (enter runs, esc cancels)", theme.fg(Color::Gray)),
        ]);
        frame.render_widget(Paragraph::new(prompt), line2);
        return;
    }
    let mut spans = vec![Span::raw(" ")];
    for (k, h) in hint_items(area.width.saturating_sub(2) as usize) {
        spans.push(Span::styled(k, theme.em(Color::Yellow).add_modifier(Modifier::BOLD)));
        spans.push(Span::styled(format!(" {h} "), theme.fg(Color::Gray)));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), line2);
}

/// The help overlay: every [`KEYMAP`] binding, in as many columns as the frame needs.
fn render_help(frame: &mut Frame, area: Rect, theme: Theme) {
    const KEY_W: usize = 6;
    let col_w = KEY_W + 2 + HELP_MAX;
    let n = KEYMAP.len();
    let max_rows = area.height.saturating_sub(4).max(1) as usize;
    let cols = n.div_ceil(max_rows).max(1);
    let rows = n.div_ceil(cols);
    let width = ((col_w + 3) * cols + 1).min(area.width as usize) as u16;
    let height = ((rows + 2) as u16).min(area.height);
    let r =
        Rect { x: area.x + (area.width - width) / 2, y: area.y + (area.height - height) / 2, width, height };
    let mut lines = Vec::with_capacity(rows);
    for row in 0..rows {
        let mut spans = Vec::new();
        for col in 0..cols {
            if let Some(b) = KEYMAP.get(col * rows + row) {
                spans.push(Span::styled(format!(" {:>KEY_W$}", b.key.label()), theme.em(Color::Yellow)));
                spans.push(Span::raw(format!("  {:<HELP_MAX$} ", b.help)));
            }
        }
        lines.push(Line::from(spans));
    }
    let block = Block::bordered()
        .border_type(BorderType::Double)
        .title(" Help: keys (? or esc closes) ")
        .border_style(theme.fg(Color::Yellow));
    frame.render_widget(Clear, r);
    frame.render_widget(Paragraph::new(lines).block(block), r);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_kind_thresholds() {
        let r = |w, h| Rect::new(0, 0, w, h);
        assert_eq!(LayoutKind::of(r(0, 0)), LayoutKind::TooSmall);
        assert_eq!(LayoutKind::of(r(79, 50)), LayoutKind::TooSmall);
        assert_eq!(LayoutKind::of(r(200, 23)), LayoutKind::TooSmall);
        assert_eq!(LayoutKind::of(r(80, 24)), LayoutKind::Compact);
        assert_eq!(LayoutKind::of(r(119, 60)), LayoutKind::Compact);
        assert_eq!(LayoutKind::of(r(120, 36)), LayoutKind::Full);
    }

    #[test]
    fn progress_bar_is_clamped() {
        assert_eq!(progress_bar(0.5, 4), "[##--]  50%");
        assert_eq!(progress_bar(2.0, 2), "[##] 100%");
        assert_eq!(progress_bar(f64::NAN, 2), "[--]   0%");
    }
}
