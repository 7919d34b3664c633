//! The command vocabulary: the only way to change a [`super::Workbench`], shared by the TUI
//! (through its keymap) and by headless scripts (one command per line).
//!
//! # Script grammar
//!
//! ```text
//! script     := line*
//! line       := blank | '#' comment | command [ '#' comment ]
//! command    := 'collect' [count]              -- drive the next N planned runs (default all)
//!             | 'learn' [count]                -- learn the next N tasks, every method (default all)
//!             | 'evaluate'                     -- b row, B, BWT, F and the closed-loop test, now
//!             | 'method' NAME                  -- select a method (one of learner.methods)
//!             | 'controller' NAME              -- select the controller: pp, mpc or a method
//!             | 'episode' SECTION SPEED [NAME] -- start an episode (default: selected controller)
//!             | 'tick' N                       -- advance the episode N control steps
//!             | 'run'                          -- run the episode to its end
//!             | 'stop'                         -- stop the running work at the next safe point
//!             | 'car' NAME [FRICTION]          -- the runs not collected yet drive this car (a
//!                                                 preset, or `scenario`: [vehicle]) and road
//!                                                 friction (default: the road's own)
//!             | 'save' PATH | 'load' PATH      -- snapshot (a name without '/' -> saves/NAME.lptsave)
//!             | 'export' METHOD PATH           -- the method's policy as .onnx or .safetensors
//!             | 'assert' EXPR                  -- see [`super::assert`]
//! count      := N (an integer >= 1) | 'all'
//! ```
//!
//! Words are separated by blanks; keywords are lower case. Numbers are Rust `f64` / `usize`
//! literals.
//!
//! # Checked where the script enters
//!
//! [`parse_script`] refuses a script before anything runs when a line has an unknown command,
//! the wrong number of words, a count or a step number that is not a whole number >= 1, a
//! speed outside the scenario range [`SPEED_RANGE`] (0.5 to 60 m/s; not a number, NaN and
//! infinities are refused), a method or controller name outside the vocabulary (`pp`, `mpc`,
//! [`Method::all`]), a save path naming a folder or holding a control character, or an
//! `assert` that does not parse (see [`super::assert`]). The error is
//! [`ScriptError`] (`LINE:COLUMN: message`). What depends on the scenario and the state (a
//! section name, a method missing from `learner.methods`, more runs than are left, a missing
//! save file) is refused when the command runs, by a [`super::WorkbenchError`] that
//! [`Command::error_message`] prefixes with the command's word.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use super::assert::Assertion;
use lpt_learn::strategy::Method;
use lpt_scenario::world::BASELINES;
use lpt_sim::episode::SPEED_RANGE;
use std::fmt;

/// How many items a `collect` or `learn` covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Count {
    /// Exactly this many (an error when fewer are left).
    N(usize),
    /// Everything left (nothing left is not an error).
    All,
}

impl fmt::Display for Count {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Count::N(n) => write!(f, "{n}"),
            Count::All => write!(f, "all"),
        }
    }
}

/// One workbench command.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Drive the next planned runs with MPC, keeping completed ones as tasks.
    Collect(Count),
    /// Learn the next tasks with every method, evaluating after each task.
    Learn(Count),
    /// Re-evaluate every method at the current point (b row, B, BWT, F, closed-loop test).
    Evaluate,
    /// Select the method whose metrics, memory and policy are shown.
    Method(String),
    /// Select the controller of the next episode: `pp`, `mpc` or a method name.
    Controller(String),
    /// Start an episode (constant speed, from the road centre).
    Episode { section: String, speed: f64, controller: Option<String> },
    /// Advance the current episode by N control steps (stops at its end).
    Tick(usize),
    /// Run the current episode to its end.
    Run,
    /// Stop the running work at the next consistent point: an episode at once, a collection
    /// after the run being driven, learning after the task being learned (and its evaluation).
    Stop,
    /// Drive the runs not collected yet on another car (a preset, or `scenario` for the
    /// scenario's `[vehicle]`) and road friction: a phase that takes over from the next run.
    Car { car: String, friction: Option<f64> },
    /// Write a snapshot.
    Save(String),
    /// Replace the workbench by a snapshot.
    Load(String),
    /// Check a condition; fails the script when false.
    Assert(Assertion),
    /// Write a method's current policy as ONNX or safetensors (by the file's extension).
    Export { method: String, path: String },
    /// Examine the ended episode a method's policy drove: why it failed or where it peaked
    /// ([`lpt_study::autopsy`]).
    Autopsy,
}

impl Command {
    /// `Learn(All)`.
    pub const LEARN_ALL: Command = Command::Learn(Count::All);

    /// The vocabulary words, in the order of the grammar.
    pub const WORDS: [&'static str; 16] = [
        "collect",
        "learn",
        "evaluate",
        "method",
        "controller",
        "episode",
        "tick",
        "run",
        "stop",
        "car",
        "save",
        "load",
        "assert",
        "export",
        "autopsy",
        "#",
    ];

    /// The first word of the command as typed.
    pub fn word(&self) -> &'static str {
        match self {
            Command::Collect(_) => "collect",
            Command::Learn(_) => "learn",
            Command::Evaluate => "evaluate",
            Command::Method(_) => "method",
            Command::Controller(_) => "controller",
            Command::Episode { .. } => "episode",
            Command::Tick(_) => "tick",
            Command::Run => "run",
            Command::Stop => "stop",
            Command::Car { .. } => "car",
            Command::Save(_) => "save",
            Command::Load(_) => "load",
            Command::Assert(_) => "assert",
            Command::Export { .. } => "export",
            Command::Autopsy => "autopsy",
        }
    }

    /// Parse one script line. `Ok(None)` for a blank line or a comment. Every argument is
    /// checked here (see the module docs); what depends on the scenario (a section, whether a
    /// method is among `learner.methods`) is checked when the command runs.
    pub fn parse(line: &str) -> Result<Option<Command>, String> {
        Self::parse_located(line).map_err(|(_, message)| message)
    }

    /// [`parse`](Self::parse), with the 1-based column (in characters) of the word at fault.
    pub fn parse_located(line: &str) -> Result<Option<Command>, (usize, String)> {
        let code = match line.find('#') {
            Some(i) => &line[..i],
            None => line,
        };
        let words = words_at(code);
        let Some(&(_, word)) = words.first() else { return Ok(None) };
        let args: Vec<&str> = words.iter().skip(1).map(|&(_, w)| w).collect();
        // Argument `i` (checked present by `arity` before it is read).
        let arg = |i: usize| args.get(i).copied().unwrap_or_default();
        let column = |byte: usize| code[..byte].chars().count() + 1;
        // The column of argument `i` (0-based), or just after the line for a missing one.
        let arg_column = |i: usize| match words.get(i + 1) {
            Some(&(at, _)) => column(at),
            None => column(code.trim_end().len()),
        };
        let arity = |min: usize, max: usize, usage: &str| -> Result<(), (usize, String)> {
            let at = arg_column(args.len().min(max));
            if args.len() < min || args.len() > max { Err((at, format!("usage: {usage}"))) } else { Ok(()) }
        };
        // An argument check: the error, prefixed by the command word, at argument `i`.
        let at_arg = |i: usize| move |e: String| (arg_column(i), format!("{word}: {e}"));
        let cmd = match word {
            "collect" | "learn" => {
                arity(0, 1, &format!("{word} [N|all]"))?;
                let count = match args.first() {
                    None => Count::All,
                    Some(a) => parse_count(a).map_err(at_arg(0))?,
                };
                if word == "collect" { Command::Collect(count) } else { Command::Learn(count) }
            }
            "evaluate" => {
                arity(0, 0, "evaluate")?;
                Command::Evaluate
            }
            "run" => {
                arity(0, 0, "run")?;
                Command::Run
            }
            "autopsy" => {
                arity(0, 0, "autopsy")?;
                Command::Autopsy
            }
            "stop" => {
                arity(0, 0, "stop")?;
                Command::Stop
            }
            "method" => {
                arity(1, 1, "method NAME")?;
                Method::parse(arg(0)).map_err(at_arg(0))?;
                Command::Method(arg(0).to_string())
            }
            "controller" => {
                arity(1, 1, "controller NAME (pp, mpc or a method)")?;
                check_controller_name(arg(0)).map_err(at_arg(0))?;
                Command::Controller(arg(0).to_string())
            }
            "episode" => {
                arity(2, 3, "episode SECTION SPEED [CONTROLLER]")?;
                let speed = parse_speed(arg(1)).map_err(at_arg(1))?;
                if let Some(c) = args.get(2) {
                    check_controller_name(c).map_err(at_arg(2))?;
                }
                Command::Episode {
                    section: arg(0).to_string(),
                    speed,
                    controller: args.get(2).map(|s| s.to_string()),
                }
            }
            "car" => {
                arity(1, 2, "car NAME [FRICTION] (NAME: a vehicle preset or `scenario`)")?;
                check_car(arg(0)).map_err(at_arg(0))?;
                let friction = match args.get(1) {
                    None => None,
                    Some(f) => Some(parse_friction(f).map_err(at_arg(1))?),
                };
                Command::Car { car: arg(0).to_string(), friction }
            }
            "tick" => {
                arity(1, 1, "tick N")?;
                Command::Tick(parse_steps(arg(0)).map_err(at_arg(0))?)
            }
            "save" | "load" => {
                arity(1, 1, &format!("{word} PATH"))?;
                check_path(arg(0)).map_err(at_arg(0))?;
                if word == "save" {
                    Command::Save(arg(0).to_string())
                } else {
                    Command::Load(arg(0).to_string())
                }
            }
            "export" => {
                arity(2, 2, "export METHOD PATH")?;
                Method::parse(arg(0)).map_err(at_arg(0))?;
                check_path(arg(1)).map_err(at_arg(1))?;
                if lpt_interchange::Format::of_path(std::path::Path::new(arg(1))).is_none() {
                    return Err(at_arg(1)(format!("`{}` must end in .onnx or .safetensors", arg(1))));
                }
                Command::Export { method: arg(0).to_string(), path: arg(1).to_string() }
            }
            "assert" => {
                let expr = code.trim_start()["assert".len()..].trim();
                let at = words.get(1).map_or(1, |&(at, _)| column(at));
                Command::Assert(Assertion::parse(expr).map_err(|e| (at, e))?)
            }
            other => {
                let words: Vec<&str> = Self::WORDS.iter().take(Self::WORDS.len() - 1).copied().collect();
                return Err((1, format!("unknown command `{other}` (expected one of {})", words.join(", "))));
            }
        };
        Ok(Some(cmd))
    }

    /// A message about this command failing with `e`: prefixed by the command word unless the
    /// message starts with it already (the workbench's often do: `learn 5: only ...`).
    pub fn error_message(&self, e: &dyn fmt::Display) -> String {
        let e = e.to_string();
        if e.starts_with(self.word()) { e } else { format!("{}: {e}", self.word()) }
    }
}

/// The blank-separated words of `code` with their byte offsets.
fn words_at(code: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in code.char_indices() {
        match (c.is_whitespace(), start) {
            (true, Some(s)) => {
                out.push((s, &code[s..i]));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, &code[s..]));
    }
    out
}

fn parse_count(a: &str) -> Result<Count, String> {
    if a == "all" {
        return Ok(Count::All);
    }
    match parse_whole(a) {
        Ok(0) => Err("N must be >= 1 (or `all`)".into()),
        Ok(n) => Ok(Count::N(n)),
        Err(e) => Err(format!("`{a}` is not a count (a whole number >= 1, or `all`){e}")),
    }
}

fn parse_steps(a: &str) -> Result<usize, String> {
    match parse_whole(a) {
        Ok(0) => Err("N must be >= 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("`{a}` is not a whole number of steps{e}")),
    }
}

/// A whole number; the error is empty, or says the number is too large.
fn parse_whole(a: &str) -> Result<usize, String> {
    a.parse::<usize>().map_err(|e| match e.kind() {
        std::num::IntErrorKind::PosOverflow => format!(": too large (at most {})", usize::MAX),
        _ => String::new(),
    })
}

/// A reference speed within [`SPEED_RANGE`], as a scenario's.
fn parse_speed(a: &str) -> Result<f64, String> {
    let speed: f64 = a.parse().map_err(|_| format!("speed `{a}` is not a number"))?;
    let [lo, hi] = SPEED_RANGE;
    if !(speed.is_finite() && (lo..=hi).contains(&speed)) {
        return Err(format!("speed must be within [{lo}, {hi}] m/s, got {a}"));
    }
    Ok(speed)
}

/// `scenario` or a vehicle preset's name.
fn check_car(name: &str) -> Result<(), String> {
    if name == "scenario" || lpt_sim::vehicle::presets::preset(name).is_some() {
        return Ok(());
    }
    Err(format!(
        "unknown car `{name}` (expected `scenario` or a preset: {})",
        lpt_sim::vehicle::presets::names()
    ))
}

/// A road's relative friction within the scenario range.
fn parse_friction(a: &str) -> Result<f64, String> {
    let f: f64 = a.parse().map_err(|_| format!("friction `{a}` is not a number"))?;
    let (lo, hi) = lpt_sim::road::FRICTION_RANGE;
    if !(f.is_finite() && (lo..=hi).contains(&f)) {
        return Err(format!("friction must be within [{lo}, {hi}], got {a}"));
    }
    Ok(f)
}

/// `pp`, `mpc` or a method name (whether the scenario has the method is known when it runs).
fn check_controller_name(name: &str) -> Result<(), String> {
    if BASELINES.contains(&name)
        || Method::parse(name).is_ok()
        || lpt_scenario::world::is_file_controller(name)
    {
        return Ok(());
    }
    let names: Vec<&str> = BASELINES.iter().copied().chain(Method::all().iter().map(|m| m.name())).collect();
    Err(format!("unknown controller `{name}` (expected one of {})", names.join(", ")))
}

/// A save's name or path: a file (not a folder), printable.
fn check_path(p: &str) -> Result<(), String> {
    if p.chars().any(char::is_control) {
        return Err(format!("{p:?} contains a control character"));
    }
    let last = p.rsplit(['/', std::path::MAIN_SEPARATOR]).next().unwrap_or(p);
    if last.is_empty() || last == "." || last == ".." {
        return Err(format!("`{p}` names a folder, not a file"));
    }
    Ok(())
}

impl fmt::Display for Command {
    /// The script form; `Command::parse(&c.to_string())` gives `c` back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Command::Collect(c) => write!(f, "collect {c}"),
            Command::Learn(c) => write!(f, "learn {c}"),
            Command::Evaluate => write!(f, "evaluate"),
            Command::Method(m) => write!(f, "method {m}"),
            Command::Controller(c) => write!(f, "controller {c}"),
            Command::Episode { section, speed, controller } => {
                write!(f, "episode {section} {speed}")?;
                if let Some(c) = controller {
                    write!(f, " {c}")?;
                }
                Ok(())
            }
            Command::Tick(n) => write!(f, "tick {n}"),
            Command::Run => write!(f, "run"),
            Command::Stop => write!(f, "stop"),
            Command::Car { car, friction } => {
                write!(f, "car {car}")?;
                if let Some(mu) = friction {
                    write!(f, " {mu}")?;
                }
                Ok(())
            }
            Command::Save(p) => write!(f, "save {p}"),
            Command::Load(p) => write!(f, "load {p}"),
            Command::Assert(a) => write!(f, "assert {a}"),
            Command::Export { method, path } => write!(f, "export {method} {path}"),
            Command::Autopsy => write!(f, "autopsy"),
        }
    }
}

/// A script line that failed to parse: `LINE:COLUMN: message` (both 1-based; the column, in
/// characters, is that of the word at fault).
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptError {
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.line, self.column, self.message)
    }
}

impl std::error::Error for ScriptError {}

/// Parse a whole script: `(line number, command)` for every command line, or the first line
/// that does not parse. A byte-order mark at the start is ignored.
pub fn parse_script(text: &str) -> Result<Vec<(usize, Command)>, ScriptError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        match Command::parse_located(line) {
            Ok(Some(c)) => out.push((i + 1, c)),
            Ok(None) => {}
            Err((column, message)) => return Err(ScriptError { line: i + 1, column, message }),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_word_parses_and_round_trips() {
        let lines = [
            "collect",
            "collect 3",
            "collect all",
            "learn",
            "learn 2",
            "learn all",
            "evaluate",
            "method agem-me",
            "controller mpc",
            "episode S1 10",
            "episode S1 7.5 agem",
            "tick 50",
            "run",
            "stop",
            "car scenario",
            "car commonroad-bmw-320i 0.75",
            "save quick",
            "load saves/quick.json",
            "assert completed",
            "assert not completed",
            "assert B < 0.01",
            "assert agem-me.max_abs_ey <= 0.5",
            "assert agem.B < naive.B",
            "export agem policy.onnx",
            "export agem-me out/p.safetensors",
            "episode S1 10 onnx:models/p.onnx",
            "controller safetensors:p.safetensors",
        ];
        for l in lines {
            let c = Command::parse(l).unwrap().unwrap_or_else(|| panic!("{l}"));
            let again = Command::parse(&c.to_string()).unwrap().unwrap();
            assert_eq!(c, again, "{l}");
            assert!(Command::WORDS.contains(&c.word()));
        }
        assert_eq!(Command::parse("collect").unwrap(), Some(Command::Collect(Count::All)));
        assert_eq!(Command::parse("  learn 2  # two tasks").unwrap(), Some(Command::Learn(Count::N(2))));
        assert_eq!(Command::parse("   # comment").unwrap(), None);
        assert_eq!(Command::parse("").unwrap(), None);
    }

    #[test]
    fn bad_arguments_say_what_is_expected() {
        for (line, want) in [
            ("fly 3", "unknown command `fly`"),
            ("collect 0", "N must be >= 1"),
            ("collect some", "`some` is not a count"),
            ("learn 1 2", "usage: learn [N|all]"),
            ("evaluate now", "usage: evaluate"),
            ("method", "usage: method NAME"),
            ("episode S1", "usage: episode SECTION SPEED"),
            ("episode S1 fast", "speed `fast` is not a number"),
            ("episode S1 -3", "speed must be within [0.5, 60] m/s, got -3"),
            ("episode S1 nan", "speed must be within"),
            ("episode S1 inf", "speed must be within"),
            ("episode S1 0.1", "speed must be within"),
            ("episode S1 61", "speed must be within"),
            ("episode S1 10 lqr", "episode: unknown controller `lqr` (expected one of pp, mpc, naive"),
            ("method sgd", "method: unknown method `sgd`"),
            ("controller lqr", "controller: unknown controller `lqr`"),
            ("tick 18446744073709551616", "too large"),
            ("collect 18446744073709551616", "too large"),
            ("learn -1", "`-1` is not a count"),
            ("save saves/", "names a folder"),
            ("load ..", "names a folder"),
            ("save a\u{7}b", "control character"),
            ("tick", "usage: tick N"),
            ("tick 1.5", "not a whole number"),
            ("tick 0", "N must be >= 1"),
            ("save", "usage: save PATH"),
            ("car", "usage: car NAME [FRICTION]"),
            ("car truck", "car: unknown car `truck` (expected `scenario` or a preset"),
            ("car scenario wet", "friction `wet` is not a number"),
            ("car scenario 0", "friction must be within [0.05, 2]"),
            ("export agem", "usage: export METHOD PATH"),
            ("export agem p.bin", "export: `p.bin` must end in .onnx or .safetensors"),
            ("export sgd p.onnx", "export: unknown method `sgd`"),
            ("episode S1 10 onnx:", "unknown controller `onnx:`"),
            ("assert", "assert: expected"),
            ("assert B <", "assert"),
            ("assert speed > 3", "unknown metric `speed`"),
            ("assert B < naive.B extra", "not a number or a [METHOD.]METRIC"),
        ] {
            let err = Command::parse(line).unwrap_err();
            assert!(err.contains(want), "{line}: {err}");
        }
    }

    #[test]
    fn errors_point_at_the_word() {
        for (line, column) in [
            ("fly 3", 1),
            ("  learn 1 2", 11),
            ("episode S1", 11),
            ("episode S1 fast", 12),
            ("episode  S1 10 lqr", 16),
            ("tick x", 6),
            ("é tick", 1),
            ("method\tsgd", 8),
            ("évaluate", 1),
            ("assert  B <", 9),
        ] {
            let (at, message) = Command::parse_located(line).unwrap_err();
            assert_eq!(at, column, "{line}: {message}");
        }
    }

    #[test]
    fn scripts_report_the_line_number() {
        let s = "# header\ncollect\n\nlearn 2\nbogus\n";
        let e = parse_script(s).unwrap_err();
        assert_eq!((e.line, e.column), (5, 1));
        assert!(e.to_string().starts_with("5:1: unknown command `bogus`"), "{e}");
        assert_eq!(parse_script("\u{feff}collect 1\r\nlearn\r\n").unwrap().len(), 2);
        let ok = parse_script("collect\n# x\nlearn\n").unwrap();
        assert_eq!(ok.iter().map(|(l, _)| *l).collect::<Vec<_>>(), vec![1, 3]);
    }
}
