//! The reference road: a C2 spline through waypoints, re-parameterised by arc length.
//! (Skeleton: implemented by the road work package.)

use crate::scenario::RoadConfig;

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

/// A named arc-length interval of the road.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    pub name: String,
    pub start: f64,
    pub end: f64,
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
}

impl Road {
    /// Build from a scenario's road table. Errors carry the dotted field path and a message.
    pub fn from_config(cfg: &RoadConfig) -> Result<Road, (String, String)> {
        let _ = cfg;
        todo!()
    }

    /// Build from waypoints alone (no sections), spacing `sample_step` metres.
    pub fn from_waypoints(waypoints: &[[f64; 2]], sample_step: f64) -> Result<Road, String> {
        let _ = (waypoints, sample_step);
        todo!()
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        todo!()
    }

    /// The road at arc length `s` (clamped to [0, length]), interpolated between table rows.
    pub fn sample(&self, s: f64) -> RoadSample {
        let _ = s;
        todo!()
    }

    /// Nearest road point to (x, y). With `hint` (the previous s) the search is windowed
    /// around it, with a global fallback when the window's best point is not a true minimum.
    pub fn project(&self, x: f64, y: f64, hint: Option<f64>) -> Projection {
        let _ = (x, y, hint);
        todo!()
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
    pub fn min_radius(&self, start: f64, end: f64) -> f64 {
        let _ = (start, end);
        todo!()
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
