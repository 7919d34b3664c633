//! The Results overlay: every method's numbers after its last learned task (or the last
//! `evaluate`), so what `e` computes is on screen: `B_k`, `BWT_k`, `F_k` (eq. 12), the b row
//! `b[k][j]` over the tasks j as a sparkline (log scale, one character per task, shared by all
//! methods), and the closed-loop test of the evaluation episode. `v` toggles it; it opens by
//! itself when an `evaluate` finishes.

use super::theme::Theme;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Color;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, BorderType, Clear, Paragraph};

/// One method's row of the overlay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResultRow {
    pub method: String,
    /// Tasks learned (the row is after task `learned`, 1-based).
    pub learned: usize,
    /// `B_k`, `BWT_k`, `F_k` after the last learned task k (rad^2).
    pub b: Option<f64>,
    pub bwt: Option<f64>,
    pub forgetting: Option<f64>,
    /// `b[k][j]` for every collected task j (rad^2).
    pub b_row: Vec<f64>,
    /// The last closed-loop test: `(completed, failure, max |e_y|, mean |e_y|)`.
    pub test: Option<(bool, Option<String>, f64, f64)>,
}

/// The eight levels of the sparkline, low to high.
pub(crate) const LEVELS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

/// `values` as one character each on a log10 scale from `lo` to `hi` (`?` for a value that is
/// not finite and positive), at most `width` characters (the last ones kept: the most recent
/// tasks).
pub fn sparkline(values: &[f64], lo: f64, hi: f64, width: usize) -> String {
    let (lo, hi) = (lo.log10(), hi.log10());
    let span = if hi > lo { hi - lo } else { 1.0 };
    let skip = values.len().saturating_sub(width);
    values[skip..]
        .iter()
        .map(|&v| {
            if !(v.is_finite() && v > 0.0) {
                return '?';
            }
            let t = ((v.log10() - lo) / span).clamp(0.0, 1.0);
            LEVELS[((t * (LEVELS.len() - 1) as f64).round() as usize).min(LEVELS.len() - 1)]
        })
        .collect()
}

/// A number in rad^2 as `1.23e-4`, `-` when absent (never cut: always 7-8 characters).
fn sci(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2e}"))
}

/// `text` cut to at most `width` characters at its last blank that fits (the blanks between
/// columns kept, no word cut), or whole when it fits.
fn cut_at_blank(text: &str, width: usize) -> String {
    if text.chars().count() <= width {
        return text.trim_end().to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    let end = (1..=width).rev().find(|&i| chars[i] == ' ').unwrap_or(0);
    chars[..end].iter().collect::<String>().trim_end().to_string()
}

/// The lines of the overlay for `rows`, fitted to `width` columns.
pub(crate) fn results_lines(rows: &[ResultRow], width: usize, theme: Theme) -> Vec<Line<'static>> {
    let positive: Vec<f64> =
        rows.iter().flat_map(|r| r.b_row.iter().copied()).filter(|v| v.is_finite() && *v > 0.0).collect();
    let lo = positive.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = positive.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let name_w = rows.iter().map(|r| r.method.chars().count()).max().unwrap_or(6).max(6);
    // The test column narrows in a narrow frame (its text is shortened after a whole word).
    let test_w = if width >= 110 { 28 } else { 20 };
    let columns = format!(
        "{:<name_w$} {:>5} {:>9} {:>9} {:>9}  {:<test_w$}  ",
        "method",
        "after",
        "B rad^2",
        "BWT",
        "F",
        if test_w == 28 { "test: max/mean |e_y| m" } else { "test max/mean m" }
    );
    let spark_head = if columns.chars().count() + 18 <= width { "b row over tasks j" } else { "b row" };
    let head = cut_at_blank(&format!("{columns}{spark_head}"), width);
    let mut lines = vec![Line::styled(head, theme.em(Color::Yellow))];
    for r in rows {
        let test = match &r.test {
            None => "-".to_string(),
            Some((true, _, max, mean)) => format!("ok {max:.3}/{mean:.3}"),
            // Shortened after a whole word, never inside a number.
            Some((false, why, _, _)) => {
                super::theme::wrap_words(&format!("FAILED: {}", why.as_deref().unwrap_or("?")), test_w, 1)
                    .pop()
                    .unwrap_or_default()
            }
        };
        let fixed = format!(
            "{:<name_w$} {:>5} {:>9} {:>9} {:>9}  {:<test_w$}  ",
            r.method,
            if r.learned == 0 { "-".into() } else { format!("k={}", r.learned) },
            sci(r.b),
            sci(r.bwt),
            sci(r.forgetting),
            test
        );
        let room = width.saturating_sub(fixed.chars().count());
        let spark = if positive.is_empty() { String::new() } else { sparkline(&r.b_row, lo, hi, room) };
        let failed = matches!(r.test, Some((false, ..)));
        let style = if failed { theme.fg(Color::Red) } else { theme.fg(Color::Reset) };
        lines.push(Line::from(vec![Span::styled(fixed, style), Span::styled(spark, theme.fg(Color::Cyan))]));
    }
    if rows.iter().all(|r| r.learned == 0) {
        lines.push(Line::from("nothing learned yet: n collects a task, l learns it"));
        return lines;
    }
    if rows.iter().all(|r| r.test.is_none()) {
        lines.push(Line::from("no closed-loop test driven yet (test -): e evaluates every method"));
    }
    if !positive.is_empty() {
        let legend = format!(
            "b row: {} = {lo:.1e} to {} = {hi:.1e} rad^2 (log scale); one character per task, 1 first",
            LEVELS[0],
            LEVELS[LEVELS.len() - 1]
        );
        lines.extend(super::theme::wrap_words(&legend, width.max(1), 2).into_iter().map(Line::from));
    }
    lines
}

/// The width of an overlay in `area` (borders included).
pub(crate) fn overlay_width(area: Rect) -> u16 {
    area.width.saturating_sub(2).min(150)
}

/// Draw `lines` in a double-bordered box titled `title`, centred in `area`, as wide as
/// [`overlay_width`] and as tall as the lines (at most `area`).
pub(crate) fn draw_overlay(
    frame: &mut Frame,
    area: Rect,
    title: &str,
    lines: Vec<Line<'static>>,
    theme: Theme,
) {
    let width = overlay_width(area);
    let height = (lines.len() as u16 + 2).min(area.height);
    let r =
        Rect { x: area.x + (area.width - width) / 2, y: area.y + (area.height - height) / 2, width, height };
    let block = Block::bordered()
        .border_type(BorderType::Double)
        .title(title.to_string())
        .border_style(theme.fg(Color::Yellow));
    frame.render_widget(Clear, r);
    frame.render_widget(Paragraph::new(lines).block(block), r);
}

/// Draw the overlay centred in `area`.
pub(crate) fn render_results(frame: &mut Frame, area: Rect, rows: &[ResultRow], theme: Theme) {
    let inner_w = overlay_width(area).saturating_sub(2) as usize;
    let lines = results_lines(rows, inner_w, theme);
    let title = " Results: B, BWT, F (eq. 12) and the closed-loop test (v or esc closes) ";
    draw_overlay(frame, area, title, lines, theme);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sparkline_is_log_scaled_and_keeps_the_last_tasks() {
        assert_eq!(sparkline(&[1e-4, 1e-3, 1e-2], 1e-4, 1e-2, 10), "▁▅█");
        assert_eq!(sparkline(&[1e-4, 1e-3, 1e-2], 1e-4, 1e-2, 2), "▅█");
        assert_eq!(sparkline(&[0.0, f64::NAN, 1e-3], 1e-3, 1e-3, 5), "??▁");
        assert_eq!(sparkline(&[], 1.0, 2.0, 5), "");
    }

    #[test]
    fn rows_show_every_number_whole() {
        let rows = vec![
            ResultRow {
                method: "agem-me".into(),
                learned: 12,
                b: Some(4.93e-4),
                bwt: Some(1.84e-4),
                forgetting: Some(1.27e-4),
                b_row: vec![1e-4, 1e-3, 1e-2],
                test: Some((true, None, 0.0301, 0.006)),
            },
            ResultRow {
                method: "naive".into(),
                learned: 12,
                b: Some(2.3e-3),
                test: Some((false, Some("off-road e_y 2.01 m".into()), 2.01, 0.5)),
                ..ResultRow::default()
            },
        ];
        let text: Vec<String> =
            results_lines(&rows, 120, Theme { mono: true }).iter().map(|l| l.to_string()).collect();
        assert!(
            text[1].starts_with("agem-me  k=12   4.93e-4   1.84e-4   1.27e-4  ok 0.030/0.006"),
            "{text:?}"
        );
        assert!(text[1].ends_with("▁▅█"), "{text:?}");
        assert!(text[0].starts_with("method  after   B rad^2"), "the header keeps its columns: {text:?}");
        assert!(text[0].ends_with("b row over tasks j"), "{text:?}");
        // Narrow: the header's columns stay over their numbers, the sparkline's title shortens.
        let narrow: Vec<String> =
            results_lines(&rows, 76, Theme { mono: true }).iter().map(|l| l.to_string()).collect();
        let col = |line: &str, word: &str| line.find(word).unwrap();
        assert_eq!(col(&narrow[0], "BWT") + 3, col(&narrow[1], "1.84e-4") + 7, "{narrow:?}");
        assert!(narrow[0].ends_with("b row") && narrow[0].chars().count() <= 76, "{narrow:?}");
        assert_eq!(cut_at_blank("ab  cd ef", 6), "ab  cd");
        assert_eq!(cut_at_blank("abcdef", 3), "");
        assert!(text[2].contains("FAILED: off-road e_y 2.01 m ") && text[2].contains("2.30e-3"), "{text:?}");
        assert!(text[3].contains("1.0e-4") && text[3].contains("1.0e-2"), "{text:?}");
        let empty = results_lines(
            &[ResultRow { method: "naive".into(), ..ResultRow::default() }],
            80,
            Theme { mono: true },
        );
        assert!(empty.last().unwrap().to_string().starts_with("nothing learned yet"));
        // Learned but never driven: the overlay says how to drive the test.
        let untested: Vec<ResultRow> = rows.iter().map(|r| ResultRow { test: None, ..r.clone() }).collect();
        let lines: Vec<String> =
            results_lines(&untested, 120, Theme { mono: true }).iter().map(|l| l.to_string()).collect();
        assert!(lines.iter().any(|l| l.starts_with("no closed-loop test driven yet")), "{lines:?}");
        assert!(!text.iter().any(|l| l.starts_with("no closed-loop test")), "{text:?}");
    }
}
