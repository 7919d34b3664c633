//! The Autopsy report: why the ended drive of a method's policy went as it did
//! ([`lpt_study::autopsy`]), over the panes that show its evidence. `a` after a drive runs it
//! (re-learning the method in the background), opens the report when it is done, and shows or
//! closes it; esc closes it. Behind it the Trace pane draws the window in red with the onset
//! marked, and the Memory pane marks the entries nearest the window's states (`»`).

use super::theme::{Theme, wrap_words};
use lpt_study::autopsy::{Autopsy, Nearest};
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Color;
use ratatui::text::Line;

/// Position in the shown memory of the first entry the autopsy marks (the memory of the method
/// that drove; none when another method's is shown).
pub(crate) fn first_marked(vm: &super::view_model::ViewModel) -> Option<usize> {
    let (method, a) = vm.autopsy?;
    let memory = vm.memory.filter(|_| vm.method == method)?;
    let ids = a.nearest_memory_ids();
    memory.entries().iter().position(|e| ids.contains(&e.id))
}

/// Window rows the report lists (evenly spread, the onset, the excursion's start and the
/// critical step always among them).
const WINDOW_ROWS: usize = 8;

fn nearest(n: &Option<Nearest>) -> String {
    n.as_ref()
        .map_or("-".into(), |n| format!("{:.3} task {} {} a {:+.3}", n.distance, n.task, n.label, n.action))
}

/// The report's lines, wrapped to `width` columns.
pub(crate) fn autopsy_lines(
    method: &str,
    a: &Autopsy,
    selected: &str,
    width: usize,
    theme: Theme,
) -> Vec<Line<'static>> {
    let width = width.max(20);
    let mut lines: Vec<Line<'static>> = Vec::new();
    let para = |text: String, lines: &mut Vec<Line<'static>>| {
        lines.extend(wrap_words(&text, width, 4).into_iter().map(Line::from));
    };
    lines.push(Line::styled(
        format!("{method} after task {}: {}", a.task, a.verdict),
        theme.em(Color::Yellow),
    ));
    para(format!("because {}", a.because), &mut lines);
    para(a.critical.describe(), &mut lines);
    let limit = a.settings.outside_factor * a.reference_distance;
    let onset = match a.onset_step() {
        Some(o) => format!("last inside at t {:.2} s (s {:.1} m)", o.t, o.s),
        None => "never inside up to the critical step".into(),
    };
    let left = match (a.excursion.map(|i| &a.window[i]), a.mpc_reference) {
        (Some(x), Some((_, d))) => {
            format!("; left it at t {:.2} s, where the MPC's own drive lies {d:.3} from it", x.t)
        }
        (Some(x), None) => format!("; left it at t {:.2} s", x.t),
        (None, _) => String::new(),
    };
    para(
        format!(
            "experience: held-out spacing {:.3}, inside within {limit:.3}; {onset}{left}",
            a.reference_distance
        ),
        &mut lines,
    );
    // The memory's column only where both fit (at 80 columns the training sample's alone).
    let both = width >= 120;
    let nearest_title = if both { "nearest training / memory entry" } else { "nearest training sample" };
    lines.push(Line::styled(
        format!("  {:>6} {:>7} {:>8} {:>8}  {nearest_title}", "t s", "e_y m", "policy", "mpc"),
        theme.em(Color::Yellow),
    ));
    let n = a.window.len();
    let mut rows: Vec<usize> =
        (0..WINDOW_ROWS).map(|i| i * n.saturating_sub(1) / (WINDOW_ROWS - 1).max(1)).collect();
    rows.extend(a.onset.iter().chain(a.excursion.iter()).copied());
    rows.sort_unstable();
    rows.dedup();
    for i in rows.into_iter().filter(|&i| i < n) {
        let w = &a.window[i];
        let mark = if Some(i) == a.onset {
            ">"
        } else if Some(i) == a.excursion {
            "x"
        } else {
            " "
        };
        let memory = if both { format!(" / {}", nearest(&w.memory)) } else { String::new() };
        let row = format!(
            "{mark} {:>6.2} {:>+7.3} {:>+8.4} {:>+8.4}  {}{memory}",
            w.t,
            w.e_y,
            w.policy,
            w.mpc,
            nearest(&w.train),
        );
        lines.push(Line::from(row.chars().take(width).collect::<String>()));
    }
    if !a.knowledge.is_empty() {
        let hood: Vec<String> = a.neighbourhood.iter().map(|(t, c)| format!("T{t}:{c}")).collect();
        para(
            format!("the onset's {} nearest training samples: {}", a.settings.neighbours, hood.join(" ")),
            &mut lines,
        );
        let marks: String = a
            .knowledge
            .iter()
            .map(|k| match k.known {
                Some(true) => '+',
                Some(false) => '-',
                None => '.',
            })
            .collect();
        para(
            format!("known after tasks 1..{}: {marks} (+ known, - not, . none seen yet)", a.knowledge.len()),
            &mut lines,
        );
    }
    let select =
        if selected == method { String::new() } else { format!(" (m: select {method} to see them)") };
    lines.push(Line::styled(
        format!("Trace: the window in red, the onset marked; Memory: the entries nearest the window marked »{select}."),
        theme.fg(Color::Gray),
    ));
    lines
}

/// Draw the report centred in `area`.
pub(crate) fn render_autopsy(
    frame: &mut Frame,
    area: Rect,
    method: &str,
    a: &Autopsy,
    selected: &str,
    theme: Theme,
) {
    let width = super::results::overlay_width(area);
    let lines = autopsy_lines(method, a, selected, width.saturating_sub(2) as usize, theme);
    super::results::draw_overlay(frame, area, " Autopsy of the last drive (a or esc closes) ", lines, theme);
}
