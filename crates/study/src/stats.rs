//! Statistics for the summary over seeds: sample mean, standard deviation, the Student-t
//! confidence interval of the mean, the median, and the Wilcoxon signed-rank test of paired
//! differences. Plain functions on slices; `None` where a quantity is undefined (too few values).

use serde::Serialize;

/// `mean = (1/n) sum x_i`; `None` for an empty slice.
pub fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// Sample standard deviation `s = sqrt(sum (x_i - mean)^2 / (n - 1))`; `None` for `n < 2`.
pub fn std_dev(x: &[f64]) -> Option<f64> {
    if x.len() < 2 {
        return None;
    }
    let m = mean(x)?;
    Some((x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt())
}

/// Median: the middle value of the sorted values, or the mean of the two middle ones for an
/// even count; `None` for an empty slice.
pub fn median(x: &[f64]) -> Option<f64> {
    if x.is_empty() {
        return None;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// `ln Gamma(x)` for `x > 0` (Lanczos approximation, g = 7, 9 terms; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + G + 0.5;
    let a = C[0] + (1..9).map(|i| C[i] / (x + i as f64)).sum::<f64>();
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes
/// `betacf`).
fn beta_continued_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        for aa in
            [m * (b - m) * x / ((qam + m2) * (a + m2)), -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))]
        {
            d = 1.0 + aa * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// Regularised incomplete beta `I_x(a, b) = B(x; a, b) / B(a, b)` for `0 <= x <= 1`.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_continued_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_continued_fraction(b, a, 1.0 - x) / b
    }
}

/// Student-t distribution function `P(T <= t)` with `df` degrees of freedom:
/// `1 - I_{df/(df+t^2)}(df/2, 1/2) / 2` for `t >= 0`, and by symmetry for `t < 0`.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(0.5 * df, 0.5, df / (df + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The Student-t quantile `t_{p,df}`: the `t` with `P(T <= t) = p`, for `0 < p < 1` and
/// `df > 0`, by bisection on [`student_t_cdf`] (to a relative width of 1e-15).
pub fn student_t_quantile(p: f64, df: f64) -> Option<f64> {
    if !(p > 0.0 && p < 1.0 && df > 0.0) {
        return None;
    }
    if p < 0.5 {
        return student_t_quantile(1.0 - p, df).map(|t| -t);
    }
    let mut hi = 1.0;
    while student_t_cdf(hi, df) < p {
        hi *= 2.0;
        if hi > 1e300 {
            return None;
        }
    }
    let mut lo = 0.0;
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Regularised lower incomplete gamma `P(a, x)` (series for `x < a + 1`, else `1 - Q` by the
/// continued fraction; Numerical Recipes `gammp`).
fn incomplete_gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    1.0 - incomplete_gamma_q(a, x)
}

/// Regularised upper incomplete gamma `Q(a, x) = 1 - P(a, x)`.
fn incomplete_gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_front = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum) = (a, 1.0 / a);
        let mut del = sum;
        for _ in 0..1000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        1.0 - sum * ln_front.exp()
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-17 {
                break;
            }
        }
        ln_front.exp() * h
    }
}

/// Standard normal distribution function `Phi(z) = (1 + erf(z / sqrt 2)) / 2`, with
/// `erf(u) = P(1/2, u^2)`; the lower tail is computed directly (no cancellation).
pub fn normal_cdf(z: f64) -> f64 {
    let half = 0.5 * z * z;
    if z >= 0.0 { 0.5 * (1.0 + incomplete_gamma_p(0.5, half)) } else { 0.5 * incomplete_gamma_q(0.5, half) }
}

/// Mean, sample standard deviation and the 95 % interval of the mean over the given values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n - 1); `None` for one value.
    pub std: Option<f64>,
    /// `mean - t_{0.975,n-1} s / sqrt(n)`; `None` for one value.
    pub ci95_low: Option<f64>,
    /// `mean + t_{0.975,n-1} s / sqrt(n)`.
    pub ci95_high: Option<f64>,
    pub min: f64,
    pub max: f64,
}

/// [`Interval`] of `x`: `mean ± t_{0.975,n-1} s / sqrt(n)`; `None` for an empty slice.
pub fn interval95(x: &[f64]) -> Option<Interval> {
    let m = mean(x)?;
    let s = std_dev(x);
    let half =
        s.and_then(|s| Some(student_t_quantile(0.975, (x.len() - 1) as f64)? * s / (x.len() as f64).sqrt()));
    Some(Interval {
        n: x.len(),
        mean: m,
        std: s,
        ci95_low: half.map(|h| m - h),
        ci95_high: half.map(|h| m + h),
        min: x.iter().copied().fold(f64::INFINITY, f64::min),
        max: x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

/// Largest number of non-zero differences for which the Wilcoxon p-value is exact.
pub const WILCOXON_EXACT_MAX: usize = 20;

/// The Wilcoxon signed-rank test of paired differences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wilcoxon {
    /// Non-zero differences (the zeros are dropped).
    pub n: usize,
    /// Sum of the ranks of |d_i| over the positive differences.
    pub w_plus: f64,
    /// Sum of the ranks over the negative differences (`w_plus + w_minus = n(n+1)/2`).
    pub w_minus: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// True: exact (n <= 20); false: normal approximation.
    pub exact: bool,
}

/// Average ranks (1-based) of `v`: tied values share the mean of the ranks they span.
pub fn average_ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        // Positions i..=j (0-based) share the rank ((i + 1) + (j + 1)) / 2.
        let r = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = r;
        }
        i = j + 1;
    }
    ranks
}

/// Spearman's rank correlation of `a` and `b`: the Pearson correlation of their
/// [`average_ranks`]; `None` with fewer than two pairs or when either is constant.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let (ra, rb) = (average_ranks(a), average_ranks(b));
    let mean = (a.len() as f64 + 1.0) / 2.0;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - mean) * (y - mean);
        saa += (x - mean) * (x - mean);
        sbb += (y - mean) * (y - mean);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// Two-sided Wilcoxon signed-rank test of the paired differences `d` (e.g. `x_i - y_i`).
///
/// Zero differences are dropped; the `n` others are ranked by `|d_i|` with average ranks for
/// ties; `W+` is the rank sum of the positive ones. Under the null every sign assignment is
/// equally likely, so `W+` has mean `R/2` with `R = sum of ranks = n(n+1)/2`.
/// - `n <= 20`: exact, `p = #{assignments s : |W+(s) - R/2| >= |W+ - R/2|} / 2^n` over all `2^n`
///   sign assignments of the (average) ranks, counted by dynamic programming over the doubled
///   ranks (integers even with ties), which gives the same count as enumerating them.
/// - `n > 20`: normal approximation without continuity correction,
///   `z = (W+ - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24 - sum_ties (t^3 - t)/48)`, `p = 2 Phi(-|z|)`.
///
/// `None` when every difference is zero (or `d` is empty) or one is not finite.
pub fn wilcoxon_signed_rank(d: &[f64]) -> Option<Wilcoxon> {
    if d.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let nz: Vec<f64> = d.iter().copied().filter(|x| *x != 0.0).collect();
    let n = nz.len();
    if n == 0 {
        return None;
    }
    let abs: Vec<f64> = nz.iter().map(|x| x.abs()).collect();
    let ranks = average_ranks(&abs);
    // `+ 0.0`: an empty f64 sum is -0.0.
    let w_plus: f64 = nz.iter().zip(&ranks).filter(|(x, _)| **x > 0.0).map(|(_, r)| r).sum::<f64>() + 0.0;
    let total = (n * (n + 1)) as f64 / 2.0;
    let w_minus = total - w_plus;
    let (p_value, exact) = if n <= WILCOXON_EXACT_MAX {
        // Doubled ranks are integers: 2 * average rank = (i + j) + 2.
        let doubled: Vec<usize> = ranks.iter().map(|r| (2.0 * r).round() as usize).collect();
        let r2: usize = doubled.iter().sum();
        let mut counts = vec![0u64; r2 + 1];
        counts[0] = 1;
        for &r in &doubled {
            for s in (r..=r2).rev() {
                counts[s] += counts[s - r];
            }
        }
        let obs = (2.0 * w_plus).round() as i64;
        let dev = (2 * obs - r2 as i64).abs();
        let extreme: u64 = counts
            .iter()
            .enumerate()
            .filter(|(s, _)| (2 * *s as i64 - r2 as i64).abs() >= dev)
            .map(|(_, c)| c)
            .sum();
        ((extreme as f64 / (1u64 << n) as f64).min(1.0), true)
    } else {
        let nf = n as f64;
        let mut sorted = abs.clone();
        sorted.sort_by(f64::total_cmp);
        let mut tie_term = 0.0;
        let mut i = 0;
        while i < sorted.len() {
            let j = sorted[i..].iter().take_while(|v| **v == sorted[i]).count();
            tie_term += (j * j * j - j) as f64;
            i += j;
        }
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
        let z = (w_plus - nf * (nf + 1.0) / 4.0) / var.sqrt();
        ((2.0 * normal_cdf(-z.abs())).min(1.0), false)
    };
    Some(Wilcoxon { n, w_plus, w_minus, p_value, exact })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn mean_std_median_by_hand() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&x), Some(5.0));
        // Sum of squared deviations 32, n - 1 = 7.
        assert!(close(std_dev(&x).unwrap(), (32.0f64 / 7.0).sqrt(), 1e-15));
        assert_eq!(median(&x), Some(4.5));
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(mean(&[]), None);
        assert_eq!(std_dev(&[1.0]), None);
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn ln_gamma_matches_factorials() {
        for (x, f) in [(1.0, 1.0f64), (2.0, 1.0), (5.0, 24.0), (11.0, 3_628_800.0)] {
            assert!(close(ln_gamma(x), f.ln(), 1e-12), "{x}");
        }
        // Gamma(1/2) = sqrt(pi).
        assert!(close(ln_gamma(0.5), std::f64::consts::PI.sqrt().ln(), 1e-13));
    }

    #[test]
    fn t_quantiles_match_the_tables() {
        // Two-sided 95 % critical values (t_{0.975, df}) from any statistics table.
        for (df, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (4.0, 2.776_445_105),
            (9.0, 2.262_157_163),
            (19.0, 2.093_024_054),
            (30.0, 2.042_272_456),
            (1000.0, 1.962_339_081),
        ] {
            let q = student_t_quantile(0.975, df).unwrap();
            assert!(close(q, t, 1e-8), "df {df}: {q} vs {t}");
        }
        assert!(close(student_t_quantile(0.025, 9.0).unwrap(), -2.262_157_163, 1e-8));
        assert!(close(student_t_cdf(0.0, 5.0), 0.5, 1e-15));
        // df = 1 is the Cauchy distribution: P(T <= 1) = 3/4.
        assert!(close(student_t_cdf(1.0, 1.0), 0.75, 1e-14));
        assert_eq!(student_t_quantile(1.0, 3.0), None);
    }

    #[test]
    fn normal_cdf_known_values() {
        assert!(close(normal_cdf(0.0), 0.5, 1e-15));
        assert!(close(normal_cdf(1.959_963_984_540_054), 0.975, 1e-13));
        assert!(close(normal_cdf(-1.0), 0.158_655_253_931_457_05, 1e-13));
        assert!(close(normal_cdf(-5.0), 2.866_515_718_791_939e-7, 1e-18));
    }

    #[test]
    fn interval_uses_the_t_quantile() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        let i = interval95(&x).unwrap();
        let s = (55.0f64 / 6.0).sqrt(); // sum of squares 82.5 over 9
        assert!(close(i.mean, 5.5, 1e-15) && close(i.std.unwrap(), s, 1e-14));
        assert!(close(i.ci95_high.unwrap(), 5.5 + 2.262_157_163 * s / 10f64.sqrt(), 1e-8));
        assert!(close(i.ci95_low.unwrap(), 5.5 - 2.262_157_163 * s / 10f64.sqrt(), 1e-8));
        assert_eq!((i.min, i.max, i.n), (1.0, 10.0, 10));
        let one = interval95(&[3.0]).unwrap();
        assert_eq!((one.std, one.ci95_low), (None, None));
    }

    /// Hand-computed: ranks (1, 2, 3, 4) against (1, 3, 2, 4): 1 - 6 * 2 / (4 * 15) = 0.8;
    /// with a tie in b the average ranks (1, 2.5, 2.5, 4).
    #[test]
    fn spearman_against_hand_computed_ranks() {
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 30.0, 20.0, 40.0]).unwrap();
        assert!((r - 0.8).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&[1.0, 2.0], &[5.0, 5.0]), None);
        let t = spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 2.0, 2.0, 4.0]).unwrap();
        // Ranks (1,2,3,4) and (1,2.5,2.5,4): sum of products of deviations 4.5 over sqrt(5 * 4.5).
        assert!((t - 4.5 / (5.0f64 * 4.5).sqrt()).abs() < 1e-12, "{t}");
    }

    #[test]
    fn average_ranks_share_ties() {
        assert_eq!(average_ranks(&[10.0, 20.0, 20.0, 5.0]), vec![2.0, 3.5, 3.5, 1.0]);
    }

    /// Exact p by enumerating the 2^n sign assignments (the definition).
    fn brute_force_p(d: &[f64]) -> f64 {
        let nz: Vec<f64> = d.iter().copied().filter(|x| *x != 0.0).collect();
        let ranks = average_ranks(&nz.iter().map(|x| x.abs()).collect::<Vec<_>>());
        let n = nz.len();
        let centre = ranks.iter().sum::<f64>() / 2.0;
        let obs: f64 = nz.iter().zip(&ranks).filter(|(x, _)| **x > 0.0).map(|(_, r)| r).sum();
        let hits = (0u32..1 << n)
            .filter(|mask| {
                let w: f64 = (0..n).filter(|i| mask & (1 << i) != 0).map(|i| ranks[i]).sum();
                (w - centre).abs() >= (obs - centre).abs() - 1e-9
            })
            .count();
        hits as f64 / (1u64 << n) as f64
    }

    #[test]
    fn wilcoxon_darwin_textbook_example() {
        // Darwin's Zea mays data (Fisher, The Design of Experiments): n = 15, W- = 24,
        // exact two-sided p = 1352 / 32768 = 0.041259765625 (also scipy.stats.wilcoxon's).
        let d = [6.0, 8.0, 14.0, 16.0, 23.0, 24.0, 28.0, 29.0, 41.0, -48.0, 49.0, 56.0, 60.0, -67.0, 75.0];
        let w = wilcoxon_signed_rank(&d).unwrap();
        assert_eq!((w.n, w.w_minus, w.w_plus, w.exact), (15, 24.0, 96.0, true));
        assert_eq!(w.p_value, 0.041_259_765_625);
        assert_eq!(w.p_value, brute_force_p(&d));
    }

    #[test]
    fn wilcoxon_small_samples_by_hand() {
        // All 5 positive: only "all +" and "all -" are as extreme, p = 2/32.
        let w = wilcoxon_signed_rank(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!((w.w_plus, w.p_value), (15.0, 0.0625));
        let w = wilcoxon_signed_rank(&[-1.0, -2.0]).unwrap();
        assert!(w.w_plus == 0.0 && w.w_plus.is_sign_positive() && w.w_minus == 3.0);
        // Zeros are dropped: n = 3, p = 2/8.
        assert_eq!(wilcoxon_signed_rank(&[0.0, 1.0, -0.0, 2.0, 3.0]).unwrap().p_value, 0.25);
        // Ties: ranks 1.5, 1.5, 3; W+ = 3 is the centre, so p = 1.
        let w = wilcoxon_signed_rank(&[1.0, 1.0, -2.0]).unwrap();
        assert_eq!((w.w_plus, w.p_value), (3.0, 1.0));
        // Ranks 1.5, 1.5, 3 all positive: p = 2/8.
        assert_eq!(wilcoxon_signed_rank(&[1.0, 1.0, 2.0]).unwrap().p_value, 0.25);
        assert_eq!(wilcoxon_signed_rank(&[0.0, 0.0]), None);
        assert_eq!(wilcoxon_signed_rank(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn wilcoxon_exact_equals_enumeration_with_ties() {
        let d = [0.3, -0.1, 0.3, 0.7, -0.3, 0.2, 0.9, -0.7, 0.4, 0.4, 1.1, 0.0, -0.2];
        let w = wilcoxon_signed_rank(&d).unwrap();
        assert!(close(w.p_value, brute_force_p(&d), 1e-15), "{} vs {}", w.p_value, brute_force_p(&d));
        assert_eq!(w.w_plus + w.w_minus, 12.0 * 13.0 / 2.0);
    }

    #[test]
    fn wilcoxon_normal_approximation_beyond_twenty() {
        // d = 1..=25 all positive: W+ = 325, mean 162.5, var = 25*26*51/24 = 1381.25.
        let d: Vec<f64> = (1..=25).map(f64::from).collect();
        let w = wilcoxon_signed_rank(&d).unwrap();
        let z = (325.0 - 162.5) / 1381.25f64.sqrt();
        assert!(!w.exact);
        assert!(close(w.p_value, 2.0 * normal_cdf(-z), 1e-18));
        assert!(close(w.p_value, 1.229e-5, 1e-8), "{}", w.p_value);
        // At n = 20 exact and approximate p agree to about 1e-2.
        let d: Vec<f64> = (1..=20).map(|i| if i % 3 == 0 { -(i as f64) } else { i as f64 }).collect();
        let exact = wilcoxon_signed_rank(&d).unwrap();
        let nz = 20.0;
        let z = (exact.w_plus - nz * 21.0 / 4.0) / (nz * 21.0 * 41.0 / 24.0f64).sqrt();
        assert!(exact.exact && close(exact.p_value, 2.0 * normal_cdf(-z.abs()), 1e-2));
    }
}
