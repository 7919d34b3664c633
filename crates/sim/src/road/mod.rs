//! The reference road: a C2 spline through waypoints, re-parameterised by arc length.
//!
//! # Construction
//!
//! 1. **Spline.** The waypoints `P_0 .. P_n` get the chord-length parameter
//!    `t_0 = 0`, `t_{i+1} = t_i + |P_{i+1} - P_i|`. `x(t)` and `y(t)` are each a natural cubic
//!    spline (C2, zero second derivative at both ends) through the waypoints; on segment `i`,
//!    with `u = t - t_i`, `x(u) = a + b u + c u^2 + d u^3` (same for `y`).
//! 2. **Arc length.** `s(t) = integral_0^t sqrt(x'^2 + y'^2) dt`, evaluated per segment by
//!    composite 8-point Gauss-Legendre quadrature (error far below a micrometre).
//! 3. **Table.** Every `sample_step` metres of arc length (and at the road's end) the parameter
//!    `t(s)` is found by safeguarded Newton iteration on `s(t) - s = 0`, and the row stores
//!    position, heading `psi = atan2(y', x')` (unwrapped: continuous along the table) and the
//!    analytic signed curvature `kappa = (x' y'' - y' x'') / (x'^2 + y'^2)^(3/2)`.
//!
//! Between table rows, [`Road::sample`] interpolates every field linearly. That interpolated
//! curve *is* the road for everything downstream (projection, preview points, controllers).

pub mod centre_line;
mod config;
pub mod opendrive;
pub mod propose;
pub mod source;

pub use config::{FRICTION_RANGE, LaneSpec, RoadConfig, RoadSource, SectionConfig, check_friction};

/// The road at one arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadSample {
    /// Arc length, m.
    pub s: f64,
    pub x: f64,
    pub y: f64,
    /// Tangent heading, rad (counter-clockwise from +x).
    pub heading: f64,
    /// Signed curvature, 1/m (positive = turning left).
    pub curvature: f64,
}

impl RoadSample {
    /// Unit tangent `(cos psi, sin psi)`.
    pub fn tangent(&self) -> [f64; 2] {
        [self.heading.cos(), self.heading.sin()]
    }

    /// Unit left normal `(-sin psi, cos psi)` (the tangent turned +90 degrees).
    pub fn left_normal(&self) -> [f64; 2] {
        [-self.heading.sin(), self.heading.cos()]
    }
}

/// A named arc-length interval of the road.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    pub name: String,
    pub start: f64,
    pub end: f64,
    /// The road's relative friction on this section, when it has its own.
    pub friction: Option<f64>,
}

/// Where a point lies relative to the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the nearest road point, m.
    pub s: f64,
    /// Signed lateral error, m: positive when the point is left of the road.
    pub e_y: f64,
}

/// The road: dense arc-length table plus named sections.
#[derive(Debug, Clone)]
pub struct Road {
    samples: Vec<RoadSample>,
    step: f64,
    sections: Vec<Section>,
    /// Per table row, the drivable distance `[right, left]` of the road, m (when the road
    /// has widths).
    bounds: Option<Vec<[f64; 2]>>,
    /// The road's relative friction where no section sets its own (1: the tyres' surface).
    friction: f64,
}

/// Windowed projection searches rows in `[hint - PROJECT_BEHIND, hint + PROJECT_AHEAD]`, m.
pub const PROJECT_BEHIND: f64 = 10.0;
/// See [`PROJECT_BEHIND`].
pub const PROJECT_AHEAD: f64 = 30.0;
/// A windowed best row farther than this from the point triggers the global search, m.
pub const PROJECT_MAX_WINDOW_DISTANCE: f64 = 5.0;

impl Road {
    /// Build from a scenario's road table. Errors carry the dotted field path and a message.
    ///
    /// Checks the waypoints (`road.waypoints[i]`), the step (`road.sample_step`) and that every
    /// section satisfies `0 <= start < end <= length` (`road.sections[i].start` / `.end`).
    pub fn from_config(cfg: &RoadConfig) -> Result<Road, (String, String)> {
        validate_step(cfg.sample_step)?;
        validate_waypoints(&cfg.waypoints)?;
        let mut road =
            Road::build(&cfg.waypoints, cfg.sample_step).map_err(|m| ("road.waypoints".to_string(), m))?;
        let length = road.length();
        for (i, sc) in cfg.sections.iter().enumerate() {
            if !(sc.start.is_finite() && sc.start >= 0.0) {
                return Err((
                    format!("road.sections[{i}].start"),
                    format!("{} must be a finite value >= 0 m", sc.start),
                ));
            }
            if !(sc.end.is_finite() && sc.end > sc.start) {
                return Err((
                    format!("road.sections[{i}].end"),
                    format!("{} must be finite and greater than start {}", sc.end, sc.start),
                ));
            }
            if sc.end > length + 1e-9 {
                return Err((
                    format!("road.sections[{i}].end"),
                    format!("{} m is beyond road length {length:.3} m", sc.end),
                ));
            }
            road.sections.push(Section {
                name: sc.name.clone(),
                start: sc.start,
                end: sc.end,
                friction: sc.friction,
            });
        }
        road.friction = cfg.friction.unwrap_or(1.0);
        if let Some(widths) = &cfg.widths {
            validate_widths(widths, cfg.waypoints.len())?;
            let knots = Spline::natural(&cfg.waypoints).knot_arc_lengths();
            road.bounds =
                Some(road.samples.iter().map(|row| interpolate_at(&knots, widths, row.s)).collect());
        }
        Ok(road)
    }

    /// The road's relative friction at arc length `s`: that of the first section with its own
    /// `friction` that holds `s` (`start <= s < end`), else the road's.
    pub fn friction_at(&self, s: f64) -> f64 {
        self.sections
            .iter()
            .find_map(|sec| sec.friction.filter(|_| sec.start <= s && s < sec.end))
            .unwrap_or(self.friction)
    }

    /// `true` when the friction is 1 everywhere (the tyres' own surface).
    pub fn has_uniform_unit_friction(&self) -> bool {
        self.friction == 1.0 && self.sections.iter().all(|s| s.friction.is_none_or(|f| f == 1.0))
    }

    /// The drivable distance `[right, left]` of the road at `s`, m, linear between table rows;
    /// `None` when the road has no widths.
    pub fn drivable(&self, s: f64) -> Option<[f64; 2]> {
        let bounds = self.bounds.as_ref()?;
        let (k, f) = self.locate(s);
        let (a, b) = (bounds[k], bounds[k + 1]);
        Some([(1.0 - f) * a[0] + f * b[0], (1.0 - f) * a[1] + f * b[1]])
    }

    /// Build from waypoints alone (no sections), spacing `sample_step` metres.
    ///
    /// Errors (as `"field: message"`): fewer than 4 waypoints, a non-finite coordinate, a
    /// waypoint repeating its predecessor, a non-positive step, or a spline with a cusp.
    pub fn from_waypoints(waypoints: &[[f64; 2]], sample_step: f64) -> Result<Road, String> {
        validate_step(sample_step)
            .and_then(|()| validate_waypoints(waypoints))
            .map_err(|(field, msg)| format!("{field}: {msg}"))?;
        Road::build(waypoints, sample_step).map_err(|m| format!("road.waypoints: {m}"))
    }

    /// Spline the (validated) waypoints and tabulate them by arc length.
    fn build(waypoints: &[[f64; 2]], step: f64) -> Result<Road, String> {
        let spline = Spline::natural(waypoints);
        let samples = spline.tabulate(step)?;
        Ok(Road { samples, step, sections: Vec::new(), bounds: None, friction: 1.0 })
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        self.samples.last().map_or(0.0, |r| r.s)
    }

    /// The table interval holding `s` (clamped to [0, length]): row index `k` (so the interval
    /// is rows `k`, `k + 1`) and the fraction `f = (s - s_k) / (s_{k+1} - s_k)` in [0, 1].
    fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.samples.len();
        let s = s.clamp(0.0, self.length());
        let k = ((s / self.step).floor().max(0.0) as usize).min(n - 2);
        let (a, b) = (self.samples[k].s, self.samples[k + 1].s);
        (k, ((s - a) / (b - a)).clamp(0.0, 1.0))
    }

    /// The road at arc length `s` (clamped to [0, length]), interpolated between table rows.
    ///
    /// Every field is linear between rows `k`, `k+1`: `q(s) = (1 - f) q_k + f q_{k+1}`.
    pub fn sample(&self, s: f64) -> RoadSample {
        let (k, f) = self.locate(s);
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        // (1 - f) p + f q is exact at both rows (f = 0 and f = 1).
        let lerp = |p: f64, q: f64| (1.0 - f) * p + f * q;
        RoadSample {
            s: lerp(a.s, b.s),
            x: lerp(a.x, b.x),
            y: lerp(a.y, b.y),
            heading: lerp(a.heading, b.heading),
            curvature: lerp(a.curvature, b.curvature),
        }
    }

    /// Nearest road point to (x, y). With `hint` (the previous s) the search is windowed
    /// around it, with a global fallback when the window's best point is not a true minimum.
    ///
    /// Algorithm:
    /// 1. **Coarse.** The nearest table row: with a hint, among rows with
    ///    `s in [hint - 10 m, hint + 30 m]`; the search becomes global (all rows) when there is no
    ///    hint, when the best row lies on the window's edge (the distance was still falling) or
    ///    when it is farther than 5 m from the point.
    /// 2. **Fine.** On the interpolated road (see [`Road::sample`]) the foot point is where the
    ///    offset is perpendicular to the tangent:
    ///    `f(s) = (p - r(s)) . t(s) = 0`, `t = (cos psi, sin psi)`. Its derivative on a table
    ///    interval is `f'(s) = -r'(s) . t(s) + psi'(s) (p - r(s)) . n(s)` with the left normal
    ///    `n = (-sin psi, cos psi)`. The root is bracketed by the coarse row's neighbours and
    ///    found by Newton iteration safeguarded by bisection (to 1e-10 m). A point beyond
    ///    either end of the road projects onto that end.
    /// 3. **Lateral error.** `e_y = (p - r(s)) . n(s)`, the cross product `t x (p - r)`:
    ///    positive to the left.
    pub fn project(&self, x: f64, y: f64, hint: Option<f64>) -> Projection {
        let p = [x, y];
        let k = match hint {
            Some(h) if h.is_finite() => {
                self.nearest_row_windowed(p, h).unwrap_or_else(|| self.nearest_row_global(p))
            }
            _ => self.nearest_row_global(p),
        };
        let s = self.refine_foot(p, k);
        let r = self.sample(s);
        let n = r.left_normal();
        Projection { s, e_y: (x - r.x) * n[0] + (y - r.y) * n[1] }
    }

    /// Squared distance from `p` to table row `i`.
    fn row_dist2(&self, p: [f64; 2], i: usize) -> f64 {
        let r = &self.samples[i];
        (p[0] - r.x).powi(2) + (p[1] - r.y).powi(2)
    }

    /// Index of the nearest row among `lo..=hi` (the first of equally near ones, by
    /// `total_cmp`; each distance computed once).
    fn nearest_row_in(&self, p: [f64; 2], lo: usize, hi: usize) -> usize {
        let mut best = (lo, self.row_dist2(p, lo));
        for i in lo + 1..=hi {
            let d = self.row_dist2(p, i);
            if d.total_cmp(&best.1).is_lt() {
                best = (i, d);
            }
        }
        best.0
    }

    /// Nearest row of the whole table.
    fn nearest_row_global(&self, p: [f64; 2]) -> usize {
        self.nearest_row_in(p, 0, self.samples.len() - 1)
    }

    /// Nearest row within the window around `hint`, or `None` when it is not trustworthy (on
    /// an interior edge of the window, or farther than [`PROJECT_MAX_WINDOW_DISTANCE`]).
    fn nearest_row_windowed(&self, p: [f64; 2], hint: f64) -> Option<usize> {
        let last = self.samples.len() - 1;
        let lo = self.locate(hint - PROJECT_BEHIND).0;
        let hi = (self.locate(hint + PROJECT_AHEAD).0 + 1).min(last);
        let best = self.nearest_row_in(p, lo, hi);
        let on_edge = (best == lo && lo > 0) || (best == hi && hi < last);
        let too_far = self.row_dist2(p, best) > PROJECT_MAX_WINDOW_DISTANCE.powi(2);
        (!on_edge && !too_far).then_some(best)
    }

    /// Perpendicularity residual `f(s) = (p - r(s)) . t(s)` and its derivative `f'(s)`.
    fn foot_residual(&self, p: [f64; 2], s: f64) -> (f64, f64) {
        let (k, _) = self.locate(s);
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        let ds = b.s - a.s;
        let r = self.sample(s);
        let (t, n) = (r.tangent(), r.left_normal());
        let d = [p[0] - r.x, p[1] - r.y];
        let dr = [(b.x - a.x) / ds, (b.y - a.y) / ds];
        let dpsi = (b.heading - a.heading) / ds;
        let f = d[0] * t[0] + d[1] * t[1];
        let fp = -(dr[0] * t[0] + dr[1] * t[1]) + dpsi * (d[0] * n[0] + d[1] * n[1]);
        (f, fp)
    }

    /// Arc length of the foot point near row `k`: root of `f(s)` on `[s_{k-1}, s_{k+1}]`.
    fn refine_foot(&self, p: [f64; 2], k: usize) -> f64 {
        let last = self.samples.len() - 1;
        let nodes = [k.saturating_sub(1), k, (k + 1).min(last)].map(|i| self.samples[i].s);
        let fs = nodes.map(|s| self.foot_residual(p, s).0);
        // f > 0: the foot lies ahead of s; f < 0: behind it. Find a sign change.
        if fs[0] >= 0.0 && fs[1] <= 0.0 {
            self.newton_bracketed(p, nodes[0], nodes[1])
        } else if fs[1] >= 0.0 && fs[2] <= 0.0 {
            self.newton_bracketed(p, nodes[1], nodes[2])
        } else if fs[0] < 0.0 {
            nodes[0] // behind the start of the bracket (the road's start)
        } else {
            nodes[2] // ahead of the end of the bracket (the road's end)
        }
    }

    /// Newton iteration on `f(s) = 0` kept inside the bracket `[lo, hi]` with
    /// `f(lo) >= 0 >= f(hi)`; a step leaving the bracket is replaced by bisection.
    fn newton_bracketed(&self, p: [f64; 2], mut lo: f64, mut hi: f64) -> f64 {
        let mut s = 0.5 * (lo + hi);
        for _ in 0..60 {
            let (f, fp) = self.foot_residual(p, s);
            if f > 0.0 {
                lo = s;
            } else {
                hi = s;
            }
            let newton = s - f / fp;
            let next = if fp < 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
            let done = (next - s).abs() < 1e-10 || hi - lo < 1e-10;
            s = next;
            if done {
                break;
            }
        }
        s
    }

    /// All named sections.
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }

    /// The section with this name.
    pub fn section(&self, name: &str) -> Option<&Section> {
        self.sections.iter().find(|s| s.name == name)
    }

    /// Smallest |radius| = 1/|curvature| on [start, end], m (infinite on a straight).
    ///
    /// `R_min = 1 / max |kappa|` over the table rows inside the range and the interpolated
    /// samples at both ends (curvature is linear between rows, so this is exact for the table).
    pub fn min_radius(&self, start: f64, end: f64) -> f64 {
        let (lo, hi) = (start.min(end), start.max(end));
        let ends = [self.sample(lo).curvature, self.sample(hi).curvature];
        let inside = self.samples.iter().filter(|r| r.s >= lo && r.s <= hi).map(|r| r.curvature);
        let kappa = ends.into_iter().chain(inside).fold(0.0_f64, |m, k| m.max(k.abs()));
        if kappa > 0.0 { 1.0 / kappa } else { f64::INFINITY }
    }

    /// The dense table (spacing [`Road::step`]).
    pub fn samples(&self) -> &[RoadSample] {
        &self.samples
    }

    /// Table spacing, m.
    pub fn step(&self) -> f64 {
        self.step
    }
}

/// `sample_step` must be finite and positive.
fn validate_step(step: f64) -> Result<(), (String, String)> {
    if step.is_finite() && step > 0.0 {
        Ok(())
    } else {
        Err(("road.sample_step".into(), format!("{step} must be a finite value > 0 m")))
    }
}

/// One `[right, left]` pair per waypoint, each finite and in `[0, 1000]` m.
fn validate_widths(widths: &[[f64; 2]], waypoints: usize) -> Result<(), (String, String)> {
    if widths.len() != waypoints {
        return Err(("road.widths".into(), format!("{} entries for {waypoints} waypoints", widths.len())));
    }
    for (i, w) in widths.iter().enumerate() {
        if !w.iter().all(|v| v.is_finite() && (0.0..=1000.0).contains(v)) {
            return Err((format!("road.widths[{i}]"), format!("{w:?}: each width must be in [0, 1000] m")));
        }
    }
    Ok(())
}

/// `values` (one per knot at arc lengths `knots`, increasing) linearly interpolated at `s`,
/// held constant beyond both ends.
fn interpolate_at(knots: &[f64], values: &[[f64; 2]], s: f64) -> [f64; 2] {
    let i = knots.partition_point(|k| *k <= s);
    if i == 0 {
        return values[0];
    }
    if i >= knots.len() {
        return values[knots.len() - 1];
    }
    let (k0, k1) = (knots[i - 1], knots[i]);
    let f = if k1 > k0 { (s - k0) / (k1 - k0) } else { 0.0 };
    let (a, b) = (values[i - 1], values[i]);
    [(1.0 - f) * a[0] + f * b[0], (1.0 - f) * a[1] + f * b[1]]
}

/// Largest waypoint coordinate magnitude, m (a road within 1000 km of the origin).
pub const MAX_COORDINATE: f64 = 1e6;
/// Most rows of the arc-length table (the road length over `sample_step`).
pub const MAX_TABLE_ROWS: f64 = 2e6;

/// At least 4 waypoints, all finite and within [`MAX_COORDINATE`] of the origin, none
/// repeating its predecessor (closer than 1 um).
pub fn validate_waypoints(w: &[[f64; 2]]) -> Result<(), (String, String)> {
    if w.len() < 4 {
        return Err(("road.waypoints".into(), format!("needs at least 4 waypoints, got {}", w.len())));
    }
    for (i, p) in w.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err((format!("road.waypoints[{i}]"), "must be finite".into()));
        }
        if p[0].abs() > MAX_COORDINATE || p[1].abs() > MAX_COORDINATE {
            return Err((
                format!("road.waypoints[{i}]"),
                format!("[{:e}, {:e}] is farther than {MAX_COORDINATE:e} m from the origin", p[0], p[1]),
            ));
        }
        if i > 0 && dist(w[i - 1], *p) <= 1e-6 {
            return Err((format!("road.waypoints[{i}]"), "repeats the previous waypoint".into()));
        }
    }
    Ok(())
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// 8-point Gauss-Legendre nodes on [-1, 1] (positive half; the rule is symmetric).
const GL_NODES: [f64; 4] =
    [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
/// Weights matching [`GL_NODES`].
const GL_WEIGHTS: [f64; 4] =
    [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
/// Sub-intervals of the composite quadrature over one (part of a) spline segment.
const GL_PIECES: usize = 4;

/// One cubic piece `q(u) = c0 + c1 u + c2 u^2 + c3 u^3`, `u in [0, h]`, per coordinate.
#[derive(Debug, Clone, Copy)]
struct Segment {
    h: f64,
    x: [f64; 4],
    y: [f64; 4],
}

/// Value, first and second derivative of a cubic at `u`.
fn cubic(c: &[f64; 4], u: f64) -> (f64, f64, f64) {
    (
        c[0] + u * (c[1] + u * (c[2] + u * c[3])),
        c[1] + u * (2.0 * c[2] + 3.0 * u * c[3]),
        2.0 * c[2] + 6.0 * u * c[3],
    )
}

impl Segment {
    /// Speed `|r'(u)| = sqrt(x'^2 + y'^2)` (ds/dt).
    fn speed(&self, u: f64) -> f64 {
        cubic(&self.x, u).1.hypot(cubic(&self.y, u).1)
    }

    /// Arc length from the segment start to `u`: composite Gauss-Legendre of `|r'|`.
    fn arc_length(&self, u: f64) -> f64 {
        let piece = u / GL_PIECES as f64;
        let half = 0.5 * piece;
        (0..GL_PIECES)
            .map(|j| {
                let mid = (j as f64 + 0.5) * piece;
                GL_NODES
                    .iter()
                    .zip(GL_WEIGHTS)
                    .map(|(&x, w)| w * (self.speed(mid - half * x) + self.speed(mid + half * x)))
                    .sum::<f64>()
                    * half
            })
            .sum()
    }

    /// The parameter `u` with `arc_length(u) = target` (`0 <= target <= arc_length(h)`):
    /// Newton `u <- u - (arc_length(u) - target) / |r'(u)|`, safeguarded by bisection.
    fn param_at(&self, target: f64, guess: f64) -> f64 {
        let (mut lo, mut hi) = (0.0, self.h);
        let mut u = guess.clamp(lo, hi);
        for _ in 0..60 {
            let g = self.arc_length(u) - target;
            if g < 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            let speed = self.speed(u);
            let newton = u - g / speed;
            let next = if speed > 0.0 && newton >= lo && newton <= hi { newton } else { 0.5 * (lo + hi) };
            let done = (next - u).abs() < 1e-13 * self.h.max(1.0) || g.abs() < 1e-12;
            u = next;
            if done {
                break;
            }
        }
        u
    }

    /// Table row at `u`: position, raw heading `atan2(y', x')` and curvature
    /// `(x' y'' - y' x'') / (x'^2 + y'^2)^(3/2)`.
    fn row(&self, s: f64, u: f64) -> RoadSample {
        let (x, dx, ddx) = cubic(&self.x, u);
        let (y, dy, ddy) = cubic(&self.y, u);
        RoadSample {
            s,
            x,
            y,
            heading: dy.atan2(dx),
            curvature: (dx * ddy - dy * ddx) / (dx * dx + dy * dy).powf(1.5),
        }
    }
}

/// Natural cubic spline `(x(t), y(t))` with chord-length knots.
#[derive(Debug, Clone)]
struct Spline {
    segments: Vec<Segment>,
}

/// Second derivatives `M_i` of the natural cubic spline through `(t_i, v_i)`: `M_0 = M_n = 0`
/// and, for interior knots, `h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1}
/// = 6 ((v_{i+1} - v_i) / h_i - (v_i - v_{i-1}) / h_{i-1})`, solved by the Thomas algorithm.
fn natural_second_derivatives(h: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len() - 1;
    let mut m = vec![0.0; n + 1];
    if n < 2 {
        return m;
    }
    // Forward sweep over interior unknowns 1..n-1 (diag, rhs modified in place).
    let mut diag = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for i in 1..n {
        diag[i] = 2.0 * (h[i - 1] + h[i]);
        rhs[i] = 6.0 * ((v[i + 1] - v[i]) / h[i] - (v[i] - v[i - 1]) / h[i - 1]);
        if i > 1 {
            let w = h[i - 1] / diag[i - 1];
            diag[i] -= w * h[i - 1];
            rhs[i] -= w * rhs[i - 1];
        }
    }
    for i in (1..n).rev() {
        let upper = if i + 1 < n { h[i] * m[i + 1] } else { 0.0 };
        m[i] = (rhs[i] - upper) / diag[i];
    }
    m
}

/// Cubic coefficients on one segment from end values and second derivatives:
/// `c0 = v_i`, `c1 = (v_{i+1} - v_i)/h - h (2 M_i + M_{i+1})/6`, `c2 = M_i/2`,
/// `c3 = (M_{i+1} - M_i)/(6 h)`.
fn cubic_coefficients(h: f64, v0: f64, v1: f64, m0: f64, m1: f64) -> [f64; 4] {
    [v0, (v1 - v0) / h - h * (2.0 * m0 + m1) / 6.0, 0.5 * m0, (m1 - m0) / (6.0 * h)]
}

impl Spline {
    /// The natural spline through validated waypoints (>= 4, no repeats).
    fn natural(w: &[[f64; 2]]) -> Spline {
        let h: Vec<f64> = w.windows(2).map(|p| dist(p[0], p[1])).collect();
        let xs: Vec<f64> = w.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = w.iter().map(|p| p[1]).collect();
        let (mx, my) = (natural_second_derivatives(&h, &xs), natural_second_derivatives(&h, &ys));
        let segments = (0..h.len())
            .map(|i| Segment {
                h: h[i],
                x: cubic_coefficients(h[i], xs[i], xs[i + 1], mx[i], mx[i + 1]),
                y: cubic_coefficients(h[i], ys[i], ys[i + 1], my[i], my[i + 1]),
            })
            .collect();
        Spline { segments }
    }

    /// Arc length at each waypoint (knot): `0, L_0, L_0 + L_1, ..`, with `L_i` the segment
    /// lengths by the same quadrature as [`Spline::tabulate`].
    fn knot_arc_lengths(&self) -> Vec<f64> {
        let mut s = 0.0;
        std::iter::once(0.0)
            .chain(self.segments.iter().map(|g| {
                s += g.arc_length(g.h);
                s
            }))
            .collect()
    }

    /// Rows every `step` of arc length, plus one at the very end; heading unwrapped.
    fn tabulate(&self, step: f64) -> Result<Vec<RoadSample>, String> {
        let seg_len: Vec<f64> = self.segments.iter().map(|g| g.arc_length(g.h)).collect();
        let total: f64 = seg_len.iter().sum();
        if !(total.is_finite() && total / step <= MAX_TABLE_ROWS) {
            return Err(format!(
                "a road of {total:.6e} m sampled every {step} m needs more than \
                 {MAX_TABLE_ROWS:e} table rows; shorten the road or raise road.sample_step"
            ));
        }
        let mut rows: Vec<RoadSample> = Vec::with_capacity((total / step) as usize + 2);
        let (mut seg, mut seg_start, mut u) = (0, 0.0, 0.0);
        let mut k = 0usize;
        loop {
            let s = (k as f64 * step).min(total);
            // Drop a last regular row that would sit (almost) on the end row.
            if s < total && total - s < 1e-3 * step && k > 0 {
                k += 1;
                continue;
            }
            while seg + 1 < self.segments.len() && s > seg_start + seg_len[seg] {
                seg_start += seg_len[seg];
                seg += 1;
                u = 0.0;
            }
            let g = &self.segments[seg];
            let target = (s - seg_start).clamp(0.0, seg_len[seg]);
            u = g.param_at(target, u + (target - g.arc_length(u)).max(0.0));
            let mut row = g.row(s, u);
            if let Some(prev) = rows.last() {
                row.heading = prev.heading + wrap_angle(row.heading - prev.heading);
            }
            if !(row.x.is_finite() && row.y.is_finite() && row.curvature.is_finite()) {
                return Err(format!(
                    "the spline has a cusp near s = {s:.3} m \
                     (segment {seg}); spread the waypoints out"
                ));
            }
            rows.push(row);
            if s >= total {
                break;
            }
            k += 1;
        }
        Ok(rows)
    }
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut w = a % two_pi;
    if w > std::f64::consts::PI {
        w -= two_pi;
    } else if w <= -std::f64::consts::PI {
        w += two_pi;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::SectionConfig;
    use rand::{RngExt, SeedableRng};
    use std::f64::consts::PI;

    const R: f64 = 50.0;

    /// Waypoints every 10 degrees on 3/4 of a circle of radius `R` centred at the origin,
    /// counter-clockwise (`ccw`) or clockwise.
    fn circle(ccw: bool) -> Vec<[f64; 2]> {
        let sign = if ccw { 1.0 } else { -1.0 };
        (0..=27)
            .map(|i| {
                let a = sign * (i as f64 * 10.0).to_radians();
                [R * a.cos(), R * a.sin()]
            })
            .collect()
    }

    fn paper_road() -> Road {
        Road::from_config(&crate::testing::paper().road).expect("paper road builds")
    }

    /// Largest relative curvature error to `expected` in the middle 60 % of the road.
    fn interior_curvature_error(road: &Road, expected: f64) -> f64 {
        let l = road.length();
        road.samples()
            .iter()
            .filter(|r| r.s > 0.2 * l && r.s < 0.8 * l)
            .map(|r| (r.curvature - expected).abs() / expected.abs())
            .fold(0.0, f64::max)
    }

    /// The friction at s is the first section's that holds s and sets one, else the road's.
    #[test]
    fn friction_is_the_sections_else_the_roads() {
        let mut cfg = crate::testing::paper().road;
        assert_eq!(Road::from_config(&cfg).unwrap().friction_at(100.0), 1.0);
        assert!(Road::from_config(&cfg).unwrap().has_uniform_unit_friction());
        cfg.friction = Some(0.8);
        cfg.sections[1].friction = Some(0.6);
        let (s2_start, s2_end) = (cfg.sections[1].start, cfg.sections[1].end);
        let road = Road::from_config(&cfg).unwrap();
        assert_eq!(road.friction_at(10.0), 0.8);
        assert_eq!(road.friction_at(s2_start), 0.6);
        assert_eq!(road.friction_at(0.5 * (s2_start + s2_end)), 0.6);
        assert_eq!(road.friction_at(s2_end), 0.8, "sections are [start, end)");
        assert!(!road.has_uniform_unit_friction());
    }

    #[test]
    fn circle_arc_length_matches_r_theta() {
        let road = Road::from_waypoints(&circle(true), 0.1).unwrap();
        let exact = R * 1.5 * PI;
        let rel = (road.length() - exact).abs() / exact;
        eprintln!("circle length {} vs {exact}: rel err {rel:e}", road.length());
        assert!(rel < 1e-3, "relative arc-length error {rel}");
    }

    #[test]
    fn circle_curvature_has_radius_and_sign() {
        let ccw = Road::from_waypoints(&circle(true), 0.1).unwrap();
        let cw = Road::from_waypoints(&circle(false), 0.1).unwrap();
        let e_ccw = interior_curvature_error(&ccw, 1.0 / R);
        let e_cw = interior_curvature_error(&cw, -1.0 / R);
        eprintln!("interior curvature rel err: ccw {e_ccw:e}, cw {e_cw:e}");
        assert!(e_ccw < 0.01, "ccw curvature error {e_ccw}");
        assert!(e_cw < 0.01, "cw curvature error {e_cw}");
        assert!(ccw.sample(0.5 * ccw.length()).curvature > 0.0);
        assert!(cw.sample(0.5 * cw.length()).curvature < 0.0);
    }

    #[test]
    fn table_is_uniform_and_heading_continuous() {
        let road = Road::from_waypoints(&circle(true), 0.1).unwrap();
        let rows = road.samples();
        for w in rows.windows(2) {
            let ds = w[1].s - w[0].s;
            assert!(ds > 0.0 && ds <= 0.1 * 1.001 + 1e-12, "spacing {ds}");
            // Heading change over one row is curvature * ds, never a 2 pi jump.
            assert!((w[1].heading - w[0].heading).abs() < 0.01);
        }
        // Unwrapped: over the 3/4 turn the heading grows by about 3 pi / 2 (less a little at
        // the natural ends, where curvature goes to zero); wrapped it would jump by -2 pi.
        let turn = rows.last().unwrap().heading - rows[0].heading;
        assert!(turn > 1.4 * PI && turn < 1.5 * PI, "total turn {turn}");
        // In the interior the heading is the circle's tangent, atan2(y, x) + pi / 2.
        for r in rows.iter().filter(|r| r.s > 50.0 && r.s < 185.0) {
            let tangent = r.y.atan2(r.x) + 0.5 * PI;
            assert!(wrap_angle(r.heading - tangent).abs() < 1e-3, "heading at s={}", r.s);
            assert!((r.x.hypot(r.y) - R).abs() < 1e-3, "radius at s={}", r.s);
        }
    }

    #[test]
    fn sample_clamps_and_interpolates() {
        let road = Road::from_waypoints(&circle(true), 0.1).unwrap();
        assert_eq!(road.sample(-5.0), road.samples()[0]);
        assert_eq!(road.sample(1e9), *road.samples().last().unwrap());
        let (a, b) = (road.samples()[10], road.samples()[11]);
        let mid = road.sample(0.5 * (a.s + b.s));
        assert!((mid.x - 0.5 * (a.x + b.x)).abs() < 1e-12);
        assert!((mid.heading - 0.5 * (a.heading + b.heading)).abs() < 1e-12);
    }

    #[test]
    fn projection_round_trip_on_paper_road() {
        let road = paper_road();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (mut worst_s, mut worst_e, mut worst_agree) = (0.0_f64, 0.0_f64, 0.0_f64);
        for _ in 0..2000 {
            let s = road.length() * rng.random::<f64>();
            let n = 6.0 * rng.random::<f64>() - 3.0;
            let hint = s + 4.0 * rng.random::<f64>() - 2.0;
            let r = road.sample(s);
            let nrm = r.left_normal();
            let (x, y) = (r.x + n * nrm[0], r.y + n * nrm[1]);
            let windowed = road.project(x, y, Some(hint));
            let global = road.project(x, y, None);
            worst_s = worst_s.max((windowed.s - s).abs());
            worst_e = worst_e.max((windowed.e_y - n).abs());
            worst_agree =
                worst_agree.max((windowed.s - global.s).abs()).max((windowed.e_y - global.e_y).abs());
            assert!((windowed.s - s).abs() < 1e-3, "s {s} n {n}: got {windowed:?}");
            assert!((windowed.e_y - n).abs() < 1e-3, "s {s} n {n}: got {windowed:?}");
            assert!((global.s - windowed.s).abs() < 1e-6, "{global:?} vs {windowed:?}");
            assert!((global.e_y - windowed.e_y).abs() < 1e-6);
        }
        eprintln!("projection: max |ds| {worst_s:e}, max |de_y| {worst_e:e}, agree {worst_agree:e}");
    }

    #[test]
    fn projection_with_stale_hint_falls_back_to_global() {
        let road = paper_road();
        let r = road.sample(600.0);
        let p = road.project(r.x, r.y, Some(100.0));
        assert!((p.s - 600.0).abs() < 1e-6, "{p:?}");
        assert!(p.e_y.abs() < 1e-6);
    }

    #[test]
    fn nearest_row_is_the_first_minimum() {
        // The circle's centre is equidistant from every row: the first of the range wins.
        let road = Road::from_waypoints(&circle(true), 0.1).unwrap();
        let reference = |p: [f64; 2], lo: usize, hi: usize| {
            (lo..=hi).min_by(|&i, &j| road.row_dist2(p, i).total_cmp(&road.row_dist2(p, j))).unwrap_or(lo)
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let last = road.samples.len() - 1;
        for _ in 0..200 {
            let p = [rng.random_range(-80.0..80.0), rng.random_range(-80.0..80.0)];
            let lo = rng.random_range(0..last);
            let hi = rng.random_range(lo..=last);
            assert_eq!(road.nearest_row_in(p, lo, hi), reference(p, lo, hi));
        }
        assert_eq!(road.nearest_row_in([0.0, 0.0], 7, last), reference([0.0, 0.0], 7, last));
    }

    #[test]
    fn straight_road_lateral_error_sign() {
        let road = Road::from_waypoints(&[[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]], 0.1).unwrap();
        assert!((road.length() - 30.0).abs() < 1e-9);
        assert_eq!(road.min_radius(0.0, 30.0), f64::INFINITY);
        let left = road.project(12.34, 2.0, Some(12.0));
        assert!((left.s - 12.34).abs() < 1e-9 && (left.e_y - 2.0).abs() < 1e-9, "{left:?}");
        let right = road.project(12.34, -1.5, None);
        assert!((right.e_y + 1.5).abs() < 1e-9, "{right:?}");
        // Beyond the ends: clamped to the end points.
        assert_eq!(road.project(-3.0, 1.0, None).s, 0.0);
        assert_eq!(road.project(40.0, 1.0, Some(29.0)).s, 30.0);
        // Driving in -x: left is -y.
        let back = Road::from_waypoints(&[[30.0, 0.0], [20.0, 0.0], [10.0, 0.0], [0.0, 0.0]], 0.1).unwrap();
        assert!(back.project(15.0, -1.0, None).e_y > 0.0);
    }

    /// Min radius of a named section of the paper road, printing where it occurs.
    fn section_min_radius(road: &Road, name: &str) -> f64 {
        let sec = road.section(name).unwrap_or_else(|| panic!("section {name}"));
        let r = road.min_radius(sec.start, sec.end);
        let tightest = road
            .samples()
            .iter()
            .filter(|row| row.s >= sec.start && row.s <= sec.end)
            .max_by(|a, b| a.curvature.abs().total_cmp(&b.curvature.abs()))
            .expect("section has rows");
        eprintln!(
            "{name}: min radius {r:.2} m at s = {:.1} m ({:.2}, {:.2})",
            tightest.s, tightest.x, tightest.y
        );
        r
    }

    #[test]
    fn paper_road_length_and_sections() {
        let road = paper_road();
        eprintln!("paper road length {:.2} m", road.length());
        assert!(road.length() >= 1000.0, "length {}", road.length());
        let names: Vec<&str> = road.sections().iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["S1", "S2", "S3"]);
        for s in road.sections() {
            assert!(0.0 <= s.start && s.start < s.end && s.end <= road.length(), "{s:?}");
        }
        // S1, the test section, holds the tightest turn of the road.
        let r1 = section_min_radius(&road, "S1");
        assert!(r1 < section_min_radius(&road, "S2"));
        assert!(r1 < section_min_radius(&road, "S3"));
    }

    /// The design targets of DESIGN.md section 2: S1 holds a ~15 m turn, S2 and S3 are gentler
    /// (S2 >= 25 m everywhere; S3 has one ~19 m hairpin so that the fastest runs can fail).
    #[test]
    fn paper_road_meets_its_radius_design() {
        let road = paper_road();
        let r1 = section_min_radius(&road, "S1");
        let r2 = section_min_radius(&road, "S2");
        let r3 = section_min_radius(&road, "S3");
        assert!((13.0..=17.0).contains(&r1), "S1 min radius {r1}");
        assert!(r2 >= 25.0, "S2 min radius {r2}");
        assert!((17.0..25.0).contains(&r3), "S3 min radius {r3}");
    }

    #[test]
    fn too_few_waypoints_is_an_error() {
        let err = Road::from_waypoints(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 0.1).unwrap_err();
        assert!(err.contains("at least 4"), "{err}");
        let mut cfg = crate::testing::paper().road;
        cfg.waypoints.truncate(3);
        let (field, _) = Road::from_config(&cfg).unwrap_err();
        assert_eq!(field, "road.waypoints");
    }

    #[test]
    fn repeated_or_non_finite_waypoints_are_errors() {
        let w = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [3.0, 0.0]];
        let err = Road::from_waypoints(&w, 0.1).unwrap_err();
        assert!(err.contains("road.waypoints[2]") && err.contains("repeats"), "{err}");
        let w = [[0.0, 0.0], [1.0, f64::NAN], [2.0, 0.0], [3.0, 0.0]];
        let err = Road::from_waypoints(&w, 0.1).unwrap_err();
        assert!(err.contains("road.waypoints[1]") && err.contains("finite"), "{err}");
        let w = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]];
        assert!(Road::from_waypoints(&w, 0.0).unwrap_err().contains("sample_step"));
    }

    #[test]
    fn section_beyond_road_end_names_its_field() {
        let mut cfg = crate::testing::paper().road;
        cfg.sections.push(SectionConfig { name: "far".into(), start: 10.0, end: 1e6, friction: None });
        let i = cfg.sections.len() - 1;
        let (field, msg) = Road::from_config(&cfg).unwrap_err();
        assert_eq!(field, format!("road.sections[{i}].end"));
        assert!(msg.contains("beyond road length"), "{msg}");
    }
}
