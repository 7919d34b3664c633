//! `lpt scenario check F`: validate a scenario and summarise it.

use crate::vehicle::bicycle::LinearBicycle;

pub fn run(file: &str) -> anyhow::Result<()> {
    let world = super::load_world(Some(file))?;
    let s = &world.scenario;
    let road = &world.road;
    outln!("scenario `{}` ({file}): ok, seed {}", s.name, s.seed)?;
    outln!(
        "road: {:.1} m from {} waypoints ({} samples every {} m)",
        road.length(),
        s.road.waypoints.len(),
        road.samples().len(),
        road.step()
    )?;
    outln!("sections:")?;
    for sec in road.sections() {
        outln!(
            "  {:<6} {:>7.1} .. {:>7.1} m  length {:>6.1} m  min radius {:>6.1} m",
            sec.name,
            sec.start,
            sec.end,
            sec.end - sec.start,
            road.min_radius(sec.start, sec.end)
        )?;
    }
    let v = &s.vehicle;
    let bike = LinearBicycle::from_config(v);
    outln!(
        "vehicle: m {} kg, Iz {} kg m^2, a {} m, b {} m, h {} m, tracks {}/{} m",
        v.mass,
        v.yaw_inertia,
        v.cg_to_front,
        v.cg_to_rear,
        v.cg_height,
        v.track_front,
        v.track_rear
    )?;
    outln!(
        "  axle cornering stiffness front {:.0} N/rad, rear {:.0} N/rad; understeer gradient {:.2e} rad/(m/s^2)",
        bike.cf,
        bike.cr,
        bike.understeer_gradient()
    )?;
    outln!(
        "  steering: lag {} s, rate {} rad/s, max {} rad; control period {} s, RK4 step {} s",
        v.steering.time_constant,
        v.steering.max_rate,
        v.steering.max_angle,
        s.simulation.control_period,
        s.simulation.dt
    )?;
    let runs: usize = s.tasks.entries.iter().map(|e| e.speeds.len() * e.profiles.len() * e.repetitions).sum();
    outln!(
        "evaluation: {} at {} m/s ({}); task stream: {runs} runs; learner: {:?} hidden, {} passes, methods {}",
        s.evaluation.section,
        s.evaluation.speed,
        s.evaluation.profile,
        s.learner.hidden,
        s.learner.precision.name(),
        s.learner.methods.join(",")
    )?;
    let l = &s.learner;
    outln!(
        "evaluated memory (agem-me): capacity {}, eta {}, full {}, offer {}{}, EVAL {}",
        l.memory_capacity,
        l.eta,
        l.memory_full.name(),
        l.memory_offer.name(),
        l.memory_offer_quota.map_or(String::new(), |q| format!(" (at most {q} per task)")),
        l.memory_eval.name()
    )?;
    Ok(())
}
