//! Structural checks of restored state (a loaded save): each type checks its own sizes,
//! indices and counters next to its definition and names what is wrong by the path of the
//! field in the saved document (`learners[1].adam.m`, `stream.tasks[0].index`, ...).
//!
//! Only structure is checked, never values: a diverged policy's NaN weights, NaN metrics or
//! an infinite sample are data and load as they were saved.

/// Why restored state was refused: the path of the field and what is wrong with it.
pub type Refusal = (String, String);

/// The result of a structural check.
pub type Checked = Result<(), Refusal>;

/// `Ok` when `ok`, else the refusal `what` builds (built only on failure, so a check in a
/// loop over many entries costs no formatting).
pub fn ensure(ok: bool, what: impl FnOnce() -> Refusal) -> Checked {
    if ok { Ok(()) } else { Err(what()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ensure_builds_the_refusal_only_on_failure() {
        assert_eq!(ensure(true, || unreachable!()), Ok(()));
        assert_eq!(
            ensure(false, || ("a.b".into(), "bad".into())),
            Err(("a.b".to_string(), "bad".to_string()))
        );
    }
}
