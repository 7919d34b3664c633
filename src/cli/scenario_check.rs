//! `lpt scenario check F`: validate a scenario and summarise it.

use lpt_sim::vehicle::bicycle::LinearBicycle;

pub fn run(file: &str) -> anyhow::Result<()> {
    let world = super::load_world(Some(file))?;
    let s = &world.scenario;
    let road = &world.road;
    outln!("scenario `{}` ({file}): ok, seed {}, scenario hash {}", s.name, s.seed, s.seedless_hash())?;
    outln!(
        "road: {:.1} m from {} waypoints ({} samples every {} m)",
        road.length(),
        s.road.waypoints.len(),
        road.samples().len(),
        road.step()
    )?;
    if let Some(source) = &s.road.source {
        let base = std::path::Path::new(file).parent().unwrap_or(std::path::Path::new(""));
        outln!(
            "  read from {}",
            lpt_sim::road::source::read(source, base).map_err(anyhow::Error::msg)?.account
        )?;
    }
    outln!("  min radius {:.1} m over the whole road", road.min_radius(0.0, road.length()))?;
    if let Some(w) = &s.road.widths {
        outln!("  drivable width: {}; off-road rule {:?}", width_range(w), s.failure.off_road)?;
    }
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
    for t in world.tests.iter() {
        let (tw, spec) = (&t.world, t.world.evaluation_spec());
        let sec =
            tw.road.section(&spec.section).ok_or_else(|| anyhow::anyhow!("test {}: no section", t.name))?;
        let own = tw.scenario.road.source.as_ref().and_then(|x| x.xodr.clone().or(x.csv.clone()));
        outln!(
            "test {}: {} {:.1} .. {:.1} m (length {:.1} m, min radius {:.1} m) at {} m/s ({}), car {}{}",
            t.name,
            own.map_or("this road".into(), |f| format!("road {f}")),
            sec.start,
            sec.end,
            sec.end - sec.start,
            tw.road.min_radius(sec.start, sec.end),
            spec.speed,
            spec.profile,
            tw.scenario.vehicle.preset.as_deref().unwrap_or(if tw.scenario.vehicle == s.vehicle {
                "this scenario's"
            } else {
                "typed"
            }),
            tw.scenario.road.friction.map_or(String::new(), |f| format!(", friction {f}"))
        )?;
    }
    let v = &s.vehicle;
    if let Some(p) = &v.preset {
        outln!("vehicle preset `{p}` (with the scenario's overrides)")?;
    }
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
    let source = |t: &lpt_sim::vehicle::TyreConfig| match t {
        lpt_sim::vehicle::TyreConfig::MagicFormula(m) => {
            m.source.as_deref().map(|s| format!(" ({s})")).unwrap_or_default()
        }
        lpt_sim::vehicle::TyreConfig::LinearLoad(_) => String::new(),
    };
    outln!(
        "  tyres: front {}{}, rear {}{}; roll stiffness front share {} (`lpt tyre`, `lpt handling`)",
        v.tyre_front.model(),
        source(&v.tyre_front),
        v.tyre_rear.model(),
        source(&v.tyre_rear),
        v.roll_stiffness_front.map_or("the static share b / L".to_string(), |s| s.to_string())
    )?;
    outln!(
        "  steering: lag {} s, rate {} rad/s, max {} rad; control period {} s, RK4 step {} s",
        v.steering.time_constant,
        v.steering.max_rate,
        v.steering.max_angle,
        s.simulation.control_period,
        s.simulation.dt
    )?;
    let plan = lpt_collect::tasks::plan(&world);
    let runs = plan.len();
    outln!(
        "evaluation: {} at {} m/s ({}); task stream: {runs} runs; learner: {:?} hidden, {} passes, methods {}",
        s.evaluation.section,
        s.evaluation.speed,
        s.evaluation.profile,
        s.learner.hidden,
        s.learner.precision.name(),
        s.learner.methods.join(",")
    )?;
    for (i, p) in s.tasks.phases.iter().enumerate() {
        let tag = plan.iter().find_map(|r| r.phase.as_ref().filter(|t| t.index == i));
        let n = plan.iter().filter(|r| r.phase.as_ref().is_some_and(|t| t.index == i)).count();
        outln!(
            "  phase {} `{}`: {n} runs, car {}, friction {}{}; judged on {}",
            i + 1,
            p.name,
            tag.map_or("-", |t| t.car.as_str()),
            tag.map_or(1.0, |t| t.friction),
            if i > 0 && p.schedule == lpt_collect::config::PhaseSchedule::Interleave {
                ", interleaved"
            } else {
                ""
            },
            p.test.as_deref().unwrap_or("the evaluation")
        )?;
    }
    if !s.mpc.both_true() {
        outln!(
            "MPC model: baseline {}, collecting {}",
            s.mpc.model.label(),
            s.mpc.collecting_model().label()
        )?;
    }
    if !s.evaluation.baselines.is_empty() {
        outln!("baselines: pp, mpc, {}", s.evaluation.baselines.join(", "))?;
    }
    let l = &s.learner;
    if !l.inputs.is_paper() {
        outln!(
            "policy inputs: the state and the {} history over {} steps (scales {:?}): {} network inputs",
            l.inputs.name(),
            l.history_steps,
            l.inputs.slots().iter().filter_map(|&j| l.history_scales().get(j).copied()).collect::<Vec<_>>(),
            lpt_learn::dataset::STATE_DIM + l.inputs.width()
        )?;
    }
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

/// `right min..max m, left min..max m` of per-waypoint widths.
fn width_range(w: &[[f64; 2]]) -> String {
    let range = |side: fn(&[f64; 2]) -> f64| {
        let (lo, hi) =
            w.iter().map(side).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
        format!("{lo:.2}..{hi:.2} m")
    };
    format!("right {}, left {}", range(|&[r, _]| r), range(|&[_, l]| l))
}
