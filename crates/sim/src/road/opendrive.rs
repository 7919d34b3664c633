//! OpenDRIVE (`.xodr`) road reader: the centre line of one lane of one road, or of a route of
//! linked roads, sampled as points for the caller's spline.
//!
//! Supported: the `planView` geometries of OpenDRIVE 1.4-1.8, `lanes/laneOffset`,
//! `laneSection`s with `width` records, and `link/predecessor|successor` between roads.
//! Ignored: elevation, superelevation, `rule` (right-hand traffic is assumed), objects, signals.
//! Every failure is an [`OpenDriveError`] that names the file, the line and column, the element
//! (`road id="1" / planView / geometry[3]`) and, where it applies, the attribute; nothing panics.
//!
//! # Reference line
//!
//! A `geometry` record has a start `s0`, start point `(x0, y0)`, start heading `h` and length
//! `L`; at `ds = s - s0` in `[0, L]`, with the start tangent `T = (cos h, sin h)` and the left
//! normal `N = (-sin h, cos h)`:
//!
//! * `line`: `P = P0 + ds T`, heading `h`.
//! * `arc` (curvature `k`): heading `h + k ds`; `P = P0 + c (cos(h + k ds / 2), sin(h + k ds / 2))`
//!   with the chord `c = ds sin(k ds / 2) / (k ds / 2)` (a line when `k = 0`).
//! * `spiral` (clothoid, `curvStart = k0`, `curvEnd = k1`): curvature `k0 + (k1 - k0) q / L`,
//!   heading `theta(q) = h + k0 q + (k1 - k0) q^2 / (2 L)`, and
//!   `P = P0 + integral_0^ds (cos theta(q), sin theta(q)) dq`, integrated by 10-point
//!   Gauss-Legendre quadrature on sub-intervals over which the heading turns at most 0.3 rad
//!   and that are at most 2 m long (anchors stored at their ends, so a point costs one
//!   sub-interval); the error is far below 1e-9 m over 100 m.
//! * `poly3` (`a, b, c, d`): the local curve `(u, v(u))`, `v = a + b u + c u^2 + d u^3`, placed as
//!   `P = P0 + u T + v N`, heading `h + atan(v'(u))`. `ds` is arc length along it:
//!   `ds = integral_0^u sqrt(1 + v'(w)^2) dw`, and `u(ds)` is found by safeguarded Newton
//!   iteration on a table of that integral (10-point Gauss-Legendre per 1 m of `u`).
//! * `paramPoly3` (`aU..dU`, `aV..dV`): `u(p) = aU + bU p + cU p^2 + dU p^3`, likewise `v(p)`,
//!   `P = P0 + u T + v N`, heading `h + atan2(v'(p), u'(p))`.
//!   `pRange="arcLength"` (the default): `p = ds` in `[0, L]`.
//!   `pRange="normalized"`: `p` in `[0, 1]` is found by Newton iteration on the integrated
//!   length `A(p) = integral_0^p |(u', v')| dp` so that `A(p) = ds A(1) / L` (the file's length
//!   and the curve's measured length `A(1)` usually agree to a few micrometres; the scale makes
//!   the geometry end exactly at its last point).
//!
//! Within a road, each geometry must start where the previous one ends (within
//! [`GAP_TOLERANCE`] in position and in `s`).
//!
//! # Lanes
//!
//! `laneOffset` records `(s, a, b, c, d)` give `offset(s) = a + b e + c e^2 + d e^3`,
//! `e = s - s_record` (the last record with `s_record <= s`; 0 before the first one).
//! A lane's width in a `laneSection` starting at `s_sec` is the `width` record
//! `(sOffset, a, b, c, d)` with the last `sOffset <= s - s_sec`, evaluated as the same cubic in
//! `e = s - s_sec - sOffset`. For lane `n > 0` the centre is at
//! `t = offset + w_1 + .. + w_(n-1) + w_n / 2`; for `n < 0` at
//! `t = offset - w_-1 - .. - w_(n+1) - w_n / 2`; lane 0 is the lane reference line
//! `t = offset`. The path point is `P_ref(s) + t N_ref(s)`, `N_ref` the left normal of the
//! reference line. Headings of the lane path are left to the points.
//!
//! Drivable widths (per point, to the right and to the left of the path in the driving
//! direction): half the chosen lane's own width plus the widths of the lanes of type
//! `driving` that follow it without a break on that side (the centre line is no break).
//!
//! # Routes and driving direction
//!
//! A route lists road ids in driving order. The first road is driven along `s` unless its
//! link to the second road is its `predecessor`. From a road driven along `s` the next road is
//! its `successor` (or a road whose own link names it with `contactPoint="end"`), from one
//! driven against `s` its `predecessor` (resp. `contactPoint="start"`); the next road is driven
//! along its `s` when entered at its start and against it (sampled backwards) when entered at its
//! end. Lane numbers in [`LaneChoice::Id`] and [`DrivenPath::lane`] are relative to the driving
//! direction: negative is on the right of the driver. On a road driven along `s` that is the
//! file's lane id; on a road driven against `s` the file's lane id is its negation (the driver's
//! right-hand lanes are the file's left lanes there). Junction links are not followed: list the
//! connecting roads in the route (they name the incoming road in their own links).

use std::fmt;

use roxmltree::{Document, Node};

/// Most `geometry` elements a file may hold.
pub const MAX_GEOMETRIES: usize = 100_000;
/// Longest path, m (reference-line length over the route).
pub const MAX_PATH_LENGTH: f64 = 1e6;
/// Most points a path may have (`length / step`).
pub const MAX_POINTS: usize = 10_000_000;
/// Smallest and largest sampling step, m.
pub const STEP_RANGE: [f64; 2] = [0.01, 100.0];
/// Largest gap allowed between consecutive geometries or linked roads, m.
pub const GAP_TOLERANCE: f64 = 0.01;

/// What to read from the file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Select {
    /// Road id; `None` = the first road of the file (or `route[0]`).
    pub road: Option<String>,
    /// Road ids to join in driving order via their links; empty = just `road`.
    pub route: Vec<String>,
    pub lane: LaneChoice,
}

/// Which line of the road the path follows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LaneChoice {
    /// The centre of the first lane of type `driving` on the right of the driving direction.
    #[default]
    FirstRightDriving,
    /// The bare reference line (plan view, without `laneOffset`).
    Reference,
    /// The centre of this lane, numbered relative to the driving direction (see the module
    /// documentation); `Id(0)` is the lane reference line (reference line + `laneOffset`).
    Id(i32),
}

/// The chosen line, sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivenPath {
    /// Path points every `step` m of reference-line `s` (and at each road's end), in driving
    /// order; a joined road's first point (the join) is not repeated.
    pub points: Vec<[f64; 2]>,
    /// Per point: drivable distance `[right, left]` of the path in the driving direction, m.
    /// `None` for [`LaneChoice::Reference`].
    pub widths: Option<Vec<[f64; 2]>>,
    /// Road ids in driving order.
    pub roads: Vec<String>,
    /// Per road: driven against its `s` direction (sampled backwards).
    pub reversed: Vec<bool>,
    /// The lane followed, relative to the driving direction (negative = right); 0 for the
    /// reference line and the lane reference line.
    pub lane: i32,
    /// Reference-line length of the path (sum over the roads), m.
    pub length: f64,
}

/// A located reading error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpenDriveError {
    pub file: String,
    /// 1-based line of the element or attribute.
    pub line: u32,
    /// 1-based column.
    pub column: u32,
    /// Path to the element, e.g. `road id="1" / planView / geometry[3]`.
    pub element: String,
    pub attribute: Option<String>,
    pub message: String,
}

impl fmt::Display for OpenDriveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.element)?;
        if let Some(a) = &self.attribute {
            write!(f, " attribute `{a}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for OpenDriveError {}

/// Reads the path chosen by `select` from OpenDRIVE `text` (`file` names it in errors),
/// sampled every `step` m of reference-line `s`.
pub fn read(text: &str, file: &str, select: &Select, step: f64) -> Result<DrivenPath, OpenDriveError> {
    let doc = Document::parse(text).map_err(|e| {
        let p = e.pos();
        OpenDriveError {
            file: file.to_string(),
            line: p.row,
            column: p.col,
            element: "document".into(),
            attribute: None,
            message: format!("not XML: {e}"),
        }
    })?;
    let cx = Cx { doc: &doc, file };
    let root = doc.root_element();
    if root.tag_name().name() != "OpenDRIVE" {
        return Err(cx.err(root, root.tag_name().name(), None, "the root element is not `OpenDRIVE`"));
    }
    if !(STEP_RANGE[0]..=STEP_RANGE[1]).contains(&step) {
        return Err(cx.err(
            root,
            "OpenDRIVE",
            None,
            format!("step {step} m is outside [{}, {}] m", STEP_RANGE[0], STEP_RANGE[1]),
        ));
    }
    if let Some(g) = doc.descendants().filter(|n| n.has_tag_name("geometry")).nth(MAX_GEOMETRIES) {
        return Err(cx.err(g, "geometry", None, format!("more than {MAX_GEOMETRIES} geometries")));
    }
    let road_nodes: Vec<Node> = root.children().filter(|n| n.has_tag_name("road")).collect();
    if road_nodes.is_empty() {
        return Err(cx.err(root, "OpenDRIVE", None, "no `road` element"));
    }
    let ids: Vec<String> = if select.route.is_empty() {
        match &select.road {
            Some(id) => vec![id.clone()],
            None => vec![road_nodes[0].attribute("id").unwrap_or("").to_string()],
        }
    } else {
        if let Some(id) = &select.road
            && *id != select.route[0]
        {
            return Err(cx.err(
                root,
                "OpenDRIVE",
                None,
                format!("the selected road \"{id}\" is not the route's first road \"{}\"", select.route[0]),
            ));
        }
        select.route.clone()
    };
    let mut roads = Vec::with_capacity(ids.len());
    let mut total = 0.0;
    for id in &ids {
        let node = if select.route.is_empty() && select.road.is_none() {
            road_nodes[0]
        } else {
            *road_nodes.iter().find(|n| n.attribute("id") == Some(id.as_str())).ok_or_else(|| {
                let known: Vec<&str> = road_nodes.iter().map(|n| n.attribute("id").unwrap_or("?")).collect();
                cx.err(
                    root,
                    "OpenDRIVE",
                    None,
                    format!("no road with id \"{id}\" (roads: {})", known.join(", ")),
                )
            })?
        };
        let road = cx.road(node)?;
        total += road.s1 - road.s0;
        if total > MAX_PATH_LENGTH {
            return Err(cx.err(
                node,
                &road.path,
                None,
                format!("the path is longer than {MAX_PATH_LENGTH} m"),
            ));
        }
        roads.push(road);
    }
    let mut points_needed = 0.0;
    for r in &roads {
        points_needed += ((r.s1 - r.s0) / step).ceil() + 1.0;
    }
    if points_needed > MAX_POINTS as f64 {
        return Err(cx.err(
            root,
            "OpenDRIVE",
            None,
            format!("the path would have more than {MAX_POINTS} points: choose a larger step"),
        ));
    }

    // Driving directions.
    let mut reversed = vec![false; roads.len()];
    if roads.len() >= 2 {
        if cx.join(&roads[0], End::End, &roads[1])?.is_some() {
            reversed[0] = false;
        } else if cx.join(&roads[0], End::Start, &roads[1])?.is_some() {
            reversed[0] = true;
        } else {
            return Err(cx.not_linked(&roads[0], None, &roads[1]));
        }
    }
    for i in 1..roads.len() {
        let exit = if reversed[i - 1] { End::Start } else { End::End };
        match cx.join(&roads[i - 1], exit, &roads[i])? {
            Some(entry) => reversed[i] = entry == End::End,
            None => return Err(cx.not_linked(&roads[i - 1], Some(exit), &roads[i])),
        }
    }

    // The lane, relative to the driving direction.
    let lane = match select.lane {
        LaneChoice::Reference => 0,
        LaneChoice::Id(m) => m,
        LaneChoice::FirstRightDriving => {
            let r = &roads[0];
            let sec = r.section_at(if reversed[0] { r.s1 } else { r.s0 }, &cx)?;
            let mut right: Vec<&Lane> = sec
                .lanes
                .iter()
                .filter(|l| l.driving && if reversed[0] { l.id > 0 } else { l.id < 0 })
                .collect();
            right.sort_by_key(|l| l.id.abs());
            match right.first() {
                Some(l) => {
                    if reversed[0] {
                        -l.id
                    } else {
                        l.id
                    }
                }
                None => {
                    return Err(cx.err(
                        sec.node,
                        &sec.path,
                        None,
                        "no lane of type \"driving\" on the right of the driving direction",
                    ));
                }
            }
        }
    };

    let with_widths = select.lane != LaneChoice::Reference;
    let mut points = Vec::new();
    let mut widths = Vec::new();
    for (i, r) in roads.iter().enumerate() {
        let len = r.s1 - r.s0;
        let n = (len / step).floor() as usize;
        let mut ss: Vec<f64> = (0..=n).map(|j| j as f64 * step).collect();
        if len - n as f64 * step > 1e-9 {
            ss.push(len);
        }
        let file_lane = if reversed[i] { -lane } else { lane };
        for (j, &d) in ss.iter().enumerate() {
            if i > 0 && j == 0 {
                continue;
            }
            let s = if reversed[i] { r.s1 - d } else { r.s0 + d };
            let (p, hdg) = r.reference(s);
            let normal = [-hdg.sin(), hdg.cos()];
            let q = if with_widths {
                let c = r.lane_at(s, file_lane, &cx)?;
                let w = if reversed[i] { [c.plus, c.minus] } else { [c.minus, c.plus] };
                if !(w[0].is_finite() && w[1].is_finite()) {
                    return Err(cx.err(
                        r.node,
                        &r.path,
                        None,
                        format!("lane widths are not finite at s = {s}"),
                    ));
                }
                widths.push(w);
                [p[0] + c.t * normal[0], p[1] + c.t * normal[1]]
            } else {
                p
            };
            if !(q[0].is_finite() && q[1].is_finite()) {
                return Err(cx.err(r.node, &r.path, None, format!("the path is not finite at s = {s}")));
            }
            points.push(q);
        }
    }
    Ok(DrivenPath {
        points,
        widths: with_widths.then_some(widths),
        roads: roads.iter().map(|r| r.id.clone()).collect(),
        reversed,
        lane,
        length: total,
    })
}

// ---------------------------------------------------------------------------------------------
// Numerics

/// 10-point Gauss-Legendre nodes (positive half) and weights on [-1, 1].
#[allow(clippy::excessive_precision)]
const GL_X: [f64; 5] = [
    0.148_874_338_981_631_2,
    0.433_395_394_129_247_2,
    0.679_409_568_299_024_4,
    0.865_063_366_688_984_5,
    0.973_906_528_517_171_7,
];
#[allow(clippy::excessive_precision)]
const GL_W: [f64; 5] = [
    0.295_524_224_714_752_9,
    0.269_266_719_309_996_3,
    0.219_086_362_515_982,
    0.149_451_349_150_580_6,
    0.066_671_344_308_688_1,
];

/// `integral_a^b f`, 10-point Gauss-Legendre (one interval).
fn gl<F: Fn(f64) -> [f64; 2]>(a: f64, b: f64, f: F) -> [f64; 2] {
    let m = 0.5 * (a + b);
    let r = 0.5 * (b - a);
    let mut acc = [0.0, 0.0];
    for (x, w) in GL_X.iter().zip(GL_W) {
        for sgn in [-1.0, 1.0] {
            let v = f(m + sgn * r * x);
            acc[0] += w * v[0];
            acc[1] += w * v[1];
        }
    }
    [acc[0] * r, acc[1] * r]
}

fn gl1<F: Fn(f64) -> f64>(a: f64, b: f64, f: F) -> f64 {
    gl(a, b, |x| [f(x), 0.0])[0]
}

fn cubic(c: &[f64; 4], x: f64) -> f64 {
    c[0] + x * (c[1] + x * (c[2] + x * c[3]))
}

fn cubic_d(c: &[f64; 4], x: f64) -> f64 {
    c[1] + x * (2.0 * c[2] + x * 3.0 * c[3])
}

/// `sin(x) / x`.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 { 1.0 - x * x / 6.0 } else { x.sin() / x }
}

/// Cumulative arc length of a curve on `[0, p_max]` at `n` equal parameter steps.
#[derive(Debug, Clone)]
struct ArcTable {
    dp: f64,
    cum: Vec<f64>,
}

impl ArcTable {
    fn new(p_max: f64, n: usize, speed: &dyn Fn(f64) -> f64) -> Self {
        let dp = p_max / n as f64;
        let mut cum = Vec::with_capacity(n + 1);
        cum.push(0.0);
        let mut acc = 0.0;
        for i in 0..n {
            acc += gl1(i as f64 * dp, (i + 1) as f64 * dp, speed);
            cum.push(acc);
        }
        ArcTable { dp, cum }
    }

    fn total(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    /// The parameter at arc length `a` (clamped to the curve): safeguarded Newton iteration
    /// inside the table interval that holds `a`.
    fn param_at(&self, a: f64, speed: &dyn Fn(f64) -> f64) -> f64 {
        let n = self.cum.len() - 1;
        let a = a.clamp(0.0, self.total());
        let i = (self.cum.partition_point(|&c| c <= a).max(1) - 1).min(n - 1);
        let (mut lo, mut hi) = (i as f64 * self.dp, (i + 1) as f64 * self.dp);
        let base = self.cum[i];
        let span = self.cum[i + 1] - base;
        let mut p = if span > 0.0 { lo + (a - base) / span * self.dp } else { lo };
        for _ in 0..60 {
            let f = base + gl1(i as f64 * self.dp, p, speed) - a;
            if f.abs() < 1e-12 * (1.0 + a) {
                break;
            }
            if f > 0.0 {
                hi = p;
            } else {
                lo = p;
            }
            let v = speed(p);
            let next = if v > 0.0 { p - f / v } else { f64::NAN };
            p = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
            if hi - lo < 1e-15 * (1.0 + hi.abs()) {
                break;
            }
        }
        p
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry

/// A plan-view geometry as given in the file.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ShapeSpec {
    Line,
    Arc { k: f64 },
    Spiral { k0: f64, k1: f64 },
    Poly3 { c: [f64; 4] },
    ParamPoly3 { u: [f64; 4], v: [f64; 4], normalized: bool },
}

#[derive(Debug, Clone)]
enum Shape {
    Line,
    Arc {
        k: f64,
    },
    /// `anchors[i]`: offset from the start at `ds = i h`.
    Spiral {
        k0: f64,
        dk: f64,
        h: f64,
        anchors: Vec<[f64; 2]>,
    },
    Poly3 {
        c: [f64; 4],
        table: ArcTable,
    },
    /// `table`: `Some((table, A(1) / L))` when normalized.
    ParamPoly3 {
        u: [f64; 4],
        v: [f64; 4],
        table: Option<(ArcTable, f64)>,
    },
}

#[derive(Debug, Clone)]
struct Geom {
    s: f64,
    x: f64,
    y: f64,
    hdg: f64,
    len: f64,
    shape: Shape,
}

fn table_steps(len: f64) -> usize {
    (len.ceil() as usize).clamp(8, 1_000_000)
}

impl Geom {
    fn new(s: f64, x: f64, y: f64, hdg: f64, len: f64, spec: ShapeSpec) -> Geom {
        let shape = match spec {
            ShapeSpec::Line => Shape::Line,
            ShapeSpec::Arc { k } => Shape::Arc { k },
            ShapeSpec::Spiral { k0, k1 } => {
                let kmax = k0.abs().max(k1.abs());
                let mut h = if kmax > 0.0 { (0.3 / kmax).min(2.0) } else { 2.0 };
                h = h.max(len / 1e6);
                let n = (len / h).ceil() as usize;
                let dk = (k1 - k0) / len;
                let mut anchors = Vec::with_capacity(n + 1);
                let mut acc = [0.0, 0.0];
                anchors.push(acc);
                for i in 0..n {
                    let a = i as f64 * h;
                    let b = ((i + 1) as f64 * h).min(len);
                    let d = gl(a, b, |q| {
                        let th = hdg + k0 * q + 0.5 * dk * q * q;
                        [th.cos(), th.sin()]
                    });
                    acc = [acc[0] + d[0], acc[1] + d[1]];
                    anchors.push(acc);
                }
                Shape::Spiral { k0, dk, h, anchors }
            }
            ShapeSpec::Poly3 { c } => {
                let speed = |u: f64| (1.0 + cubic_d(&c, u).powi(2)).sqrt();
                Shape::Poly3 { c, table: ArcTable::new(len, table_steps(len), &speed) }
            }
            ShapeSpec::ParamPoly3 { u, v, normalized } => {
                let table = normalized.then(|| {
                    let speed = |p: f64| cubic_d(&u, p).hypot(cubic_d(&v, p));
                    let t = ArcTable::new(1.0, table_steps(len), &speed);
                    let scale = t.total() / len;
                    (t, scale)
                });
                Shape::ParamPoly3 { u, v, table }
            }
        };
        Geom { s, x, y, hdg, len, shape }
    }

    /// Position and heading at `ds` in `[0, len]` from the geometry's start.
    fn eval(&self, ds: f64) -> ([f64; 2], f64) {
        let ds = ds.clamp(0.0, self.len);
        let (ch, sh) = (self.hdg.cos(), self.hdg.sin());
        let local = |u: f64, v: f64| [self.x + u * ch - v * sh, self.y + u * sh + v * ch];
        match &self.shape {
            Shape::Line => ([self.x + ds * ch, self.y + ds * sh], self.hdg),
            Shape::Arc { k } => {
                let half = 0.5 * k * ds;
                let c = ds * sinc(half);
                let dir = self.hdg + half;
                ([self.x + c * dir.cos(), self.y + c * dir.sin()], self.hdg + k * ds)
            }
            Shape::Spiral { k0, dk, h, anchors } => {
                let i = ((ds / h).floor() as usize).min(anchors.len() - 1);
                let a = i as f64 * h;
                let hdg = self.hdg;
                let d = gl(a, ds, |q| {
                    let th = hdg + k0 * q + 0.5 * dk * q * q;
                    [th.cos(), th.sin()]
                });
                let o = anchors[i];
                ([self.x + o[0] + d[0], self.y + o[1] + d[1]], hdg + k0 * ds + 0.5 * dk * ds * ds)
            }
            Shape::Poly3 { c, table } => {
                let speed = |u: f64| (1.0 + cubic_d(c, u).powi(2)).sqrt();
                let u = table.param_at(ds, &speed);
                (local(u, cubic(c, u)), self.hdg + cubic_d(c, u).atan())
            }
            Shape::ParamPoly3 { u, v, table } => {
                let p = match table {
                    None => ds,
                    Some((t, scale)) => {
                        let speed = |p: f64| cubic_d(u, p).hypot(cubic_d(v, p));
                        t.param_at(ds * scale, &speed)
                    }
                };
                (local(cubic(u, p), cubic(v, p)), self.hdg + cubic_d(v, p).atan2(cubic_d(u, p)))
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Roads and lanes

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Start,
    End,
}

#[derive(Debug, Clone)]
struct Link<'a, 'i> {
    element_type: String,
    id: String,
    contact: Option<End>,
    node: Node<'a, 'i>,
    path: String,
}

#[derive(Debug, Clone)]
struct Cubic {
    s: f64,
    c: [f64; 4],
}

#[derive(Debug, Clone)]
struct Lane {
    id: i32,
    driving: bool,
    widths: Vec<Cubic>,
}

impl Lane {
    fn width(&self, ds: f64) -> f64 {
        if self.widths.is_empty() {
            return 0.0;
        }
        let i = self.widths.partition_point(|w| w.s <= ds).max(1) - 1;
        let w = &self.widths[i];
        cubic(&w.c, ds - w.s)
    }
}

#[derive(Debug, Clone)]
struct Section<'a, 'i> {
    s: f64,
    node: Node<'a, 'i>,
    path: String,
    lanes: Vec<Lane>,
}

#[derive(Debug)]
struct Road<'a, 'i> {
    id: String,
    node: Node<'a, 'i>,
    path: String,
    geoms: Vec<Geom>,
    s0: f64,
    s1: f64,
    offsets: Vec<Cubic>,
    sections: Vec<Section<'a, 'i>>,
    lanes_node: Option<Node<'a, 'i>>,
    pred: Option<Link<'a, 'i>>,
    succ: Option<Link<'a, 'i>>,
}

/// A lane centre at one `s`: lateral offset and drivable extents toward `-t` and `+t`.
struct LaneCut {
    t: f64,
    minus: f64,
    plus: f64,
}

impl<'a, 'i> Road<'a, 'i> {
    fn reference(&self, s: f64) -> ([f64; 2], f64) {
        let i = self.geoms.partition_point(|g| g.s <= s).max(1) - 1;
        let g = &self.geoms[i];
        g.eval(s - g.s)
    }

    fn offset(&self, s: f64) -> f64 {
        let i = self.offsets.partition_point(|o| o.s <= s);
        if i == 0 {
            return 0.0;
        }
        let o = &self.offsets[i - 1];
        cubic(&o.c, s - o.s)
    }

    fn section_at(&self, s: f64, cx: &Cx) -> Result<&Section<'a, 'i>, OpenDriveError> {
        if self.sections.is_empty() {
            let (node, path) = match self.lanes_node {
                Some(n) => (n, format!("{} / lanes", self.path)),
                None => (self.node, self.path.clone()),
            };
            return Err(cx.err(node, &path, None, "no laneSection: only the reference line can be read"));
        }
        let i = self.sections.partition_point(|x| x.s <= s).max(1) - 1;
        Ok(&self.sections[i])
    }

    /// The centre of file lane `id` at `s` and the drivable extents around it.
    fn lane_at(&self, s: f64, id: i32, cx: &Cx) -> Result<LaneCut, OpenDriveError> {
        let sec = self.section_at(s, cx)?;
        let ds = s - sec.s;
        let off = self.offset(s);
        // Strips in order of decreasing t: left lanes outermost first, then right lanes.
        let mut left: Vec<&Lane> = sec.lanes.iter().filter(|l| l.id > 0).collect();
        left.sort_by_key(|l| std::cmp::Reverse(l.id));
        let mut right: Vec<&Lane> = sec.lanes.iter().filter(|l| l.id < 0).collect();
        right.sort_by_key(|l| std::cmp::Reverse(l.id));
        let left_total: f64 = left.iter().map(|l| l.width(ds)).sum();
        let mut strips = Vec::with_capacity(left.len() + right.len()); // (id, hi, lo, driving)
        let mut top = off + left_total;
        for l in left.iter().chain(right.iter()) {
            let w = l.width(ds);
            strips.push((l.id, top, top - w, l.driving));
            top -= w;
        }
        let (t, mut lo, mut hi, mut lo_i, mut hi_i) = if id == 0 {
            let k = left.len();
            (off, off, off, k, k as isize - 1)
        } else {
            let Some(k) = strips.iter().position(|x| x.0 == id) else {
                let mut ids: Vec<i32> = sec.lanes.iter().map(|l| l.id).collect();
                ids.sort();
                let list: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
                return Err(cx.err(
                    sec.node,
                    &sec.path,
                    None,
                    format!("lane {id} not found (lanes here: {})", list.join(", ")),
                ));
            };
            let st = strips[k];
            (0.5 * (st.1 + st.2), st.2, st.1, k + 1, k as isize - 1)
        };
        while lo_i < strips.len() && strips[lo_i].3 {
            lo = strips[lo_i].2;
            lo_i += 1;
        }
        while hi_i >= 0 && strips[hi_i as usize].3 {
            hi = strips[hi_i as usize].1;
            hi_i -= 1;
        }
        Ok(LaneCut { t, minus: t - lo, plus: hi - t })
    }

    fn link(&self, end: End) -> Option<&Link<'a, 'i>> {
        match end {
            End::Start => self.pred.as_ref(),
            End::End => self.succ.as_ref(),
        }
    }

    fn end_point(&self, end: End) -> [f64; 2] {
        self.reference(if end == End::Start { self.s0 } else { self.s1 }).0
    }
}

// ---------------------------------------------------------------------------------------------
// Parsing

struct Cx<'d, 'i> {
    doc: &'d Document<'i>,
    file: &'d str,
}

fn child<'a, 'i>(n: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(name))
}

impl<'d, 'i> Cx<'d, 'i> {
    fn err(&self, node: Node, path: &str, attr: Option<&str>, msg: impl Into<String>) -> OpenDriveError {
        let pos =
            attr.and_then(|a| node.attribute_node(a)).map(|a| a.range().start).unwrap_or(node.range().start);
        let tp = self.doc.text_pos_at(pos);
        OpenDriveError {
            file: self.file.to_string(),
            line: tp.row,
            column: tp.col,
            element: path.to_string(),
            attribute: attr.map(str::to_string),
            message: msg.into(),
        }
    }

    fn num(&self, node: Node, path: &str, name: &str) -> Result<f64, OpenDriveError> {
        match self.opt_num(node, path, name)? {
            Some(v) => Ok(v),
            None => Err(self.err(node, path, Some(name), "missing")),
        }
    }

    fn opt_num(&self, node: Node, path: &str, name: &str) -> Result<Option<f64>, OpenDriveError> {
        let Some(text) = node.attribute(name) else { return Ok(None) };
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            Ok(_) => Err(self.err(node, path, Some(name), format!("not a finite number: \"{text}\""))),
            Err(_) => Err(self.err(node, path, Some(name), format!("not a number: \"{text}\""))),
        }
    }

    fn coeffs(&self, node: Node, path: &str, names: [&str; 4]) -> Result<[f64; 4], OpenDriveError> {
        let mut c = [0.0; 4];
        for (k, name) in names.iter().enumerate() {
            c[k] = self.num(node, path, name)?;
        }
        Ok(c)
    }

    fn road(&self, node: Node<'d, 'i>) -> Result<Road<'d, 'i>, OpenDriveError> {
        let id = node.attribute("id").unwrap_or("").to_string();
        let path = format!("road id=\"{id}\"");
        if node.attribute("id").is_none() {
            return Err(self.err(node, &path, Some("id"), "missing"));
        }
        let Some(pv) = child(node, "planView") else {
            return Err(self.err(node, &path, None, "no `planView`"));
        };
        let pv_path = format!("{path} / planView");
        let mut geoms: Vec<Geom> = Vec::new();
        for (k, g) in pv.children().filter(|c| c.has_tag_name("geometry")).enumerate() {
            let gp = format!("{pv_path} / geometry[{}]", k + 1);
            let s = self.num(g, &gp, "s")?;
            let x = self.num(g, &gp, "x")?;
            let y = self.num(g, &gp, "y")?;
            let hdg = self.num(g, &gp, "hdg")?;
            let len = self.num(g, &gp, "length")?;
            if len <= 0.0 {
                return Err(self.err(g, &gp, Some("length"), format!("not positive: {len}")));
            }
            if len > MAX_PATH_LENGTH {
                return Err(self.err(g, &gp, Some("length"), format!("longer than {MAX_PATH_LENGTH} m")));
            }
            let Some(e) = g.children().find(|c| c.is_element()) else {
                return Err(self.err(
                    g,
                    &gp,
                    None,
                    "no shape element (line, arc, spiral, poly3, paramPoly3)",
                ));
            };
            let name = e.tag_name().name();
            let ep = format!("{gp} / {name}");
            let spec = match name {
                "line" => ShapeSpec::Line,
                "arc" => ShapeSpec::Arc { k: self.num(e, &ep, "curvature")? },
                "spiral" => {
                    ShapeSpec::Spiral { k0: self.num(e, &ep, "curvStart")?, k1: self.num(e, &ep, "curvEnd")? }
                }
                "poly3" => ShapeSpec::Poly3 { c: self.coeffs(e, &ep, ["a", "b", "c", "d"])? },
                "paramPoly3" => {
                    let u = self.coeffs(e, &ep, ["aU", "bU", "cU", "dU"])?;
                    let v = self.coeffs(e, &ep, ["aV", "bV", "cV", "dV"])?;
                    let normalized = match e.attribute("pRange") {
                        None | Some("arcLength") => false,
                        Some("normalized") => true,
                        Some(other) => {
                            return Err(self.err(
                                e,
                                &ep,
                                Some("pRange"),
                                format!("\"{other}\" is neither \"arcLength\" nor \"normalized\""),
                            ));
                        }
                    };
                    ShapeSpec::ParamPoly3 { u, v, normalized }
                }
                other => {
                    return Err(self.err(
                        e,
                        &ep,
                        None,
                        format!(
                            "unsupported geometry element `{other}` (supported: line, arc, spiral, poly3, paramPoly3)"
                        ),
                    ));
                }
            };
            let geom = Geom::new(s, x, y, hdg, len, spec);
            if let Some(prev) = geoms.last() {
                let (end, _) = prev.eval(prev.len);
                let gap = (end[0] - x).hypot(end[1] - y);
                if gap.is_nan() || gap > GAP_TOLERANCE {
                    return Err(self.err(
                        g,
                        &gp,
                        None,
                        format!(
                            "not contiguous: starts at ({x}, {y}), {gap:.6} m from the end of geometry[{k}] at ({:.6}, {:.6}) (gap {gap:.6} m > {GAP_TOLERANCE} m)",
                            end[0], end[1]
                        ),
                    ));
                }
                let ds = s - (prev.s + prev.len);
                if ds.abs() > GAP_TOLERANCE {
                    return Err(self.err(
                        g,
                        &gp,
                        Some("s"),
                        format!(
                            "not contiguous in s: {s}, but geometry[{k}] ends at s = {}",
                            prev.s + prev.len
                        ),
                    ));
                }
            }
            geoms.push(geom);
        }
        if geoms.is_empty() {
            return Err(self.err(pv, &pv_path, None, "no `geometry`"));
        }
        let s0 = geoms[0].s;
        let last = &geoms[geoms.len() - 1];
        let s1 = last.s + last.len;

        // Links.
        let mut pred = None;
        let mut succ = None;
        if let Some(link) = child(node, "link") {
            for (name, slot) in [("predecessor", &mut pred), ("successor", &mut succ)] {
                if let Some(l) = child(link, name) {
                    let lp = format!("{path} / link / {name}");
                    let Some(eid) = l.attribute("elementId") else {
                        return Err(self.err(l, &lp, Some("elementId"), "missing"));
                    };
                    let contact = match l.attribute("contactPoint") {
                        None => None,
                        Some("start") => Some(End::Start),
                        Some("end") => Some(End::End),
                        Some(other) => {
                            return Err(self.err(
                                l,
                                &lp,
                                Some("contactPoint"),
                                format!("\"{other}\" is neither \"start\" nor \"end\""),
                            ));
                        }
                    };
                    *slot = Some(Link {
                        element_type: l.attribute("elementType").unwrap_or("road").to_string(),
                        id: eid.to_string(),
                        contact,
                        node: l,
                        path: lp,
                    });
                }
            }
        }

        // Lanes.
        let mut offsets = Vec::new();
        let mut sections = Vec::new();
        let lanes_node = child(node, "lanes");
        if let Some(lanes) = lanes_node {
            let lp = format!("{path} / lanes");
            for (k, o) in lanes.children().filter(|c| c.has_tag_name("laneOffset")).enumerate() {
                let op = format!("{lp} / laneOffset[{}]", k + 1);
                let s = self.num(o, &op, "s")?;
                offsets.push(Cubic { s, c: self.coeffs(o, &op, ["a", "b", "c", "d"])? });
            }
            offsets.sort_by(|a, b| a.s.total_cmp(&b.s));
            for (k, sec) in lanes.children().filter(|c| c.has_tag_name("laneSection")).enumerate() {
                let sp = format!("{lp} / laneSection[{}]", k + 1);
                let s = self.num(sec, &sp, "s")?;
                let mut lanes_here = Vec::new();
                for side in ["left", "center", "right"] {
                    let Some(sd) = child(sec, side) else { continue };
                    for lane in sd.children().filter(|c| c.has_tag_name("lane")) {
                        let raw = lane.attribute("id").unwrap_or("");
                        let lnp = format!("{sp} / {side} / lane id=\"{raw}\"");
                        let Ok(lid) = raw.trim().parse::<i32>() else {
                            return Err(self.err(
                                lane,
                                &lnp,
                                Some("id"),
                                format!("not an integer: \"{raw}\""),
                            ));
                        };
                        let mut widths = Vec::new();
                        for (j, w) in lane.children().filter(|c| c.has_tag_name("width")).enumerate() {
                            let wp = format!("{lnp} / width[{}]", j + 1);
                            let so = self.num(w, &wp, "sOffset")?;
                            widths.push(Cubic { s: so, c: self.coeffs(w, &wp, ["a", "b", "c", "d"])? });
                        }
                        if widths.is_empty()
                            && lid != 0
                            && let Some(b) = child(lane, "border")
                        {
                            return Err(self.err(
                                b,
                                &format!("{lnp} / border"),
                                None,
                                "lane `border` records are not supported (only `width`)",
                            ));
                        }
                        widths.sort_by(|a, b| a.s.total_cmp(&b.s));
                        lanes_here.push(Lane {
                            id: lid,
                            driving: lane.attribute("type") == Some("driving"),
                            widths,
                        });
                    }
                }
                sections.push(Section { s, node: sec, path: sp, lanes: lanes_here });
            }
            sections.sort_by(|a, b| a.s.total_cmp(&b.s));
        }
        Ok(Road { id, node, path, geoms, s0, s1, offsets, sections, lanes_node, pred, succ })
    }

    /// Where road `b` is entered when leaving road `a` at `exit`, if they are linked there.
    fn join<'r>(
        &self,
        a: &'r Road<'d, 'i>,
        exit: End,
        b: &'r Road<'d, 'i>,
    ) -> Result<Option<End>, OpenDriveError> {
        let mut entry = None;
        let mut via: Option<&'r Link<'d, 'i>> = None;
        if let Some(l) = a.link(exit)
            && l.element_type == "road"
            && l.id == b.id
        {
            via = Some(l);
            entry = match l.contact {
                Some(c) => Some(c),
                None => {
                    if b.pred.as_ref().is_some_and(|p| p.id == a.id && p.element_type == "road") {
                        Some(End::Start)
                    } else if b.succ.as_ref().is_some_and(|p| p.id == a.id && p.element_type == "road") {
                        Some(End::End)
                    } else {
                        return Err(self.err(
                            l.node,
                            &l.path,
                            Some("contactPoint"),
                            format!("missing, and road \"{}\" does not link back", b.id),
                        ));
                    }
                }
            };
        }
        if entry.is_none() {
            for (end, l) in [(End::Start, b.pred.as_ref()), (End::End, b.succ.as_ref())] {
                if let Some(l) = l
                    && l.element_type == "road"
                    && l.id == a.id
                    && l.contact.is_none_or(|c| c == exit)
                {
                    entry = Some(end);
                    via = Some(l);
                    break;
                }
            }
        }
        let (Some(entry), Some(via)) = (entry, via) else { return Ok(None) };
        let p = a.end_point(exit);
        let q = b.end_point(entry);
        let gap = (p[0] - q[0]).hypot(p[1] - q[1]);
        if gap.is_nan() || gap > GAP_TOLERANCE {
            return Err(self.err(
                via.node,
                &via.path,
                None,
                format!(
                    "roads \"{}\" and \"{}\" are linked but their reference lines are {gap:.6} m apart there (> {GAP_TOLERANCE} m)",
                    a.id, b.id
                ),
            ));
        }
        Ok(Some(entry))
    }

    fn not_linked(&self, a: &Road, exit: Option<End>, b: &Road) -> OpenDriveError {
        let ends: &[End] = match exit {
            Some(End::Start) => &[End::Start],
            Some(End::End) => &[End::End],
            None => &[End::End, End::Start],
        };
        for &e in ends {
            if let Some(l) = a.link(e)
                && l.element_type == "junction"
            {
                return self.err(
                    l.node,
                    &l.path,
                    None,
                    format!(
                        "junction connections are not supported: give a route of roads (road \"{}\" leads into junction \"{}\", not to road \"{}\")",
                        a.id, l.id, b.id
                    ),
                );
            }
        }
        let where_ = match exit {
            Some(End::Start) => "at its start (predecessor)",
            Some(End::End) => "at its end (successor)",
            None => "at either end",
        };
        self.err(
            a.node,
            &a.path,
            None,
            format!("road \"{}\" is not linked to road \"{}\" {where_}", a.id, b.id),
        )
    }
}

#[cfg(test)]
mod tests;
