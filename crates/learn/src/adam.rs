//! Adam (Kingma & Ba, 2015) with bias correction, on flat parameter vectors.
//!
//! Per step `t = 1, 2, ...` and element:
//! `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`,
//! `m_hat = m / (1 - b1^t)`, `v_hat = v / (1 - b2^t)`,
//! `theta -= lr m_hat / (sqrt(v_hat) + eps)`.
//!
//! The whole state (moments, step count and the running powers `b1^t`, `b2^t`) is serialisable,
//! so a restored optimiser continues bit for bit (given a bit-exact float format).

use lpt_base::check::{Checked, ensure};
use serde::{Deserialize, Serialize};

/// Adam hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl AdamConfig {
    /// The usual defaults `b1 = 0.9`, `b2 = 0.999`, `eps = 1e-8` with the given learning rate.
    pub fn with_lr(lr: f64) -> Self {
        AdamConfig { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

impl Default for AdamConfig {
    /// `lr = 1e-3` and the defaults of [`AdamConfig::with_lr`].
    fn default() -> Self {
        Self::with_lr(1e-3)
    }
}

/// `beta^t` as the running product of [`Adam::step`] (`t` multiplications from 1), stopping
/// at the product's fixed point (0, or the smallest subnormal that `x beta` rounds back to),
/// where it stays: at most about 7.5 x 10^5 products for `beta <= 0.999`, whatever `t`.
fn running_power(beta: f64, t: u64) -> f64 {
    let mut p: f64 = 1.0;
    for _ in 0..t {
        let next = p * beta;
        if next.to_bits() == p.to_bits() {
            break;
        }
        p = next;
    }
    p
}

/// The largest first moment `|m|` a run writes, with margin: the learner applies only
/// gradients whose squares are finite (`|g| < 2^512`), and `m` is a running convex combination
/// of them, so `|m| < 2^512 (1 + t eps_mach)`. It bounds every update from a state that passes
/// [`Adam::check_against`]: `|lr m_hat / (sqrt(v_hat) + eps)| <= lr 2^513 / ((1 - b1) eps)`,
/// about 2.7e163 for `lr <= 1`, `b1 = 0.9`, `eps = 1e-8`, far below half an ulp of `f64::MAX`
/// (2^970), so a finite weight stays finite. A moment near `f64::MAX` (finite, but from no run)
/// would overflow the weight it updates.
pub const FIRST_MOMENT_BOUND: f64 = f64::from_bits((1023 + 513) << 52); // 2^513

/// Adam state for a parameter vector of fixed length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Adam {
    pub config: AdamConfig,
    /// Steps taken.
    t: u64,
    /// `b1^t`, `b2^t` (kept as running products so the state restores exactly).
    beta1_pow: f64,
    beta2_pow: f64,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Adam {
    /// Fresh state (zero moments, `t = 0`) for `n_params` parameters.
    pub fn new(n_params: usize, config: AdamConfig) -> Self {
        Adam { config, t: 0, beta1_pow: 1.0, beta2_pow: 1.0, m: vec![0.0; n_params], v: vec![0.0; n_params] }
    }

    /// Fresh state with the default betas and eps and learning rate `lr`.
    pub fn with_lr(n_params: usize, lr: f64) -> Self {
        Self::new(n_params, AdamConfig::with_lr(lr))
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    pub fn n_params(&self) -> usize {
        self.m.len()
    }

    /// `Ok` when this is the state of an optimiser with `config` over `n_params` parameters
    /// that has taken `steps` steps, else the refusal naming the field under `path`: both
    /// moment vectors of that length, every second moment finite and `v >= 0` (a sum of
    /// squares), every first moment within [`FIRST_MOMENT_BOUND`], the step counter, and the
    /// running powers equal to `beta1^t` and `beta2^t` as [`Adam::step`] computes them (the same
    /// products, bit for bit). The learner never applies a step with a non-finite gradient or
    /// one whose square overflows, so a state off these invariants is one no run could have
    /// written; and from a state on them every step writes finite weights (see the bound).
    pub fn check_against(&self, n_params: usize, config: &AdamConfig, steps: u64, path: &str) -> Checked {
        for (name, v) in [("m", &self.m), ("v", &self.v)] {
            ensure(v.len() == n_params, || {
                (
                    format!("{path}.{name}"),
                    format!("{} values for a network of {n_params} parameters", v.len()),
                )
            })?;
        }
        ensure(&self.config == config, || {
            (format!("{path}.config"), format!("{:?}, the scenario's learner gives {config:?}", self.config))
        })?;
        ensure(self.t == steps, || {
            (format!("{path}.t"), format!("{} steps, the learner took {steps}", self.t))
        })?;
        for (name, v) in [("m", &self.m), ("v", &self.v)] {
            let off = |x: f64| {
                if name == "v" {
                    !x.is_finite() || x < 0.0
                } else {
                    x.is_nan() || x.abs() > FIRST_MOMENT_BOUND
                }
            };
            let bad = v.iter().position(|&x| off(x));
            ensure(bad.is_none(), || {
                let i = bad.unwrap_or_default();
                let want = if name == "v" { "finite and >= 0" } else { "within +-2^513" };
                (format!("{path}.{name}[{i}]"), format!("{:e}: a moment must be {want}", v[i]))
            })?;
        }
        for (name, pow, beta) in
            [("beta1_pow", self.beta1_pow, config.beta1), ("beta2_pow", self.beta2_pow, config.beta2)]
        {
            let want = running_power(beta, self.t);
            ensure(pow.to_bits() == want.to_bits(), || {
                (format!("{path}.{name}"), format!("{pow:e}, {beta}^{} is {want:e}", self.t))
            })?;
        }
        Ok(())
    }

    /// First and second moment estimates (biased, as stored).
    pub fn moments(&self) -> (&[f64], &[f64]) {
        (&self.m, &self.v)
    }

    /// Forgets the moments and the step count (keeps the configuration).
    pub fn reset(&mut self) {
        self.t = 0;
        self.beta1_pow = 1.0;
        self.beta2_pow = 1.0;
        self.m.fill(0.0);
        self.v.fill(0.0);
    }

    /// One Adam step: updates `params` in place from `grad`.
    ///
    /// # Panics
    /// If `params` or `grad` do not have [`Adam::n_params`] entries.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        let n = self.m.len();
        assert_eq!(params.len(), n, "Adam::step: params length");
        assert_eq!(grad.len(), n, "Adam::step: grad length");
        #[cfg(target_arch = "x86_64")]
        if crate::mlp::has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.step_avx2(params, grad) };
        }
        self.step_impl(params, grad)
    }

    /// The same operations as the portable build, 4 lanes wide (bitwise identical results).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2(&mut self, params: &mut [f64], grad: &[f64]) {
        self.step_impl(params, grad)
    }

    #[inline(always)]
    fn step_impl(&mut self, params: &mut [f64], grad: &[f64]) {
        let AdamConfig { lr, beta1, beta2, eps } = self.config;
        self.t += 1;
        self.beta1_pow *= beta1;
        self.beta2_pow *= beta2;
        let inv_bc1 = 1.0 / (1.0 - self.beta1_pow);
        let inv_bc2 = 1.0 / (1.0 - self.beta2_pow);
        let (c1, c2) = (1.0 - beta1, 1.0 - beta2);
        for (((p, &g), m), v) in params.iter_mut().zip(grad).zip(self.m.iter_mut()).zip(self.v.iter_mut()) {
            *m = beta1 * *m + c1 * g;
            *v = beta2 * *v + c2 * (g * g);
            let m_hat = *m * inv_bc1;
            let v_hat = *v * inv_bc2;
            *p -= lr * m_hat / (v_hat.sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_lr_times_sign() {
        let lr = 0.01;
        let mut adam = Adam::with_lr(5, lr);
        let mut p = vec![1.0, -2.0, 0.5, 3.0, 0.0];
        let g = [0.3, -4.0, 1e-3, -1e-2, 0.0];
        let before = p.clone();
        adam.step(&mut p, &g);
        assert_eq!(adam.steps(), 1);
        for i in 0..5 {
            let moved = p[i] - before[i];
            let expected = -lr * g[i].signum() * (g[i].abs() / (g[i].abs() + 1e-8));
            assert!((moved - expected).abs() < 1e-12, "i {i}: {moved} vs {expected}");
            if g[i] != 0.0 {
                assert!((moved.abs() - lr).abs() < 1e-6 * lr / g[i].abs().min(1.0));
                assert_eq!(moved.signum(), -g[i].signum());
            } else {
                assert_eq!(moved, 0.0);
            }
        }
    }

    #[test]
    fn minimises_a_quadratic() {
        // f(x) = sum_i c_i (x_i - t_i)^2, badly scaled.
        let c = [1.0, 10.0, 100.0, 0.1];
        let t = [1.0, -2.0, 0.5, 3.0];
        let mut x = vec![0.0; 4];
        let mut adam = Adam::with_lr(4, 0.05);
        let mut g = vec![0.0; 4];
        for _ in 0..3000 {
            for i in 0..4 {
                g[i] = 2.0 * c[i] * (x[i] - t[i]);
            }
            adam.step(&mut x, &g);
        }
        for i in 0..4 {
            assert!((x[i] - t[i]).abs() < 1e-3, "x {x:?}");
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_build_is_bitwise_identical_to_portable() {
        if !crate::mlp::has_avx2() {
            return;
        }
        let n = 1003;
        let mut a = Adam::with_lr(n, 1e-2);
        let mut b = a.clone();
        let mut p: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut q = p.clone();
        for k in 0..5 {
            let g: Vec<f64> = p.iter().map(|x| (x * (k + 1) as f64).cos()).collect();
            a.step_impl(&mut p, &g);
            // SAFETY: AVX2 checked above.
            unsafe { b.step_avx2(&mut q, &g) };
        }
        assert_eq!(p, q);
        assert_eq!(a, b);
    }

    #[test]
    fn restored_state_continues_identically() {
        let mut a = Adam::with_lr(3, 0.1);
        let mut p = vec![0.5, -0.5, 2.0];
        for k in 0..7 {
            let g: Vec<f64> = p.iter().map(|x| x * (k as f64 + 1.0)).collect();
            a.step(&mut p, &g);
        }
        // Bit-exact snapshot (the save format's float fidelity is the save module's concern).
        let mut b = a.clone();
        let mut q = p.clone();
        for _ in 0..5 {
            let g: Vec<f64> = p.iter().map(|x| x.sin()).collect();
            a.step(&mut p, &g);
            let g: Vec<f64> = q.iter().map(|x| x.sin()).collect();
            b.step(&mut q, &g);
        }
        assert_eq!(p, q);
        assert_eq!(a, b);
        let json = serde_json::to_string(&a).unwrap();
        let back: Adam = serde_json::from_str(&json).unwrap();
        assert_eq!(back.steps(), 12);
        assert_eq!(back.n_params(), 3);
        a.reset();
        assert_eq!(a.steps(), 0);
        assert!(a.moments().0.iter().all(|&m| m == 0.0));
    }

    #[test]
    fn check_against_names_the_field() {
        let mut a = Adam::with_lr(3, 0.1);
        let mut p = vec![1.0, 2.0, 3.0];
        a.step(&mut p, &[-2.0, 1.0, 1.0]);
        let cfg = AdamConfig::with_lr(0.1);
        assert_eq!(a.check_against(3, &cfg, 1, "a"), Ok(()));
        assert_eq!(a.check_against(4, &cfg, 1, "a").unwrap_err().0, "a.m");
        let mut b = a.clone();
        b.v.pop();
        assert_eq!(b.check_against(3, &cfg, 1, "a").unwrap_err().0, "a.v");
        assert_eq!(a.check_against(3, &AdamConfig::with_lr(0.2), 1, "a").unwrap_err().0, "a.config");
        let e = a.check_against(3, &cfg, 2, "a").unwrap_err();
        assert_eq!(e, ("a.t".to_string(), "1 steps, the learner took 2".to_string()));
        // The values' invariants.
        let refused = |f: &dyn Fn(&mut Adam)| {
            let mut b = a.clone();
            f(&mut b);
            b.check_against(3, &cfg, b.t, "a").unwrap_err().0
        };
        assert_eq!(refused(&|b| b.m[1] = f64::NAN), "a.m[1]");
        assert_eq!(refused(&|b| b.v[2] = -1e-30), "a.v[2]");
        assert_eq!(refused(&|b| b.v[0] = f64::INFINITY), "a.v[0]");
        assert_eq!(refused(&|b| b.beta1_pow = 0.9 * (1.0 + f64::EPSILON)), "a.beta1_pow");
        assert_eq!(refused(&|b| b.beta2_pow = 1.0), "a.beta2_pow");
        // t steps later the powers are the products of t steps (here past the underflow of
        // beta1^t, about 7000 steps).
        let mut long = Adam::with_lr(1, 1e-3);
        let mut q = vec![0.5];
        for _ in 0..8000 {
            long.step(&mut q, &[1e-3]);
        }
        assert!(long.beta1_pow < 1e-300);
        assert_eq!(long.check_against(1, &AdamConfig::with_lr(1e-3), 8000, "a"), Ok(()));
        // A huge counter costs at most the products until the power reaches 0.
        assert!(running_power(0.999, u64::MAX) < 1e-320);
        assert_eq!(running_power(0.5, 3), 0.125);
    }

    /// A first moment beyond 2^513 (finite, so it parses) is refused by name; at the bound a
    /// step from the worst state (`v = 0`, the first step's bias correction) keeps a weight
    /// at `f64::MAX` finite, while the moment near `f64::MAX` would overflow it.
    #[test]
    fn the_first_moment_bound_keeps_every_update_finite() {
        assert_eq!(FIRST_MOMENT_BOUND, 2f64.powi(513));
        let cfg = AdamConfig::with_lr(1.0);
        let fresh = Adam::new(2, cfg);
        let mut at_bound = fresh.clone();
        at_bound.m = vec![FIRST_MOMENT_BOUND, -FIRST_MOMENT_BOUND];
        assert_eq!(at_bound.check_against(2, &cfg, 0, "adam"), Ok(()));
        let mut p = vec![-f64::MAX, f64::MAX];
        let g = [0.0, 0.0]; // v stays 0: the largest update
        at_bound.step(&mut p, &g);
        assert!(p.iter().all(|x| x.is_finite()), "{p:?}");
        let mut damaged = fresh.clone();
        damaged.m = vec![0.0, -1e308];
        let e = damaged.check_against(2, &cfg, 0, "adam").unwrap_err();
        assert_eq!(e.0, "adam.m[1]");
        assert!(e.1.contains("2^513"), "{}", e.1);
        let mut nan = damaged.clone();
        nan.m[1] = f64::NAN;
        assert_eq!(nan.check_against(2, &cfg, 0, "adam").unwrap_err().0, "adam.m[1]");
        let mut p = vec![0.0, -1e300];
        damaged.step(&mut p, &[0.0, -1.0]);
        assert!(!p[1].is_finite(), "what the bound refuses: {p:?}");
    }
}
