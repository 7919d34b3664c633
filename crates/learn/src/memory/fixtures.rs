//! Memories and data the memory's tests share.

use super::*;

pub const ONES: State = [1.0; 5];

pub fn evaluated(capacity: usize, eta: f64) -> EpisodicMemory {
    EpisodicMemory::new(MemoryConfig {
        capacity,
        selection: Selection::evaluated(eta, ONES),
        eval: Eval::SteeringEffort,
        seed: 0,
    })
    .unwrap()
}

pub fn random(capacity: usize, per_task: usize, seed: u64) -> EpisodicMemory {
    EpisodicMemory::new(MemoryConfig {
        capacity,
        selection: Selection::Random { per_task },
        eval: Eval::SteeringEffort,
        seed,
    })
    .unwrap()
}

pub fn at(x: f64) -> State {
    [x, 0.0, 0.0, 0.0, 0.0]
}

/// Checks the bookkeeping of the last update against the memory size before it.
pub fn check_counts(m: &EpisodicMemory, len_before: usize) {
    let u = m.last_update().unwrap();
    let c = u.counts;
    assert_eq!(c.inserted + c.replaced + c.rejected, c.offered);
    assert_eq!(u.decisions.len(), c.offered);
    let ev: usize = u.decisions.iter().map(|d| d.evictions().len()).sum();
    assert_eq!(ev, c.evicted);
    assert_eq!(len_before + c.inserted + c.replaced - c.evicted, m.len());
    assert_eq!(u.len_after, m.len());
    assert!(m.len() <= m.capacity());
}

/// Deterministic pseudo-random driving-like data.
pub fn synthetic_task(seed: u64, n: usize) -> Vec<(State, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let s = [
                rng.random::<f64>() * 2.0,
                rng.random::<f64>() - 0.5,
                3.0 + 12.0 * rng.random::<f64>(),
                0.2 * rng.random::<f64>() - 0.1,
                rng.random::<f64>() - 0.5,
            ];
            (s, 0.6 * rng.random::<f64>() - 0.3)
        })
        .collect()
}
