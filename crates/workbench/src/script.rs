//! Running a script headless (`lpt run`, tests): [`Script::parse`] checks every line before
//! anything runs, [`Script::run`] executes the commands in order on a [`Workbench`] and stops
//! at the first failure. Every failure names the script and the line: `SCRIPT:LINE:COLUMN:`
//! for a line that does not parse, `SCRIPT:LINE: WORD: message` for a command that was refused
//! or failed (see [`Command::error_message`]).
//!
//! # Interrupts
//!
//! [`Script::run`] takes an optional interrupt flag (raised by a Ctrl-C handler, say). Work is
//! advanced in slices of [`SLICE`] budget units and the flag is read between them: once it is
//! raised, the running work is stopped as by `stop` (a collection after the run being
//! committed, learning after the task being learned and its evaluation, an episode or an
//! evaluation at once; the `stopped ...` event says where), no later command runs, and the
//! run ends with [`ScriptFailure::Interrupted`]. A flag raised between two commands stops the
//! script before the next one.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use super::command::{Command, ScriptError, parse_script};
use super::{Event, Workbench};
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};

/// Budget units of one slice of [`Script::run`]: how often an interrupt is looked at (4096
/// training minibatches or control steps: well under a second of work).
pub const SLICE: usize = 1 << 12;

/// A parsed script: its name (for messages) and its commands with their line numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    pub name: String,
    pub commands: Vec<(usize, Command)>,
}

/// Why a script stopped before its end. `Display` gives the whole message, script name first.
#[derive(Debug, Clone, PartialEq)]
pub enum ScriptFailure {
    /// A line does not parse (nothing ran).
    Parse { name: String, error: ScriptError },
    /// A command was refused or its work failed; the message names the command.
    Command { name: String, line: usize, message: String },
    /// The interrupt flag was raised while (or before) the command of `line` ran.
    Interrupted { name: String, line: usize, message: String },
    /// The events could not be written out.
    Output(String),
}

impl fmt::Display for ScriptFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScriptFailure::Parse { name, error } => write!(f, "{name}:{error}"),
            ScriptFailure::Command { name, line, message } => write!(f, "{name}:{line}: {message}"),
            ScriptFailure::Interrupted { name, line, message } => {
                write!(f, "{name}:{line}: interrupted: {message}")
            }
            ScriptFailure::Output(e) => write!(f, "cannot write the events: {e}"),
        }
    }
}

impl std::error::Error for ScriptFailure {}

impl Script {
    /// Parse a script; a line that does not parse is refused with its place.
    pub fn parse(name: &str, text: &str) -> Result<Script, ScriptFailure> {
        match parse_script(text) {
            Ok(commands) => Ok(Script { name: name.to_string(), commands }),
            Err(error) => Err(ScriptFailure::Parse { name: name.to_string(), error }),
        }
    }

    /// Execute the commands in order until the first failure. `on_events` gets the events as
    /// they come: after each slice of work and after each command (also one that failed or was
    /// interrupted). Results are those of [`Workbench::execute`] for each command (slicing
    /// does not change them).
    pub fn run(
        &self,
        wb: &mut Workbench,
        interrupt: Option<&AtomicBool>,
        mut on_events: impl FnMut(&[Event]) -> Result<(), String>,
    ) -> Result<(), ScriptFailure> {
        let raised = || interrupt.is_some_and(|f| f.load(Ordering::SeqCst));
        let mut printed = wb.events().len();
        let mut flush = |wb: &Workbench| {
            let new = wb.events().get(printed..).unwrap_or_default();
            printed = wb.events().len();
            on_events(new).map_err(Outcome::Output)
        };
        for (line, cmd) in &self.commands {
            let line = *line;
            let outcome = if raised() {
                Err(Outcome::Interrupted(format!("before `{cmd}` (it did not run)")))
            } else {
                execute(wb, cmd, &raised, &mut flush)
            };
            // The events of the command's end (a failure, `stopped ...`) go out first.
            let flushed = flush(wb);
            if let Err(o) = outcome.and(flushed) {
                return Err(o.into_failure(&self.name, line));
            }
        }
        Ok(())
    }
}

/// How a command ended when not done.
#[derive(Debug)]
enum Outcome {
    Failed(String),
    Interrupted(String),
    Output(String),
}

impl Outcome {
    fn into_failure(self, name: &str, line: usize) -> ScriptFailure {
        let name = name.to_string();
        match self {
            Outcome::Failed(message) => ScriptFailure::Command { name, line, message },
            Outcome::Interrupted(message) => ScriptFailure::Interrupted { name, line, message },
            Outcome::Output(e) => ScriptFailure::Output(e),
        }
    }
}

/// `wb.execute(cmd)` in slices, handing the events out after each, stopping the work when
/// `raised()` turns true.
fn execute(
    wb: &mut Workbench,
    cmd: &Command,
    raised: &dyn Fn() -> bool,
    flush: &mut dyn FnMut(&Workbench) -> Result<(), Outcome>,
) -> Result<(), Outcome> {
    let failed = |e: super::WorkbenchError| Outcome::Failed(cmd.error_message(&e));
    let result = wb.apply(cmd.clone());
    flush(wb)?;
    result.map_err(failed)?;
    let mut stopped = None;
    while !wb.advance(SLICE) {
        flush(wb)?;
        if stopped.is_none() && raised() {
            stopped = Some(wb.events().len());
            wb.apply(Command::Stop).map_err(failed)?;
        }
    }
    wb.run_until_idle().map_err(failed)?;
    let Some(from) = stopped else { return Ok(()) };
    let what = wb.events().iter().skip(from).find_map(|e| match e {
        Event::Stopped { what } => Some(format!("`{cmd}` stopped after {}", what_done(what))),
        _ => None,
    });
    Err(Outcome::Interrupted(what.unwrap_or_else(|| format!("`{cmd}` finished first"))))
}

/// `collect after 2 runs` -> `2 runs`; other texts as they are.
fn what_done(what: &str) -> &str {
    what.split_once(" after ").map_or(what, |(_, rest)| rest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_scenario::Scenario;

    fn quick() -> Workbench {
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.set_parallel_collect(false);
        wb
    }

    fn run(
        text: &str,
        interrupt: Option<&AtomicBool>,
    ) -> (Workbench, Vec<String>, Result<(), ScriptFailure>) {
        let mut wb = quick();
        let mut lines = Vec::new();
        let script = Script::parse("t.lpt", text).unwrap();
        let r = script.run(&mut wb, interrupt, |evs| {
            lines.extend(evs.iter().map(|e| e.to_string()));
            Ok(())
        });
        (wb, lines, r)
    }

    #[test]
    fn failures_name_the_script_line_and_command() {
        let e = Script::parse("t.lpt", "collect 1\n  tick 0\n").unwrap_err();
        assert_eq!(e.to_string(), "t.lpt:2:8: tick: N must be >= 1");
        let (_, lines, r) = run("collect 1\nepisode S9 10\n", None);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert_eq!(r.unwrap_err().to_string(), "t.lpt:2: episode: unknown section `S9` (known: S1, S2, S3)");
        let (_, _, r) = run("tick 3\n", None);
        assert!(r.unwrap_err().to_string().starts_with("t.lpt:1: tick: no episode"));
        let (_, _, r) = run("assert tasks > 0\n", None);
        assert_eq!(r.unwrap_err().to_string(), "t.lpt:1: assertion failed: tasks > 0: tasks = 0.0");
    }

    /// A raised flag stops learning after the task being learned and a collection after the
    /// run being driven; nothing after it runs.
    #[test]
    fn an_interrupt_stops_like_stop_and_ends_the_script() {
        let flag = AtomicBool::new(true);
        let (wb, lines, r) = run("# x\ncollect all\nsave never", Some(&flag));
        assert_eq!(r.unwrap_err().to_string(), "t.lpt:2: interrupted: before `collect all` (it did not run)");
        assert!(lines.is_empty() && wb.runs().is_empty());
        // Raised during the work (seen after the first slice).
        let mut wb = quick();
        let message = |r: Result<(), Outcome>| match r {
            Err(Outcome::Interrupted(m)) => m,
            Err(Outcome::Failed(m) | Outcome::Output(m)) => panic!("failed: {m}"),
            Ok(()) => panic!("not interrupted"),
        };
        let mut flush = |_: &Workbench| Ok(());
        let m = message(execute(&mut wb, &Command::Collect(super::super::Count::All), &|| true, &mut flush));
        let runs = wb.runs().len();
        assert!(runs < wb.plan().len(), "{m}");
        assert_eq!(m, format!("`collect all` stopped after {runs} runs"));
        wb.execute(Command::Collect(super::super::Count::All)).unwrap();
        let m = message(execute(&mut wb, &Command::Learn(super::super::Count::All), &|| true, &mut flush));
        let learned = wb.learned();
        assert!(learned >= 1 && learned < wb.tasks().len(), "{m}");
        assert_eq!(m, format!("`learn all` stopped after {learned} tasks"));
        assert!(!wb.busy());
        assert!(matches!(wb.events().last(), Some(Event::Stopped { .. })));
    }
}
