//! Structural checks of restored state (a loaded save): each type checks its own sizes,
//! indices and counters next to its definition and names what is wrong by the path of the
//! field in the saved document (`learners[1].adam.m`, `stream.tasks[0].index`, ...).
//!
//! Structure, and the values' invariants that every run keeps: a policy's weights are finite
//! (the divergence guard never keeps others), Adam's moments are finite with `v >= 0` and its
//! powers are `beta^t`, samples are finite, a memory entry holds the sample it names,
//! counters equal what they count. Recorded outcomes are data and load as they were saved
//! (a NaN metric of a failed episode, a diverged step's NaN loss).

/// Why restored state was refused: the path of the field and what is wrong with it.
pub type Refusal = (String, String);

/// The result of a structural check.
pub type Checked = Result<(), Refusal>;

/// A restored random-number generator against the one its owner starts with: the same seed
/// and stream (both derived from the scenario's seed: a state with another seed is not one
/// this scenario's run reaches), its position anywhere within ChaCha's 2^68-word period.
pub fn check_rng(rng: &rand_chacha::ChaCha8Rng, fresh: &rand_chacha::ChaCha8Rng, path: &str) -> Checked {
    ensure(rng.get_seed() == fresh.get_seed() && rng.get_stream() == fresh.get_stream(), || {
        (path.to_string(), "seed or stream differs from the one the scenario's seed derives".into())
    })?;
    ensure(rng.get_word_pos() < 1 << 68, || {
        (path.to_string(), format!("word position {} beyond ChaCha's period", rng.get_word_pos()))
    })
}

/// `Ok` when `ok`, else the refusal `what` builds (built only on failure, so a check in a
/// loop over many entries costs no formatting).
pub fn ensure(ok: bool, what: impl FnOnce() -> Refusal) -> Checked {
    if ok { Ok(()) } else { Err(what()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_rng_is_its_seed_and_stream_at_any_position() {
        use rand::{Rng, SeedableRng};
        let fresh = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut used = fresh.clone();
        let _: u64 = used.next_u64();
        assert_eq!(check_rng(&used, &fresh, "r"), Ok(()));
        let other = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        assert_eq!(check_rng(&other, &fresh, "r").unwrap_err().0, "r");
        let mut streamed = fresh.clone();
        streamed.set_stream(3);
        assert!(check_rng(&streamed, &fresh, "r").is_err());
    }

    #[test]
    fn ensure_builds_the_refusal_only_on_failure() {
        assert_eq!(ensure(true, || unreachable!()), Ok(()));
        assert_eq!(
            ensure(false, || ("a.b".into(), "bad".into())),
            Err(("a.b".to_string(), "bad".to_string()))
        );
    }
}
