//! Figures of an experiment (`lpt plot`): B_k per method (paper Fig. 3) and the closed-loop
//! max |e_y| on the test section after each task, next to pure pursuit and MPC (Fig. 4), as SVG
//! drawn from `results.json`. [`seeds`] draws the same over seeds (`lpt reproduce`).

pub mod autopsy;
pub mod curves;
pub mod seeds;

use anyhow::{Context, bail};
use plotters::prelude::*;
use std::path::Path;

pub(crate) const COLORS: [RGBColor; 7] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// One method's curves read from `results.json`.
struct Curves {
    name: String,
    b: Vec<f64>,
    /// (task 1-based, max |e_y|) of completed closed-loop tests.
    completed: Vec<(f64, f64)>,
    /// Tasks whose closed-loop test failed.
    failed: Vec<f64>,
}

/// A baseline's name and its max |e_y| on the test episode.
type Baseline = (String, f64);

fn read_curves(results: &serde_json::Value) -> anyhow::Result<(Vec<Curves>, Vec<Baseline>)> {
    let Some(methods) = results["methods"].as_object() else { bail!("no `methods` object") };
    let mut out = Vec::new();
    for (name, m) in methods {
        let b: Vec<f64> = m["B"].as_array().context("`B` list")?.iter().filter_map(|v| v.as_f64()).collect();
        let mut completed = Vec::new();
        let mut failed = Vec::new();
        for (k, c) in m["closed_loop"].as_array().context("`closed_loop` list")?.iter().enumerate() {
            let k = k as f64 + 1.0;
            match (c["completed"].as_bool(), c["max_abs_ey"].as_f64()) {
                (Some(true), Some(e)) => completed.push((k, e)),
                _ => failed.push(k),
            }
        }
        out.push(Curves { name: name.clone(), b, completed, failed });
    }
    let baselines = results["baselines"]
        .as_object()
        .map(|o| o.iter().filter_map(|(n, m)| m["max_abs_ey"].as_f64().map(|e| (n.clone(), e))).collect())
        .unwrap_or_default();
    Ok((out, baselines))
}

/// Write `B_k.svg` and `closed_loop.svg` for `results.json` into `out`.
pub fn plot_results(results_json: &Path, out: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(results_json)
        .with_context(|| format!("{}: cannot read", results_json.display()))?;
    let results: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", results_json.display()))?;
    let (curves, baselines) = read_curves(&results).with_context(|| format!("{}", results_json.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let title = format!("scenario {}, seed {}", results["scenario"].as_str().unwrap_or("?"), results["seed"]);
    plot_b(&curves, &out.join("B_k.svg"), &title)?;
    plot_closed_loop(&curves, &baselines, &out.join("closed_loop.svg"), &title)?;
    Ok(())
}

/// A chart of B_k over tasks 1..=t on a log y axis.
type LogChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, LogCoord<f64>>>;

/// The log-axis range for positive `values`: from half the smallest to twice the largest
/// (1e-8..1 without any).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| *v > 0.0).fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    if lo.is_finite() { (lo / 2.0, hi * 2.0) } else { (1e-8, 1.0) }
}

/// The axes of a B_k figure (paper Fig. 3): tasks 1..=t, B_k on a log scale over `range`.
fn b_axes<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    t: usize,
    (lo, hi): (f64, f64),
) -> anyhow::Result<LogChart<'a, 'b>> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(1f64..t as f64, (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("task k")
        .x_label_formatter(&task_label)
        .y_desc("B_k [rad^2]")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    Ok(chart)
}

/// Axis labels of a task axis: whole numbers only.
fn task_label(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 { format!("{}", v.round()) } else { String::new() }
}

fn plot_b(curves: &[Curves], path: &Path, title: &str) -> anyhow::Result<()> {
    let t = curves.iter().map(|c| c.b.len()).max().unwrap_or(1).max(2);
    let range = log_range(curves.iter().flat_map(|c| c.b.iter().copied()));
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let caption = format!("B_k: average test MSE over tasks learned so far ({title})");
    let mut chart = b_axes(&root, &caption, t, range)?;
    for (i, c) in curves.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts = c.b.iter().enumerate().filter(|(_, v)| **v > 0.0).map(|(k, v)| (k as f64 + 1.0, *v));
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(c.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

fn plot_closed_loop(
    curves: &[Curves],
    baselines: &[(String, f64)],
    path: &Path,
    title: &str,
) -> anyhow::Result<()> {
    let t = curves.iter().map(|c| c.b.len()).max().unwrap_or(1).max(2);
    let hi = curves
        .iter()
        .flat_map(|c| c.completed.iter().map(|p| p.1))
        .chain(baselines.iter().map(|b| b.1))
        .fold(0.1f64, f64::max)
        * 1.1;
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("closed-loop max |e_y| on the test episode after each task ({title})"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5f64..t as f64 + 0.5, 0f64..hi)?;
    chart
        .configure_mesh()
        .x_desc("task k (x at the top: the test episode failed)")
        .y_desc("max |e_y| [m]")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    for (i, c) in curves.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(c.completed.iter().copied(), color.stroke_width(1)))?
            .label(c.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(c.completed.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        let top = hi * (0.97 - 0.03 * i as f64);
        chart.draw_series(c.failed.iter().map(|&k| Cross::new((k, top), 4, color.stroke_width(2))))?;
    }
    for (j, (name, e)) in baselines.iter().enumerate() {
        let style = COLORS[(curves.len() + j) % COLORS.len()].stroke_width(2);
        chart
            .draw_series(LineSeries::new([(0.5, *e), (t as f64 + 0.5, *e)], style))?
            .label(format!("{name} (baseline)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_written_from_results_json() {
        let dir = std::env::temp_dir().join(format!("lpt-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let results = serde_json::json!({
            "scenario": "t", "seed": 1,
            "methods": {"naive": {"B": [1e-4, 2e-4, 5e-5], "closed_loop": [
                {"completed": true, "max_abs_ey": 0.2}, {"completed": false, "max_abs_ey": 2.0},
                {"completed": true, "max_abs_ey": 0.1}]}},
            "baselines": {"mpc": {"max_abs_ey": 0.04}}
        });
        let path = dir.join("results.json");
        std::fs::write(&path, results.to_string()).unwrap();
        plot_results(&path, &dir).unwrap();
        let svg = std::fs::read_to_string(dir.join("closed_loop.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("naive") && svg.contains("mpc (baseline)"));
        let (curves, _) = read_curves(&results).unwrap();
        assert_eq!(curves[0].failed, vec![2.0]);
        assert_eq!(curves[0].completed, vec![(1.0, 0.2), (3.0, 0.1)]);
        assert!(std::fs::read_to_string(dir.join("B_k.svg")).unwrap().contains("B_k"));
        assert!(plot_results(&dir.join("missing.json"), &dir).is_err());
    }
}
