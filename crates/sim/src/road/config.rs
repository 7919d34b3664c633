//! The road's settings (`[road]` of a scenario) and their checks.

use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

/// Road geometry: waypoints interpolated by a C2 spline, and named arc-length sections.
///
/// The waypoints are typed in (`waypoints`) or read from a road file (`source`, OpenDRIVE or CSV):
/// loading a scenario file reads the source into `waypoints` and `widths`, so a scenario in a
/// save or a results folder carries the points it drove and needs no file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    /// Waypoints `[x, y]` in metres, in driving order (at least 4, no two equal in a row).
    #[serde(default)]
    pub waypoints: Vec<[f64; 2]>,
    /// Spacing of the dense arc-length lookup table, metres.
    #[serde(default = "default_sample_step")]
    pub sample_step: f64,
    /// Named sections `[start, end)` in arc length along the road.
    #[serde(default)]
    pub sections: Vec<SectionConfig>,
    /// The road file the waypoints were read from (absent for typed waypoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<RoadSource>,
    /// Drivable distance `[right, left]` of each waypoint, m (from the road file, or typed):
    /// where given, "off-road" is leaving it rather than `failure.max_abs_ey`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub widths: Option<Vec<[f64; 2]>>,
    /// The road's friction coefficient relative to the tyres' own (absent: 1, the surface the
    /// tyre coefficients were measured on). A section's `friction` overrides it there. See
    /// [`crate::vehicle::plant`] for how it scales the tyre forces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
}

/// The road table's default spacing, m.
fn default_sample_step() -> f64 {
    0.1
}

/// A road file: OpenDRIVE (`xodr`) or a centre-line CSV (`csv`), its path relative to the
/// scenario file. See [`crate::road::source`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RoadSource {
    /// OpenDRIVE file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xodr: Option<String>,
    /// Centre-line CSV file (TUM racetrack format or plain `x,y`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub csv: Option<String>,
    /// OpenDRIVE: the road id (default: the file's first road, or `route[0]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road: Option<String>,
    /// OpenDRIVE: road ids joined in driving order by their links.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub route: Vec<String>,
    /// OpenDRIVE: the lane whose centre is the path, relative to the driving direction
    /// (negative = right); `"right"` (the default: the first right-hand driving lane) or
    /// `"reference"` (the reference line, no widths).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane: Option<LaneSpec>,
    /// OpenDRIVE: spacing of the points read along the reference line, m (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    /// CSV: the points are a closed lap (the spline is closed smoothly over the seam).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub closed: bool,
}

/// An OpenDRIVE lane: an id, or `"right"` / `"reference"`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum LaneSpec {
    Id(i32),
    Name(String),
}

/// One named road section, an arc-length interval.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SectionConfig {
    pub name: String,
    /// Arc length where the section starts, metres.
    pub start: f64,
    /// Arc length where the section ends, metres.
    pub end: f64,
    /// The road's relative friction on this section (absent: the road's `friction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
}

impl RoadConfig {
    /// Range checks under `path` (`road`, or a further test's road): the spacing, the road
    /// itself (waypoints finite, bounded, no repeats; a finite spline and arc-length table of
    /// bounded size, built by [`super::Road::from_config`]) and the sections.
    pub fn check(&self, c: &mut Checker, path: &str) {
        c.range(self.sample_step, 0.001, 10.0, &format!("{path}.sample_step"));
        if !c.failed()
            && let Err((field, message)) = super::Road::from_config(self)
        {
            c.fail(&field, &message);
        }
        c.check(!self.sections.is_empty(), &format!("{path}.sections"), "needs at least one section");
        if let Some(f) = self.friction {
            check_friction(c, f, &format!("{path}.friction"));
        }
        for (i, s) in self.sections.iter().enumerate() {
            c.check(!s.name.is_empty(), &format!("{path}.sections[{i}].name"), "must not be empty");
            c.range(s.start, 0.0, 1e7, &format!("{path}.sections[{i}].start"));
            c.check(s.end > s.start, &format!("{path}.sections[{i}].end"), "must be greater than start");
            if let Some(f) = s.friction {
                check_friction(c, f, &format!("{path}.sections[{i}].friction"));
            }
            if self.sections.iter().take(i).any(|o| o.name == s.name) {
                c.fail(
                    &format!("{path}.sections[{i}].name"),
                    &format!("duplicate section name `{}`", s.name),
                );
            }
        }
    }

    /// The section with this name.
    pub fn section(&self, name: &str) -> Option<&SectionConfig> {
        self.sections.iter().find(|s| s.name == name)
    }

    /// Fail `field` unless this road has a section `name` (the error lists the known ones).
    pub fn check_section(&self, c: &mut Checker, name: &str, field: &str) {
        if self.section(name).is_none() {
            let known: Vec<&str> = self.sections.iter().map(|s| s.name.as_str()).collect();
            c.fail(field, &format!("unknown section `{name}` (known: {})", known.join(", ")));
        }
    }
}

/// Smallest and largest relative road friction: ice to a racing surface.
pub const FRICTION_RANGE: (f64, f64) = (0.05, 2.0);

/// Fail `field` unless `f` is a relative friction in [`FRICTION_RANGE`].
pub fn check_friction(c: &mut Checker, f: f64, field: &str) {
    c.range(f, FRICTION_RANGE.0, FRICTION_RANGE.1, field);
}
