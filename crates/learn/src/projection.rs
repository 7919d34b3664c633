//! Gradient projections for continual learning, on flat parameter vectors.
//!
//! Both functions work on the policy's parameters flattened into one vector (the MLP exposes its
//! gradient that way); they never project per tensor.
//!
//! * [`agem_project`]: A-GEM (Chaudhry et al. 2019; the paper's eq. 2-4). One reference gradient
//!   `g_ref`, computed on a random batch of the whole episodic memory. If `g . g_ref < 0`,
//!
//!   ```text
//!   g~ = g - (g . g_ref / g_ref . g_ref) g_ref          (eq. 4)
//!   ```
//!
//!   which is the closest vector to `g` (Euclidean) with `g~ . g_ref >= 0`; in fact
//!   `g~ . g_ref = 0` exactly in real arithmetic.
//!
//! * [`gem_project`]: GEM (Lopez-Paz & Ranzato 2017). One constraint per previous task `k`, with
//!   `g_k` the gradient of the loss on that task's memory. The primal problem is
//!
//!   ```text
//!   min_z 1/2 ||z - g||^2   s.t.   G z >= 0,            G = [g_1'; ...; g_t']
//!   ```
//!
//!   Its Lagrangian `1/2 ||z - g||^2 - v' G z` (v >= 0) is stationary at `z = g + G' v`, which
//!   gives the dual
//!
//!   ```text
//!   min_v 1/2 v' (G G') v + (G g)' v   s.t.   v >= 0
//!   ```
//!
//!   solved with clarabel; the projected gradient is `z = g + G' v`. Exactly as in the GEM
//!   reference code (`project2cone2`, which calls `quadprog.solve_qp(P, -Gg, I, margin)`), we
//!   implement the *margin* as a lower bound on the dual variables and the *ridge* as a diagonal
//!   term on the dual Hessian:
//!
//!   ```text
//!   min_v 1/2 v' (G G' + ridge I) v + (G g)' v   s.t.   v_k >= margin  for every k
//!   ```
//!
//!   With `margin = 0` and `ridge = 0` this is the exact projection onto the cone `{z : G z >= 0}`.
//!   A positive margin pushes `z` further inside the cone (every memory gradient contributes at
//!   least `margin * g_k`), so `g~ . g_k >= 0` still holds; this is GEM's "memory strength". The
//!   ridge only regularises a rank-deficient `G G'`; it is absolute (not scaled by `G`) as in the
//!   reference code, and it relaxes the constraints by at most `ridge * v_k`
//!   (at the optimum `G z = mu - ridge v` with the multipliers `mu >= 0`), so keep it small
//!   relative to `||g_k||^2`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};

/// Dot product of two equally long slices.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `(dot(a, b), dot(b, b))` in one pass: the same two sequential sums, bit for bit, as two
/// calls of [`dot`]. Each sum is a chain of dependent additions, so the second runs in the
/// shadow of the first (A-GEM needs `b . b` only when it projects, about a third of its
/// steps, but then costs nothing extra).
#[inline]
pub fn dot_and_square(a: &[f64], b: &[f64]) -> (f64, f64) {
    debug_assert_eq!(a.len(), b.len());
    // The starting value of `Iterator::sum` for f64, so that every bit matches `dot`.
    let zero: f64 = std::iter::empty::<f64>().sum();
    a.iter().zip(b).fold((zero, zero), |(ab, bb), (x, y)| (ab + x * y, bb + y * y))
}

/// A-GEM projection (paper eq. 4) of the flat gradient `g` against the reference gradient `g_ref`.
///
/// If `g . g_ref < 0` then `g <- g - (g . g_ref / g_ref . g_ref) g_ref` and the function returns
/// `true`; otherwise (no conflict) `g` is left untouched, bit for bit, and it returns `false`.
/// A reference gradient that is zero (or whose squared norm is not finite) never projects.
///
/// # Panics
/// In debug builds, if the lengths differ.
pub fn agem_project(g: &mut [f64], g_ref: &[f64]) -> bool {
    debug_assert_eq!(g.len(), g_ref.len(), "agem_project: length mismatch");
    let (gg_ref, rr) = dot_and_square(g, g_ref);
    // `!(x < 0)` also covers NaN: a non-finite gradient is not "conflicting".
    if gg_ref.partial_cmp(&0.0) != Some(std::cmp::Ordering::Less) {
        return false;
    }
    if rr <= 0.0 || !rr.is_finite() {
        return false;
    }
    let c = gg_ref / rr;
    for (gi, ri) in g.iter_mut().zip(g_ref) {
        *gi -= c * ri;
    }
    true
}

/// GEM projection of `g` onto the cone of the memory gradients (one row per previous task).
///
/// Returns `g` unchanged (a copy) when no constraint is violated, i.e. `g . g_k >= 0` for every
/// `k`; this is also the case for an empty `memory_grads`. Otherwise solves the dual QP described
/// in the module docs,
///
/// ```text
/// min_v 1/2 v' (G G' + ridge I) v + (G g)' v   s.t.   v >= margin,     z = g + G' v,
/// ```
///
/// with clarabel, polishes `v` by re-solving the equality system on clarabel's active set (exact
/// up to rounding; kept only if it satisfies the KKT conditions), and returns `z`.
///
/// Memory gradients that are exactly zero impose no constraint and are dropped before the solve.
///
/// # Errors
/// A length mismatch, non-finite input, a negative or non-finite `margin` or `ridge`, or a solver
/// failure (clarabel status other than solved / almost solved).
pub fn gem_project<R: AsRef<[f64]>>(
    g: &[f64],
    memory_grads: &[R],
    margin: f64,
    ridge: f64,
) -> Result<Vec<f64>, String> {
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(format!("gem_project: margin must be finite and >= 0, got {margin}"));
    }
    if !(ridge.is_finite() && ridge >= 0.0) {
        return Err(format!("gem_project: ridge must be finite and >= 0, got {ridge}"));
    }
    if g.iter().any(|x| !x.is_finite()) {
        return Err("gem_project: g is not finite".into());
    }
    let mut rows: Vec<&[f64]> = Vec::with_capacity(memory_grads.len());
    let mut violated = false;
    for (k, r) in memory_grads.iter().enumerate() {
        let r = r.as_ref();
        if r.len() != g.len() {
            return Err(format!(
                "gem_project: memory gradient {k} has length {}, g has {}",
                r.len(),
                g.len()
            ));
        }
        if r.iter().any(|x| !x.is_finite()) {
            return Err(format!("gem_project: memory gradient {k} is not finite"));
        }
        if r.iter().all(|&x| x == 0.0) {
            continue;
        }
        if dot(g, r) < 0.0 {
            violated = true;
        }
        rows.push(r);
    }
    if !violated {
        return Ok(g.to_vec());
    }

    let t = rows.len();
    // Dual Hessian P = G G' + ridge I and linear term q = G g.
    let mut p = vec![vec![0.0; t]; t];
    for i in 0..t {
        for j in i..t {
            let v = dot(rows[i], rows[j]);
            p[i][j] = v;
            p[j][i] = v;
        }
        p[i][i] += ridge;
    }
    let q: Vec<f64> = rows.iter().map(|r| dot(r, g)).collect();

    // Scaling the objective by a positive constant does not move the minimiser; it keeps
    // clarabel's data near unit size whatever the gradient magnitudes.
    let scale = (0..t).map(|i| p[i][i]).fold(0.0_f64, f64::max).max(f64::MIN_POSITIVE);
    let v = solve_dual_clarabel(&p, &q, margin, scale)?;
    let v = polish(&p, &q, margin, &v).unwrap_or(v);

    let mut z = g.to_vec();
    for (r, &vk) in rows.iter().zip(&v) {
        for (zi, ri) in z.iter_mut().zip(r.iter()) {
            *zi += vk * ri;
        }
    }
    Ok(z)
}

/// `min_v 1/2 v' P v + q' v  s.t. v >= margin` with clarabel (data divided by `scale`).
fn solve_dual_clarabel(p: &[Vec<f64>], q: &[f64], margin: f64, scale: f64) -> Result<Vec<f64>, String> {
    let t = q.len();
    // Upper triangle of P in CSC form.
    let mut colptr = Vec::with_capacity(t + 1);
    let mut rowval = Vec::with_capacity(t * (t + 1) / 2);
    let mut nzval = Vec::with_capacity(t * (t + 1) / 2);
    colptr.push(0);
    for j in 0..t {
        for (i, row) in p.iter().enumerate().take(j + 1) {
            rowval.push(i);
            nzval.push(row[j] / scale);
        }
        colptr.push(rowval.len());
    }
    let p_csc = CscMatrix::new(t, t, colptr, rowval, nzval);
    let q_s: Vec<f64> = q.iter().map(|x| x / scale).collect();
    // Clarabel: A v + s = b, s >= 0. With A = -I and b = -margin: s = v - margin >= 0.
    let a_csc = CscMatrix::new(t, t, (0..=t).collect(), (0..t).collect(), vec![-1.0; t]);
    let b = vec![-margin; t];
    let cones = [NonnegativeConeT(t)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| format!("gem_project: clarabel settings: {e}"))?;
    let mut solver = DefaultSolver::new(&p_csc, &q_s, &a_csc, &b, &cones, settings)
        .map_err(|e| format!("gem_project: clarabel setup: {e}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        s => return Err(format!("gem_project: clarabel status {s:?}")),
    }
    // Clamp tiny infeasibilities of the interior-point iterate.
    Ok(solver.solution.x.iter().map(|&x| x.max(margin)).collect())
}

/// Active-set polish: with F = {k : v_k > margin} (from the interior-point solution), solve
/// `P_FF v_F = -(q_F + margin P_F,L 1)` exactly and keep it if the KKT conditions hold
/// (`v_F >= margin`, `(P v + q)_L >= 0` up to a small tolerance).
fn polish(p: &[Vec<f64>], q: &[f64], margin: f64, v: &[f64]) -> Option<Vec<f64>> {
    let t = q.len();
    let vmax = v.iter().fold(margin.abs(), |m, &x| m.max(x.abs())).max(1.0);
    let tau = 1e-7 * vmax;
    let free: Vec<usize> = (0..t).filter(|&k| v[k] - margin > tau).collect();
    let mut out = vec![margin; t];
    if !free.is_empty() {
        let n = free.len();
        let m = nalgebra::DMatrix::from_fn(n, n, |a, b| p[free[a]][free[b]]);
        let rhs = nalgebra::DVector::from_fn(n, |a, _| {
            let i = free[a];
            let bound: f64 = (0..t).filter(|k| !free.contains(k)).map(|k| p[i][k] * margin).sum();
            -(q[i] + bound)
        });
        let sol = m.cholesky()?.solve(&rhs);
        for (a, &i) in free.iter().enumerate() {
            if !sol[a].is_finite() || sol[a] < margin {
                return None;
            }
            out[i] = sol[a];
        }
    }
    // Dual feasibility on the bound set: gradient of the objective must be >= 0 there.
    let pscale = (0..t).map(|i| p[i][i]).fold(0.0_f64, f64::max).max(f64::MIN_POSITIVE);
    for k in 0..t {
        let grad: f64 = (0..t).map(|j| p[k][j] * out[j]).sum::<f64>() + q[k];
        if !free.contains(&k) && grad < -1e-9 * pscale * vmax {
            return None;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn randvec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect()
    }

    /// A random pair with g . g_ref < 0.
    fn conflicting_pair(rng: &mut ChaCha8Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
        loop {
            let g = randvec(rng, n);
            let r = randvec(rng, n);
            if dot(&g, &r) < -0.1 {
                return (g, r);
            }
        }
    }

    #[test]
    fn dot_and_square_is_two_dots_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in [0usize, 1, 2, 7, 4609] {
            let a: Vec<f64> =
                (0..n).map(|_| rng.random_range(-1.0..1.0) * 1e3f64.powi(rng.random_range(-3..3))).collect();
            let b: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let (ab, bb) = dot_and_square(&a, &b);
            assert_eq!(
                (ab.to_bits(), bb.to_bits()),
                (dot(&a, &b).to_bits(), dot(&b, &b).to_bits()),
                "n = {n}"
            );
        }
        let z = [-0.0, -0.0];
        let (ab, bb) = dot_and_square(&z, &z);
        assert_eq!((ab.to_bits(), bb.to_bits()), (dot(&z, &z).to_bits(), dot(&z, &z).to_bits()));
    }

    #[test]
    fn agem_projects_conflicting_pair_by_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let (g0, r) = conflicting_pair(&mut rng, 57);
            let mut g = g0.clone();
            assert!(agem_project(&mut g, &r));
            assert!(dot(&g, &r) >= -1e-9, "g~ . g_ref = {}", dot(&g, &r));
            let c = dot(&g0, &r) / dot(&r, &r);
            for i in 0..g.len() {
                let expect = g0[i] - c * r[i];
                assert!((g[i] - expect).abs() <= 1e-12, "element {i}: {} vs {expect}", g[i]);
            }
            // It actually changed g.
            assert!(g.iter().zip(&g0).any(|(a, b)| a != b));
        }
    }

    #[test]
    fn agem_leaves_non_conflicting_g_bitwise() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut tested = 0;
        while tested < 20 {
            let g0 = randvec(&mut rng, 33);
            let r = randvec(&mut rng, 33);
            if dot(&g0, &r) < 0.0 {
                continue;
            }
            let mut g = g0.clone();
            assert!(!agem_project(&mut g, &r));
            assert!(g.iter().zip(&g0).all(|(a, b)| a.to_bits() == b.to_bits()));
            tested += 1;
        }
        // Orthogonal: dot exactly 0, not projected.
        let mut g = vec![1.0, 0.0];
        assert!(!agem_project(&mut g, &[0.0, 3.0]));
        assert_eq!(g, vec![1.0, 0.0]);
    }

    #[test]
    fn agem_zero_reference_never_projects() {
        let mut g = vec![1.0, -2.0, 3.0];
        assert!(!agem_project(&mut g, &[0.0, 0.0, 0.0]));
        assert_eq!(g, vec![1.0, -2.0, 3.0]);
    }

    #[test]
    fn gem_satisfies_all_constraints() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut projected_cases = 0;
        for case in 0..30 {
            let n = 40;
            let t = 2 + case % 6;
            let g = randvec(&mut rng, n);
            let mem: Vec<Vec<f64>> = (0..t).map(|_| randvec(&mut rng, n)).collect();
            let any_violated = mem.iter().any(|m| dot(&g, m) < 0.0);
            for &margin in &[0.0, 0.5] {
                let z = gem_project(&g, &mem, margin, 0.0).unwrap();
                for (k, m) in mem.iter().enumerate() {
                    assert!(
                        dot(&z, m) >= -1e-6,
                        "case {case} margin {margin}: constraint {k} violated: {}",
                        dot(&z, m)
                    );
                }
                if any_violated {
                    assert_ne!(z, g);
                    projected_cases += 1;
                }
            }
        }
        assert!(projected_cases > 10);
    }

    #[test]
    fn gem_is_the_closest_point_of_the_cone() {
        // Exact projection (margin 0, ridge 0): the KKT conditions hold, and random feasible
        // points of the cone are never closer to g.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 12;
        let t = 4;
        let mut checked = 0;
        while checked < 5 {
            let g = randvec(&mut rng, n);
            let mem: Vec<Vec<f64>> = (0..t).map(|_| randvec(&mut rng, n)).collect();
            if mem.iter().all(|m| dot(&g, m) >= 0.0) {
                continue;
            }
            let z = gem_project(&g, &mem, 0.0, 0.0).unwrap();
            let d_opt: f64 = z.iter().zip(&g).map(|(a, b)| (a - b).powi(2)).sum();
            // Perturbations of z that stay feasible are not closer.
            for _ in 0..2000 {
                let dz = randvec(&mut rng, n);
                let y: Vec<f64> = z.iter().zip(&dz).map(|(a, b)| a + 0.05 * b).collect();
                if mem.iter().all(|m| dot(&y, m) >= 0.0) {
                    let d: f64 = y.iter().zip(&g).map(|(a, b)| (a - b).powi(2)).sum();
                    assert!(d >= d_opt - 1e-9, "found closer feasible point {d} < {d_opt}");
                }
            }
            checked += 1;
        }
    }

    #[test]
    fn gem_matches_agem_with_one_memory_task() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..10 {
            let (g, r) = conflicting_pair(&mut rng, 64);
            let z = gem_project(&g, std::slice::from_ref(&r), 0.0, 0.0).unwrap();
            let mut a = g.clone();
            assert!(agem_project(&mut a, &r));
            for i in 0..g.len() {
                assert!((z[i] - a[i]).abs() <= 1e-6, "element {i}: gem {} agem {}", z[i], a[i]);
            }
        }
    }

    #[test]
    fn gem_unchanged_when_no_violation() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let g = randvec(&mut rng, 20);
        // Memory gradients built to agree with g: g + small noise, and g itself.
        let mem: Vec<Vec<f64>> = (0..4)
            .map(|_| {
                let e = randvec(&mut rng, 20);
                g.iter().zip(&e).map(|(a, b)| a + 0.1 * b).collect()
            })
            .collect();
        assert!(mem.iter().all(|m| dot(&g, m) >= 0.0));
        let z = gem_project(&g, &mem, 0.5, 1e-3).unwrap();
        assert!(z.iter().zip(&g).all(|(a, b)| a.to_bits() == b.to_bits()));
        let empty: [Vec<f64>; 0] = [];
        assert_eq!(gem_project(&g, &empty, 0.0, 0.0).unwrap(), g);
    }

    #[test]
    fn gem_handles_tiny_gradient_scales_and_duplicates() {
        // Gradients of size 1e-6 and duplicated memory rows (rank-deficient G G').
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (g, r) = conflicting_pair(&mut rng, 30);
        let g: Vec<f64> = g.iter().map(|x| x * 1e-6).collect();
        let r: Vec<f64> = r.iter().map(|x| x * 1e-6).collect();
        let z = gem_project(&g, &[r.clone(), r.clone(), vec![0.0; 30]], 0.0, 0.0).unwrap();
        assert!(dot(&z, &r) >= -1e-18);
        let mut a = g.clone();
        agem_project(&mut a, &r);
        let err: f64 = z.iter().zip(&a).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(err <= 1e-12, "max error {err}");
    }

    #[test]
    fn gem_rejects_bad_input() {
        assert!(gem_project(&[1.0, 2.0], &[vec![1.0]], 0.0, 0.0).is_err());
        assert!(gem_project(&[1.0], &[vec![f64::NAN]], 0.0, 0.0).is_err());
        assert!(gem_project(&[1.0], &[vec![-1.0]], -1.0, 0.0).is_err());
        assert!(gem_project(&[1.0], &[vec![-1.0]], 0.0, f64::INFINITY).is_err());
    }
}
