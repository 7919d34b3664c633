//! `lpt tyre`: a scenario's tyres as a vehicle engineer reads them: Fy against slip angle at
//! several loads, and the cornering stiffness and friction against load.

use anyhow::Context;
use lpt_sim::vehicle::{GRAVITY, TyreConfig};
use lpt_study::report::curves::line_chart;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct TyreArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Write `tyre_fy.csv`, `tyre_load.csv` and their SVGs here (else only the table).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(a: TyreArgs) -> anyhow::Result<()> {
    let s = a.scenario.load()?;
    let v = &s.vehicle;
    let l = v.cg_to_front + v.cg_to_rear;
    let axles = [
        ("front", &v.tyre_front, v.mass * GRAVITY * v.cg_to_rear / (2.0 * l)),
        ("rear", &v.tyre_rear, v.mass * GRAVITY * v.cg_to_front / (2.0 * l)),
    ];
    outln!(
        "tyre: scenario {} (static wheel loads: front {:.0} N, rear {:.0} N)",
        s.name,
        axles[0].2,
        axles[1].2
    )?;
    outln!("{:<6} {:<14} {:>8} {:>12} {:>8}", "axle", "model", "Fz/Fz_s", "Ky [kN/rad]", "mu")?;
    let factors = [0.5, 1.0, 1.5];
    for (name, tyre, fz) in &axles {
        for k in factors {
            let load = k * fz;
            outln!(
                "{name:<6} {:<14} {k:>8.1} {:>12.1} {:>8.3}",
                tyre.model(),
                tyre.cornering_stiffness(load) / 1e3,
                tyre.mu(load)
            )?;
        }
    }
    let Some(out) = a.out else { return Ok(()) };
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    let alphas: Vec<f64> = (0..=300).map(|i| i as f64 * 0.001).collect();
    let mut fy_csv = String::from("axle,load_factor,fz,alpha,fy\n");
    let mut fy_series = Vec::new();
    for (name, tyre, fz) in &axles {
        for k in factors {
            let load = k * fz;
            let pts: Vec<(f64, f64)> =
                alphas.iter().map(|&al| (al.to_degrees(), tyre.lateral_force(al, load))).collect();
            for (al, (_, f)) in alphas.iter().zip(&pts) {
                writeln!(fy_csv, "{name},{k},{load},{al},{f}")?;
            }
            fy_series.push((format!("{name} {k} Fz_s"), pts));
        }
    }
    let mut load_csv = String::from("axle,fz,ky,mu\n");
    let mut ky_series = Vec::new();
    for (name, tyre, fz) in &axles {
        let pts: Vec<(f64, f64, f64)> = (1..=40)
            .map(|i| {
                let load = i as f64 * 0.05 * fz;
                (load, tyre.cornering_stiffness(load), tyre.mu(load))
            })
            .collect();
        for (load, ky, mu) in &pts {
            writeln!(load_csv, "{name},{load},{ky},{mu}")?;
        }
        ky_series.push((format!("{name} Ky [N/rad]"), pts.iter().map(|p| (p.0, p.1)).collect()));
        let linear = tyre_linear_reference(tyre, *fz);
        ky_series
            .push((format!("{name} Ky linear from Fz_s"), pts.iter().map(|p| (p.0, linear * p.0)).collect()));
    }
    lpt_base::files::write_atomic(&out.join("tyre_fy.csv"), fy_csv.as_bytes()).map_err(anyhow::Error::msg)?;
    lpt_base::files::write_atomic(&out.join("tyre_load.csv"), load_csv.as_bytes())
        .map_err(anyhow::Error::msg)?;
    line_chart(
        &out.join("tyre_fy.svg"),
        &format!("Fy against slip angle ({})", s.name),
        "slip angle [deg]",
        "Fy [N]",
        &fy_series,
    )?;
    line_chart(
        &out.join("tyre_ky.svg"),
        &format!("cornering stiffness against load ({})", s.name),
        "Fz [N]",
        "Ky [N/rad]",
        &ky_series,
    )?;
    outln!("tyre: tyre_fy.csv, tyre_load.csv, tyre_fy.svg, tyre_ky.svg in {}", out.display())?;
    Ok(())
}

/// `Ky(Fz_s) / Fz_s`: the slope of a cornering stiffness proportional to the load, through the
/// static point.
fn tyre_linear_reference(tyre: &TyreConfig, fz_static: f64) -> f64 {
    tyre.cornering_stiffness(fz_static) / fz_static
}
