//! Centre-line files: a road given as points along its centre, one per row, with optional
//! track widths. Two forms are read:
//! - the TUM racetrack database's CSV: a comment header `# x_m,y_m,w_tr_right_m,w_tr_left_m`
//!   (or `# x_m,y_m` for centre lines alone), then rows of numbers;
//! - plain `x,y` (or `x,y,w_right,w_left`) with or without a header line.
//!
//! Columns are found by name when there is a header (`x_m` or `x`, `y_m` or `y`,
//! `w_tr_right_m` or `w_right`, `w_tr_left_m` or `w_left`; other columns are ignored), by
//! position otherwise (2 or 4 columns). Every cell must be a finite number and no width
//! negative; lines starting with `#` after the header and blank lines are skipped. A closed track
//! (a lap: the last point runs back into the first) gets its first two points appended after
//! the first point repeated, so that the spline through the points ([`super::Road`]) passes the
//! seam smoothly; arc length `[0, lap length]` is then one lap. Errors name the file, line and
//! column.

/// A centre line as read: points in driving order and, when the file gives them, the
/// drivable width to the right and to the left of each point, m.
#[derive(Debug, Clone, PartialEq)]
pub struct CentreLine {
    pub points: Vec<[f64; 2]>,
    /// `[right, left]` per point.
    pub widths: Option<Vec<[f64; 2]>>,
    /// Points appended after the lap to close it smoothly (0 for an open line).
    pub overlap: usize,
}

/// Why a centre-line file was refused: `file:line:column: message`.
#[derive(Debug, Clone, PartialEq)]
pub struct CentreLineError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl std::fmt::Display for CentreLineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.message)
    }
}

impl std::error::Error for CentreLineError {}

/// The most rows a centre-line file may hold.
pub const MAX_ROWS: usize = 1_000_000;

/// Where each column is: x, y and the optional widths.
struct Columns {
    x: usize,
    y: usize,
    widths: Option<(usize, usize)>,
    count: usize,
}

impl Columns {
    /// From a header's names; `None` when it does not name x and y.
    fn named(names: &[&str]) -> Option<Columns> {
        let find = |want: &[&str]| names.iter().position(|n| want.contains(&n.trim()));
        let (x, y) = (find(&["x_m", "x"])?, find(&["y_m", "y"])?);
        let right = find(&["w_tr_right_m", "w_right"]);
        let left = find(&["w_tr_left_m", "w_left"]);
        let widths = right.zip(left);
        Some(Columns { x, y, widths, count: names.len() })
    }

    /// By position: `x,y` or `x,y,w_right,w_left`.
    fn positional(count: usize) -> Option<Columns> {
        match count {
            2 => Some(Columns { x: 0, y: 1, widths: None, count }),
            4 => Some(Columns { x: 0, y: 1, widths: Some((2, 3)), count }),
            _ => None,
        }
    }
}

/// Read a centre-line file's text (`file` names it in errors).
pub fn read(text: &str, file: &str, closed: bool) -> Result<CentreLine, CentreLineError> {
    let err = |line: usize, column: usize, message: String| CentreLineError {
        file: file.to_string(),
        line,
        column,
        message,
    };
    let mut columns: Option<Columns> = None;
    let (mut points, mut widths) = (Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() {
            continue;
        }
        let comment = trimmed.strip_prefix('#');
        // The header: the first comment that names columns, or a first row of names.
        if columns.is_none() && points.is_empty() {
            let body = comment.unwrap_or(trimmed);
            let names: Vec<&str> = body.split(',').collect();
            let numeric = names.iter().all(|n| n.trim().parse::<f64>().is_ok());
            if !numeric {
                match Columns::named(&names) {
                    Some(c) => {
                        columns = Some(c);
                        continue;
                    }
                    None if comment.is_some() => continue,
                    None => {
                        return Err(err(
                            line_no,
                            1,
                            format!("header `{trimmed}` names no `x` and `y` columns"),
                        ));
                    }
                }
            }
        }
        if comment.is_some() {
            continue;
        }
        let cells: Vec<&str> = raw.split(',').collect();
        let cols = match &columns {
            Some(c) => c,
            None => columns.insert(Columns::positional(cells.len()).ok_or_else(|| {
                err(
                    line_no,
                    1,
                    format!(
                        "{} columns: a row without a header is `x,y` or `x,y,w_right,w_left`",
                        cells.len()
                    ),
                )
            })?),
        };
        if cells.len() != cols.count {
            return Err(err(
                line_no,
                1,
                format!("{} columns, the file's rows have {}", cells.len(), cols.count),
            ));
        }
        if points.len() >= MAX_ROWS {
            return Err(err(line_no, 1, format!("more than {MAX_ROWS} rows")));
        }
        // 1-based column where cell k starts.
        let column_of = |k: usize| cells[..k].iter().map(|c| c.len() + 1).sum::<usize>() + 1;
        let cell = |k: usize| -> Result<f64, CentreLineError> {
            match cells[k].trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(line_no, column_of(k), format!("`{}` is not a finite number", cells[k].trim()))),
            }
        };
        points.push([cell(cols.x)?, cell(cols.y)?]);
        if let Some((r, l)) = cols.widths {
            let (wr, wl) = (cell(r)?, cell(l)?);
            if wr < 0.0 || wl < 0.0 {
                let k = if wr < 0.0 { r } else { l };
                return Err(err(line_no, column_of(k), "a track width is >= 0".into()));
            }
            widths.push([wr, wl]);
        }
    }
    if points.len() < 4 {
        return Err(err(
            text.lines().count().max(1),
            1,
            format!("{} points, a road needs at least 4", points.len()),
        ));
    }
    let has_widths = columns.as_ref().is_some_and(|c| c.widths.is_some());
    let mut overlap = 0;
    if closed {
        // The lap ends where it started; the first points again let the spline pass the seam.
        let first = points[0];
        let last = points[points.len() - 1];
        let repeat =
            if first == last { vec![points[1], points[2]] } else { vec![first, points[1], points[2]] };
        overlap = repeat.len();
        for (k, p) in repeat.into_iter().enumerate() {
            points.push(p);
            if has_widths {
                let w = widths[(k + usize::from(first == last)) % widths.len()];
                widths.push(w);
            }
        }
    }
    Ok(CentreLine { points, widths: has_widths.then_some(widths), overlap })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_and_tum_files_read_by_name_or_position() {
        let plain = "0,0\n10,0\n20,1\n30,3\n";
        let c = read(plain, "p.csv", false).unwrap();
        assert_eq!(c.points, vec![[0.0, 0.0], [10.0, 0.0], [20.0, 1.0], [30.0, 3.0]]);
        assert_eq!((c.widths, c.overlap), (None, 0));
        let named = "y,x\n0,0\n0,10\n1,20\n3,30\n";
        assert_eq!(read(named, "n.csv", false).unwrap().points, c.points, "columns by name");
        let tum =
            "# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,5,4\n10,0,5,4.5\n# a comment\n\n20,1,6,4\n30,3,6,4\n";
        let t = read(tum, "t.csv", false).unwrap();
        assert_eq!(t.points, c.points);
        assert_eq!(t.widths.unwrap()[1], [5.0, 4.5]);
    }

    #[test]
    fn a_closed_track_repeats_its_first_points() {
        let square = "# x_m,y_m\n0,0\n10,0\n10,10\n0,10\n";
        let c = read(square, "s.csv", true).unwrap();
        assert_eq!(c.overlap, 3);
        assert_eq!(&c.points[4..], &[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]);
        // A file that already repeats its first point at the end.
        let c = read("0,0\n10,0\n10,10\n0,10\n0,0\n", "s.csv", true).unwrap();
        assert_eq!((c.overlap, c.points.len()), (2, 7));
    }

    #[test]
    fn bad_files_are_refused_at_their_place() {
        let refusal = |text: &str| read(text, "bad.csv", false).unwrap_err().to_string();
        assert_eq!(refusal("0,0\n1,x\n2,0\n3,0\n"), "bad.csv:2:3: `x` is not a finite number");
        assert_eq!(refusal("0,0\n1,NaN\n2,0\n3,0\n"), "bad.csv:2:3: `NaN` is not a finite number");
        assert_eq!(refusal("0,0\n1,0,2\n"), "bad.csv:2:1: 3 columns, the file's rows have 2");
        assert_eq!(
            refusal("0,0,1\n"),
            "bad.csv:1:1: 3 columns: a row without a header is `x,y` or `x,y,w_right,w_left`"
        );
        assert_eq!(
            refusal("# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,1,-1\n"),
            "bad.csv:2:7: a track width is >= 0"
        );
        assert_eq!(refusal("0,0\n1,0\n2,0\n"), "bad.csv:3:1: 3 points, a road needs at least 4");
        assert_eq!(refusal("a,b\n0,0\n"), "bad.csv:1:1: header `a,b` names no `x` and `y` columns");
        assert!(refusal("").contains("0 points"));
    }

    /// The TUM racetrack database's Norisring (tests/data/tracks, licence there): 2.3 km of
    /// centre line every ~5 m with widths, read whole.
    #[test]
    fn the_norisring_file_reads() {
        let text = include_str!("../../../../tests/data/tracks/Norisring.csv");
        let c = read(text, "Norisring.csv", true).unwrap();
        let rows = text.lines().filter(|l| !l.starts_with('#')).count();
        assert_eq!(c.points.len(), rows + c.overlap);
        assert_eq!(c.points[0], [-1.196326, -0.660119]);
        let w = c.widths.as_ref().unwrap();
        assert_eq!(w[0], [7.520, 7.291]);
        let lap: f64 =
            c.points[..rows].windows(2).map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1])).sum();
        assert!((2200.0..2400.0).contains(&lap), "{lap}");
        assert!(w.iter().all(|w| w[0] > 4.0 && w[1] > 4.0));
        // The road the simulator drives through it: one lap plus the closing overlap, its
        // tightest corner (the hairpin) about 10 m in radius and no sharper than the data.
        let road = super::super::Road::from_waypoints(&c.points, 0.5).unwrap();
        assert!(road.length() > lap && road.length() < lap + 20.0, "{} vs {lap}", road.length());
        let r = road.min_radius(0.0, lap);
        assert!((5.0..30.0).contains(&r), "min radius {r}");
    }

    proptest::proptest! {
        /// Generated tracks written in the TUM format (shortest round-trip decimals) read back
        /// to the same points and widths, open or closed.
        #[test]
        fn generated_tum_files_read_back(
            rows in proptest::collection::vec((-1e5f64..1e5, -1e5f64..1e5, 0.0f64..50.0, 0.0f64..50.0), 4..60),
            closed: bool,
        ) {
            let mut text = String::from("# x_m,y_m,w_tr_right_m,w_tr_left_m\n");
            for (x, y, r, l) in &rows {
                text.push_str(&format!("{x},{y},{r},{l}\n"));
            }
            let c = read(&text, "g.csv", closed).unwrap();
            let n = rows.len();
            proptest::prop_assert_eq!(c.points.len(), n + c.overlap);
            for (k, (x, y, r, l)) in rows.iter().enumerate() {
                proptest::prop_assert_eq!(c.points[k], [*x, *y]);
                proptest::prop_assert_eq!(c.widths.as_ref().unwrap()[k], [*r, *l]);
            }
            proptest::prop_assert_eq!(c.overlap > 0, closed);
        }

        /// Arbitrary text is read or refused with a located error, never a panic.
        #[test]
        fn arbitrary_text_never_panics(text in "[0-9eE.,+\\- #xym_a-z\n]{0,300}", closed: bool) {
            if let Err(e) = read(&text, "r.csv", closed) {
                proptest::prop_assert!(e.line >= 1 && e.column >= 1);
            }
        }
    }
}
