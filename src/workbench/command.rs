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
//!             | 'save' PATH | 'load' PATH      -- snapshot (a name without '/' -> saves/NAME.json)
//!             | 'assert' EXPR                  -- see [`super::assert`]
//! count      := N (an integer >= 1) | 'all'
//! ```
//!
//! Words are separated by blanks; keywords are lower case. Numbers are Rust `f64` / `usize`
//! literals.

use super::assert::Assertion;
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
    /// Write a snapshot.
    Save(String),
    /// Replace the workbench by a snapshot.
    Load(String),
    /// Check a condition; fails the script when false.
    Assert(Assertion),
}

impl Command {
    /// `Learn(All)`.
    pub const LEARN_ALL: Command = Command::Learn(Count::All);

    /// The vocabulary words, in the order of the grammar.
    pub const WORDS: [&'static str; 13] = [
        "collect",
        "learn",
        "evaluate",
        "method",
        "controller",
        "episode",
        "tick",
        "run",
        "stop",
        "save",
        "load",
        "assert",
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
            Command::Save(_) => "save",
            Command::Load(_) => "load",
            Command::Assert(_) => "assert",
        }
    }

    /// Parse one script line. `Ok(None)` for a blank line or a comment.
    pub fn parse(line: &str) -> Result<Option<Command>, String> {
        let code = match line.find('#') {
            Some(i) => &line[..i],
            None => line,
        };
        let words: Vec<&str> = code.split_whitespace().collect();
        let Some((&word, args)) = words.split_first() else { return Ok(None) };
        let arity = |min: usize, max: usize, usage: &str| -> Result<(), String> {
            if args.len() < min || args.len() > max { Err(format!("usage: {usage}")) } else { Ok(()) }
        };
        let cmd = match word {
            "collect" | "learn" => {
                arity(0, 1, &format!("{word} [N|all]"))?;
                let count = match args.first() {
                    None => Count::All,
                    Some(a) => parse_count(a).map_err(|e| format!("{word}: {e}"))?,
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
            "stop" => {
                arity(0, 0, "stop")?;
                Command::Stop
            }
            "method" => {
                arity(1, 1, "method NAME")?;
                Command::Method(args[0].to_string())
            }
            "controller" => {
                arity(1, 1, "controller NAME (pp, mpc or a method)")?;
                Command::Controller(args[0].to_string())
            }
            "episode" => {
                arity(2, 3, "episode SECTION SPEED [CONTROLLER]")?;
                let speed: f64 =
                    args[1].parse().map_err(|_| format!("episode: speed `{}` is not a number", args[1]))?;
                if !(speed.is_finite() && speed > 0.0) {
                    return Err(format!("episode: speed must be > 0 m/s, got {}", args[1]));
                }
                Command::Episode {
                    section: args[0].to_string(),
                    speed,
                    controller: args.get(2).map(|s| s.to_string()),
                }
            }
            "tick" => {
                arity(1, 1, "tick N")?;
                let n: usize = args[0]
                    .parse()
                    .map_err(|_| format!("tick: `{}` is not a whole number of steps", args[0]))?;
                if n == 0 {
                    return Err("tick: N must be >= 1".into());
                }
                Command::Tick(n)
            }
            "save" | "load" => {
                arity(1, 1, &format!("{word} PATH"))?;
                if word == "save" {
                    Command::Save(args[0].to_string())
                } else {
                    Command::Load(args[0].to_string())
                }
            }
            "assert" => {
                let expr = code.trim_start()["assert".len()..].trim();
                Command::Assert(Assertion::parse(expr)?)
            }
            other => {
                let words: Vec<&str> = Self::WORDS[..Self::WORDS.len() - 1].to_vec();
                return Err(format!("unknown command `{other}` (expected one of {})", words.join(", ")));
            }
        };
        Ok(Some(cmd))
    }
}

fn parse_count(a: &str) -> Result<Count, String> {
    if a == "all" {
        return Ok(Count::All);
    }
    match a.parse::<usize>() {
        Ok(0) => Err("N must be >= 1 (or `all`)".into()),
        Ok(n) => Ok(Count::N(n)),
        Err(_) => Err(format!("`{a}` is not a count (a whole number >= 1, or `all`)")),
    }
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
            Command::Save(p) => write!(f, "save {p}"),
            Command::Load(p) => write!(f, "load {p}"),
            Command::Assert(a) => write!(f, "assert {a}"),
        }
    }
}

/// A script line that failed to parse.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptError {
    /// 1-based line number.
    pub line: usize,
    pub message: String,
}

/// Parse a whole script: `(line number, command)` for every command line.
pub fn parse_script(text: &str) -> Result<Vec<(usize, Command)>, ScriptError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        match Command::parse(line) {
            Ok(Some(c)) => out.push((i + 1, c)),
            Ok(None) => {}
            Err(message) => return Err(ScriptError { line: i + 1, message }),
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
            "save quick",
            "load saves/quick.json",
            "assert completed",
            "assert not completed",
            "assert B < 0.01",
            "assert agem-me.max_abs_ey <= 0.5",
            "assert agem.B < naive.B",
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
            ("episode S1 -3", "speed must be > 0"),
            ("tick", "usage: tick N"),
            ("tick 1.5", "not a whole number"),
            ("tick 0", "N must be >= 1"),
            ("save", "usage: save PATH"),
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
    fn scripts_report_the_line_number() {
        let s = "# header\ncollect\n\nlearn 2\nbogus\n";
        let e = parse_script(s).unwrap_err();
        assert_eq!(e.line, 5);
        let ok = parse_script("collect\n# x\nlearn\n").unwrap();
        assert_eq!(ok.iter().map(|(l, _)| *l).collect::<Vec<_>>(), vec![1, 3]);
    }
}
