//! What the status message says when work ends: one line built from the workbench's events
//! of that work, so a message carries what happened (`learned 2 tasks x 3 methods in 21s`,
//! `mpc on S1 at 10 m/s: completed, max |e_y| 0.037 m ...`, `saved saves/tui.lptsave (9.2
//! MB)`), never a bare `ok`. Tasks are counted from 1, as the paper and every screen do.

use lpt_workbench::Event;
use std::time::Duration;

/// The episode a drive ran on: controller, section, speed (m/s).
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeLabel {
    pub controller: String,
    pub section: String,
    pub speed: f64,
}

/// A byte count as `812 B`, `4.1 kB`, `9.2 MB`.
pub fn bytes(n: u64) -> String {
    match n {
        0..1_000 => format!("{n} B"),
        1_000..1_000_000 => format!("{:.1} kB", n as f64 / 1e3),
        _ => format!("{:.1} MB", n as f64 / 1e6),
    }
}

/// `s` for a count other than one.
pub(crate) fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// ` in 21s` (whole seconds; `in <1s` below one).
fn took(elapsed: Option<Duration>) -> String {
    match elapsed {
        Some(d) if d.as_secs() >= 1 => format!(" in {}s", d.as_secs()),
        Some(_) => " in <1s".into(),
        None => String::new(),
    }
}

/// The line for the events of one piece of work (`events`: those it emitted), `None` when
/// they say nothing worth a line. `episode` names the current episode (for drives).
pub fn summarise(
    events: &[Event],
    elapsed: Option<Duration>,
    episode: Option<&EpisodeLabel>,
) -> Option<String> {
    let mut parts: Vec<String> = Vec::new();
    let learned: Vec<&Event> = events.iter().filter(|e| matches!(e, Event::Learned { .. })).collect();
    if let (
        Some(Event::Learned { task: first, .. }),
        Some(Event::Learned { task: last, tasks, methods, .. }),
    ) = (learned.first(), learned.last())
    {
        let n = learned.len();
        let range =
            if n == 1 { format!("task {}", first + 1) } else { format!("tasks {}-{}", first + 1, last + 1) };
        parts.push(format!(
            "learned {n} task{} x {} method{}{} ({range} of {tasks}; v toggles the results)",
            plural(n),
            methods.len(),
            plural(methods.len()),
            took(elapsed)
        ));
    }
    let collected: Vec<(bool, Option<&String>)> = events
        .iter()
        .filter_map(|e| match e {
            Event::Collected { kept, reason, .. } => Some((*kept, reason.as_ref())),
            _ => None,
        })
        .collect();
    if !collected.is_empty() {
        let kept = collected.iter().filter(|c| c.0).count();
        let dropped = collected.len() - kept;
        let mut line = format!(
            "collected {} run{}{}: {kept} kept, {dropped} dropped",
            collected.len(),
            plural(collected.len()),
            took(elapsed)
        );
        if let Some((_, Some(reason))) = collected.iter().rev().find(|c| !c.0) {
            line.push_str(&format!(" (last: {reason})"));
        }
        parts.push(line);
    }
    for e in events {
        match e {
            Event::Evaluate { learned, methods, .. } => parts.push(format!(
                "evaluated {} method{} after task {learned}{}: v toggles the results",
                methods.len(),
                plural(methods.len()),
                took(elapsed)
            )),
            Event::EpisodeEnded { controller, metrics: m } => {
                let on = episode.map_or(String::new(), |e| format!(" on {} at {} m/s", e.section, e.speed));
                let outcome = match &m.failure {
                    None => "completed".to_string(),
                    Some(why) => format!("FAILED ({why}) after {:.1} m", m.distance),
                };
                // A learned policy's drive can be examined.
                let policy = lpt_learn::strategy::Method::parse(controller).is_ok();
                let autopsy = if policy { "; a: its autopsy" } else { "" };
                parts.push(format!(
                    "{controller}{on}: {outcome}, max |e_y| {:.3} m, mean |e_y| {:.3} m, {} steps{autopsy}",
                    m.max_abs_ey, m.mean_abs_ey, m.steps
                ));
            }
            Event::Saved { path, bytes: n } => parts.push(format!("saved {path} ({})", bytes(*n))),
            Event::Loaded { path, tasks, learned } => {
                parts.push(format!("loaded {path}: {tasks} tasks, {learned} learned"))
            }
            Event::Autopsy { method, task, verdict, .. } => parts.push(format!(
                "autopsy of {method} after task {task}: {verdict}{} (a shows or closes the report)",
                took(elapsed)
            )),
            Event::Stopped { what } => parts.push(format!("stopped {what}")),
            Event::Failed { message } => parts.push(format!("failed: {message}")),
            Event::Note { message } => parts.push(message.clone()),
            Event::LearningDiverged { .. } | Event::MemoryDeparts { .. } => parts.push(e.to_string()),
            _ => {}
        }
    }
    // A drive that did not end the episode: where it stands.
    if parts.is_empty()
        && let Some(Event::Ticked { total_steps, t, s, e_y, .. }) =
            events.iter().rev().find(|e| matches!(e, Event::Ticked { .. }))
    {
        let who = episode.map_or(String::new(), |e| format!("{} ", e.controller));
        parts.push(format!("{who}step {total_steps}: t {t:.2} s, s {s:.1} m, e_y {e_y:.4} m"));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_sim::episode::EpisodeMetrics;
    use lpt_workbench::MethodEvaluation;

    fn metrics(failure: Option<&str>) -> EpisodeMetrics {
        EpisodeMetrics {
            completed: failure.is_none(),
            failure: failure.map(String::from),
            mean_abs_ey: 0.005,
            max_abs_ey: 0.0371,
            rms_ey: 0.006,
            max_abs_epsi: 0.01,
            mean_abs_steer_rate: 0.1,
            distance: 123.45,
            duration: 12.0,
            steps: 1200,
            fallbacks: 0,
        }
    }

    fn learned(task: usize) -> Event {
        let m = MethodEvaluation::new("naive", task + 1, None, None, None, &metrics(None), 0);
        Event::Learned { task, tasks: 4, label: "S2@6".into(), methods: vec![m.clone(), m] }
    }

    #[test]
    fn lines_say_what_happened() {
        let s = Some(Duration::from_millis(21_400));
        assert_eq!(
            summarise(&[learned(0), learned(1)], s, None).unwrap(),
            "learned 2 tasks x 2 methods in 21s (tasks 1-2 of 4; v toggles the results)"
        );
        let collected = |kept: bool, reason: Option<&str>| Event::Collected {
            run: 0,
            planned: 4,
            label: "x".into(),
            kept,
            task: kept.then_some(0),
            samples: 10,
            reason: reason.map(String::from),
        };
        assert_eq!(
            summarise(&[collected(true, None), collected(false, Some("too short"))], None, None).unwrap(),
            "collected 2 runs: 1 kept, 1 dropped (last: too short)"
        );
        let ep = EpisodeLabel { controller: "mpc".into(), section: "S1".into(), speed: 10.0 };
        let ended = |f| Event::EpisodeEnded { controller: "mpc".into(), metrics: metrics(f) };
        assert_eq!(
            summarise(&[ended(None)], None, Some(&ep)).unwrap(),
            "mpc on S1 at 10 m/s: completed, max |e_y| 0.037 m, mean |e_y| 0.005 m, 1200 steps"
        );
        assert!(
            summarise(&[ended(Some("off-road"))], None, Some(&ep))
                .unwrap()
                .contains("FAILED (off-road) after 123.5 m")
        );
        let tick = Event::Ticked { steps: 1, total_steps: 7, t: 0.07, s: 0.7, e_y: 0.0012 };
        assert_eq!(
            summarise(&[tick], None, Some(&ep)).unwrap(),
            "mpc step 7: t 0.07 s, s 0.7 m, e_y 0.0012 m"
        );
        let saved = Event::Saved { path: "saves/tui.lptsave".into(), bytes: 9_200_000 };
        assert_eq!(summarise(&[saved], None, None).unwrap(), "saved saves/tui.lptsave (9.2 MB)");
        assert_eq!(summarise(&[Event::MethodSelected { method: "agem".into() }], None, None), None);
        assert_eq!((bytes(999), bytes(4100)), ("999 B".into(), "4.1 kB".into()));
    }
}
