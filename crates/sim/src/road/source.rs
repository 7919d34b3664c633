//! Road files named by a scenario (`[road] source = { .. }`): read into the waypoints and
//! drivable widths of a [`RoadConfig`], so everything downstream (the C2 spline, sections,
//! controllers, the learner) is unchanged.
//!
//! * `{ xodr = "roads/x.xodr", road = "1", route = ["1", "2"], lane = -1, step = 1.0 }`: the
//!   centre of a lane of an OpenDRIVE road or route ([`super::opendrive`]), sampled every
//!   `step` m of reference line; `lane` is an id relative to the driving direction, `"right"`
//!   (default: the first right-hand driving lane) or `"reference"` (the reference line).
//! * `{ csv = "tracks/t.csv", closed = true }`: a centre-line file ([`super::centre_line`]).
//!
//! Paths are relative to the scenario file's folder. Points closer than 1 mm to their
//! predecessor are dropped (the spline needs distinct points), with their widths.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use std::path::{Path, PathBuf};

use super::opendrive::{LaneChoice, Select};
use crate::road::{LaneSpec, RoadConfig, RoadSource};

/// Largest road file read, bytes (the OpenDRIVE reader's own bounds apply after it).
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;
/// Default spacing of OpenDRIVE points, m.
pub const DEFAULT_XODR_STEP: f64 = 1.0;
/// Consecutive points closer than this are merged, m.
const MIN_SPACING: f64 = 1e-3;

/// What a road file gave: the points, their widths, and a one-line account of what was read.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadRoad {
    pub points: Vec<[f64; 2]>,
    pub widths: Option<Vec<[f64; 2]>>,
    /// For `lpt scenario check`: format, file, roads and lane (or rows and closure).
    pub account: String,
    /// A closed track's lap ends at this point index (the first point repeated), if closed.
    pub lap_end: Option<usize>,
}

/// The file a source names, relative to `base` (the scenario file's folder).
pub fn path_of(source: &RoadSource, base: &Path) -> Result<PathBuf, String> {
    match (&source.xodr, &source.csv) {
        (Some(f), None) | (None, Some(f)) => Ok(base.join(f)),
        (Some(_), Some(_)) => Err("give one of `xodr` and `csv`, not both".into()),
        (None, None) => Err("needs `xodr = \"file.xodr\"` or `csv = \"file.csv\"`".into()),
    }
}

/// The OpenDRIVE lane a source asks for.
fn lane_choice(lane: &Option<LaneSpec>) -> Result<LaneChoice, String> {
    match lane {
        None => Ok(LaneChoice::FirstRightDriving),
        Some(LaneSpec::Id(id)) => Ok(LaneChoice::Id(*id)),
        Some(LaneSpec::Name(n)) if n == "right" => Ok(LaneChoice::FirstRightDriving),
        Some(LaneSpec::Name(n)) if n == "reference" => Ok(LaneChoice::Reference),
        Some(LaneSpec::Name(n)) => Err(format!("lane `{n}`: expected a lane id, \"right\" or \"reference\"")),
    }
}

/// Read the file `source` names (relative to `base`). Errors are one line, naming the road
/// file with its line and column (and, for OpenDRIVE, the element and attribute).
pub fn read(source: &RoadSource, base: &Path) -> Result<ReadRoad, String> {
    let path = path_of(source, base)?;
    let file = path.display().to_string();
    let size = std::fs::metadata(&path).map_err(|e| format!("{file}: cannot read: {e}"))?.len();
    if size > MAX_FILE_BYTES {
        return Err(format!("{file}: {size} bytes is more than the {MAX_FILE_BYTES} a road file may have"));
    }
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{file}: cannot read: {e}"))?;
    let csv_only =
        source.road.is_some() || !source.route.is_empty() || source.lane.is_some() || source.step.is_some();
    if source.xodr.is_some() {
        if source.closed {
            return Err("`closed` applies to `csv` sources (an OpenDRIVE route is open)".into());
        }
        let select = Select {
            road: source.road.clone(),
            route: source.route.clone(),
            lane: lane_choice(&source.lane)?,
        };
        let step = source.step.unwrap_or(DEFAULT_XODR_STEP);
        let path = super::opendrive::read(&text, &file, &select, step).map_err(|e| e.to_string())?;
        let (points, widths) = merge_close(path.points, path.widths);
        let lane = match select.lane {
            LaneChoice::Reference => "the reference line".to_string(),
            _ => format!("lane {}", path.lane),
        };
        let reversed = path.reversed.iter().filter(|r| **r).count();
        let account = format!(
            "OpenDRIVE {file}: road{} {} ({reversed} driven against s), {lane}, {} points every {step} m",
            if path.roads.len() == 1 { "" } else { "s" },
            path.roads.join(" -> "),
            points.len(),
        );
        Ok(ReadRoad { points, widths, account, lap_end: None })
    } else {
        if csv_only {
            return Err("`road`, `route`, `lane` and `step` apply to `xodr` sources".into());
        }
        let line = super::centre_line::read(&text, &file, source.closed).map_err(|e| e.to_string())?;
        let rows = line.points.len() - line.overlap;
        let (points, widths) = merge_close(line.points, line.widths);
        let first = points.first().copied();
        let lap_end = if source.closed { points.iter().rposition(|p| Some(*p) == first) } else { None };
        let account = format!(
            "centre line {file}: {rows} rows{}, {}",
            if widths.is_some() { " with widths" } else { "" },
            if source.closed { "closed lap" } else { "open" }
        );
        Ok(ReadRoad { points, widths, account, lap_end })
    }
}

/// Drop points closer than [`MIN_SPACING`] to the one kept before them (and their widths).
fn merge_close(
    points: Vec<[f64; 2]>,
    widths: Option<Vec<[f64; 2]>>,
) -> (Vec<[f64; 2]>, Option<Vec<[f64; 2]>>) {
    let mut keep = Vec::with_capacity(points.len());
    let mut last: Option<[f64; 2]> = None;
    for p in &points {
        let far = last.is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= MIN_SPACING);
        keep.push(far);
        if far {
            last = Some(*p);
        }
    }
    let pick = |v: Vec<[f64; 2]>| v.into_iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| p).collect();
    (pick(points), widths.map(pick))
}

/// Fill `road.waypoints` and `road.widths` from its source, when it has one and no waypoints
/// yet (a scenario from a save already carries them). `base` is the scenario file's folder.
/// Typed waypoints beside a source are refused: one road, one origin.
pub fn resolve(road: &mut RoadConfig, base: &Path) -> Result<Option<ReadRoad>, String> {
    let Some(source) = &road.source else { return Ok(None) };
    if !road.waypoints.is_empty() {
        return Err("give either `waypoints` or `source`, not both".into());
    }
    if road.widths.is_some() {
        return Err("`widths` come from the source file; do not type them beside it".into());
    }
    let read = read(source, base)?;
    road.waypoints = read.points.clone();
    road.widths = read.widths.clone();
    Ok(Some(read))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data")
    }

    #[test]
    fn reads_the_public_files() {
        let xodr = RoadSource { xodr: Some("xodr/esmini_curves.xodr".into()), ..Default::default() };
        let read = super::read(&xodr, &data()).unwrap();
        assert!(read.points.len() > 100, "{}", read.account);
        assert!(read.widths.is_some());
        assert!(read.account.contains("lane -1"), "{}", read.account);
        let csv = RoadSource { csv: Some("tracks/Norisring.csv".into()), closed: true, ..Default::default() };
        let read = super::read(&csv, &data()).unwrap();
        let end = read.lap_end.unwrap();
        assert_eq!(read.points[end], read.points[0], "the lap ends on its first point");
        assert!(read.account.contains("closed lap"));
    }

    #[test]
    fn refuses_mixed_and_missing_sources() {
        let both = RoadSource { xodr: Some("a".into()), csv: Some("b".into()), ..Default::default() };
        assert!(super::read(&both, &data()).unwrap_err().contains("not both"));
        assert!(super::read(&RoadSource::default(), &data()).unwrap_err().contains("needs"));
        let csv_lane = RoadSource {
            csv: Some("tracks/Norisring.csv".into()),
            lane: Some(LaneSpec::Id(-1)),
            ..Default::default()
        };
        assert!(super::read(&csv_lane, &data()).unwrap_err().contains("apply to `xodr`"));
        let bad_lane = RoadSource {
            xodr: Some("xodr/esmini_curves.xodr".into()),
            lane: Some(LaneSpec::Name("left".into())),
            ..Default::default()
        };
        assert!(super::read(&bad_lane, &data()).unwrap_err().contains("lane `left`"));
        let missing = RoadSource { csv: Some("tracks/none.csv".into()), ..Default::default() };
        assert!(super::read(&missing, &data()).unwrap_err().contains("none.csv: cannot read"));
    }

    #[test]
    fn merging_drops_repeated_points_with_their_widths() {
        let pts = vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0005], [2.0, 0.0]];
        let w = vec![[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0], [5.0, 5.0]];
        let (p, w) = merge_close(pts, Some(w));
        assert_eq!(p, vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
        assert_eq!(w.unwrap(), vec![[1.0, 1.0], [3.0, 3.0], [5.0, 5.0]]);
    }
}
