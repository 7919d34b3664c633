//! `lpt sim`: the plant open loop, for validating it against any other simulator.

use anyhow::Context;
use lpt_sim::vehicle::open_loop::{OpenLoopRow, SteerProfile, simulate_open_loop};
use std::io::Write;

#[derive(clap::Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Speed held by the PI speed controller, m/s.
    #[arg(long)]
    pub speed: f64,
    /// Steering profile: `step:AMP@T0` (rad from T0 s) or `sine:AMP:HZ`.
    #[arg(long)]
    pub steer: String,
    /// Duration, s.
    #[arg(long)]
    pub duration: f64,
    /// Output CSV with columns t,x,y,psi,vx,vy,r,delta.
    #[arg(long, value_name = "OUT")]
    pub csv: std::path::PathBuf,
}

pub fn run(a: SimArgs) -> anyhow::Result<()> {
    let scenario = a.scenario.load()?;
    let profile = SteerProfile::parse(&a.steer).map_err(anyhow::Error::msg)?;
    anyhow::ensure!(a.speed.is_finite() && a.speed > 0.0, "--speed must be > 0");
    anyhow::ensure!(
        a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0,
        "--duration must be in (0, 3600] s"
    );
    let rows = simulate_open_loop(&scenario.sim(), a.speed, &profile, a.duration);
    let file =
        std::fs::File::create(&a.csv).with_context(|| format!("{}: cannot create", a.csv.display()))?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "{}", OpenLoopRow::CSV_HEADER)?;
    for r in &rows {
        writeln!(w, "{}", r.csv_line())?;
    }
    w.flush()?;
    #[expect(clippy::expect_used, reason = "the simulation writes the t = 0 row first")]
    let last = rows.last().expect("at least the t = 0 row");
    outln!(
        "sim: {} rows to {}; final vx {:.3} m/s, r {:.4} rad/s, delta {:.4} rad",
        rows.len(),
        a.csv.display(),
        last.vx,
        last.r,
        last.delta
    )?;
    Ok(())
}
