//! A grid that finds the candidates of the evaluated memory's neighbourhood test (eq. 8/10)
//! without scanning every entry.
//!
//! The test is `sim(s, s_j) = sum_k (s_k - s_jk)^2 / scale_k^2 <= eta`. Every term of that sum
//! is at most the sum (the terms are non-negative and floating-point addition of a
//! non-negative number never decreases a sum), so a pair within `eta` is within `sqrt(eta)`
//! in every standardised coordinate `u_k = s_k / scale_k`. The grid cuts two of the five
//! coordinates (the two with the widest standardised extent over the data of one update) into
//! cells of width `h` slightly above `sqrt(eta)`, so such a pair lies in the same or in
//! adjacent cells: the 3 x 3 block around a state's cell holds every entry within `eta` of it
//! (and usually few others). The caller applies the exact test to those candidates, so the
//! set it finds is the scan's, to the bit.
//!
//! Rounding: `h = sqrt(eta) (1 + 1e-6)`, and at least `1e-6` of the largest `|u_k|` of the
//! data, so the cell index of a state (`floor(u_k / h)`, computed as `s_k * (1 / (scale_k h))`)
//! is off by less than `1e-9` of a cell, far inside the `1e-6` margin.
//!
//! Each cell holds its entries' ids and a copy of their states (the exact test runs on the
//! copy), not positions, which shift when entries leave. Two coordinates, not three: on the
//! paper stream the third cut the candidates but its 27 cell lookups per sample cost more
//! (`memory/offer_task_evaluated` bench: 2.4 ms against 3.2 ms).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::memory::State;

/// Relative margin of the cell width over `sqrt(eta)`.
const WIDTH_MARGIN: f64 = 1e-6;
/// Largest `|u_k| / h`: keeps the rounding of a cell index below `1e-9` of a cell.
const MAX_CELLS_FROM_ORIGIN: f64 = 1e6;

/// Cell indices in the grid's coordinates.
type Cell = [i64; DIMS];
/// Number of coordinates cut into cells.
const DIMS: usize = 2;

/// Entry ids by the cell of their state in two coordinates.
#[derive(Debug, Clone)]
pub(crate) struct NeighbourGrid {
    /// The two coordinates cut into cells.
    dims: [usize; DIMS],
    /// `1 / (scale_k h)` for the two coordinates.
    inv_width: [f64; DIMS],
    /// Entries (id and state) by the hash of their cell. Cells whose hashes collide share a
    /// bucket, which only adds candidates (the caller drops duplicates).
    cells: HashMap<u64, Vec<(u64, State)>, BuildHasherDefault<KeyHasher>>,
}

impl NeighbourGrid {
    /// An empty grid for threshold `eta` and `scales`, its coordinates and cell width chosen
    /// from `states` (every state the update will insert or query: the memory's entries and
    /// the offered samples; all finite).
    pub(crate) fn new<'a>(eta: f64, scales: &State, states: impl Iterator<Item = &'a State>) -> Self {
        let mut low = [f64::INFINITY; 5];
        let mut high = [f64::NEG_INFINITY; 5];
        for s in states {
            for k in 0..5 {
                let u = s[k] / scales[k];
                low[k] = low[k].min(u);
                high[k] = high[k].max(u);
            }
        }
        let extent = |k: usize| if high[k] >= low[k] { high[k] - low[k] } else { 0.0 };
        // The two widest coordinates (ties: the lower index).
        let mut order = [0, 1, 2, 3, 4];
        order.sort_by(|&a, &b| extent(b).total_cmp(&extent(a)).then(a.cmp(&b)));
        let dims: [usize; DIMS] = std::array::from_fn(|i| order[i]);
        let largest = dims.iter().map(|&k| low[k].abs().max(high[k].abs())).fold(0.0, f64::max);
        let mut h = (eta.sqrt() * (1.0 + WIDTH_MARGIN)).max(largest / MAX_CELLS_FROM_ORIGIN);
        if !(h > 0.0 && h.is_finite()) {
            h = 1.0;
        }
        let inv_width = dims.map(|k| 1.0 / (scales[k] * h));
        Self { dims, inv_width, cells: HashMap::default() }
    }

    /// The bucket key of a cell: its indices mixed into one word.
    fn key(cell: &Cell) -> u64 {
        cell.iter().fold(0x243F_6A88_85A3_08D3u64, |h, &c| {
            (h ^ c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29)
        })
    }

    /// The cell of `state`: `floor(s_k / (scale_k h))` in each of the grid's coordinates.
    fn cell(&self, state: &State) -> Cell {
        // `as` saturates (and maps NaN to 0), which keeps neighbours adjacent.
        std::array::from_fn(|i| (state[self.dims[i]] * self.inv_width[i]).floor() as i64)
    }

    /// Record entry `id` with `state`.
    pub(crate) fn insert(&mut self, id: u64, state: &State) {
        self.cells.entry(Self::key(&self.cell(state))).or_default().push((id, *state));
    }

    /// Forget entry `id` with `state` (as inserted).
    pub(crate) fn remove(&mut self, id: u64, state: &State) {
        let key = Self::key(&self.cell(state));
        if let Some(ids) = self.cells.get_mut(&key) {
            if let Some(i) = ids.iter().position(|&(x, _)| x == id) {
                ids.swap_remove(i);
            }
            if ids.is_empty() {
                self.cells.remove(&key);
            }
        }
    }

    /// Show `visit` the id and state of every entry in the 3 x 3 block of cells around
    /// `state`: a superset of the entries within `eta` of it, in no particular order (an entry
    /// twice when two cells of the block share a bucket).
    pub(crate) fn candidates(&self, state: &State, mut visit: impl FnMut(u64, &State)) {
        let c = self.cell(state);
        for n in 0..3usize.pow(DIMS as u32) {
            let mut key = c;
            let mut m = n;
            for k in key.iter_mut() {
                *k = match m % 3 {
                    0 => k.saturating_sub(1),
                    1 => *k,
                    _ => k.saturating_add(1),
                };
                m /= 3;
            }
            if let Some(ids) = self.cells.get(&Self::key(&key)) {
                for (id, s) in ids {
                    visit(*id, s);
                }
            }
        }
    }
}

/// Passes a bucket key (already mixed by [`NeighbourGrid::key`]) through as its hash.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8) ^ b as u64;
        }
    }
    fn write_u64(&mut self, key: u64) {
        self.0 = key;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::memory::{sq_dist_weighted, standardising_weights};

    #[test]
    fn every_state_within_eta_is_a_candidate() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for case in 0..40 {
            let eta = [0.0, 1e-6, 1e-3, 0.05, 1.0][case % 5];
            let scales: State = std::array::from_fn(|_| rng.random_range(0.1..10.0));
            // Clustered states, some on the exact boundary of a cell.
            let states: Vec<State> = (0..300)
                .map(|_| {
                    std::array::from_fn(|k| {
                        scales[k] * (rng.random_range(-3..3) as f64 * 0.1 + rng.random_range(-0.05..0.05))
                    })
                })
                .collect();
            let w = standardising_weights(&scales);
            let mut grid = NeighbourGrid::new(eta, &scales, states.iter());
            for (id, s) in states.iter().enumerate() {
                grid.insert(id as u64, s);
            }
            let mut out = Vec::new();
            for q in &states {
                out.clear();
                grid.candidates(q, |id, _| out.push(id));
                for (id, s) in states.iter().enumerate() {
                    if sq_dist_weighted(q, s, &w) <= eta {
                        assert!(out.contains(&(id as u64)), "case {case}: {id} within eta {eta} missed");
                    }
                }
            }
        }
    }

    #[test]
    fn removed_ids_are_no_longer_candidates() {
        let scales = [1.0; 5];
        let s = [0.5, 0.5, 0.0, 0.0, 0.0];
        let mut grid = NeighbourGrid::new(0.01, &scales, [s].iter());
        grid.insert(3, &s);
        grid.insert(4, &s);
        grid.remove(3, &s);
        let mut out = Vec::new();
        grid.candidates(&s, |id, _| out.push(id));
        assert_eq!(out, vec![4]);
        grid.remove(4, &s);
        assert!(grid.cells.is_empty());
    }

    #[test]
    fn far_states_are_not_candidates() {
        let scales = [1.0; 5];
        let a = [0.0; 5];
        let b = [1.0, 1.0, 0.0, 0.0, 0.0];
        let mut grid = NeighbourGrid::new(0.01, &scales, [a, b].iter());
        grid.insert(1, &b);
        let mut out = Vec::new();
        grid.candidates(&a, |id, _| out.push(id));
        assert!(out.is_empty(), "{out:?}");
    }
}
