//! `assert EXPR`: conditions a script checks so CI can verify an experiment.
//!
//! # Grammar
//!
//! ```text
//! expr    := ['not'] [METHOD '.'] 'completed'
//!          | [METHOD '.'] METRIC OP NUMBER
//!          | [METHOD '.'] METRIC OP [METHOD '.'] METRIC
//! OP      := '<' | '<=' | '>' | '>=' | '=='          ('==' is exact: bit-for-bit equal values)
//! METRIC  := 'B'           average test MSE B_k after the last learned task (rad^2)
//!          | 'bwt'         backward transfer after the last learned task (needs 2+ tasks)
//!          | 'forgetting'  forgetting after the last learned task (needs 2+ tasks)
//!          | 'max_abs_ey' | 'mean_abs_ey' | 'rms_ey'   lateral error of a closed-loop run (m)
//!          | 'tasks'       tasks collected (kept runs)
//!          | 'runs'        runs collected (kept or dropped)
//!          | 'learned'     tasks learned
//!          | 'memory_size' entries in the method's episodic memory (0 without one)
//!          | 'steps'       control steps of the current episode
//!          | 'diverged'    tasks whose learning diverged for the method (0 unless a fault)
//! ```
//!
//! Without `METHOD.` the selected method is meant. `completed` and the lateral-error metrics
//! refer to the current episode when there is one and no method is named; otherwise to the
//! method's last closed-loop test (after `learn` or `evaluate`). Examples: `assert completed`,
//! `assert not completed`, `assert B < 0.01`, `assert agem-me.max_abs_ey < 0.5`,
//! `assert agem-me.forgetting < naive.forgetting` (two metrics: robust to retuning, where a
//! number would have to be updated), `assert naive.diverged == 0` (learning goes on past a
//! diverged task; a script that must not stops here). An undefined metric (B before any task is learned, bwt after one
//! task, a closed-loop metric before any test) fails the assertion with a message saying so.
//!
//! Checked when parsed: the operator, the metric names, `METHOD` among the method names
//! ([`Method::all`]) and `NUMBER` finite. Checked when run: whether the scenario has the method.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use lpt_learn::strategy::Method;
use std::fmt;

/// A comparison operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
}

impl Op {
    pub fn symbol(self) -> &'static str {
        match self {
            Op::Lt => "<",
            Op::Le => "<=",
            Op::Gt => ">",
            Op::Ge => ">=",
            Op::Eq => "==",
        }
    }

    pub fn holds(self, a: f64, b: f64) -> bool {
        match self {
            Op::Lt => a < b,
            Op::Le => a <= b,
            Op::Gt => a > b,
            Op::Ge => a >= b,
            Op::Eq => a == b,
        }
    }
}

/// A metric an assertion can read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    B,
    Bwt,
    Forgetting,
    MaxAbsEy,
    MeanAbsEy,
    RmsEy,
    Tasks,
    Runs,
    Learned,
    MemorySize,
    Steps,
    Diverged,
}

impl Metric {
    pub const ALL: [Metric; 12] = [
        Metric::B,
        Metric::Bwt,
        Metric::Forgetting,
        Metric::MaxAbsEy,
        Metric::MeanAbsEy,
        Metric::RmsEy,
        Metric::Tasks,
        Metric::Runs,
        Metric::Learned,
        Metric::MemorySize,
        Metric::Steps,
        Metric::Diverged,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Metric::B => "B",
            Metric::Bwt => "bwt",
            Metric::Forgetting => "forgetting",
            Metric::MaxAbsEy => "max_abs_ey",
            Metric::MeanAbsEy => "mean_abs_ey",
            Metric::RmsEy => "rms_ey",
            Metric::Tasks => "tasks",
            Metric::Runs => "runs",
            Metric::Learned => "learned",
            Metric::MemorySize => "memory_size",
            Metric::Steps => "steps",
            Metric::Diverged => "diverged",
        }
    }

    pub fn parse(text: &str) -> Result<Metric, String> {
        Metric::ALL.iter().copied().find(|m| m.name() == text).ok_or_else(|| {
            let names: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
            format!("assert: unknown metric `{text}` (expected one of {})", names.join(", "))
        })
    }

    /// Lateral-error metrics of a closed-loop run.
    pub fn is_tracking(self) -> bool {
        matches!(self, Metric::MaxAbsEy | Metric::MeanAbsEy | Metric::RmsEy)
    }
}

/// A parsed `assert` expression.
#[derive(Debug, Clone, PartialEq)]
pub enum Assertion {
    /// `[not] [METHOD.]completed`.
    Completed { negate: bool, method: Option<String> },
    /// `[METHOD.]METRIC OP NUMBER`.
    Compare { method: Option<String>, metric: Metric, op: Op, value: f64 },
    /// `[METHOD.]METRIC OP [METHOD.]METRIC`.
    Relate { method: Option<String>, metric: Metric, op: Op, other_method: Option<String>, other: Metric },
}

/// `METHOD.METRIC` or `METRIC`.
pub fn operand_name(method: Option<&str>, metric: Metric) -> String {
    match method {
        Some(m) => format!("{m}.{}", metric.name()),
        None => metric.name().to_string(),
    }
}

/// Split `METHOD.NAME` (a method name contains no dot); the method must be a method's name.
fn qualified(text: &str) -> Result<(Option<String>, &str), String> {
    match text.rsplit_once('.') {
        Some((m, rest)) => {
            Method::parse(m).map_err(|e| format!("assert: {e}"))?;
            Ok((Some(m.to_string()), rest))
        }
        None => Ok((None, text)),
    }
}

impl Assertion {
    /// Parse the text after `assert`. Method names must be methods' names (whether the
    /// scenario has the method is checked when the assertion runs) and numbers finite.
    pub fn parse(expr: &str) -> Result<Assertion, String> {
        let expr = expr.trim();
        if expr.is_empty() {
            return Err(
                "assert: expected an expression (`completed`, `not completed` or `METRIC OP NUMBER`)".into(),
            );
        }
        let Some(at) = expr.find(['<', '>', '=']) else {
            let (negate, rest) = match expr.split_once(char::is_whitespace) {
                Some(("not", r)) => (true, r.trim()),
                _ => (false, expr),
            };
            let cannot_read =
                || format!("assert: cannot read `{expr}` (expected `[not] completed` or `METRIC OP NUMBER`)");
            if rest.contains(char::is_whitespace) {
                return Err(cannot_read());
            }
            let (method, word) = qualified(rest)?;
            if word == "completed" {
                return Ok(Assertion::Completed { negate, method });
            }
            return Err(cannot_read());
        };
        let (lhs, rest) = expr.split_at(at);
        let (op, rhs) = if let Some(r) = rest.strip_prefix("<=") {
            (Op::Le, r)
        } else if let Some(r) = rest.strip_prefix(">=") {
            (Op::Ge, r)
        } else if let Some(r) = rest.strip_prefix("==") {
            (Op::Eq, r)
        } else if let Some(r) = rest.strip_prefix('<') {
            (Op::Lt, r)
        } else if let Some(r) = rest.strip_prefix('>') {
            (Op::Gt, r)
        } else {
            return Err(format!("assert: bad operator in `{expr}` (expected <, <=, >, >= or ==)"));
        };
        let lhs = lhs.trim();
        let rhs = rhs.trim();
        if lhs.is_empty() {
            return Err(format!("assert: missing metric before `{}`", op.symbol()));
        }
        let (method, name) = qualified(lhs)?;
        let metric = Metric::parse(name)?;
        if rhs.is_empty() {
            return Err(format!("assert: missing number after `{}`", op.symbol()));
        }
        if let Ok(value) = rhs.parse::<f64>() {
            if !value.is_finite() {
                return Err(format!("assert: `{rhs}` is not a finite number"));
            }
            return Ok(Assertion::Compare { method, metric, op, value });
        }
        let not_an_operand = || format!("assert: `{rhs}` is not a number or a [METHOD.]METRIC");
        if rhs.contains(char::is_whitespace) {
            return Err(not_an_operand());
        }
        let (other_method, other_name) = qualified(rhs)?;
        match Metric::parse(other_name) {
            Ok(other) => Ok(Assertion::Relate { method, metric, op, other_method, other }),
            _ => Err(not_an_operand()),
        }
    }
}

impl fmt::Display for Assertion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Assertion::Completed { negate, method } => {
                if *negate {
                    write!(f, "not ")?;
                }
                if let Some(m) = method {
                    write!(f, "{m}.")?;
                }
                write!(f, "completed")
            }
            Assertion::Compare { method, metric, op, value } => {
                write!(f, "{} {} {value}", operand_name(method.as_deref(), *metric), op.symbol())
            }
            Assertion::Relate { method, metric, op, other_method, other } => write!(
                f,
                "{} {} {}",
                operand_name(method.as_deref(), *metric),
                op.symbol(),
                operand_name(other_method.as_deref(), *other)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_forms() {
        assert_eq!(
            Assertion::parse("completed").unwrap(),
            Assertion::Completed { negate: false, method: None }
        );
        assert_eq!(
            Assertion::parse("not agem.completed").unwrap(),
            Assertion::Completed { negate: true, method: Some("agem".into()) }
        );
        assert_eq!(
            Assertion::parse("agem-me.B<1e-3").unwrap(),
            Assertion::Compare { method: Some("agem-me".into()), metric: Metric::B, op: Op::Lt, value: 1e-3 }
        );
        for (text, op) in [("<", Op::Lt), ("<=", Op::Le), (">", Op::Gt), (">=", Op::Ge), ("==", Op::Eq)] {
            let a = Assertion::parse(&format!("tasks {text} 4")).unwrap();
            assert_eq!(a, Assertion::Compare { method: None, metric: Metric::Tasks, op, value: 4.0 });
            assert_eq!(Assertion::parse(&a.to_string()).unwrap(), a);
        }
        let r = Assertion::parse("agem-me.forgetting<naive.forgetting").unwrap();
        assert_eq!(
            r,
            Assertion::Relate {
                method: Some("agem-me".into()),
                metric: Metric::Forgetting,
                op: Op::Lt,
                other_method: Some("naive".into()),
                other: Metric::Forgetting
            }
        );
        assert_eq!(r.to_string(), "agem-me.forgetting < naive.forgetting");
        assert_eq!(Assertion::parse(&r.to_string()).unwrap(), r);
        for m in Metric::ALL {
            assert_eq!(Metric::parse(m.name()).unwrap(), m);
        }
        assert_eq!(
            Assertion::parse("not\tcompleted").unwrap(),
            Assertion::Completed { negate: true, method: None }
        );
    }

    #[test]
    fn errors_are_clear() {
        for (text, want) in [
            ("", "expected an expression"),
            ("done", "cannot read `done`"),
            ("B = 3", "bad operator"),
            ("< 3", "missing metric"),
            ("B <", "missing number"),
            ("B < small", "`small` is not a number or a [METHOD.]METRIC"),
            ("B < agem.speed", "not a number or a [METHOD.]METRIC"),
            ("speed > 3", "unknown metric `speed`"),
            ("B < nan", "`nan` is not a finite number"),
            ("B > -inf", "not a finite number"),
            ("sgd.B < 1", "unknown method `sgd`"),
            ("B < sgd.B", "unknown method `sgd`"),
            ("not sgd.completed", "unknown method `sgd`"),
            (".completed", "unknown method ``"),
            ("not  completed now", "cannot read"),
        ] {
            let e = Assertion::parse(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
