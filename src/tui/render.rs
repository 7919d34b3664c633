//! The frame: layout, status bar, help overlay, "terminal too small".
//!
//! Layouts (chosen from the frame size, see [`LayoutKind::of`]):
//!
//! - **full** (>= 120x36): Road | Trace over Steering on top; Memory | Tasks below; a two-line
//!   status bar. The focused pane (tab / shift-tab / 1-5) has a double border.
//! - **compact** (>= 80x24): a tab bar naming every pane, the selected pane on the whole
//!   screen (tab / shift-tab / 1-5 switch), the status bar. `f` shows the full layout this
//!   way too (the focused pane full screen), and `f` again goes back.
//! - below 80x24: the message "terminal too small (need 80x24)" and nothing else.
//!
//! NO_COLOR ([`UiState::no_color`]): no cell gets a colour; series are told apart by glyphs
//! (digits for methods, the controller's initial for baselines) and the legends say which.

use super::keymap::{HELP_MAX, KEYMAP, hint_items};
use super::panes;
use super::state::{Pane, UiState};
use super::theme::{Theme, wrap_words};
use super::view_model::ViewModel;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, BorderType, Clear, Paragraph, Tabs, Wrap};

/// Smallest usable frame.
pub const MIN_WIDTH: u16 = 80;
pub const MIN_HEIGHT: u16 = 24;
/// Smallest frame for the full layout.
pub const FULL_WIDTH: u16 = 120;
pub const FULL_HEIGHT: u16 = 36;

/// The message shown below [`MIN_WIDTH`] x [`MIN_HEIGHT`].
pub const TOO_SMALL: &str = "terminal too small (need 80x24); q quits";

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

/// What a frame drew that the scroll keys need: the rows of the tables shown.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rendered {
    pub memory_rows: Option<usize>,
    pub tasks_rows: Option<usize>,
}

/// Render the whole UI into `area` of `frame`. Never panics, whatever the size.
pub fn render(frame: &mut Frame, area: Rect, vm: &ViewModel, ui: &UiState) -> Rendered {
    let mut rendered = Rendered::default();
    let theme = Theme { mono: ui.no_color };
    let status_bar = StatusBar::new(vm, area.width, theme);
    let status_height = Constraint::Length(status_bar.height());
    // `f`: the focused pane on the whole screen, as the compact layout shows one.
    let kind = match LayoutKind::of(area) {
        LayoutKind::Full if ui.maximised => LayoutKind::Compact,
        kind => kind,
    };
    match kind {
        LayoutKind::TooSmall => {
            render_too_small(frame, area);
            return rendered;
        }
        LayoutKind::Compact => {
            let [tabs, main, status] =
                Layout::vertical([Constraint::Length(1), Constraint::Min(0), status_height]).areas(area);
            render_tabs(frame, tabs, ui, theme);
            render_pane(frame, main, ui.pane, vm, ui, theme, false, &mut rendered);
            status_bar.render(frame, status, ui, theme);
        }
        LayoutKind::Full => {
            let [main, status] = Layout::vertical([Constraint::Min(0), status_height]).areas(area);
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
                render_pane(frame, r, pane, vm, ui, theme, ui.pane == pane, &mut rendered);
            }
            status_bar.render(frame, status, ui, theme);
        }
    }
    if ui.show_results {
        super::results::render_results(frame, area, &vm.results, theme);
    }
    if let (true, Some((method, a))) = (ui.show_autopsy, vm.autopsy) {
        super::autopsy::render_autopsy(frame, area, method, a, &vm.method, theme);
    }
    if ui.show_help {
        render_help(frame, area, ui.help_scroll, theme);
    }
    rendered
}

#[expect(clippy::too_many_arguments, reason = "the frame, the pane, its data and its view state")]
fn render_pane(
    frame: &mut Frame,
    area: Rect,
    pane: Pane,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
    rendered: &mut Rendered,
) {
    match pane {
        Pane::Road => panes::road(frame, area, vm, ui, theme, focused),
        Pane::Trace => panes::trace(frame, area, vm, ui, theme, focused),
        Pane::Steering => panes::steering(frame, area, vm, ui, theme, focused),
        Pane::Memory => rendered.memory_rows = panes::memory(frame, area, vm, ui, theme, focused),
        Pane::Tasks => rendered.tasks_rows = Some(panes::tasks(frame, area, vm, ui, theme, focused)),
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

/// Most rows a status message too long for the status line takes on rows of its own (wrapped
/// at blanks, the last shortened with `…` after a whole word).
pub const MESSAGE_ROWS: usize = 3;

/// The status bar: a line of fields (scenario, method, controller, tasks, time, play state,
/// running job) and the message, then the key hints (or the command line being typed). Fields
/// that do not fit are left out whole (see [`fit_fields`]). The message follows the fields when it
/// fits; otherwise it gets rows of its own above the hints, wrapped at blanks, at most
/// [`MESSAGE_ROWS`] (the last shortened with `…` after a whole word). A word is cut only when
/// it is wider than the frame.
struct StatusBar {
    fields: Line<'static>,
    message_rows: Vec<String>,
    /// A job runs: the hints keep the stop key.
    busy: bool,
}

impl StatusBar {
    fn new(vm: &ViewModel, width: u16, theme: Theme) -> StatusBar {
        let sep = Span::styled(" | ", theme.fg(Color::DarkGray));
        let mut fields = fit_fields(status_fields(vm, width, theme), width as usize, &sep);
        let busy = vm.job.is_some();
        if vm.message.is_empty() {
            return StatusBar { fields, message_rows: Vec::new(), busy };
        }
        let message = vm.message.split_whitespace().collect::<Vec<_>>().join(" ");
        let inline = fields.width() + sep.width() + Span::raw(message.as_str()).width();
        if inline <= width as usize {
            fields.spans.extend([sep, Span::raw(message)]);
            return StatusBar { fields, message_rows: Vec::new(), busy };
        }
        let rows = wrap_words(&message, (width as usize).saturating_sub(1), MESSAGE_ROWS);
        StatusBar { fields, message_rows: rows.into_iter().map(|r| format!(" {r}")).collect(), busy }
    }

    /// Rows the bar takes.
    fn height(&self) -> u16 {
        2 + self.message_rows.len() as u16
    }

    fn render(self, frame: &mut Frame, area: Rect, ui: &UiState, theme: Theme) {
        let bar_style = if theme.mono { Style::new().add_modifier(Modifier::REVERSED) } else { Style::new() };
        let n = self.message_rows.len() as u16;
        let [line1, rows, line2] =
            Layout::vertical([Constraint::Length(1), Constraint::Length(n), Constraint::Length(1)])
                .areas(area);
        frame.render_widget(Paragraph::new(self.fields).style(bar_style), line1);
        let rows_text: Vec<Line> = self.message_rows.into_iter().map(Line::from).collect();
        frame.render_widget(Paragraph::new(rows_text), rows);
        if let Some(editor) = &ui.command_line {
            let text: Vec<char> = editor.text().chars().collect();
            let at = editor.cursor().min(text.len());
            let under: String = text.get(at).map_or(" ".into(), |c| c.to_string());
            let hint = if editor.candidates.is_empty() {
                "   (enter runs, esc cancels, tab completes, up/down: history)".to_string()
            } else {
                format!("   tab: {}", editor.candidates.join(" | "))
            };
            let prompt = Line::from(vec![
                Span::styled(" :", theme.em(Color::Yellow).add_modifier(Modifier::BOLD)),
                Span::raw(text[..at].iter().collect::<String>()),
                Span::styled(under, Style::new().add_modifier(Modifier::REVERSED)),
                Span::raw(text.get(at + 1..).map_or(String::new(), |t| t.iter().collect())),
                Span::styled(hint, theme.fg(Color::Gray)),
            ]);
            frame.render_widget(Paragraph::new(prompt), line2);
            return;
        }
        let mut spans = vec![Span::raw(" ")];
        for (k, h) in hint_items(area.width.saturating_sub(2) as usize, self.busy) {
            spans.push(Span::styled(k, theme.em(Color::Yellow).add_modifier(Modifier::BOLD)));
            spans.push(Span::styled(format!(" {h} "), theme.fg(Color::Gray)));
        }
        frame.render_widget(Paragraph::new(Line::from(spans)), line2);
    }
}

/// How much a status field is worth keeping when the line is too narrow for all of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Keep {
    Always,
    /// The running job: shortened (after a whole word) before it is left out.
    Job,
    /// The job's bar and times: kept, joined to the job's label by one blank.
    JobTail,
    /// Left out first: the highest rank first (among equal ranks, the last first).
    Optional(u8),
}

/// The fields of the status line (everything but the message).
fn status_fields(vm: &ViewModel, width: u16, theme: Theme) -> Vec<(Span<'static>, Keep)> {
    let dash = |s: &str| if s.is_empty() { "-".to_string() } else { s.to_string() };
    // Narrow frames: short labels, and a running job before the time so it stays visible.
    let short = width < FULL_WIDTH;
    // The job's label gives way (shortened after a whole word) before its bar and times do.
    let job = vm.job.as_ref().map(|job| {
        let mut fields = vec![(Span::styled(job.label.clone(), theme.em(Color::Yellow)), Keep::Job)];
        let mut bar = job.progress.map(|p| progress_bar(p, if short { 5 } else { 10 })).unwrap_or_default();
        if let Some(e) = job.elapsed_s {
            bar.push_str(&format!(" {}", clock(e)));
        }
        if let Some(r) = job.remaining_s {
            bar.push_str(&format!(" ~{} left", clock(r)));
        }
        if !bar.is_empty() {
            fields.push((Span::styled(bar.trim_start().to_string(), theme.em(Color::Yellow)), Keep::JobTail));
        }
        fields
    });
    // The selected controller (what the next episode uses), and the episode's when it differs.
    let next = if vm.selected_controller.is_empty() { &vm.controller } else { &vm.selected_controller };
    let at = vm.episode_where.as_deref().map_or(String::new(), |w| format!(" on {w}"));
    let ctrl = match vm.controller.as_str() {
        c if c.is_empty() || c == next => format!("{}{at}", dash(next)),
        c => format!("{} (episode: {c}{at})", dash(next)),
    };
    let mut fields =
        vec![(Span::styled(format!(" {}", dash(&vm.scenario)), theme.em(Color::Cyan)), Keep::Always)];
    if short {
        // Named by the keys that change them (m, c), as the hints and help do.
        fields.push((Span::raw(format!("m {} | c {ctrl}", dash(&vm.method))), Keep::Always));
        fields.push((Span::raw(format!("task {}/{}", vm.tasks_learned, vm.tasks_total)), Keep::Always));
        fields.extend(job.clone().into_iter().flatten());
    } else {
        fields.push((Span::raw(format!("method {}", dash(&vm.method))), Keep::Always));
        fields.push((Span::raw(format!("ctrl {ctrl}")), Keep::Always));
        fields.push((Span::raw(format!("task {} of {}", vm.tasks_learned, vm.tasks_total)), Keep::Always));
    }
    if let Some(plant) = &vm.plant {
        fields.push((Span::styled(plant.clone(), theme.em(Color::Magenta)), Keep::Optional(1)));
    }
    // The episode's time gives way before the plant, which gives way before playing/paused.
    fields.push((Span::raw(format!("t {:.2} s", vm.sim_time)), Keep::Optional(2)));
    let play = if vm.playing { theme.em(Color::Green) } else { Style::new() };
    fields.push((Span::styled(if vm.playing { "playing" } else { "paused" }, play), Keep::Optional(0)));
    if !short {
        fields.extend(job.into_iter().flatten());
    }
    fields
}

/// Seconds as `42s`, `3:07` or `1:02:03`.
fn clock(s: u64) -> String {
    match s {
        0..60 => format!("{s}s"),
        60..3600 => format!("{}:{:02}", s / 60, s % 60),
        _ => format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60),
    }
}

/// The fields joined by `sep`, fitted to `width` columns: the optional ones left out from the
/// last, then the job's label shortened after a whole word (or left out when too little room
/// is left), then fields left out from the end. No field is cut inside a word.
fn fit_fields(mut fields: Vec<(Span<'static>, Keep)>, width: usize, sep: &Span<'static>) -> Line<'static> {
    // The separator before field i: one blank between the job's label and its tail.
    let joined = |f: &[(Span, Keep)], i: usize| f[i].1 == Keep::JobTail && f[i - 1].1 == Keep::Job;
    let total = |f: &[(Span, Keep)]| {
        let seps: usize = (1..f.len()).map(|i| if joined(f, i) { 1 } else { sep.width() }).sum();
        f.iter().map(|(s, _)| s.width()).sum::<usize>() + seps
    };
    while total(&fields) > width {
        let rank = |k: &Keep| if let Keep::Optional(r) = k { Some(*r) } else { None };
        let Some(top) = fields.iter().filter_map(|(_, k)| rank(k)).max() else { break };
        let Some(i) = fields.iter().rposition(|(_, k)| rank(k) == Some(top)) else { break };
        fields.remove(i);
    }
    if let Some(i) = fields.iter().position(|(_, k)| *k == Keep::Job)
        && total(&fields) > width
    {
        let room = width.saturating_sub(total(&fields) - fields[i].0.width());
        match wrap_words(&fields[i].0.content, room, 1).pop() {
            // At least one whole word before the `…`.
            Some(short) if room >= 8 && short.chars().count() > 1 => fields[i].0.content = short.into(),
            _ => {
                fields.remove(i);
            }
        }
    }
    while total(&fields) > width && fields.len() > 1 {
        fields.pop();
    }
    let mut spans = Vec::with_capacity(2 * fields.len());
    for i in 0..fields.len() {
        if i > 0 {
            spans.push(if joined(&fields, i) { Span::raw(" ") } else { sep.clone() });
        }
        spans.push(fields[i].0.clone());
    }
    Line::from(spans)
}

/// The workflow the help opens with: from nothing to a learned policy driving S1.
pub const WORKFLOW: [&str; 5] = [
    "1 n collects a task (MPC drives a run of the stream; L or l then learns)",
    "2 l learns the next task with every method (L: all); esc stops any job",
    "3 m picks a method, c a controller: pp, mpc or a method's learned policy",
    "4 space or r drives the test section with it; the status line gives the result",
    "5 e evaluates (B, BWT, F, closed loop); v toggles the results; S saves",
];

/// The `:` vocabulary in the help.
pub const COMMAND_LINE_HELP: &str = ": collect N|all, learn N|all, evaluate, method M, controller C, episode S V [C], \
                                     tick N, run, stop, car NAME [MU], save F, load F, export M F, assert EXPR, autopsy, help, q";

/// The help overlay: the workflow, every [`KEYMAP`] binding (in as many columns as fit),
/// then the `:` vocabulary; scrolled by `help_scroll` when taller than the frame. Modal:
/// behind it only `?`, `esc`, the scroll keys and quit act.
fn render_help(frame: &mut Frame, area: Rect, help_scroll: usize, theme: Theme) {
    const KEY_W: usize = 6;
    let col_w = KEY_W + 2 + HELP_MAX + 3;
    let n = KEYMAP.len();
    let cols = ((area.width as usize).saturating_sub(3) / col_w).clamp(1, 3);
    let rows = n.div_ceil(cols);
    let width = (col_w * cols + 3).max(82).min(area.width as usize) as u16;
    let inner_w = width.saturating_sub(2) as usize;
    let mut lines: Vec<Line> = WORKFLOW
        .iter()
        .flat_map(|w| wrap_words(w, inner_w.saturating_sub(1).max(1), 2))
        .map(|w| Line::from(format!(" {w}")))
        .collect();
    lines.push(Line::styled(" keys", theme.em(Color::Yellow)));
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
    lines.push(Line::styled(" the command line (:)", theme.em(Color::Yellow)));
    let words = wrap_words(COMMAND_LINE_HELP, inner_w.saturating_sub(1).max(1), 4);
    lines.extend(words.into_iter().map(|w| Line::from(format!(" {w}"))));
    let visible = (area.height as usize).saturating_sub(2);
    let scroll = help_scroll.min(lines.len().saturating_sub(visible));
    let height = ((lines.len() + 2) as u16).min(area.height);
    let r =
        Rect { x: area.x + (area.width - width) / 2, y: area.y + (area.height - height) / 2, width, height };
    let title = if lines.len() > visible {
        " Help (j/k, PgUp/PgDn scroll; ? or esc closes) "
    } else {
        " Help: the workflow, keys, commands (? or esc closes) "
    };
    let block =
        Block::bordered().border_type(BorderType::Double).title(title).border_style(theme.fg(Color::Yellow));
    frame.render_widget(Clear, r);
    frame.render_widget(Paragraph::new(lines).scroll((scroll as u16, 0)).block(block), r);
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
    fn status_fields_give_way_whole_and_the_job_is_shortened_last() {
        let vm = ViewModel {
            scenario: "quick".into(),
            method: "agem-me".into(),
            controller: "mpc".into(),
            job: Some(crate::tui::Job::new("learning task 12/40 agem-me", Some(0.5))),
            ..ViewModel::default()
        };
        let theme = Theme { mono: true };
        let sep = Span::raw(" | ");
        let line = |w: usize| fit_fields(status_fields(&vm, w as u16, theme), w, &sep).to_string();
        assert_eq!(
            line(120),
            " quick | method agem-me | ctrl mpc | task 0 of 0 | t 0.00 s | paused | learning task 12/40 agem-me \
             [#####-----]  50%"
        );
        assert_eq!(
            line(119),
            " quick | m agem-me | c mpc | task 0/0 | learning task 12/40 agem-me [###--]  50% | t 0.00 s | paused"
        );
        assert_eq!(
            line(80),
            " quick | m agem-me | c mpc | task 0/0 | learning task 12/40 agem-me [###--]  50%"
        );
        // The label gives way after a whole word; the bar stays.
        assert_eq!(line(79), " quick | m agem-me | c mpc | task 0/0 | learning task 12/40… [###--]  50%");
        // Too little room for a label: the bar alone.
        assert_eq!(line(54), " quick | m agem-me | c mpc | task 0/0 | [###--]  50%");
        assert_eq!(line(44), " quick | m agem-me | c mpc | task 0/0");
        assert_eq!(line(12), " quick");
        for w in 0..130 {
            assert!(Span::raw(line(w)).width() <= w.max(6), "{w}: {}", line(w));
        }
        // A changed plant is named after the task; the time gives way first, then the plant, and
        // the play state last of the three.
        let changed = ViewModel { plant: Some("phase wet, friction 0.8 | MPC nominal".into()), ..vm.clone() };
        let line = |w: usize| fit_fields(status_fields(&changed, w as u16, theme), w, &sep).to_string();
        assert_eq!(
            line(160),
            " quick | method agem-me | ctrl mpc | task 0 of 0 | phase wet, friction 0.8 | MPC nominal | t 0.00 s \
             | paused | learning task 12/40 agem-me [#####-----]  50%"
        );
        let wide = line(150);
        assert!(!wide.contains("t 0.00 s") && wide.contains("MPC nominal | paused"), "{wide}");
        let narrow = line(140);
        assert!(!narrow.contains("MPC nominal") && narrow.contains("| paused"), "{narrow}");
        let timed = ViewModel {
            job: Some(crate::tui::Job {
                elapsed_s: Some(75),
                remaining_s: Some(3725),
                ..vm.job.clone().unwrap()
            }),
            ..vm.clone()
        };
        let line = fit_fields(status_fields(&timed, 80, theme), 80, &sep).to_string();
        assert_eq!(line, " quick | m agem-me | c mpc | task 0/0 | [###--]  50% 1:15 ~1:02:05 left");
        let line = fit_fields(status_fields(&timed, 84, theme), 84, &sep).to_string();
        assert_eq!(line, " quick | m agem-me | c mpc | task 0/0 | learning… [###--]  50% 1:15 ~1:02:05 left");
    }

    #[test]
    fn clock_reads_seconds_minutes_and_hours() {
        assert_eq!(
            (clock(0), clock(59), clock(60), clock(3599), clock(3600)),
            ("0s".into(), "59s".into(), "1:00".into(), "59:59".into(), "1:00:00".into())
        );
    }

    #[test]
    fn progress_bar_is_clamped() {
        assert_eq!(progress_bar(0.5, 4), "[##--]  50%");
        assert_eq!(progress_bar(2.0, 2), "[##] 100%");
        assert_eq!(progress_bar(f64::NAN, 2), "[--]   0%");
    }
}
