//! The five panes. Each takes its area, the view model and the view state, and draws only
//! from them; data series are thinned to about two points per braille column, so a frame
//! costs the same for a short or a long trace.

use super::numbers;
use super::state::{SCATTER_AXES, UiState};
use super::theme::{Theme, series_glyph};
use super::view_model::{EpisodeStates, TaskStatus, ViewModel, follow_first};
use lpt_learn::memory::diagnostics::{HISTOGRAM_EDGES, MemoryDiagnostics};
use lpt_learn::memory::{Entry, EpisodicMemory};
use lpt_sim::episode::TraceRow;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Line as CLine, Points};
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, GraphType, Paragraph, Row, Table, Wrap};

/// Every `step`-th element of `v` (plus the last), with `step` chosen so at most about `max`
/// elements remain.
fn thin<T>(v: &[T], max: usize) -> impl Iterator<Item = &T> {
    let step = v.len().div_ceil(max.max(1)).max(1);
    let last = v.len().checked_sub(1);
    v.iter().enumerate().filter(move |(i, _)| i % step == 0 || Some(*i) == last).map(|(_, x)| x)
}

/// Largest magnitude of an axis bound. Ratatui's canvas multiplies a span by the cell count
/// in `f64` and adds the result to a `u16` cell position, so a span near `f64::MAX` (a save's
/// 1e308 state) would overflow it; `2e300` times any cell count is far from that.
const MAX_BOUND: f64 = 1e300;

/// Valid axis bounds (finite, at most [`MAX_BOUND`] in magnitude, min < max).
fn bounds(lo: f64, hi: f64) -> [f64; 2] {
    if !(lo.is_finite() && hi.is_finite()) {
        return [0.0, 1.0];
    }
    let (lo, hi) = (lo.clamp(-MAX_BOUND, MAX_BOUND), hi.clamp(-MAX_BOUND, MAX_BOUND));
    let pad = 0.5f64.max(1e-9 * lo.abs().max(hi.abs()));
    if hi - lo > 1e-12 { [lo, hi] } else { [lo - pad, hi + pad] }
}

/// Three axis labels: min, middle, max (at least one decimal when the span is under 10).
fn labels(b: [f64; 2], prec: usize) -> Vec<Span<'static>> {
    let prec = if b[1] - b[0] < 10.0 { prec.max(1) } else { prec };
    [b[0], 0.5 * (b[0] + b[1]), b[1]].iter().map(|v| Span::raw(format!("{v:.prec$}"))).collect()
}

/// A centred grey note inside a pane.
fn note(frame: &mut Frame, area: Rect, text: &str, theme: Theme) {
    if area.height == 0 {
        return;
    }
    let y = area.y + area.height / 2;
    let r = Rect { y, height: 1, ..area };
    frame.render_widget(
        Paragraph::new(Line::styled(text.to_string(), theme.fg(Color::DarkGray))).centered(),
        r,
    );
}

/// Bounds of `[cx - hx, cx + hx] x [cy - hy, cy + hy]` widened so one braille dot is square
/// on a `w x h` cell area (a cell is about twice as tall as wide).
fn square_bounds(cx: f64, cy: f64, hx: f64, hy: f64, w: u16, h: u16) -> ([f64; 2], [f64; 2]) {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let (mut hx, mut hy) = (hx.max(1e-6), hy.max(1e-6));
    let ux = 2.0 * hx / w;
    let uy = 2.0 * hy / h;
    if uy < 2.0 * ux {
        hy = ux * h;
    } else {
        hx = uy * w / 4.0;
    }
    ([cx - hx, cx + hx], [cy - hy, cy + hy])
}

/// The s window of the charts: the zoom window around the vehicle, else the section (or the
/// trace's extent, or the road).
fn s_window(vm: &ViewModel, ui: &UiState) -> [f64; 2] {
    if ui.zoom
        && let Some(p) = vm.vehicle_pose()
    {
        return bounds(p.s - ui.zoom_half_width, p.s + ui.zoom_half_width);
    }
    if let Some(r) = vm.section_range {
        return bounds(r[0], r[1]);
    }
    if let (Some(a), Some(b)) = (vm.trace.first(), vm.trace.last()) {
        return bounds(a.s.min(b.s), a.s.max(b.s));
    }
    vm.road.map_or([0.0, 1.0], |r| bounds(0.0, r.length()))
}

// ------------------------------------------------------------------------------------ Road

pub(crate) fn road(frame: &mut Frame, area: Rect, vm: &ViewModel, ui: &UiState, theme: Theme, focused: bool) {
    let mut title = vec![Span::raw(" Road ")];
    if let Some(road) = vm.road {
        for (i, s) in road.sections().iter().enumerate() {
            title.push(Span::styled(format!("{} ", s.name), theme.fg(super::theme::PALETTE[i % 8])));
        }
    }
    if ui.zoom {
        title.push(Span::raw(format!("zoom +-{:.0} m ", ui.zoom_half_width)));
    }
    let block = theme.pane_block(Line::from(title), focused);
    let inner = block.inner(area);
    let Some(road) = vm.road else {
        frame.render_widget(block, area);
        note(frame, inner, "no road loaded", theme);
        return;
    };
    let samples = road.samples();
    let pose = vm.vehicle_pose();
    // View box.
    let (xb, yb) = match (ui.zoom, pose) {
        (true, Some(p)) => {
            let h = ui.zoom_half_width;
            square_bounds(p.x, p.y, h, h, inner.width, inner.height)
        }
        _ => {
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for s in samples {
                x0 = x0.min(s.x);
                x1 = x1.max(s.x);
                y0 = y0.min(s.y);
                y1 = y1.max(s.y);
            }
            let m = 0.04 * (x1 - x0).max(y1 - y0).max(1.0);
            square_bounds(
                0.5 * (x0 + x1),
                0.5 * (y0 + y1),
                0.5 * (x1 - x0) + m,
                0.5 * (y1 - y0) + m,
                inner.width,
                inner.height,
            )
        }
    };
    let span = (xb[1] - xb[0]).max(yb[1] - yb[0]);
    // About one road vertex per braille dot.
    let dot = (xb[1] - xb[0]) / f64::from(inner.width.max(1) * 2);
    let stride = ((dot / road.step()).floor() as usize).max(1);
    let polyline = |from: f64, to: f64| -> Vec<(f64, f64)> {
        let a = ((from / road.step()).floor().max(0.0)) as usize;
        let b = (((to / road.step()).ceil()) as usize + 1).min(samples.len());
        if a + 1 >= b {
            return Vec::new();
        }
        let mut v: Vec<(f64, f64)> = samples[a..b].iter().step_by(stride).map(|s| (s.x, s.y)).collect();
        let l = &samples[b - 1];
        v.push((l.x, l.y));
        v
    };
    // In zoom only the road near the vehicle matters.
    let (s_from, s_to) = match (ui.zoom, pose) {
        (true, Some(p)) => (p.s - 3.0 * span, p.s + 3.0 * span),
        _ => (0.0, road.length()),
    };
    let whole = polyline(s_from, s_to);
    // (name, polyline, label position) of every section.
    type SectionDraw = (String, Vec<(f64, f64)>, (f64, f64));
    let sections: Vec<SectionDraw> = road
        .sections()
        .iter()
        .map(|sc| {
            let mid = road.sample(0.5 * (sc.start + sc.end));
            let n = mid.left_normal();
            let off = 0.04 * span;
            (
                sc.name.clone(),
                polyline(sc.start.max(s_from), sc.end.min(s_to)),
                (mid.x + off * n[0], mid.y + off * n[1]),
            )
        })
        .collect();
    let trace: Vec<(f64, f64)> = thin(vm.trace, 4 * inner.width as usize).map(|r| (r.x, r.y)).collect();
    let preview = vm.preview_point();
    let car_len = (0.03 * span).max(2.0);
    let mono = theme.mono;
    let canvas =
        Canvas::default().block(block).x_bounds(xb).y_bounds(yb).marker(Marker::Braille).paint(move |ctx| {
            draw_polyline(ctx, &whole, theme.c(Color::DarkGray));
            for (i, (_, pts, _)) in sections.iter().enumerate() {
                // Mono: alternate sections between braille and dots.
                if mono {
                    ctx.marker(if i % 2 == 0 { Marker::Braille } else { Marker::Dot });
                }
                draw_polyline(ctx, pts, theme.series(i));
            }
            ctx.marker(Marker::Braille);
            ctx.draw(&Points::new(&trace, theme.c(Color::White)));
            if let Some((px, py)) = preview {
                ctx.marker(theme.marker(Marker::Braille, '+'));
                let pts = [(px, py)];
                ctx.draw(&Points::new(&pts, theme.c(Color::Magenta)));
                ctx.draw(&CLine::new(px - 0.01 * span, py, px + 0.01 * span, py, theme.c(Color::Magenta)));
            }
            if let Some(p) = pose {
                ctx.marker(theme.marker(Marker::Braille, '#'));
                let (c, s) = (p.psi.cos(), p.psi.sin());
                let nose = (p.x + car_len * c, p.y + car_len * s);
                let w = 0.5 * car_len;
                let l = (p.x - 0.5 * car_len * c - w * s, p.y - 0.5 * car_len * s + w * c);
                let r = (p.x - 0.5 * car_len * c + w * s, p.y - 0.5 * car_len * s - w * c);
                let col = theme.c(Color::Red);
                for (a, b) in [(nose, l), (l, r), (r, nose)] {
                    ctx.draw(&CLine::new(a.0, a.1, b.0, b.1, col));
                }
            }
            for (i, (name, _, at)) in sections.iter().enumerate() {
                ctx.print(at.0, at.1, Span::styled(name.clone(), theme.em(super::theme::PALETTE[i % 8])));
            }
            if let Some(p) = pose {
                // Below the vehicle, clear of its triangle.
                ctx.print(p.x, p.y - 0.06 * span, Span::styled("car", theme.em(Color::Red)));
            }
        });
    frame.render_widget(canvas, area);
}

fn draw_polyline(ctx: &mut ratatui::widgets::canvas::Context, pts: &[(f64, f64)], color: Color) {
    for w in pts.windows(2) {
        ctx.draw(&CLine::new(w[0].0, w[0].1, w[1].0, w[1].1, color));
    }
}

// ------------------------------------------------------------------------ Trace / Steering

/// One chart series along s.
struct Series {
    name: String,
    data: Vec<(f64, f64)>,
    color: Color,
    marker: Marker,
}

/// `(s, f(row))` of the rows inside the window, thinned to `max` points.
fn along_s(trace: &[TraceRow], win: [f64; 2], max: usize, f: impl Fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
    let lo = trace.partition_point(|r| r.s < win[0]).saturating_sub(1);
    let hi = (trace.partition_point(|r| r.s <= win[1]) + 1).min(trace.len());
    let slice = if lo < hi { &trace[lo..hi] } else { &trace[..0] };
    thin(slice, max).map(|r| (r.s, f(r))).collect()
}

/// A chart of series along s, y symmetric about 0.
#[allow(clippy::too_many_arguments)]
fn s_chart(
    frame: &mut Frame,
    area: Rect,
    block: Block,
    series: &[Series],
    win: [f64; 2],
    y_title: &str,
    y_min_half: f64,
    prec: usize,
) {
    let ymax = series
        .iter()
        .flat_map(|s| s.data.iter().map(|p| p.1.abs()))
        .filter(|v| v.is_finite())
        .fold(y_min_half, f64::max)
        * 1.15;
    let yb = [-ymax, ymax];
    let datasets: Vec<Dataset> = series
        .iter()
        .map(|s| {
            Dataset::default()
                .name(s.name.clone())
                .data(&s.data)
                .marker(s.marker)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(s.color))
        })
        .collect();
    let mut legend = Vec::new();
    for s in series {
        legend.push(Span::styled(format!("{} ", s.name), Style::new().fg(s.color)));
    }
    let chart = Chart::new(datasets)
        .block(block.title(Line::from(legend).right_aligned()))
        .x_axis(Axis::default().title("s [m]").bounds(win).labels(labels(win, 0)))
        .y_axis(Axis::default().title(y_title.to_string()).bounds(yb).labels(labels(yb, prec)))
        .legend_position(None);
    frame.render_widget(chart, area);
}

/// Series of the active trace and the overlays: `f` of each row.
fn trace_series(
    vm: &ViewModel,
    win: [f64; 2],
    max: usize,
    theme: Theme,
    f: impl Fn(&TraceRow) -> f64 + Copy,
) -> Vec<Series> {
    let ctrl = if vm.controller.is_empty() { "actual".to_string() } else { vm.controller.clone() };
    let mut out = Vec::new();
    for (i, o) in vm.overlays.iter().filter(|o| o.name != vm.controller).enumerate() {
        let g = o.name.chars().next().unwrap_or('o');
        out.push(Series {
            name: if theme.mono { format!("{} ({g})", o.name) } else { o.name.to_string() },
            data: along_s(o.trace, win, max, f),
            color: theme.c([Color::LightBlue, Color::LightMagenta, Color::LightGreen][i % 3]),
            marker: theme.marker(Marker::Braille, g),
        });
    }
    out.push(Series {
        name: if theme.mono { format!("{ctrl} (*)") } else { ctrl },
        data: along_s(vm.trace, win, max, f),
        color: theme.c(Color::Yellow),
        marker: theme.marker(Marker::Braille, '*'),
    });
    out
}

pub(crate) fn trace(
    frame: &mut Frame,
    area: Rect,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
) {
    let win = s_window(vm, ui);
    let max = 4 * area.width as usize;
    let mut series = vec![Series {
        name: if theme.mono { "reference (.)".into() } else { "reference".into() },
        data: vec![(win[0], 0.0), (win[1], 0.0)],
        color: theme.c(Color::DarkGray),
        marker: theme.marker(Marker::Braille, '.'),
    }];
    series.extend(trace_series(vm, win, max, theme, |r| r.e_y));
    let mut title = " Trace: lateral error along s ".to_string();
    if ui.zoom {
        title.push_str(&format!("(zoom +-{:.0} m) ", ui.zoom_half_width));
    }
    if let Some((_, a)) = vm.autopsy {
        series.extend(autopsy_series(a, win, theme));
    }
    let block = theme.pane_block(Line::from(title), focused);
    s_chart(frame, area, block, &series, win, "e_y [m]", 0.05, 2);
    if vm.trace.is_empty() {
        note(frame, inner_of(area), "no episode yet", theme);
    }
}

/// The autopsy's window over the trace (red) and its onset (a vertical mark), inside `win`.
fn autopsy_series(a: &lpt_study::autopsy::Autopsy, win: [f64; 2], theme: Theme) -> Vec<Series> {
    let inside = |s: f64| (win[0]..=win[1]).contains(&s);
    let data: Vec<(f64, f64)> = a.window.iter().map(|w| (w.s, w.e_y)).filter(|p| inside(p.0)).collect();
    let mut out = vec![Series {
        name: if theme.mono { "autopsy (#)".into() } else { "autopsy".into() },
        data,
        color: theme.c(Color::LightRed),
        marker: theme.marker(Marker::Braille, '#'),
    }];
    if let Some(o) = a.onset_step().filter(|o| inside(o.s)) {
        let h = a.window.iter().map(|w| w.e_y.abs()).fold(0.0, f64::max).max(0.02);
        out.push(Series {
            name: if theme.mono { "onset (|)".into() } else { "onset".into() },
            data: vec![(o.s, -h), (o.s, h)],
            color: theme.c(Color::LightGreen),
            marker: theme.marker(Marker::Braille, '|'),
        });
    }
    out
}

pub(crate) fn steering(
    frame: &mut Frame,
    area: Rect,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
) {
    let win = s_window(vm, ui);
    let max = 4 * area.width as usize;
    let series = trace_series(vm, win, max, theme, |r| r.delta_cmd.to_degrees());
    let block = theme.pane_block(Line::from(" Steering: command along s "), focused);
    s_chart(frame, area, block, &series, win, "steer [deg]", 1.0, 1);
    if vm.trace.is_empty() {
        note(frame, inner_of(area), "no episode yet", theme);
    }
}

fn inner_of(area: Rect) -> Rect {
    Block::bordered().inner(area)
}

// ---------------------------------------------------------------------------------- Memory

/// Value of scatter axis `axis` of an entry.
fn axis_value(e: &Entry, axis: usize) -> f64 {
    match axis {
        0..=4 => e.state[axis],
        5 => e.action,
        _ => e.eval,
    }
}

/// Colour of the current episode's states on the memory scatter (no task has it).
const EPISODE_COLOR: Color = Color::White;

/// Width of the memory table (border included).
const MEMORY_TABLE_W: u16 = 58;
/// The same without its x_ref column (the reference point's distance ahead, nearly the
/// lookahead in every entry), which gives way before the side column gets cramped.
const MEMORY_TABLE_NARROW_W: u16 = MEMORY_TABLE_W - 7;
/// The narrowest side column the Memory pane draws, and the width below which the table
/// drops x_ref to widen it.
const MEMORY_SIDE_MIN_W: u16 = 20;
const MEMORY_SIDE_GOOD_W: u16 = 26;
/// Rows the Memory pane's scatter keeps below its text (when the pane has them).
const MEMORY_SCATTER_MIN_H: u16 = 6;

/// The Memory pane; returns the rows its table shows (none without a memory).
pub(crate) fn memory(
    frame: &mut Frame,
    area: Rect,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
) -> Option<usize> {
    let Some(mem) = vm.memory else {
        let block = theme.pane_block(Line::from(" Memory "), focused);
        let inner = block.inner(area);
        frame.render_widget(block, area);
        let m = if vm.method.is_empty() { "-" } else { &vm.method };
        note(frame, inner, &format!("no episodic memory (method {m}): m cycles the methods"), theme);
        return None;
    };
    // The side column (counts, histograms, scatter) only where it gets a readable width;
    // otherwise the table alone, and the title says where the rest is.
    let inner_w = area.width.saturating_sub(2);
    let side_fits = inner_w >= MEMORY_TABLE_NARROW_W + MEMORY_SIDE_MIN_W;
    let x_ref = !side_fits || inner_w >= MEMORY_TABLE_W + MEMORY_SIDE_GOOD_W;
    let table_w = if x_ref { MEMORY_TABLE_W } else { MEMORY_TABLE_NARROW_W };
    let more = if side_fits { "" } else { "(f: full screen shows counts, scatter) " };
    // The entries nearest the autopsy's window, when the autopsy is of this method's drive.
    let marked: Vec<u64> =
        vm.autopsy.filter(|(m, _)| *m == vm.method).map_or_else(Vec::new, |(_, a)| a.nearest_memory_ids());
    let autopsy = if marked.is_empty() {
        String::new()
    } else {
        format!("» {} nearest the autopsy window ", marked.len())
    };
    let title = format!(" Memory ({}) {}/{} {more}{autopsy}", vm.method, mem.len(), mem.capacity());
    let block = theme.pane_block(Line::from(title), focused);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    if !side_fits {
        memory_table(frame, inner, mem, ui, theme, true, &marked);
        return Some(inner.height.saturating_sub(1) as usize);
    }
    let [table_area, side] =
        Layout::horizontal([Constraint::Length(table_w.min(inner.width)), Constraint::Min(0)]).areas(inner);
    memory_table(frame, table_area, mem, ui, theme, x_ref, &marked);
    let mut text = memory_text(mem, ui, table_area.height.saturating_sub(1) as usize, theme);
    // The text gets the rows it wraps to; the scatter keeps at least MEMORY_SCATTER_MIN_H, and
    // the histograms become one line each when the table of bins would crowd the scatter.
    let width = side.width.saturating_sub(1) as usize; // after the left border
    let rows_of =
        |t: &[Line]| -> usize { t.iter().map(|l| wrapped_lines(&l.to_string(), width).max(1)).sum() };
    let table = memory_diagnostics_text(vm.memory_diagnostics, theme, false);
    let compact = rows_of(&text) + rows_of(&table) + MEMORY_SCATTER_MIN_H as usize + 4 > side.height as usize;
    text.extend(if compact { memory_diagnostics_text(vm.memory_diagnostics, theme, true) } else { table });
    let rows = rows_of(&text);
    let text_h = (rows as u16).min(side.height.saturating_sub(MEMORY_SCATTER_MIN_H)).max(side.height.min(4));
    let [info, scatter] = Layout::vertical([Constraint::Length(text_h), Constraint::Min(0)]).areas(side);
    frame.render_widget(
        Paragraph::new(text).wrap(Wrap { trim: true }).block(Block::new().borders(Borders::LEFT)),
        info,
    );
    memory_scatter(frame, scatter, mem, &vm.episode_states, ui, theme, &marked);
    Some(table_area.height.saturating_sub(1) as usize)
}

/// The entries in view, one row each (`x_ref`: with the state's first component); the
/// entries `marked` (ids) start with `»`, reversed.
fn memory_table(
    frame: &mut Frame,
    area: Rect,
    mem: &EpisodicMemory,
    ui: &UiState,
    theme: Theme,
    x_ref: bool,
    marked: &[u64],
) {
    let visible = area.height.saturating_sub(1) as usize;
    let n = mem.len();
    let first = ui.memory_scroll.min(n.saturating_sub(visible));
    let skip = usize::from(!x_ref);
    // A random memory (A-GEM's) scores nothing: its column says so instead of 0.
    let evaluated = matches!(mem.config().selection, lpt_learn::memory::Selection::Evaluated { .. });
    let eval_header = if evaluated { "EVAL" } else { "no EVAL" };
    let names = ["task", "x_ref", "y_ref", "vx", "vy", "r", "a rad", eval_header];
    let header = Row::new(names.iter().enumerate().filter(|(i, _)| *i != 1 || x_ref).map(|(_, h)| *h))
        .style(theme.em(Color::Yellow).add_modifier(Modifier::BOLD));
    let rows: Vec<Row> = mem.entries()[first..(first + visible).min(n)]
        .iter()
        .map(|e| {
            let mark = marked.contains(&e.id);
            let mut cells = vec![format!("{}{:>3}", if mark { "»" } else { " " }, e.task + 1)];
            // Never cut by the cell (see `numbers`): 1e308 reads `1e308`, not `100000`.
            cells.extend(e.state[skip..].iter().map(|v| numbers::fit(*v, 6, 2)));
            cells.push(numbers::fit(e.action, 7, 4));
            cells.push(if evaluated { numbers::fit_sci(e.eval, 8, 2) } else { format!("{:>8}", "-") });
            let style = theme.fg(super::theme::PALETTE[e.task % 8]);
            Row::new(cells).style(if mark { style.add_modifier(Modifier::REVERSED) } else { style })
        })
        .collect();
    let widths: Vec<Constraint> = [4, 6, 6, 6, 6, 6, 7, 8]
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 1 || x_ref)
        .map(|(_, w)| Constraint::Length(*w))
        .collect();
    frame.render_widget(Table::new(rows, widths).header(header).column_spacing(1), area);
}

fn memory_text(mem: &EpisodicMemory, ui: &UiState, visible: usize, theme: Theme) -> Vec<Line<'static>> {
    let n = mem.len();
    let first = ui.memory_scroll.min(n.saturating_sub(visible));
    let mut lines = vec![Line::from(format!(
        "rows {}-{} of {n}",
        if n == 0 { 0 } else { first + 1 },
        (first + visible).min(n)
    ))];
    match mem.last_update() {
        Some(u) => {
            // One count per line: a narrow column never splits them unevenly.
            lines.push(Line::from(format!("task {} offered:", u.task + 1)));
            lines.push(Line::styled(format!(" +{} inserted", u.counts.inserted), theme.fg(Color::Green)));
            lines.push(Line::styled(format!(" ~{} replaced", u.counts.replaced), theme.fg(Color::Yellow)));
            lines.push(Line::styled(format!(" x{} rejected", u.counts.rejected), theme.fg(Color::Red)));
        }
        None => lines.push(Line::from("no update yet")),
    }
    // Every task's count while they fit a few lines; the range when there are many.
    let comp = mem.composition();
    let line = match (comp.iter().map(|c| c.1).min(), comp.iter().map(|c| c.1).max()) {
        (Some(lo), Some(hi)) if comp.len() > 8 && lo == hi => {
            format!("per task: {} tasks x {lo}", comp.len())
        }
        (Some(lo), Some(hi)) if comp.len() > 8 => {
            format!("per task ({} tasks): {lo}-{hi} entries", comp.len())
        }
        _ => {
            let list: Vec<String> = comp.iter().map(|(t, c)| format!("T{}:{c}", t + 1)).collect();
            format!("per task ({} tasks): {}", comp.len(), list.join(" "))
        }
    };
    lines.push(Line::from(line));
    lines
}

/// The memory against its data: the fill point and the |a| histograms, memory beside data
/// (percent per bin, rad), flagged when the memory holds less steering than the data.
/// `compact`: each histogram as one line of bars (a level per bin, the bins' edges below).
fn memory_diagnostics_text(d: Option<&MemoryDiagnostics>, theme: Theme, compact: bool) -> Vec<Line<'static>> {
    let Some(d) = d else { return vec![Line::from("memory vs data: after the next test")] };
    let mut lines = vec![Line::from(match d.filled_at {
        Some(t) => format!("full since task {}", t + 1),
        None => format!("not full ({}/{})", d.size, d.capacity),
    })];
    let edges = HISTOGRAM_EDGES;
    if compact {
        let bars = |h: &[f64]| -> String {
            h.iter().map(|f| super::results::LEVELS[(f.clamp(0.0, 1.0) * 7.0).round() as usize]).collect()
        };
        lines.push(Line::from(format!("|a| mem  {}", bars(&d.histogram))));
        lines.push(Line::from(format!("|a| data {}", bars(&d.data_histogram))));
        lines.push(Line::styled(
            format!("bins {}..{}+ rad", edges[0], edges[edges.len() - 1]),
            theme.fg(Color::Gray),
        ));
    } else {
        lines.push(Line::styled("|a| rad      mem  data", theme.em(Color::Yellow)));
    }
    for (b, (m, x)) in d.histogram.iter().zip(&d.data_histogram).enumerate().filter(|_| !compact) {
        let label = match edges.get(b + 1) {
            Some(hi) => format!("<{hi}"),
            None => format!(">={}", edges[b]),
        };
        // A save's numbers may be anything: the bar stays within 0-10 characters.
        let bar = "#".repeat((m.clamp(0.0, 1.0) * 10.0).round() as usize);
        lines.push(Line::from(format!("{label:<7}{:>6.0}%{:>5.0}% {bar}", m * 100.0, x * 100.0)));
    }
    let ks = |k: Option<f64>| k.map_or("-".to_string(), |k| format!("{k:.2}"));
    let flag = if d.departs { " DEPARTS FROM DATA" } else { "" };
    let style = if d.departs { theme.fg(Color::Red) } else { theme.fg(Color::Reset) };
    lines.push(Line::styled(
        format!("KS |a| low {} both {}{flag}", ks(d.action_ks_low), ks(d.action_ks)),
        style,
    ));
    lines
}

/// Value of scatter axis `axis` of a visited state and its steering command (none on EVAL).
fn visited_axis_value(state: &[f64; 5], action: f64, axis: usize) -> Option<f64> {
    match axis {
        0..=4 => Some(state[axis]),
        5 => Some(action),
        _ => None,
    }
}

/// Lines `text` takes when word-wrapped greedily to `width` columns (as a trimmed `Wrap`,
/// which keeps words joined by a no-break space together).
fn wrapped_lines(text: &str, width: usize) -> usize {
    let width = width.max(1);
    let (mut lines, mut col) = (0, 0);
    let words = text.split(|c: char| c.is_whitespace() && c != '\u{a0}').filter(|w| !w.is_empty());
    for w in words.map(|w| w.chars().count()) {
        if col > 0 && col + 1 + w <= width {
            col += 1 + w;
        } else {
            // A new line; a word wider than the line is broken over several.
            let n = w.div_ceil(width).max(1);
            lines += n;
            col = w - (n - 1) * width;
        }
    }
    lines
}

/// Glyph of the episode's states on the scatter in mono.
const EPISODE_GLYPH: char = '*';

/// The legend of the episode's states on the scatter.
fn episode_legend(ep: &EpisodeStates, on_axes: bool) -> String {
    let what = match (ep.policy, ep.coverage) {
        _ if !on_axes => "not on the EVAL axis".to_string(),
        (true, Some(c)) => format!("coverage p95 = {c:.2}"),
        (true, None) => "coverage n/a".to_string(),
        (false, _) => ep.controller.clone(),
    };
    format!("episode states ({what})")
}

fn memory_scatter(
    frame: &mut Frame,
    area: Rect,
    mem: &EpisodicMemory,
    ep: &EpisodeStates,
    ui: &UiState,
    theme: Theme,
    marked: &[u64],
) {
    let (ax, ay) = (ui.scatter_x % SCATTER_AXES.len(), ui.scatter_y % SCATTER_AXES.len());
    let title = format!("x:{} y:{}", SCATTER_AXES[ax], SCATTER_AXES[ay]);
    let block = Block::new().borders(Borders::LEFT | Borders::TOP).title(title);
    // The episode's states on these axes, and its legend below the plot (wrapped).
    let visited: Vec<(f64, f64)> = ep
        .points
        .iter()
        .filter_map(|(s, a)| Some((visited_axis_value(s, *a, ax)?, visited_axis_value(s, *a, ay)?)))
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let area = if ep.points.is_empty() {
        area
    } else {
        let g = if theme.mono { format!("{EPISODE_GLYPH}=") } else { "• ".into() };
        let legend = format!("{g}{}", episode_legend(ep, ax < 6 && ay < 6));
        let w = area.width.saturating_sub(1).max(1) as usize;
        // The legend gets its rows while the plot keeps three.
        let h = (wrapped_lines(&legend, w) as u16).min(area.height.saturating_sub(3));
        let [plot, leg] = Layout::vertical([Constraint::Min(0), Constraint::Length(h)]).areas(area);
        frame.render_widget(
            Paragraph::new(Line::styled(legend, theme.em(EPISODE_COLOR)))
                .wrap(Wrap { trim: true })
                .block(Block::new().borders(Borders::LEFT)),
            leg,
        );
        plot
    };
    let entries = mem.entries();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let points =
        entries.iter().map(|e| (axis_value(e, ax), axis_value(e, ay))).chain(visited.iter().copied());
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    let xb = bounds(x0 - 0.02 * (x1 - x0), x1 + 0.02 * (x1 - x0));
    // One point group per task, in task order.
    let mut groups: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    for e in entries {
        let p = (axis_value(e, ax), axis_value(e, ay));
        match groups.iter_mut().find(|(t, _)| *t == e.task) {
            Some((_, v)) => v.push(p),
            None => groups.push((e.task, vec![p])),
        }
    }
    groups.sort_by_key(|(t, _)| *t);
    let marked_points: Vec<(f64, f64)> = entries
        .iter()
        .filter(|e| marked.contains(&e.id))
        .map(|e| (axis_value(e, ax), axis_value(e, ay)))
        .collect();
    // Below the plot: the x axis's ticks, then the task key (colour, or glyph in mono).
    let area = if area.height >= 8 {
        let [plot, ticks, key] =
            Layout::vertical([Constraint::Min(0), Constraint::Length(1), Constraint::Length(1)]).areas(area);
        // Both rows keep the plot's left border.
        let left = || Block::new().borders(Borders::LEFT);
        let (lo, hi) = (tick(xb[0]), tick(xb[1]));
        let gap = (ticks.width as usize).saturating_sub(1 + lo.chars().count() + hi.chars().count());
        frame.render_widget(Paragraph::new(format!("{lo}{:gap$}{hi}", "")).block(left()), ticks);
        let mut spans = vec![Span::raw("tasks ")];
        for (t, _) in &groups {
            let mark = if theme.mono {
                format!("{}=T{} ", series_glyph(*t), t + 1)
            } else {
                format!("■T{} ", t + 1)
            };
            spans.push(Span::styled(mark, theme.fg(theme.series(*t))));
        }
        frame.render_widget(Paragraph::new(Line::from(spans)).block(left()), key);
        plot
    } else {
        area
    };
    // The y axis's ticks are printed in the plot's top and bottom rows: those rows are kept
    // clear of points (a row's height of margin above and below), so no tick runs into them.
    let rows = f64::from(area.height.saturating_sub(1).max(3));
    let margin = ((y1 - y0) / (rows - 2.0)).max(0.02 * (y1 - y0));
    let yb = bounds(y0 - margin, y1 + margin);
    let canvas =
        Canvas::default().block(block).x_bounds(xb).y_bounds(yb).marker(Marker::Braille).paint(move |ctx| {
            for (t, pts) in &groups {
                ctx.marker(theme.marker(Marker::Braille, series_glyph(*t)));
                ctx.draw(&Points::new(pts, theme.series(*t)));
            }
            // The episode on top, in its own colour (its own glyph in mono).
            ctx.marker(theme.marker(Marker::Braille, EPISODE_GLYPH));
            ctx.draw(&Points::new(&visited, theme.c(EPISODE_COLOR)));
            // The autopsy's nearest entries over everything.
            ctx.marker(theme.marker(Marker::Braille, '»'));
            ctx.draw(&Points::new(&marked_points, theme.c(Color::LightRed)));
            // The y axis's ticks, top and bottom.
            ctx.print(xb[0], yb[1], Span::raw(tick(yb[1])));
            ctx.print(xb[0], yb[0], Span::raw(tick(yb[0])));
        });
    frame.render_widget(canvas, area);
}

/// A tick label: 3 significant digits, an exponent for very small or large values.
fn tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-2..1e4).contains(&a) {
        format!(
            "{:.*}",
            if a >= 100.0 {
                0
            } else if a >= 10.0 {
                1
            } else {
                2 + usize::from(a < 1.0)
            },
            v
        )
    } else {
        format!("{v:.2e}")
    }
}

// ----------------------------------------------------------------------------------- Tasks

/// The Tasks pane; returns the rows its table shows.
pub(crate) fn tasks(
    frame: &mut Frame,
    area: Rect,
    vm: &ViewModel,
    ui: &UiState,
    theme: Theme,
    focused: bool,
) -> usize {
    let kept =
        vm.runs.iter().filter(|r| !matches!(r.status, TaskStatus::Dropped(_) | TaskStatus::Planned)).count();
    let title = format!(
        " Tasks: {} runs, {kept} kept, {} of {} learned ",
        vm.runs.len(),
        vm.tasks_learned,
        vm.tasks_total
    );
    let block = theme.pane_block(Line::from(title), focused);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    // The selected method's further tests, one line under the charts (when the scenario has any).
    let inner = if vm.further_tests.is_empty() {
        inner
    } else {
        let [rest, line] = Layout::vertical([Constraint::Min(0), Constraint::Length(1)]).areas(inner);
        frame.render_widget(Paragraph::new(further_tests_line(vm, theme)), line);
        rest
    };
    let (table_area, chart_b, chart_e, legend) = if inner.width >= 110 {
        let [t, c] = Layout::horizontal([Constraint::Min(58), Constraint::Percentage(45)]).areas(inner);
        let [b, e, l] =
            Layout::vertical([Constraint::Percentage(50), Constraint::Min(0), Constraint::Length(1)])
                .areas(c);
        (t, b, e, l)
    } else {
        let [t, c, l] =
            Layout::vertical([Constraint::Percentage(45), Constraint::Min(0), Constraint::Length(1)])
                .areas(inner);
        let [b, e] = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(c);
        (t, b, e, l)
    };
    let rows = tasks_table(frame, table_area, vm, ui, theme);
    // Method legend shared by both charts.
    let mut spans = vec![Span::raw(" methods: ")];
    for (i, m) in vm.methods.iter().enumerate() {
        let g = if theme.mono { format!("{}=", series_glyph(i)) } else { "■ ".into() };
        let sel = if m.name == vm.method { Modifier::BOLD | Modifier::UNDERLINED } else { Modifier::empty() };
        spans.push(Span::styled(
            format!("{g}{} ", m.name),
            theme.fg(super::theme::PALETTE[i % 8]).add_modifier(sel),
        ));
    }
    if vm.methods.is_empty() {
        spans.push(Span::styled("none learned yet", theme.fg(Color::DarkGray)));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), legend);
    // B_k on a log10 scale.
    let b_series: Vec<Vec<(f64, f64)>> = vm
        .methods
        .iter()
        .map(|m| {
            m.b.iter()
                .enumerate()
                .filter(|(_, v)| **v > 0.0 && v.is_finite())
                .map(|(k, v)| ((k + 1) as f64, v.log10()))
                .collect()
        })
        .collect();
    let n_k =
        vm.methods.iter().map(|m| m.b.len().max(m.max_abs_ey.len())).max().unwrap_or(0).max(vm.tasks_total);
    let xb = bounds(1.0, n_k.max(2) as f64);
    let (lo, hi) =
        b_series.iter().flatten().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let yb = if lo <= hi { bounds(lo.floor(), hi.ceil()) } else { [-4.0, -2.0] };
    let y_labels: Vec<Span> = [yb[0], 0.5 * (yb[0] + yb[1]), yb[1]]
        .iter()
        .map(|e| Span::raw(format!("{:.0e}", 10f64.powf(*e))))
        .collect();
    method_chart(frame, chart_b, " B_k [rad^2] (log10) ", &b_series, xb, yb, y_labels, theme);
    // Closed-loop max |e_y|.
    let e_series: Vec<Vec<(f64, f64)>> = vm
        .methods
        .iter()
        .map(|m| {
            m.max_abs_ey
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(|(k, v)| ((k + 1) as f64, *v))
                .collect()
        })
        .collect();
    let emax = e_series.iter().flatten().map(|p| p.1).fold(0.0, f64::max);
    let eb = bounds(0.0, (emax * 1.1).max(0.1));
    method_chart(frame, chart_e, " closed-loop max|e_y| [m] ", &e_series, xb, eb, labels(eb, 2), theme);
    rows
}

/// `tests after task 12: norisring 0.213 m | S1-slow off-road` (the selected method's, as the
/// charts; a failed drive names its failure).
fn further_tests_line(vm: &ViewModel, theme: Theme) -> Line<'static> {
    let after = vm.further_tests.first().map_or(0, |t| t.after_task);
    let mut spans = vec![Span::raw(format!(" tests after task {after}: "))];
    for (i, t) in vm.further_tests.iter().enumerate() {
        if i > 0 {
            spans.push(Span::raw(" | "));
        }
        let (text, color) = match &t.failure {
            None => (format!("{} {:.3} m", t.name, t.max_abs_ey), Color::Green),
            Some(f) => {
                let kind = f.split_whitespace().next().unwrap_or("failed");
                (format!("{} {kind}", t.name), Color::Red)
            }
        };
        spans.push(Span::styled(text, theme.fg(color)));
    }
    Line::from(spans)
}

#[allow(clippy::too_many_arguments)]
fn method_chart(
    frame: &mut Frame,
    area: Rect,
    title: &str,
    series: &[Vec<(f64, f64)>],
    xb: [f64; 2],
    yb: [f64; 2],
    y_labels: Vec<Span>,
    theme: Theme,
) {
    let datasets: Vec<Dataset> = series
        .iter()
        .enumerate()
        .map(|(i, d)| {
            Dataset::default()
                .data(d)
                .marker(theme.marker(Marker::Braille, series_glyph(i)))
                .graph_type(GraphType::Line)
                .style(Style::new().fg(theme.series(i)))
        })
        .collect();
    let chart = Chart::new(datasets)
        .block(Block::new().borders(Borders::TOP).title(title.to_string()))
        .x_axis(Axis::default().bounds(xb).labels(vec![Span::raw("k=1"), Span::raw(format!("{:.0}", xb[1]))]))
        .y_axis(Axis::default().bounds(yb).labels(y_labels));
    frame.render_widget(chart, area);
}

/// The Tasks table (scrolled by `ui.tasks_scroll`, else following the current run); returns
/// the rows it shows. Runs and tasks are numbered from 1; B_k and max |e_y| are the selected
/// method's, named in the header.
/// A task label with its speed profiles in short form, for a narrow Tasks table: `constant` ->
/// `const`, `sine:A:W` -> `~A:W`, `ramp:D` -> `/D`.
fn short_profiles(label: &str) -> String {
    label
        .split(' ')
        .map(|w| {
            if w == "constant" {
                "const".to_string()
            } else if let Some(rest) = w.strip_prefix("sine:") {
                format!("~{rest}")
            } else if let Some(rest) = w.strip_prefix("ramp:") {
                format!("/{rest}")
            } else {
                w.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The colours of the Tasks pane's phase bands, by phase index.
const PHASE_COLOURS: [Color; 4] = [Color::Blue, Color::Magenta, Color::Yellow, Color::Cyan];

fn tasks_table(frame: &mut Frame, area: Rect, vm: &ViewModel, ui: &UiState, theme: Theme) -> usize {
    let visible = area.height.saturating_sub(1) as usize;
    let sel = vm.selected_method().map(|i| &vm.methods[i]);
    let current = vm
        .runs
        .iter()
        .position(|r| r.status == TaskStatus::Kept)
        .or_else(|| vm.runs.iter().position(|r| r.status == TaskStatus::Planned))
        .unwrap_or(vm.runs.len().saturating_sub(1));
    let first = match ui.tasks_scroll {
        Some(f) => f.min(vm.runs.len().saturating_sub(visible)),
        None => follow_first(&vm.runs, visible),
    };
    let who = if vm.method.is_empty() { "" } else { vm.method.as_str() };
    let b_w = (4 + who.chars().count() as u16).max(7);
    // Columns: (header, width); train and test go first when the pane is narrow, so no
    // number is cut.
    let mut columns: Vec<(String, Constraint)> = vec![
        ("run".into(), Constraint::Length(3)),
        ("task".into(), Constraint::Length(4)),
        ("label".into(), Constraint::Min(12)),
        ("status".into(), Constraint::Length(7)),
        ("train".into(), Constraint::Length(5)),
        ("test".into(), Constraint::Length(4)),
        (format!("B_k {who}"), Constraint::Length(b_w)),
        ("max|e_y|".into(), Constraint::Length(9)),
    ];
    let full_width = 3 + 4 + 12 + 7 + 5 + 4 + b_w + 9 + 7;
    let keep: Vec<bool> =
        (0..columns.len()).map(|i| area.width >= full_width || !(4..=5).contains(&i)).collect();
    let mut k = keep.iter();
    columns.retain(|_| *k.next().unwrap_or(&true));
    let others = if area.width >= full_width { full_width - 12 } else { full_width - 12 - 5 - 4 - 2 };
    let band_w = if vm.runs.iter().any(|r| r.phase.is_some()) { 2 } else { 0 };
    let label_w = (area.width.saturating_sub(others + band_w) as usize).max(12);
    // Phase bands: a coloured bar per phase before the run number, the car named on the
    // first row of each phase.
    let phased = vm.runs.iter().any(|r| r.phase.is_some());
    if phased {
        columns.insert(0, (String::new(), Constraint::Length(1)));
    }
    let keep: Vec<bool> = if phased { std::iter::once(true).chain(keep).collect() } else { keep };
    let header = Row::new(columns.iter().map(|c| c.0.clone()).collect::<Vec<_>>())
        .style(theme.em(Color::Yellow).add_modifier(Modifier::BOLD));
    let rows: Vec<Row> = vm
        .runs
        .iter()
        .enumerate()
        .skip(first)
        .take(visible)
        .map(|(i, r)| {
            let k = r.task;
            let bk = k
                .and_then(|k| sel.and_then(|m| m.b.get(k)))
                .map_or("-".into(), |v| numbers::fit_sci(*v, b_w as usize, 2).trim_start().to_string());
            let ey = k
                .and_then(|k| {
                    sel.and_then(|m| {
                        m.max_abs_ey.get(k).map(|e| (*e, m.completed.get(k).copied().unwrap_or(true)))
                    })
                })
                .map_or("-".into(), |(e, ok)| {
                    if ok { numbers::fit(e, 8, 3).trim_start().to_string() } else { "failed".to_string() }
                });
            let mut label = match &r.status {
                TaskStatus::Dropped(why) if !why.is_empty() => format!("{} ({why})", r.label),
                _ => r.label.clone(),
            };
            let starts_phase = i == 0
                || vm.runs.get(i - 1).map(|p| p.phase.as_ref().map(|x| x.0))
                    != Some(r.phase.as_ref().map(|x| x.0));
            // Within a phase the band says which: only its first row keeps the `[phase]` prefix.
            if r.phase.is_some()
                && !(starts_phase || i == first)
                && label.starts_with('[')
                && let Some(at) = label.find("] ")
            {
                label = label[at + 2..].to_string();
            }
            if let Some((_, car)) = r.phase.as_ref().filter(|(_, car)| starts_phase && car != "[vehicle]") {
                label.push_str(&format!(" · {car}"));
            }
            // Too long for the column: the profiles' short forms first (so `sine` and
            // `constant` stay apart), then shortened after a whole word.
            let label = if label.chars().count() > label_w { short_profiles(&label) } else { label };
            let label = super::theme::wrap_words(&label, label_w, 1).pop().unwrap_or_default();
            let color = match r.status {
                TaskStatus::Learned => Color::Green,
                TaskStatus::Kept => Color::Cyan,
                TaskStatus::Dropped(_) => Color::Red,
                TaskStatus::Planned => Color::DarkGray,
            };
            let mut style = theme.fg(color);
            if i == current {
                style = style.add_modifier(Modifier::BOLD | Modifier::REVERSED);
            }
            let band = r.phase.as_ref().map_or(" ".to_string(), |_| "▌".to_string());
            let cells = [
                format!("{:>3}", r.run + 1),
                k.map_or(format!("{:>3}", "-"), |k| format!("{:>3}", k + 1)),
                label,
                r.status.word().to_string(),
                format!("{:>5}", r.train),
                format!("{:>4}", r.test),
                bk,
                ey,
            ];
            let mut cells: Vec<ratatui::widgets::Cell> =
                cells.into_iter().map(ratatui::widgets::Cell::from).collect();
            if phased {
                let colour = PHASE_COLOURS[r.phase.as_ref().map_or(0, |p| p.0) % PHASE_COLOURS.len()];
                cells.insert(0, ratatui::widgets::Cell::from(band).style(theme.fg(colour)));
            }
            Row::new(cells.into_iter().zip(&keep).filter(|(_, k)| **k).map(|(c, _)| c).collect::<Vec<_>>())
                .style(style)
        })
        .collect();
    let widths: Vec<Constraint> = columns.iter().map(|c| c.1).collect();
    if vm.runs.is_empty() {
        frame.render_widget(Table::new(Vec::<Row>::new(), widths).header(header), area);
        let r = Rect { y: area.y.saturating_add(1), height: area.height.saturating_sub(1), ..area };
        note(frame, r, "no tasks collected yet (n collects)", theme);
        return visible;
    }
    frame.render_widget(Table::new(rows, widths).header(header).column_spacing(1), area);
    visible
}
