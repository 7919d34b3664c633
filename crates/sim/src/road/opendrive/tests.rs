use super::*;
use proptest::prelude::*;

const CURVES: &str =
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/xodr/esmini_curves.xodr"));
const PP3: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/xodr/road_geometry_param_poly3_length_match_valid.xodr"
));
const LINKED: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/xodr/road_geometry_contact_point_valid_1.xodr"
));

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[track_caller]
fn near(a: [f64; 2], b: [f64; 2], tol: f64) {
    assert!(dist(a, b) <= tol, "{a:?} vs {b:?}: {} > {tol}", dist(a, b));
}

fn sel(lane: LaneChoice) -> Select {
    Select { lane, ..Default::default() }
}

fn route(ids: &[&str], lane: LaneChoice) -> Select {
    Select { road: None, route: ids.iter().map(|s| s.to_string()).collect(), lane }
}

/// Composite Simpson of `(cos theta, sin theta)` over `[0, ds]` with about `h` m intervals.
fn simpson_dir(theta: impl Fn(f64) -> f64, ds: f64, h: f64) -> [f64; 2] {
    let n = (2 * ((ds / h / 2.0).ceil() as usize)).max(2);
    let dh = ds / n as f64;
    let mut acc = [0.0, 0.0];
    for i in 0..=n {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let th = theta(i as f64 * dh);
        acc[0] += w * th.cos();
        acc[1] += w * th.sin();
    }
    [acc[0] * dh / 3.0, acc[1] * dh / 3.0]
}

/// 1-based line of the first occurrence of `needle`.
fn line_of(text: &str, needle: &str) -> u32 {
    let at = text.find(needle).unwrap_or_else(|| panic!("{needle} not in text"));
    1 + text[..at].matches('\n').count() as u32
}

/// One road per entry: (id, geometry xml, lanes xml, link xml).
fn doc(roads: &[(&str, &str, &str, &str)]) -> String {
    let mut t =
        String::from("<?xml version=\"1.0\"?>\n<OpenDRIVE>\n<header revMajor=\"1\" revMinor=\"6\"/>\n");
    for (id, geoms, lanes, link) in roads {
        t += &format!(
            "<road id=\"{id}\" length=\"0\" junction=\"-1\">\n<link>\n{link}</link>\n<planView>\n{geoms}</planView>\n<lanes>\n{lanes}</lanes>\n</road>\n"
        );
    }
    t + "</OpenDRIVE>\n"
}

fn line_geom(s: f64, x: f64, y: f64, hdg: f64, len: f64) -> String {
    format!("<geometry s=\"{s}\" x=\"{x}\" y=\"{y}\" hdg=\"{hdg}\" length=\"{len}\">\n<line/>\n</geometry>\n")
}

/// A laneSection at `s` with lanes (id, type, width a).
fn section(s: f64, lanes: &[(i32, &str, f64)]) -> String {
    let mut left = String::new();
    let mut right = String::new();
    for &(id, ty, w) in lanes {
        let l = format!(
            "<lane id=\"{id}\" type=\"{ty}\">\n<width sOffset=\"0\" a=\"{w}\" b=\"0\" c=\"0\" d=\"0\"/>\n</lane>\n"
        );
        if id > 0 { left += &l } else { right += &l }
    }
    format!(
        "<laneSection s=\"{s}\">\n<left>\n{left}</left>\n<center>\n<lane id=\"0\" type=\"none\"/>\n</center>\n<right>\n{right}</right>\n</laneSection>\n"
    )
}

const TWO_LANES: &[(i32, &str, f64)] = &[(1, "driving", 3.5), (-1, "driving", 3.5)];

// ----------------------------------------------------------------------------- geometry

#[test]
fn line_is_straight() {
    let g = Geom::new(5.0, 1.0, 2.0, 0.7, 30.0, ShapeSpec::Line);
    for ds in [0.0, 1.5, 12.0, 30.0] {
        let (p, h) = g.eval(ds);
        near(p, [1.0 + ds * 0.7f64.cos(), 2.0 + ds * 0.7f64.sin()], 1e-12);
        assert_eq!(h, 0.7);
    }
}

#[test]
fn arc_lies_on_its_circle() {
    for (k, hdg) in [(0.02, 0.3), (-0.05, -2.0), (0.5, 1.0)] {
        let (x0, y0, len) = (10.0, -4.0, 60.0);
        let g = Geom::new(0.0, x0, y0, hdg, len, ShapeSpec::Arc { k });
        let centre = [x0 - hdg.sin() / k, y0 + hdg.cos() / k];
        for ds in [0.0, 0.1, 7.0, 31.4, 60.0] {
            let (p, h) = g.eval(ds);
            assert!((dist(p, centre) - 1.0 / k.abs()).abs() < 1e-9);
            let th = hdg + k * ds;
            near(p, [x0 + (th.sin() - hdg.sin()) / k, y0 - (th.cos() - hdg.cos()) / k], 1e-9);
            assert!((h - th).abs() < 1e-12);
        }
    }
    // A vanishing curvature is a line (within k L^2 / 2 = 5e-11 m).
    let g = Geom::new(0.0, 0.0, 0.0, 0.2, 100.0, ShapeSpec::Arc { k: 1e-14 });
    near(g.eval(100.0).0, [100.0 * 0.2f64.cos(), 100.0 * 0.2f64.sin()], 1e-9);
}

#[test]
fn spiral_against_fine_integration() {
    for (k0, k1, len, hdg) in [(-0.01, 0.03, 100.0, 0.4), (0.0, 0.5, 40.0, -1.0), (0.2, -0.1, 100.0, 3.0)] {
        let (x0, y0) = (3.0, 4.0);
        let g = Geom::new(0.0, x0, y0, hdg, len, ShapeSpec::Spiral { k0, k1 });
        let theta = |q: f64| hdg + k0 * q + (k1 - k0) * q * q / (2.0 * len);
        for ds in [0.0, 0.7, 13.3, 0.5 * len, len - 0.01, len] {
            let d = simpson_dir(theta, ds, 1e-4);
            let (p, h) = g.eval(ds);
            near(p, [x0 + d[0], y0 + d[1]], 1e-9);
            assert!((h - theta(ds)).abs() < 1e-12);
        }
        let end_heading = hdg + 0.5 * (k0 + k1) * len;
        assert!((g.eval(len).1 - end_heading).abs() < 1e-12);
    }
}

#[test]
fn spiral_with_constant_curvature_is_an_arc() {
    let s = Geom::new(0.0, 1.0, 1.0, 0.5, 120.0, ShapeSpec::Spiral { k0: 0.02, k1: 0.02 });
    let a = Geom::new(0.0, 1.0, 1.0, 0.5, 120.0, ShapeSpec::Arc { k: 0.02 });
    let l = Geom::new(0.0, 1.0, 1.0, 0.5, 120.0, ShapeSpec::Line);
    let z = Geom::new(0.0, 1.0, 1.0, 0.5, 120.0, ShapeSpec::Spiral { k0: 0.0, k1: 0.0 });
    for ds in [0.0, 3.3, 60.0, 119.0, 120.0] {
        near(s.eval(ds).0, a.eval(ds).0, 1e-9);
        assert!((s.eval(ds).1 - a.eval(ds).1).abs() < 1e-12);
        near(z.eval(ds).0, l.eval(ds).0, 1e-9);
    }
}

#[test]
fn poly3_against_hand_computed_points() {
    // v = c u^2: arc length s(u) = u sqrt(1 + 4c^2u^2) / 2 + asinh(2cu) / (4c).
    let c = 0.01;
    let (x0, y0, hdg) = (10.0, -5.0, 0.3);
    let g = Geom::new(0.0, x0, y0, hdg, 60.0, ShapeSpec::Poly3 { c: [0.0, 0.0, c, 0.0] });
    let (t, n) = ([hdg.cos(), hdg.sin()], [-hdg.sin(), hdg.cos()]);
    for u in [0.0, 5.0, 20.0, 50.0] {
        let s = u * (1.0 + 4.0 * c * c * u * u).sqrt() / 2.0 + (2.0 * c * u).asinh() / (4.0 * c);
        let v = c * u * u;
        let (p, h) = g.eval(s);
        near(p, [x0 + u * t[0] + v * n[0], y0 + u * t[1] + v * n[1]], 1e-9);
        assert!((h - (hdg + (2.0 * c * u).atan())).abs() < 1e-9);
    }
    // A constant v = a: a line shifted sideways.
    let g = Geom::new(0.0, 0.0, 0.0, 0.0, 50.0, ShapeSpec::Poly3 { c: [0.5, 0.0, 0.0, 0.0] });
    near(g.eval(20.0).0, [20.0, 0.5], 1e-12);
}

#[test]
fn param_poly3_arc_length_range() {
    let (x0, y0, hdg) = (2.0, 3.0, -0.4);
    let u = [0.0, 1.0, 0.01, -0.0002];
    let v = [0.0, 0.0, 0.02, 0.0005];
    let g = Geom::new(0.0, x0, y0, hdg, 20.0, ShapeSpec::ParamPoly3 { u, v, normalized: false });
    for p in [0.0f64, 3.0, 11.5, 20.0] {
        let uu = p + 0.01 * p * p - 0.0002 * p * p * p;
        let vv = 0.02 * p * p + 0.0005 * p * p * p;
        let expect = [x0 + uu * hdg.cos() - vv * hdg.sin(), y0 + uu * hdg.sin() + vv * hdg.cos()];
        let (pt, h) = g.eval(p);
        near(pt, expect, 1e-12);
        let du = 1.0 + 0.02 * p - 0.0006 * p * p;
        let dv = 0.04 * p + 0.0015 * p * p;
        assert!((h - (hdg + dv.atan2(du))).abs() < 1e-12);
    }
}

#[test]
fn param_poly3_normalized_range() {
    // A straight line at atan2(40, 30), length 50, uniform speed.
    let g = Geom::new(
        0.0,
        1.0,
        1.0,
        0.5,
        50.0,
        ShapeSpec::ParamPoly3 { u: [0.0, 30.0, 0.0, 0.0], v: [0.0, 40.0, 0.0, 0.0], normalized: true },
    );
    for ds in [0.0, 10.0, 33.3, 50.0] {
        let (u, v) = (0.6 * ds, 0.8 * ds);
        near(
            g.eval(ds).0,
            [1.0 + u * 0.5f64.cos() - v * 0.5f64.sin(), 1.0 + u * 0.5f64.sin() + v * 0.5f64.cos()],
            1e-9,
        );
    }
    // u = L p^2 (speed 0 at p = 0): arc length L p^2, so the point at ds is (ds, 0).
    let g = Geom::new(
        0.0,
        0.0,
        0.0,
        0.0,
        80.0,
        ShapeSpec::ParamPoly3 { u: [0.0, 0.0, 80.0, 0.0], v: [0.0; 4], normalized: true },
    );
    for ds in [0.0, 1e-3, 2.5, 40.0, 79.0, 80.0] {
        near(g.eval(ds).0, [ds, 0.0], 1e-9);
    }
    // A curved one: it ends at p = 1 and its points lie on the curve at the right arc length.
    let (u, v) = ([0.0, 40.0, 5.0, -2.0], [0.0, 0.0, 10.0, 3.0]);
    let speed = |p: f64| cubic_d(&u, p).hypot(cubic_d(&v, p));
    let mut a = 0.0;
    let n = 200_000;
    for i in 0..n {
        let p = (i as f64 + 0.5) / n as f64;
        a += speed(p) / n as f64;
    }
    let g = Geom::new(0.0, 0.0, 0.0, 0.0, a, ShapeSpec::ParamPoly3 { u, v, normalized: true });
    near(g.eval(a).0, [cubic(&u, 1.0), cubic(&v, 1.0)], 1e-6);
    // Half way by arc length: measured independently by the midpoint rule.
    let mut acc = 0.0;
    let mut p_half = 1.0;
    for i in 0..n {
        let p = (i as f64 + 0.5) / n as f64;
        acc += speed(p) / n as f64;
        if acc >= 0.5 * a {
            p_half = (i + 1) as f64 / n as f64;
            break;
        }
    }
    near(g.eval(0.5 * a).0, [cubic(&u, p_half), cubic(&v, p_half)], 1e-3);
}

// ----------------------------------------------------------------------------- lanes

fn straight_lanes_doc() -> String {
    let lanes = format!(
        "<laneOffset s=\"0\" a=\"0.5\" b=\"0\" c=\"0\" d=\"0\"/>\n{}",
        section(
            0.0,
            &[(1, "sidewalk", 1.0), (-1, "driving", 3.5), (-2, "driving", 3.0), (-3, "border", 1.0)]
        )
    );
    doc(&[("1", &line_geom(0.0, 0.0, 0.0, 0.0, 100.0), &lanes, "")])
}

#[test]
fn lane_offsets_on_a_straight_road() {
    let text = straight_lanes_doc();
    let cases: [(LaneChoice, i32, f64, Option<[f64; 2]>); 5] = [
        (LaneChoice::Id(-2), -2, 0.5 - 3.5 - 1.5, Some([1.5, 1.5 + 3.5])),
        (LaneChoice::FirstRightDriving, -1, 0.5 - 1.75, Some([1.75 + 3.0, 1.75])),
        (LaneChoice::Reference, 0, 0.0, None),
        (LaneChoice::Id(0), 0, 0.5, Some([3.5 + 3.0, 0.0])),
        (LaneChoice::Id(1), 1, 0.5 + 0.5, Some([0.5 + 3.5 + 3.0, 0.5])),
    ];
    for (choice, lane, t, w) in cases {
        let p = read(&text, "t.xodr", &sel(choice), 10.0).unwrap();
        assert_eq!(p.lane, lane, "{choice:?}");
        assert_eq!(p.points.len(), 11);
        assert_eq!(p.roads, vec!["1".to_string()]);
        assert_eq!(p.length, 100.0);
        for (i, q) in p.points.iter().enumerate() {
            near(*q, [10.0 * i as f64, t], 1e-12);
        }
        match (w, &p.widths) {
            (None, None) => {}
            (Some(w), Some(ws)) => ws.iter().for_each(|x| near(*x, w, 1e-12)),
            other => panic!("{choice:?}: {other:?}"),
        }
    }
}

#[test]
fn lane_width_varies_along_s() {
    let lanes = "<laneOffset s=\"0\" a=\"0\" b=\"0.01\" c=\"0\" d=\"0\"/>\n\
         <laneOffset s=\"50\" a=\"0.5\" b=\"0\" c=\"0.0001\" d=\"0\"/>\n\
         <laneSection s=\"0\">\n<right>\n<lane id=\"-1\" type=\"driving\">\n\
         <width sOffset=\"0\" a=\"3\" b=\"0.02\" c=\"-0.0001\" d=\"0.000001\"/>\n\
         <width sOffset=\"40\" a=\"3.64\" b=\"0\" c=\"0\" d=\"0\"/>\n</lane>\n</right>\n</laneSection>\n\
         <laneSection s=\"70\">\n<right>\n<lane id=\"-1\" type=\"driving\">\n\
         <width sOffset=\"0\" a=\"2.5\" b=\"0.01\" c=\"0\" d=\"0\"/>\n</lane>\n\
         <lane id=\"-2\" type=\"driving\">\n<width sOffset=\"0\" a=\"3\" b=\"0\" c=\"0\" d=\"0\"/>\n</lane>\n\
         </right>\n</laneSection>\n";
    let text = doc(&[("7", &line_geom(0.0, 0.0, 0.0, 0.0, 100.0), lanes, "")]);
    let p = read(&text, "t.xodr", &sel(LaneChoice::Id(-1)), 5.0).unwrap();
    assert_eq!(p.points.len(), 21);
    let widths = p.widths.as_ref().unwrap();
    for (i, q) in p.points.iter().enumerate() {
        let s = 5.0 * i as f64;
        let off = if s < 50.0 { 0.01 * s } else { 0.5 + 0.0001 * (s - 50.0).powi(2) };
        let (w, w2) = if s < 40.0 {
            (3.0 + 0.02 * s - 0.0001 * s * s + 0.000001 * s * s * s, 0.0)
        } else if s < 70.0 {
            (3.64, 0.0)
        } else {
            (2.5 + 0.01 * (s - 70.0), 3.0)
        };
        near(*q, [s, off - 0.5 * w], 1e-12);
        near(widths[i], [0.5 * w + w2, 0.5 * w], 1e-12);
    }
}

#[test]
fn lanes_on_an_arc_are_concentric() {
    let geom = "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"100\">\n<arc curvature=\"0.02\"/>\n</geometry>\n";
    let text = doc(&[("1", geom, &section(0.0, TWO_LANES), "")]);
    for (lane, r) in [(-1, 50.0 + 1.75), (1, 50.0 - 1.75)] {
        let p = read(&text, "t.xodr", &sel(LaneChoice::Id(lane)), 2.0).unwrap();
        for q in &p.points {
            assert!((dist(*q, [0.0, 50.0]) - r).abs() < 1e-9);
        }
    }
}

// ----------------------------------------------------------------------------- routes

/// Road 1: (0,0) east 100 m, successor road 2 at its end. Road 2: from (150,0) west 50 m,
/// successor road 1 at its end: the two roads meet end to end.
fn end_to_end_doc(gap: f64) -> String {
    let lanes = section(0.0, TWO_LANES);
    doc(&[
        (
            "1",
            &line_geom(0.0, 0.0, 0.0, 0.0, 100.0),
            &lanes,
            "<successor elementType=\"road\" elementId=\"2\" contactPoint=\"end\"/>\n",
        ),
        (
            "2",
            &line_geom(0.0, 150.0 + gap, 0.0, std::f64::consts::PI, 50.0),
            &lanes,
            "<successor elementType=\"road\" elementId=\"1\" contactPoint=\"end\"/>\n",
        ),
        ("3", &line_geom(0.0, 500.0, 0.0, 0.0, 10.0), &lanes, ""),
    ])
}

#[test]
fn route_drives_a_road_against_its_s() {
    let text = end_to_end_doc(0.0);
    let p = read(&text, "t.xodr", &route(&["1", "2"], LaneChoice::FirstRightDriving), 10.0).unwrap();
    assert_eq!(p.reversed, vec![false, true]);
    assert_eq!(p.lane, -1);
    assert_eq!(p.length, 150.0);
    assert_eq!(p.points.len(), 16);
    for (i, q) in p.points.iter().enumerate() {
        near(*q, [10.0 * i as f64, -1.75], 1e-9);
    }
    for w in p.widths.as_ref().unwrap() {
        near(*w, [1.75, 1.75 + 3.5], 1e-12);
    }
    // The other way round: road 2 along s, then road 1 backwards; the driver's right is north.
    let p = read(&text, "t.xodr", &route(&["2", "1"], LaneChoice::FirstRightDriving), 10.0).unwrap();
    assert_eq!(p.reversed, vec![false, true]);
    assert_eq!(p.points.len(), 16);
    for (i, q) in p.points.iter().enumerate() {
        near(*q, [150.0 - 10.0 * i as f64, 1.75], 1e-9);
    }
    // The oncoming lane, numbered from the driver: +1.
    let p = read(&text, "t.xodr", &route(&["1", "2"], LaneChoice::Id(1)), 10.0).unwrap();
    assert!(p.points.iter().all(|q| (q[1] - 1.75).abs() < 1e-9));
}

#[test]
fn route_errors() {
    let text = end_to_end_doc(0.0);
    let e = read(&text, "t.xodr", &route(&["1", "3"], LaneChoice::Reference), 1.0).unwrap_err();
    assert!(e.message.contains("not linked"), "{e}");
    assert_eq!(e.element, "road id=\"1\"");
    assert_eq!(e.line, line_of(&text, "<road id=\"1\""));

    let text = end_to_end_doc(0.5);
    let e = read(&text, "t.xodr", &route(&["1", "2"], LaneChoice::Reference), 1.0).unwrap_err();
    assert!(e.message.contains("0.500000 m apart"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / link / successor");

    let e = read(
        &end_to_end_doc(0.0),
        "t.xodr",
        &Select { road: Some("2".into()), ..route(&["1"], LaneChoice::Reference) },
        1.0,
    )
    .unwrap_err();
    assert!(e.message.contains("not the route's first road"), "{e}");
}

#[test]
fn route_through_a_junction_needs_the_connecting_road() {
    let lanes = section(0.0, TWO_LANES);
    let text = doc(&[
        (
            "1",
            &line_geom(0.0, 0.0, 0.0, 0.0, 100.0),
            &lanes,
            "<successor elementType=\"junction\" elementId=\"9\"/>\n",
        ),
        // A connecting road that names road 1 as its predecessor.
        (
            "5",
            &line_geom(0.0, 100.0, 0.0, 0.0, 20.0),
            &lanes,
            "<predecessor elementType=\"road\" elementId=\"1\" contactPoint=\"end\"/>\n",
        ),
        ("6", &line_geom(0.0, 120.0, 0.0, 0.0, 20.0), &lanes, ""),
    ]);
    let p = read(&text, "t.xodr", &route(&["1", "5"], LaneChoice::FirstRightDriving), 5.0).unwrap();
    assert_eq!(p.points.len(), 25);
    assert_eq!(p.length, 120.0);
    let e = read(&text, "t.xodr", &route(&["1", "6"], LaneChoice::FirstRightDriving), 5.0).unwrap_err();
    assert!(e.message.starts_with("junction connections are not supported: give a route of roads"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / link / successor");
    assert_eq!(e.line, line_of(&text, "<successor elementType=\"junction\""));
}

// ----------------------------------------------------------------------------- malformed files

fn one_road(geoms: &str) -> String {
    doc(&[("1", geoms, &section(0.0, TWO_LANES), "")])
}

#[test]
fn truncated_xml_is_located() {
    let text = straight_lanes_doc();
    let cut = &text[..text.len() / 2];
    let e = read(cut, "cut.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.element, "document");
    assert!(e.message.starts_with("not XML"), "{e}");
    assert!(e.line >= 1 && e.line <= 1 + cut.matches('\n').count() as u32 + 1);
    assert!(e.to_string().starts_with("cut.xodr:"));
}

#[test]
fn missing_and_bad_attributes_are_located() {
    let text = one_road("<geometry s=\"0\" x=\"0\" y=\"0\" length=\"10\">\n<line/>\n</geometry>\n");
    let e = read(&text, "m.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("hdg"));
    assert_eq!(e.message, "missing");
    assert_eq!(e.element, "road id=\"1\" / planView / geometry[1]");
    assert_eq!(e.line, line_of(&text, "<geometry"));
    assert_eq!(e.column, 1);

    let text = one_road(
        &(line_geom(0.0, 0.0, 0.0, 0.0, 10.0)
            + "<geometry s=\"10\" x=\"10\" y=\"0\"\n   hdg=\"nan\" length=\"10\">\n<line/>\n</geometry>\n"),
    );
    let e = read(&text, "n.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("hdg"));
    assert!(e.message.contains("not a finite number"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / planView / geometry[2]");
    assert_eq!(e.line, line_of(&text, "hdg=\"nan\""));
    assert_eq!(e.column, 4);
    assert_eq!(
        e.to_string(),
        format!(
            "n.xodr:{}:4: road id=\"1\" / planView / geometry[2] attribute `hdg`: not a finite number: \"nan\"",
            e.line
        )
    );

    let text =
        one_road("<geometry s=\"0\" x=\"abc\" y=\"0\" hdg=\"0\" length=\"10\">\n<line/>\n</geometry>\n");
    let e = read(&text, "x.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("x"));
    assert!(e.message.contains("not a number"), "{e}");

    let text = one_road("<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"0\">\n<line/>\n</geometry>\n");
    let e = read(&text, "z.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("length"));
    assert!(e.message.contains("not positive"), "{e}");

    let text = one_road(
        "<geometry s=\"0\" x=\"0\" y=\"0\" hdg=\"0\" length=\"10\">\n<spiral curvStart=\"0\"/>\n</geometry>\n",
    );
    let e = read(&text, "s.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("curvEnd"));
    assert_eq!(e.element, "road id=\"1\" / planView / geometry[1] / spiral");
    assert_eq!(e.line, line_of(&text, "<spiral"));
}

#[test]
fn unknown_geometry_is_named() {
    let text = one_road(
        &(line_geom(0.0, 0.0, 0.0, 0.0, 10.0)
            + "<geometry s=\"10\" x=\"10\" y=\"0\" hdg=\"0\" length=\"5\">\n  <clothoidX/>\n</geometry>\n"),
    );
    let e = read(&text, "u.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("unsupported geometry element `clothoidX`"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / planView / geometry[2] / clothoidX");
    assert_eq!(e.line, line_of(&text, "<clothoidX"));
    assert_eq!(e.column, 3);
}

#[test]
fn gap_between_geometries_is_reported() {
    let text = one_road(&(line_geom(0.0, 0.0, 0.0, 0.0, 100.0) + &line_geom(100.0, 101.0, 0.0, 0.0, 10.0)));
    let e = read(&text, "g.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("gap 1.000000 m"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / planView / geometry[2]");
    assert_eq!(e.line, line_of(&text, "<geometry s=\"100\""));
    // A jump in s alone.
    let text = one_road(&(line_geom(0.0, 0.0, 0.0, 0.0, 100.0) + &line_geom(90.0, 100.0, 0.0, 0.0, 10.0)));
    let e = read(&text, "g.xodr", &Select::default(), 1.0).unwrap_err();
    assert_eq!(e.attribute.as_deref(), Some("s"));
}

#[test]
fn unknown_road_and_lane_are_reported() {
    let text = straight_lanes_doc();
    let e = read(&text, "r.xodr", &Select { road: Some("9".into()), ..Default::default() }, 1.0).unwrap_err();
    assert!(e.message.contains("no road with id \"9\" (roads: 1)"), "{e}");
    assert_eq!(e.element, "OpenDRIVE");
    assert_eq!(e.line, line_of(&text, "<OpenDRIVE"));

    let e = read(&text, "r.xodr", &sel(LaneChoice::Id(-5)), 1.0).unwrap_err();
    assert!(e.message.contains("lane -5 not found (lanes here: -3, -2, -1, 0, 1)"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / lanes / laneSection[1]");
    assert_eq!(e.line, line_of(&text, "<laneSection"));

    let no_right =
        doc(&[("1", &line_geom(0.0, 0.0, 0.0, 0.0, 10.0), &section(0.0, &[(1, "driving", 3.0)]), "")]);
    let e = read(&no_right, "r.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("no lane of type \"driving\" on the right"), "{e}");
}

#[test]
fn lane_missing_in_a_later_section_is_located() {
    let lanes =
        section(0.0, &[(-1, "driving", 3.5), (-2, "driving", 3.0)]) + &section(60.0, &[(-1, "driving", 3.5)]);
    let text = doc(&[("1", &line_geom(0.0, 0.0, 0.0, 0.0, 100.0), &lanes, "")]);
    let e = read(&text, "l.xodr", &sel(LaneChoice::Id(-2)), 10.0).unwrap_err();
    assert!(e.message.contains("lane -2 not found (lanes here: -1, 0)"), "{e}");
    assert_eq!(e.element, "road id=\"1\" / lanes / laneSection[2]");
    assert_eq!(e.line, line_of(&text, "<laneSection s=\"60\""));
    // Lane -1 runs through both sections; at s = 60 the narrower section's widths apply.
    let p = read(&text, "l.xodr", &sel(LaneChoice::Id(-1)), 10.0).unwrap();
    let w = p.widths.unwrap();
    near(w[5], [1.75 + 3.0, 1.75], 1e-12);
    near(w[6], [1.75, 1.75], 1e-12);
}

#[test]
fn other_refusals() {
    let e = read("<OpenDRIVE>\n<header/>\n</OpenDRIVE>", "e.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("no `road`"), "{e}");
    let e = read("<OpenDRIV>\n</OpenDRIV>", "e.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("not `OpenDRIVE`"), "{e}");
    let text = straight_lanes_doc();
    for step in [0.001, 0.0, -1.0, 1000.0, f64::NAN] {
        let e = read(&text, "e.xodr", &Select::default(), step).unwrap_err();
        assert!(e.message.contains("outside [0.01, 100] m"), "{e}");
    }
    // A path longer than 1e6 m, and one with too many points.
    let long = one_road(
        &(line_geom(0.0, 0.0, 0.0, 0.0, 600_000.0) + &line_geom(600_000.0, 600_000.0, 0.0, 0.0, 600_000.0)),
    );
    let e = read(&long, "e.xodr", &sel(LaneChoice::Reference), 100.0).unwrap_err();
    assert!(e.message.contains("longer than 1000000 m"), "{e}");
    let e = read(&one_road(&line_geom(0.0, 0.0, 0.0, 0.0, 200_000.0)), "e.xodr", &Select::default(), 0.01)
        .unwrap_err();
    assert!(e.message.contains("more than 10000000 points"), "{e}");
    // Too many geometries.
    let mut geoms = String::with_capacity(8_000_000);
    for i in 0..=MAX_GEOMETRIES {
        geoms += &line_geom(i as f64, i as f64, 0.0, 0.0, 1.0);
    }
    let e = read(&one_road(&geoms), "e.xodr", &Select::default(), 1.0).unwrap_err();
    assert!(e.message.contains("more than 100000 geometries"), "{e}");
    // Border-defined lanes.
    let lanes = "<laneSection s=\"0\">\n<right>\n<lane id=\"-1\" type=\"driving\">\n<border sOffset=\"0\" a=\"3\" b=\"0\" c=\"0\" d=\"0\"/>\n</lane>\n</right>\n</laneSection>\n";
    let e = read(
        &doc(&[("1", &line_geom(0.0, 0.0, 0.0, 0.0, 10.0), lanes, "")]),
        "b.xodr",
        &Select::default(),
        1.0,
    )
    .unwrap_err();
    assert!(e.message.contains("`border`"), "{e}");
}

#[test]
fn display_format() {
    let e = OpenDriveError {
        file: "a.xodr".into(),
        line: 3,
        column: 5,
        element: "road id=\"1\" / planView / geometry[3]".into(),
        attribute: Some("x".into()),
        message: "missing".into(),
    };
    assert_eq!(e.to_string(), "a.xodr:3:5: road id=\"1\" / planView / geometry[3] attribute `x`: missing");
    let e = OpenDriveError { attribute: None, ..e };
    assert_eq!(e.to_string(), "a.xodr:3:5: road id=\"1\" / planView / geometry[3]: missing");
}

// ----------------------------------------------------------------------------- real files

/// Sum of the `length` attributes of a road's geometries, read independently.
fn geometry_length_sum(text: &str, road: &str) -> f64 {
    let d = roxmltree::Document::parse(text).unwrap();
    let r = d.descendants().find(|n| n.has_tag_name("road") && n.attribute("id") == Some(road)).unwrap();
    r.descendants()
        .filter(|n| n.has_tag_name("geometry"))
        .map(|g| g.attribute("length").unwrap().parse::<f64>().unwrap())
        .sum()
}

#[track_caller]
fn check_continuity(p: &DrivenPath, max_gap: f64) {
    assert!(p.points.len() >= 2);
    for q in &p.points {
        assert!(q[0].is_finite() && q[1].is_finite());
    }
    for w in p.points.windows(2) {
        let d = dist(w[0], w[1]);
        assert!(d <= max_gap && d > 0.0, "{w:?}: {d} > {max_gap}");
    }
}

/// Each geometry, evaluated at its end, lands on the next one's start (as written by the
/// file's tool).
fn check_geometry_joins(text: &str, road: &str, tol: f64) {
    let d = roxmltree::Document::parse(text).unwrap();
    let cx = Cx { doc: &d, file: "f" };
    let node = d.descendants().find(|n| n.has_tag_name("road") && n.attribute("id") == Some(road)).unwrap();
    let r = cx.road(node).unwrap();
    for w in r.geoms.windows(2) {
        near(w[0].eval(w[0].len).0, [w[1].x, w[1].y], tol);
    }
}

#[test]
fn real_file_with_spirals() {
    let sum = geometry_length_sum(CURVES, "1");
    let d = roxmltree::Document::parse(CURVES).unwrap();
    let road = d.descendants().find(|n| n.has_tag_name("road")).unwrap();
    let declared: f64 = road.attribute("length").unwrap().parse().unwrap();
    assert!((sum - declared).abs() < 1e-9);
    let p = read(CURVES, "esmini_curves.xodr", &sel(LaneChoice::Reference), 1.0).unwrap();
    assert!((p.length - sum).abs() < 1e-9);
    assert_eq!(p.points.len(), 1156);
    // esmini wrote each geometry's start up to 1.6e-5 m from the previous one's end: a step
    // across a joint can be that much longer than 1 m.
    check_continuity(&p, 1.0 + 2e-5);
    near(p.points[0], [0.0, 0.0], 1e-12);
    // The last geometry is a line: its end in closed form.
    let last = road.descendants().rfind(|n| n.has_tag_name("geometry")).unwrap();
    let attr = |k: &str| last.attribute(k).unwrap().parse::<f64>().unwrap();
    let (x, y, h, l) = (attr("x"), attr("y"), attr("hdg"), attr("length"));
    near(*p.points.last().unwrap(), [x + l * f64::cos(h), y + l * f64::sin(h)], 1e-9);
    // The spirals and arcs end where esmini's next geometry starts (it wrote them 1e-5 apart).
    check_geometry_joins(CURVES, "1", 2e-5);
    // The first right driving lane: -1, 3.07 m wide; drivable: its half to the right (the
    // next lane is a border), its half plus lane 1 to the left.
    let p = read(CURVES, "esmini_curves.xodr", &Select::default(), 1.0).unwrap();
    assert_eq!(p.lane, -1);
    check_continuity(&p, 1.0 * (1.0 + 0.01 * 1.535) + 2e-5);
    for w in p.widths.as_ref().unwrap() {
        near(*w, [1.535, 1.535 + 3.07], 1e-9);
    }
}

#[test]
fn real_file_with_normalized_param_poly3() {
    let sum = geometry_length_sum(PP3, "0");
    let p = read(PP3, "pp3.xodr", &sel(LaneChoice::Reference), 0.5).unwrap();
    assert!((p.length - sum).abs() < 1e-9 && (sum - 907.679695284297).abs() < 1e-9);
    check_continuity(&p, 0.5 + 1e-6);
    near(p.points[0], [1.44437678389622e+03, 1.58807198095703e+02], 1e-9);
    check_geometry_joins(PP3, "0", 1e-6);
    let p = read(PP3, "pp3.xodr", &Select::default(), 0.5).unwrap();
    assert_eq!(p.lane, -1);
    for w in p.widths.as_ref().unwrap() {
        near(*w, [1.5, 4.5], 1e-9);
    }
    assert!(p.points.iter().all(|q| q[0].is_finite() && q[1].is_finite()));
}

#[test]
fn real_file_with_linked_roads() {
    let p = read(LINKED, "linked.xodr", &route(&["1", "2"], LaneChoice::FirstRightDriving), 1.0).unwrap();
    assert_eq!(p.roads, vec!["1".to_string(), "2".to_string()]);
    assert_eq!(p.reversed, vec![false, false]);
    let sum = geometry_length_sum(LINKED, "1") + geometry_length_sum(LINKED, "2");
    assert_eq!(p.length, sum);
    assert_eq!(p.points.len(), 101);
    check_continuity(&p, 1.0 + 1e-6);
    // Heading west, lane -1 is on the north side.
    for (i, q) in p.points.iter().enumerate() {
        near(*q, [25.0 - i as f64, 1.75], 1e-9);
    }
    // Backwards: road 2 then road 1, both against s.
    let p = read(LINKED, "linked.xodr", &route(&["2", "1"], LaneChoice::FirstRightDriving), 1.0).unwrap();
    assert_eq!(p.reversed, vec![true, true]);
    check_continuity(&p, 1.0 + 1e-6);
    for (i, q) in p.points.iter().enumerate() {
        near(*q, [-75.0 + i as f64, -1.75], 1e-9);
    }
}

// ----------------------------------------------------------------------------- properties

#[derive(Debug, Clone)]
enum G {
    Line,
    Arc(f64),
    Spiral(f64, f64),
    Pp3([f64; 4], [f64; 4]),
}

fn shape() -> impl Strategy<Value = G> {
    prop_oneof![
        Just(G::Line),
        (-0.05..0.05f64).prop_map(G::Arc),
        (-0.05..0.05f64, -0.05..0.05f64).prop_map(|(a, b)| G::Spiral(a, b)),
        (0.5..1.5f64, -0.3..0.3f64, -0.005..0.005f64, -0.005..0.005f64, -2e-5..2e-5f64, -2e-5..2e-5f64)
            .prop_map(|(bu, bv, cu, cv, du, dv)| G::Pp3([0.0, bu, cu, du], [0.0, bv, cv, dv])),
    ]
}

/// Independent evaluation: closed forms, Simpson for spirals (and near-zero arcs).
fn eval_indep(g: &G, start: ([f64; 2], f64), len: f64, ds: f64) -> ([f64; 2], f64) {
    let ([x, y], h) = start;
    match g {
        G::Line => ([x + ds * h.cos(), y + ds * h.sin()], h),
        G::Arc(k) if k.abs() > 1e-6 => {
            let th = h + k * ds;
            ([x + (th.sin() - h.sin()) / k, y - (th.cos() - h.cos()) / k], th)
        }
        G::Arc(k) => {
            let d = simpson_dir(|q| h + k * q, ds, 0.05);
            ([x + d[0], y + d[1]], h + k * ds)
        }
        G::Spiral(k0, k1) => {
            let th = |q: f64| h + k0 * q + (k1 - k0) * q * q / (2.0 * len);
            let d = simpson_dir(th, ds, 0.05);
            ([x + d[0], y + d[1]], th(ds))
        }
        G::Pp3(u, v) => {
            let (uu, vv) = (
                u[1] * ds + u[2] * ds * ds + u[3] * ds.powi(3),
                v[1] * ds + v[2] * ds * ds + v[3] * ds.powi(3),
            );
            let (du, dv) = (
                u[1] + 2.0 * u[2] * ds + 3.0 * u[3] * ds * ds,
                v[1] + 2.0 * v[2] * ds + 3.0 * v[3] * ds * ds,
            );
            ([x + uu * h.cos() - vv * h.sin(), y + uu * h.sin() + vv * h.cos()], h + dv.atan2(du))
        }
    }
}

fn geometry_xml(g: &G, s: f64, start: ([f64; 2], f64), len: f64) -> String {
    let inner = match g {
        G::Line => "<line/>".to_string(),
        G::Arc(k) => format!("<arc curvature=\"{k}\"/>"),
        G::Spiral(a, b) => format!("<spiral curvStart=\"{a}\" curvEnd=\"{b}\"/>"),
        G::Pp3(u, v) => format!(
            "<paramPoly3 aU=\"{}\" bU=\"{}\" cU=\"{}\" dU=\"{}\" aV=\"{}\" bV=\"{}\" cV=\"{}\" dV=\"{}\" pRange=\"arcLength\"/>",
            u[0], u[1], u[2], u[3], v[0], v[1], v[2], v[3]
        ),
    };
    let ([x, y], h) = start;
    format!("<geometry s=\"{s}\" x=\"{x}\" y=\"{y}\" hdg=\"{h}\" length=\"{len}\">\n{inner}\n</geometry>\n")
}

/// A valid file with every geometry kind, lanes with offsets, and two linked roads.
fn rich_doc() -> String {
    let mut geoms = String::new();
    let mut at = ([0.0, 0.0], 0.0);
    let mut s = 0.0;
    let parts = [
        (G::Line, 20.0),
        (G::Spiral(0.0, 0.02), 30.0),
        (G::Arc(0.02), 25.0),
        (G::Pp3([0.0, 1.0, 0.001, 0.0], [0.0, 0.0, -0.002, 1e-5]), 30.0),
    ];
    for (g, len) in &parts {
        geoms += &geometry_xml(g, s, at, *len);
        at = eval_indep(g, at, *len, *len);
        s += len;
    }
    geoms += &format!(
        "<geometry s=\"{s}\" x=\"{}\" y=\"{}\" hdg=\"{}\" length=\"20\">\n<poly3 a=\"0\" b=\"0\" c=\"0.001\" d=\"0\"/>\n</geometry>\n",
        at.0[0], at.0[1], at.1
    );
    let lanes = format!(
        "<laneOffset s=\"0\" a=\"0.2\" b=\"0.001\" c=\"0\" d=\"0\"/>\n{}",
        section(
            0.0,
            &[(2, "sidewalk", 2.0), (1, "driving", 3.25), (-1, "driving", 3.5), (-2, "shoulder", 1.0)]
        )
    );
    doc(&[
        ("1", &geoms, &lanes, "<successor elementType=\"road\" elementId=\"2\" contactPoint=\"start\"/>\n"),
        (
            "2",
            &line_geom(0.0, 500.0, 0.0, 0.0, 10.0),
            &lanes,
            "<predecessor elementType=\"road\" elementId=\"1\" contactPoint=\"end\"/>\n",
        ),
    ])
}

#[test]
fn rich_doc_reads() {
    let text = rich_doc();
    let p = read(&text, "rich.xodr", &Select::default(), 1.0).unwrap();
    assert!((p.length - 125.0).abs() < 1e-9);
    check_continuity(&p, 1.1);
    // Road 2 is far away: linked, but not joined.
    let e = read(&text, "rich.xodr", &route(&["1", "2"], LaneChoice::Reference), 1.0).unwrap_err();
    assert!(e.message.contains("m apart"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_geometry_sequences_read_back(
        parts in prop::collection::vec((shape(), 1.0..150.0f64), 1..=8),
        x0 in -1000.0..1000.0f64,
        y0 in -1000.0..1000.0f64,
        h0 in -3.0..3.0f64,
        step in 1.0..10.0f64,
    ) {
        let mut geoms = String::new();
        let mut starts = Vec::new();
        let mut at = ([x0, y0], h0);
        let mut s = 0.0;
        for (g, len) in &parts {
            geoms += &geometry_xml(g, s, at, *len);
            starts.push((s, at));
            at = eval_indep(g, at, *len, *len);
            s += len;
        }
        let text = doc(&[("1", &geoms, "", "")]);
        let p = read(&text, "prop.xodr", &sel(LaneChoice::Reference), step).unwrap();
        prop_assert!((p.length - s).abs() < 1e-9);
        let n = (s / step).floor() as usize;
        let mut ss: Vec<f64> = (0..=n).map(|j| j as f64 * step).collect();
        if s - n as f64 * step > 1e-9 {
            ss.push(s);
        }
        prop_assert_eq!(p.points.len(), ss.len());
        for (q, &sv) in p.points.iter().zip(&ss) {
            let i = starts.partition_point(|st| st.0 <= sv).max(1) - 1;
            let (g, len) = &parts[i];
            let (e, _) = eval_indep(g, starts[i].1, *len, (sv - starts[i].0).min(*len));
            prop_assert!(dist(*q, e) < 1e-6, "s = {}: {:?} vs {:?}", sv, q, e);
        }
    }

    #[test]
    fn damaged_files_never_panic(edits in prop::collection::vec((0.0..1.0f64, 0u8..3, any::<u8>()), 1..8)) {
        let mut bytes = rich_doc().into_bytes();
        for (at, op, b) in edits {
            let i = ((at * bytes.len() as f64) as usize).min(bytes.len().saturating_sub(1));
            match op {
                0 => bytes[i] = b,
                1 => { bytes.remove(i); }
                _ => bytes.insert(i, b),
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        for select in [Select::default(), sel(LaneChoice::Reference), route(&["1", "2"], LaneChoice::Id(1))] {
            if let Ok(p) = read(&text, "damaged.xodr", &select, 1.0) {
                prop_assert!(p.points.iter().all(|q| q[0].is_finite() && q[1].is_finite()));
            }
        }
    }
}
