//! `lpt track`: one closed-loop episode with a baseline controller.

use anyhow::Context;
use lpt_sim::episode::{Episode, EpisodeSpec, write_trace_csv};
use std::io::Write;

#[derive(clap::Args, Debug)]
pub struct TrackArgs {
    #[command(flatten)]
    pub scenario: super::ScenarioChoice,
    /// Road section to drive.
    #[arg(long)]
    pub section: String,
    /// Reference speed, m/s.
    #[arg(long)]
    pub speed: f64,
    /// Controller: `mpc` or `pp`.
    #[arg(long, default_value = "mpc")]
    pub controller: String,
    /// Speed profile: constant, sine:AMP:WAVELENGTH or ramp:DELTA.
    #[arg(long, default_value = "constant")]
    pub profile: String,
    /// Print the metrics as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the trace (one row per control step) as CSV.
    #[arg(long, value_name = "TRACE")]
    pub csv: Option<std::path::PathBuf>,
}

pub fn run(a: TrackArgs) -> anyhow::Result<()> {
    let world = a.scenario.world()?;
    let mut controller = world.baseline(&a.controller).map_err(anyhow::Error::msg)?;
    let spec = EpisodeSpec { profile: a.profile.clone(), ..EpisodeSpec::constant(&a.section, a.speed) };
    let ep = world.drive(spec, controller.as_mut()).map_err(anyhow::Error::msg)?;
    let m = ep.metrics();
    if let Some(path) = &a.csv {
        let mut w = std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("{}: cannot create", path.display()))?,
        );
        write_trace_csv(&mut w, ep.trace())?;
        w.flush()?;
    }
    let solve = ep.solve_time_stats();
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&track_json(&a, &ep))?)?;
    } else {
        let status = match &m.failure {
            None => "completed".to_string(),
            Some(f) => format!("FAILED ({f})"),
        };
        outln!("track {} at {} m/s ({}) with {}: {status}", a.section, a.speed, a.profile, a.controller)?;
        outln!("  mean |e_y|         {:.4} m", m.mean_abs_ey)?;
        outln!("  max |e_y|          {:.4} m", m.max_abs_ey)?;
        outln!("  rms e_y            {:.4} m", m.rms_ey)?;
        outln!("  max |e_psi|        {:.4} rad", m.max_abs_epsi)?;
        outln!("  mean |steer rate|  {:.4} rad/s", m.mean_abs_steer_rate)?;
        outln!("  distance           {:.1} m in {:.2} s ({} steps)", m.distance, m.duration, m.steps)?;
        if let Some((median, p99)) = solve {
            let (closed_form, clarabel, _) = ep.solve_counts();
            outln!(
                "  QP solve           median {median:.0} us, p99 {p99:.0} us; closed form {}, clarabel {}, fallbacks {}",
                closed_form,
                clarabel,
                m.fallbacks
            )?;
        }
    }
    Ok(())
}

/// The `--json` document of a driven episode: its [`EpisodeMetrics`](lpt_sim::episode::EpisodeMetrics),
/// the run's section, speed, controller and profile, and, when the controller solved QPs, their
/// times (`solve_us`) and counts by how each was solved (`solves`: `closed_form`, `clarabel`,
/// `fallback`, the last equal to the metrics' `fallbacks`).
pub fn track_json(a: &TrackArgs, ep: &Episode) -> serde_json::Value {
    #[expect(clippy::expect_used, reason = "EpisodeMetrics is a plain struct (NaN becomes null)")]
    let mut v = serde_json::to_value(ep.metrics()).expect("metrics serialise");
    #[expect(clippy::expect_used, reason = "EpisodeMetrics serialises as a struct")]
    let o = v.as_object_mut().expect("metrics are an object");
    o.insert("section".into(), a.section.clone().into());
    o.insert("speed".into(), a.speed.into());
    o.insert("controller".into(), a.controller.clone().into());
    o.insert("profile".into(), a.profile.clone().into());
    if let Some((median, p99)) = ep.solve_time_stats() {
        o.insert("solve_us".into(), serde_json::json!({ "median": median, "p99": p99 }));
        let (closed_form, clarabel, fallback) = ep.solve_counts();
        o.insert(
            "solves".into(),
            serde_json::json!({ "closed_form": closed_form, "clarabel": clarabel, "fallback": fallback }),
        );
    }
    v
}
