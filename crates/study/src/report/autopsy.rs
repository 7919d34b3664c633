//! The figure of an autopsy's window (`lpt autopsy`): above, the lateral error and the distance
//! from experience with its inside limit; below, the policy's command against the MPC's from
//! the same states; the onset and the excursion's start marked on both.

use plotters::prelude::*;
use std::path::Path;

use super::COLORS;
use crate::autopsy::Autopsy;

/// The (min, max) of finite `values`, padded by 5 % (a unit range around a single value).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return if lo.is_finite() { (lo - 1.0, lo + 1.0) } else { (0.0, 1.0) };
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A named curve: its legend, colour and points.
type Curve = (String, RGBColor, Vec<(f64, f64)>);

/// One panel over `t0..t1`: the curves, the vertical `marks` and the legend.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (t0, t1): (f64, f64),
    x_desc: &str,
    y_desc: &str,
    curves: Vec<Curve>,
    marks: &[(f64, RGBColor)],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (y0, y1) = range(curves.iter().flat_map(|(_, _, p)| p.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)?;
    chart.configure_mesh().x_desc(x_desc).y_desc(y_desc).draw()?;
    for (name, color, pts) in curves {
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    for &(t, color) in marks {
        chart.draw_series(LineSeries::new([(t, y0), (t, y1)], color.stroke_width(1)))?;
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    Ok(())
}

/// Write the SVG of `a`'s window to `path`, titled `title`.
pub fn figure(a: &Autopsy, title: &str, path: &Path) -> anyhow::Result<()> {
    let w = &a.window;
    let span = range(w.iter().map(|s| s.t));
    let root = SVGBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("{title}: {}", a.verdict), ("sans-serif", 18))?;
    let (upper, lower) = root.split_vertically(330);
    let marks: Vec<(f64, RGBColor)> =
        [a.onset.map(|i| (w[i].t, COLORS[2])), a.excursion.map(|i| (w[i].t, COLORS[3]))]
            .into_iter()
            .flatten()
            .collect();
    let limit = a.settings.outside_factor * a.reference_distance;
    let series = |f: &dyn Fn(&crate::autopsy::WindowStep) -> Option<f64>| -> Vec<(f64, f64)> {
        w.iter().filter_map(|s| f(s).map(|v| (s.t, v))).filter(|p| p.1.is_finite()).collect()
    };
    let upper_curves = vec![
        ("e_y, m".to_string(), COLORS[0], series(&|s| Some(s.e_y))),
        (
            "distance from experience".to_string(),
            COLORS[1],
            series(&|s| s.train.as_ref().map(|n| n.distance)),
        ),
        (format!("inside limit {limit:.3}"), COLORS[4], vec![(span.0, limit), (span.1, limit)]),
    ];
    panel(&upper, span, "", "e_y m / distance", upper_curves, &marks)?;
    let lower_curves = vec![
        ("policy".to_string(), COLORS[0], series(&|s| Some(s.policy))),
        ("MPC from the same state".to_string(), COLORS[1], series(&|s| Some(s.mpc))),
    ];
    let x_desc = "t, s (green: onset, red: left experience)";
    panel(&lower, span, x_desc, "steering command, rad", lower_curves, &marks)?;
    root.present()?;
    Ok(())
}
