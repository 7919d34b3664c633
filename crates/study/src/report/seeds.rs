//! Figures over seeds (`lpt reproduce`): B_k per method as the median over seeds with a min-max
//! band (Fig. 3), the closed-loop max |e_y| per task the same way with the share of failed
//! tests and the baselines (Fig. 4), and the traces of the evaluation episode after one task
//! on one seed (Fig. 5). Each series carries a legend entry with its method's name.

use super::{COLORS, b_axes, log_range, task_label};
use crate::stats::median;
use crate::summary::SeedInput;
use crate::summary::baseline_names;
use crate::trace::ControllerTrace;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Colours of the baselines (pure pursuit grey, MPC black, a policy from a file brown).
const PP_COLOR: RGBColor = RGBColor(128, 128, 128);
const MPC_COLOR: RGBColor = BLACK;
const FILE_BASELINE_COLOR: RGBColor = RGBColor(140, 86, 75);
/// The MPC variants (`mpc:MODEL`): the adaptive one purple, the others teal.
const MPC_ADAPTIVE_COLOR: RGBColor = RGBColor(148, 103, 189);
const MPC_VARIANT_COLOR: RGBColor = RGBColor(23, 160, 170);

fn color_of(name: &str, methods: &[String]) -> RGBColor {
    match name {
        "pp" => PP_COLOR,
        "mpc" => MPC_COLOR,
        _ if name.starts_with("mpc:adaptive") => MPC_ADAPTIVE_COLOR,
        _ if name.starts_with("mpc:") => MPC_VARIANT_COLOR,
        _ if lpt_scenario::world::is_file_controller(name) => FILE_BASELINE_COLOR,
        _ => {
            let i = methods.iter().position(|m| m == name).unwrap_or(0);
            COLORS[i % COLORS.len()]
        }
    }
}

/// Per task (1-based x): the median, min and max of the values, where there is any.
type BandPoint = (f64, f64, f64, f64);

/// [`BandPoint`]s of `per_task[k]` (values over seeds for task k, 0-based).
fn band(per_task: &[Vec<f64>]) -> Vec<BandPoint> {
    per_task
        .iter()
        .enumerate()
        .filter_map(|(k, v)| {
            let m = median(v)?;
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Some((k as f64 + 1.0, m, lo, hi))
        })
        .collect()
}

/// Split band points into runs of consecutive tasks (gaps where no seed has a value).
fn runs(points: &[BandPoint]) -> Vec<&[BandPoint]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=points.len() {
        if i == points.len() || points[i].0 - points[i - 1].0 > 1.5 {
            out.push(&points[start..i]);
            start = i;
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// Draw one method's band (filled min-max polygon) and median line with its legend entry.
fn draw_band<'a, DB: DrawingBackend + 'a, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    points: &[BandPoint],
    name: &str,
    color: RGBColor,
) -> anyhow::Result<()>
where
    CT: CoordTranslate<From = (f64, f64)>,
    DB::ErrorType: 'static,
{
    for run in runs(points) {
        let mut poly: Vec<(f64, f64)> = run.iter().map(|p| (p.0, p.2)).collect();
        poly.extend(run.iter().rev().map(|p| (p.0, p.3)));
        chart.draw_series(std::iter::once(Polygon::new(poly, color.mix(0.18).filled())))?;
        chart.draw_series(LineSeries::new(run.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))?;
    }
    chart
        .draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 2, color.filled())))?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a, CT>(chart: &mut ChartContext<'a, DB, CT>) -> anyhow::Result<()>
where
    CT: CoordTranslate,
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn max_tasks(seeds: &[SeedInput]) -> usize {
    seeds.iter().map(|s| s.results.tasks).max().unwrap_or(1).max(2)
}

/// Fig. 3: `B_k` per method, the median over seeds with a min-max band, log y.
pub fn fig3(seeds: &[SeedInput], methods: &[String], path: &Path) -> anyhow::Result<()> {
    let t = max_tasks(seeds);
    let bands: Vec<Vec<BandPoint>> = methods
        .iter()
        .map(|m| {
            let per_task: Vec<Vec<f64>> = (0..t)
                .map(|k| {
                    seeds
                        .iter()
                        .filter_map(|s| s.results.methods.get(m)?.b_avg.get(k).copied().flatten())
                        .filter(|v| *v > 0.0)
                        .collect()
                })
                .collect();
            band(&per_task)
        })
        .collect();
    let range = log_range(bands.iter().flatten().flat_map(|p| [p.2, p.3]));
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let caption = format!(
        "B_k: average test MSE over the tasks learned so far ({} seeds; median, min-max)",
        seeds.len()
    );
    let mut chart = b_axes(&root, &caption, t, range)?;
    for (m, b) in methods.iter().zip(&bands) {
        draw_band(&mut chart, b, m, color_of(m, methods))?;
    }
    legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// Readiness: per method (in `methods`' order), the share of seeds whose evaluation test is
/// ready by task k (every test after tasks k..T completed), k = 1..T; a seed never ready never
/// counts. The predictor (the validation drives' readiness) is a curve of its own, when present.
pub fn fig_readiness(
    readiness: &crate::readiness::ReadinessSummary,
    methods: &[String],
    tasks: usize,
    path: &Path,
) -> anyhow::Result<()> {
    let share = |per_seed: &[Option<usize>], k: usize| {
        per_seed.iter().filter(|r| r.is_some_and(|r| r <= k)).count() as f64 / per_seed.len().max(1) as f64
    };
    let mut series = Vec::new();
    for m in methods {
        let Some(r) = readiness.methods.get(m) else { continue };
        let curve =
            |per_seed: &[Option<usize>]| (1..=tasks).map(|k| (k as f64, share(per_seed, k))).collect();
        series.push((format!("{m}: evaluation test"), curve(&r.test.ready_at_per_seed)));
        if let Some(v) = &r.validation {
            series.push((format!("{m}: validation drives"), curve(&v.ready_at_per_seed)));
        }
    }
    super::curves::line_chart(
        path,
        "Readiness: share of seeds whose every later drive completes, by task",
        "task k",
        "share of seeds ready",
        &series,
    )
}

/// Fig. 4: closed-loop max |e_y| per task (median over the seeds whose test completed, min-max
/// band) with the baselines as horizontal lines (median over seeds); below, the share of seeds
/// whose test failed after each task.
pub fn fig4(seeds: &[SeedInput], methods: &[String], path: &Path) -> anyhow::Result<()> {
    fig4_on(seeds, methods, None, path)
}

/// The tasks (1-based) after which a phased stream switched phase on the first seed: a phase's
/// first task `s` (0-based) puts the switch between the tests after tasks `s` and `s + 1`.
fn switches(seeds: &[SeedInput]) -> Vec<(usize, String)> {
    let Some(first) = seeds.first() else { return Vec::new() };
    let phases = &first.results.task_phases;
    (1..phases.len())
        .filter(|&i| phases[i] != phases[i - 1])
        .filter_map(|i| Some((i, phases[i].clone()?)))
        .collect()
}

/// The file Fig. 4 of further test `test` is written to: `fig4_max_deviation_TEST.svg`, any
/// character of the name but ASCII letters, digits, `-` and `_` written as `_`.
pub fn fig4_file(test: &str) -> String {
    let safe: String = test
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect();
    format!("fig4_max_deviation_{safe}.svg")
}

/// [`fig4`] on test `test` (`None`: the evaluation; else a further test by name, with the
/// baselines' drives of it), a dashed vertical line at each phase switch.
pub fn fig4_on(
    seeds: &[SeedInput],
    methods: &[String],
    test: Option<&str>,
    path: &Path,
) -> anyhow::Result<()> {
    let t = max_tasks(seeds);
    let n = seeds.len().max(1) as f64;
    let mut bands = Vec::new();
    let mut failed = Vec::new();
    for m in methods {
        let tests = |k: usize| {
            seeds.iter().filter_map(move |s| {
                let rec = s.results.methods.get(m)?;
                match test {
                    None => rec.closed_loop.get(k),
                    Some(name) => rec.tests.get(name)?.get(k),
                }
            })
        };
        let per_task: Vec<Vec<f64>> =
            (0..t).map(|k| tests(k).filter(|c| c.completed).filter_map(|c| c.max_abs_ey).collect()).collect();
        bands.push(band(&per_task));
        failed.push(
            (0..t)
                .filter_map(|k| {
                    let all: Vec<bool> = tests(k).map(|c| c.completed).collect();
                    (!all.is_empty())
                        .then(|| (k as f64 + 1.0, all.iter().filter(|c| !**c).count() as f64 / n))
                })
                .collect::<Vec<_>>(),
        );
    }
    let baselines: Vec<(String, f64)> = baseline_names(seeds)
        .into_iter()
        .filter_map(|b| {
            let v: Vec<f64> = seeds
                .iter()
                .filter_map(|s| match test {
                    None => s.results.baselines.get(&b)?.max_abs_ey,
                    Some(name) => s.results.baseline_tests.get(&b)?.get(name)?.max_abs_ey,
                })
                .collect();
            let m = median(&v)?;
            Some((b, m))
        })
        .collect();
    let hi =
        bands.iter().flatten().map(|p| p.3).chain(baselines.iter().map(|b| b.1)).fold(0.1f64, f64::max) * 1.1;
    let root = SVGBackend::new(path, (900, 620)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(430);
    let x_range = 0.5f64..t as f64 + 0.5;
    let on = test.map_or("the test episode".to_string(), |name| format!("test `{name}`"));
    let mut chart = ChartBuilder::on(&top)
        .caption(
            format!(
                "closed-loop max |e_y| on {on} after each task ({} seeds; median of completed, min-max)",
                seeds.len()
            ),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range.clone(), 0f64..hi)?;
    chart.configure_mesh().y_desc("max |e_y| [m]").x_label_formatter(&task_label).draw()?;
    for (m, b) in methods.iter().zip(&bands) {
        draw_band(&mut chart, b, m, color_of(m, methods))?;
    }
    for (name, e) in &baselines {
        let style = color_of(name, methods).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new([(0.5, *e), (t as f64 + 0.5, *e)], 8, 5, style))?
            .label(format!("{name} (baseline)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    for (s, name) in switches(seeds) {
        let x = s as f64 + 0.5;
        let style = RED.stroke_width(1);
        chart.draw_series(DashedLineSeries::new([(x, 0.0), (x, hi)], 4, 4, style))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("switch to {name}"),
            (x + 0.3, hi * 0.97),
            ("sans-serif", 13).into_font().color(&RED),
        )))?;
    }
    legend(&mut chart)?;
    draw_failed_share(&bottom, x_range, methods, &failed)?;
    root.present()?;
    Ok(())
}

/// The lower panel of Fig. 4: share of seeds whose test failed, per task and method.
fn draw_failed_share(
    area: &Area,
    x_range: std::ops::Range<f64>,
    methods: &[String],
    failed: &[Vec<(f64, f64)>],
) -> anyhow::Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, 0f64..1.05)?;
    chart
        .configure_mesh()
        .x_desc("task k")
        .y_desc("share of tests failed")
        .x_label_formatter(&task_label)
        .draw()?;
    for (m, f) in methods.iter().zip(failed) {
        let color = color_of(m, methods);
        chart.draw_series(LineSeries::new(f.iter().copied(), color.stroke_width(1)))?;
        chart
            .draw_series(f.iter().filter(|p| p.1 > 0.0).map(|&p| Cross::new(p, 4, color.stroke_width(2))))?;
    }
    Ok(())
}

/// Fig. 5: lateral error, heading error and steering command along the test section for each
/// controller of `traces` (PP, MPC, the policies after task `k` on seed `seed`), stacked.
pub fn fig5(
    traces: &[ControllerTrace],
    methods: &[String],
    seed: u64,
    k: usize,
    path: &Path,
) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (900, 840)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("evaluation episode after task {k}, seed {seed}: tracking along the test section"),
        ("sans-serif", 18),
    )?;
    let panels = root.split_evenly((3, 1));
    let points = || traces.iter().flat_map(|t| t.points.iter());
    let s_lo = points().map(|p| p.s).fold(f64::INFINITY, f64::min);
    let s_hi = points().map(|p| p.s).fold(f64::NEG_INFINITY, f64::max);
    let (s_lo, s_hi) = if s_lo < s_hi { (s_lo, s_hi) } else { (0.0, 1.0) };
    type Field = fn(&crate::trace::TracePoint) -> f64;
    let fields: [(&str, Field); 3] =
        [("e_y [m]", |p| p.e_y), ("e_psi [rad]", |p| p.e_psi), ("delta_cmd [rad]", |p| p.delta_cmd)];
    for (i, ((label, f), area)) in fields.iter().zip(&panels).enumerate() {
        let amp = points().map(|p| f(p).abs()).filter(|v| v.is_finite()).fold(1e-3f64, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(if i == 2 { 40 } else { 25 })
            .y_label_area_size(70)
            .build_cartesian_2d(s_lo..s_hi, -amp..amp)?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(*label);
        if i == 2 {
            mesh.x_desc("s [m]");
        }
        mesh.draw()?;
        for tr in traces {
            let color = color_of(&tr.controller, methods);
            let width = if methods.contains(&tr.controller) { 1 } else { 2 };
            let series = chart.draw_series(LineSeries::new(
                tr.points.iter().map(|p| (p.s, f(p))),
                color.stroke_width(width),
            ))?;
            if i == 0 {
                series
                    .label(tr.controller.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
        }
        if i == 0 {
            legend(&mut chart)?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_and_runs() {
        let b = band(&[vec![1.0, 3.0, 2.0], vec![], vec![5.0], vec![4.0, 6.0]]);
        assert_eq!(b, vec![(1.0, 2.0, 1.0, 3.0), (3.0, 5.0, 5.0, 5.0), (4.0, 5.0, 4.0, 6.0)]);
        let r = runs(&b);
        assert_eq!(r.len(), 2);
        assert_eq!(r[1].len(), 2);
        assert!(runs(&[]).is_empty());
    }
}
