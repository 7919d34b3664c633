//! Range checks of settings, shared by every subsystem's settings type.
//!
//! Each settings type checks itself (`fn check(&self, c: &mut Checker, path: &str)`), naming a
//! bad value by its dotted field path (`vehicle.tyre_front.mu`); the scenario that assembles
//! them turns the first failure into a located error (file, line, column, field).

/// A failed check: the dotted field path and a message.
pub type Failure = (String, String);

/// Collects the first failed check.
#[derive(Debug, Default)]
pub struct Checker {
    first: Option<Failure>,
}

impl Checker {
    /// Record a failure of `field` (only the first one is kept).
    pub fn fail(&mut self, field: &str, message: &str) {
        if self.first.is_none() {
            self.first = Some((field.to_string(), message.to_string()));
        }
    }

    /// Fail `field` with `message` unless `ok`.
    pub fn check(&mut self, ok: bool, field: &str, message: &str) {
        if !ok {
            self.fail(field, message);
        }
    }

    /// Fail `field` unless `v` is finite and in `[lo, hi]`.
    pub fn range(&mut self, v: f64, lo: f64, hi: f64, field: &str) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.fail(field, &format!("{v} is out of range [{lo}, {hi}]"));
        }
    }

    /// Fail `field` with the error of `result`, if any.
    pub fn result(&mut self, result: Result<(), String>, field: &str) {
        if let Err(m) = result {
            self.fail(field, &m);
        }
    }

    /// Has a check failed yet? (Checks that build costly things run only while none has.)
    pub fn failed(&self) -> bool {
        self.first.is_some()
    }

    /// The first failure, if any.
    pub fn done(self) -> Result<(), Failure> {
        match self.first {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_failure_is_kept() {
        let mut c = Checker::default();
        c.range(1.0, 0.0, 2.0, "a");
        c.check(true, "b", "fine");
        assert!(!c.failed());
        c.range(f64::NAN, 0.0, 2.0, "c");
        c.fail("d", "later");
        assert!(c.failed());
        assert_eq!(c.done(), Err(("c".to_string(), "NaN is out of range [0, 2]".to_string())));
    }
}
