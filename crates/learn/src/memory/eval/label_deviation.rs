//! Distance of a label from its neighbourhood's mean label: eq. 9 without the luckiest noise.

use super::{EvalContext, Evaluator};
use crate::memory::{State, finite};
use crate::state_index::{Standardised, StateIndex};

/// ```text
/// N(i)      = { j : s_j finite, sim(s_i, s_j) <= eta }       (the task's offered samples, i in N(i))
/// abar_i    = mean_{j in N(i)} a_j
/// EVAL_i    = (a_i - abar_i)^2
/// ```
///
/// The label of a state is, up to noise, a function of the state, so `abar_i` estimates the
/// noise-free label near `s_i` and `EVAL_i` the squared noise of sample `i`: of similar
/// samples, eq. 9 keeps the one closest to the local consensus, whatever its magnitude (unlike
/// [`SteeringEffort`](super::SteeringEffort), which keeps the one whose noise shrank `|a|` the
/// most). A sample alone in its neighbourhood scores 0. The sums run in ascending sample order;
/// a sample with a non-finite state or action scores NaN (the memory rejects it).
#[derive(Clone, Copy, Debug, Default)]
pub struct LabelDeviation;

impl Evaluator for LabelDeviation {
    fn score_task(&self, samples: &[(State, f64)], ctx: &EvalContext) -> Vec<f64> {
        let ok = |i: usize| finite(&samples[i].0, samples[i].1);
        let mut index = StateIndex::new(Standardised::new(&ctx.scales));
        index.extend(samples.iter().enumerate().filter(|(i, _)| ok(*i)).map(|(i, (s, _))| (i as u64, 0, *s)));
        let mut near: Vec<usize> = Vec::new();
        (0..samples.len())
            .map(|i| {
                if !ok(i) {
                    return f64::NAN;
                }
                let (s, a) = samples[i];
                near.clear();
                index.within(&s, ctx.eta, |j, _| near.push(j as usize));
                near.sort_unstable();
                let mean = near.iter().map(|&j| samples[j].1).sum::<f64>() / near.len() as f64;
                (a - mean) * (a - mean)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state_index::Metric;

    fn ctx(eta: f64) -> EvalContext {
        EvalContext { eta, scales: [1.0; 5] }
    }

    fn at(x: f64) -> State {
        [x, 0.0, 0.0, 0.0, 0.0]
    }

    /// Hand-computed: three samples within eta of each other (0, 0.1, 0.2 with eta 0.02 links
    /// 0-0.1 and 0.1-0.2 but not 0-0.2), one far away.
    #[test]
    fn scores_are_the_squared_distance_from_the_neighbourhood_mean() {
        let data = vec![(at(0.0), 0.3), (at(0.1), 0.0), (at(0.2), 0.6), (at(5.0), 0.9)];
        let s = LabelDeviation.score_task(&data, &ctx(0.02));
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        // N(0) = {0, 1}: mean 0.15; N(1) = {0, 1, 2}: mean 0.3; N(2) = {1, 2}: mean 0.3.
        assert!(close(s[0], 0.15 * 0.15), "{s:?}");
        assert!(close(s[1], 0.3 * 0.3), "{s:?}");
        assert!(close(s[2], 0.3 * 0.3), "{s:?}");
        assert_eq!(s[3], 0.0, "alone in its neighbourhood");
    }

    /// Against a scan over every pair, on a noisy stream; a NaN sample scores NaN and is no
    /// one's neighbour.
    #[test]
    fn equals_a_scan_and_skips_non_finite_samples() {
        let mut data: Vec<(State, f64)> = (0..300)
            .map(|i| {
                let t = i as f64 * 0.01;
                (
                    [t.sin(), t.cos() * 0.3, 0.1 * t, 0.0, 0.02 * i as f64 % 0.3],
                    (i * 7919 % 100) as f64 / 500.0,
                )
            })
            .collect();
        data[17].1 = f64::NAN;
        let c = ctx(0.004);
        let s = LabelDeviation.score_task(&data, &c);
        let metric = Standardised::new(&c.scales);
        for i in 0..data.len() {
            if i == 17 {
                assert!(s[i].is_nan());
                continue;
            }
            let near: Vec<usize> = (0..data.len())
                .filter(|&j| j != 17 && metric.dist(&data[i].0, &data[j].0) <= c.eta)
                .collect();
            let mean = near.iter().map(|&j| data[j].1).sum::<f64>() / near.len() as f64;
            assert_eq!(s[i].to_bits(), ((data[i].1 - mean) * (data[i].1 - mean)).to_bits(), "{i}");
        }
    }
}
