//! Seed derivation: one master seed in the scenario, independent sub-seeds per stream.
//!
//! `derive(master, stream, index)` = splitmix64(master ^ fnv1a64(stream) ^ splitmix64(index)):
//! portable, stable across platforms and releases, and independent of thread order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// FNV-1a 64-bit hash of bytes (also the save files' checksum).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The splitmix64 finaliser (Steele et al.), a bijective bit mixer.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A sub-seed for `stream` (e.g. "task", "method:agem") and `index`.
pub fn derive(master: u64, stream: &str, index: u64) -> u64 {
    splitmix64(master ^ fnv1a64(stream.as_bytes()) ^ splitmix64(index))
}

/// A ChaCha8 generator seeded from a derived sub-seed.
pub fn rng(master: u64, stream: &str, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive(master, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_and_indices_differ_and_repeat() {
        assert_eq!(derive(7, "task", 3), derive(7, "task", 3));
        assert_ne!(derive(7, "task", 3), derive(7, "task", 4));
        assert_ne!(derive(7, "task", 3), derive(7, "init", 3));
        assert_ne!(derive(7, "task", 3), derive(8, "task", 3));
    }
}
