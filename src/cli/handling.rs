//! `lpt handling`: the steady-state handling diagram of a scenario's car (or a preset) at one
//! speed, with the linear understeer gradient beside it.

use anyhow::Context;
use lpt_sim::vehicle::handling::{ramp_steer, understeer_at};
use lpt_sim::vehicle::{LinearBicycle, Plant};
use lpt_study::report::curves::line_chart;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct HandlingArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Forward speed of the steady states, m/s.
    #[arg(long, default_value_t = 20.0)]
    pub speed: f64,
    /// Also draw these vehicle presets (comma-separated, `lpt scenario check` lists them).
    #[arg(long)]
    pub presets: Option<String>,
    /// Write `handling.csv` and `handling.svg` here (else only the table).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(a: HandlingArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.speed.is_finite() && a.speed >= 2.0 && a.speed <= 80.0,
        "--speed must be in [2, 80] m/s"
    );
    let s = a.scenario.load()?;
    let mut cars = vec![(s.name.clone(), s.vehicle.clone())];
    for name in a.presets.iter().flat_map(|p| p.split(',')).map(str::trim).filter(|n| !n.is_empty()) {
        let car = lpt_sim::vehicle::presets::preset(name).with_context(|| {
            format!(
                "--presets: unknown vehicle preset `{name}` (known: {})",
                lpt_sim::vehicle::presets::names()
            )
        })?;
        cars.push((format!("preset {name}"), car));
    }
    outln!("handling: steady states at {} m/s (delta - L r / vx against ay = vx r)", a.speed)?;
    outln!(
        "{:<28} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "car",
        "K linear",
        "K @ 1 m/s2",
        "K @ 4 m/s2",
        "K @ 7 m/s2",
        "ay max"
    )?;
    let mut csv = String::from("car,delta,ay,delta_minus_ackermann,vy,r,sideslip\n");
    let mut series = Vec::new();
    for (name, car) in &cars {
        let plant = Plant::new(car, s.simulation.min_slip_speed);
        let points = ramp_steer(&plant, a.speed, 0.0005, car.steering.max_angle);
        let k = LinearBicycle::from_config(car).understeer_gradient();
        let at = |ay: f64| understeer_at(&points, ay).map_or("-".to_string(), |v| format!("{v:.3e}"));
        let ay_max = points.last().map_or(0.0, |p| p.ay);
        outln!("{name:<28} {k:>12.3e} {:>12} {:>12} {:>12} {ay_max:>10.2}", at(1.0), at(4.0), at(7.0))?;
        for p in &points {
            writeln!(
                csv,
                "{name},{},{},{},{},{},{}",
                p.delta, p.ay, p.delta_minus_ackermann, p.vy, p.r, p.sideslip
            )?;
        }
        series.push((
            name.clone(),
            points.iter().map(|p| (p.ay, p.delta_minus_ackermann.to_degrees())).collect(),
        ));
        let reach = ay_max.max(1.0);
        series.push((format!("{name}: K linear"), vec![(0.0, 0.0), (reach, (k * reach).to_degrees())]));
    }
    if let Some(out) = a.out {
        std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
        lpt_base::files::write_atomic(&out.join("handling.csv"), csv.as_bytes())
            .map_err(anyhow::Error::msg)?;
        line_chart(
            &out.join("handling.svg"),
            &format!("handling diagram at {} m/s", a.speed),
            "lateral acceleration ay [m/s^2]",
            "delta - L/R [deg]",
            &series,
        )?;
        outln!("handling: handling.csv and handling.svg in {}", out.display())?;
    }
    Ok(())
}
