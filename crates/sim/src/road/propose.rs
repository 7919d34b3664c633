//! Sections proposed for a road read from a file (`lpt scenario import`), for the user to edit.
//!
//! The road (a closed track: its first lap) is cut into three stretches of equal length with a
//! gap of 2 % of the length before, between and after them. The stretch whose tightest turn is
//! tightest (smallest [`Road::min_radius`]) becomes the test section `S1`, as the paper's S1
//! holds its road's tightest turn; the other two, in road order, are the training sections
//! `S2` and `S3`.

use super::Road;
use crate::road::SectionConfig;

/// Share of the length left free before, between and after the sections.
pub const GAP: f64 = 0.02;

/// The three proposed sections over `[0, length]` of `road` (`length <= road.length()`), `S1`
/// first, each rounded to whole metres.
pub fn propose(road: &Road, length: f64) -> Vec<SectionConfig> {
    let length = length.min(road.length());
    let gap = GAP * length;
    let each = (length - 4.0 * gap) / 3.0;
    let stretches: Vec<(f64, f64)> = (0..3)
        .map(|i| {
            let start = gap + i as f64 * (each + gap);
            (start.round(), (start + each).floor())
        })
        .collect();
    let tightest = (0..3)
        .min_by(|a, b| {
            let r = |i: usize| road.min_radius(stretches[i].0, stretches[i].1);
            r(*a).total_cmp(&r(*b))
        })
        .unwrap_or(0);
    let order = std::iter::once(tightest).chain((0..3).filter(|i| *i != tightest));
    order
        .zip(["S1", "S2", "S3"])
        .map(|(i, name)| SectionConfig {
            name: name.into(),
            start: stretches[i].0,
            end: stretches[i].1,
            friction: None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight, then a 20 m-radius half turn, then a straight: the turn is in the middle
    /// third, which becomes S1; S2 and S3 are the first and last thirds.
    #[test]
    fn the_tightest_third_is_the_test_section() {
        let mut w: Vec<[f64; 2]> = (0..=40).map(|i| [i as f64 * 2.5, 0.0]).collect();
        for k in 1..=30 {
            let a = std::f64::consts::PI * k as f64 / 30.0;
            w.push([100.0 + 20.0 * a.sin(), 20.0 - 20.0 * a.cos()]);
        }
        w.extend((1..=40).map(|i| [100.0 - i as f64 * 2.5, 40.0]));
        let road = Road::from_waypoints(&w, 0.1).unwrap();
        let s = propose(&road, road.length());
        assert_eq!(s.iter().map(|x| x.name.as_str()).collect::<Vec<_>>(), ["S1", "S2", "S3"]);
        let third = road.length() / 3.0;
        assert!(s[0].start > third * 0.9 && s[0].end < 2.1 * third, "{:?}", s[0]);
        assert!(s[1].start < s[2].start && s[1].end < s[0].start && s[2].start > s[0].end);
        assert!(road.min_radius(s[0].start, s[0].end) < 25.0);
        for x in &s {
            assert!(x.end > x.start && x.end <= road.length());
        }
    }
}
