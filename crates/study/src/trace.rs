//! Closed-loop traces of the evaluation episode after a given task (paper Fig. 5): pure pursuit,
//! MPC, any policy-file baseline, and each method's policy, written as `trace_task_K.csv`
//! (`controller,t,s,e_y,e_psi,delta_cmd`, one row per control step) and read back for plotting.

use super::baselines::{Baseline, builtin};
use super::experiment::policy_controller;
use lpt_collect::tasks::Task;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_sim::control::Controller;
use std::fmt::Write as _;

/// One control step of a trace: time (s), arc length (m), lateral and heading error (m, rad),
/// steering command (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TracePoint {
    pub t: f64,
    pub s: f64,
    pub e_y: f64,
    pub e_psi: f64,
    pub delta_cmd: f64,
}

/// A controller's trace on the evaluation episode.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerTrace {
    pub controller: String,
    pub points: Vec<TracePoint>,
}

/// The 1-based task whose traces are drawn: `requested` clamped to `1..=tasks`.
pub fn clamp_task(requested: usize, tasks: usize) -> usize {
    requested.clamp(1, tasks.max(1))
}

/// File name of the traces after 1-based task `k`.
pub fn file_name(k: usize) -> String {
    format!("trace_task_{k}.csv")
}

/// Drive the evaluation episode with `ctrl` and keep its trace.
pub fn drive(world: &World, name: &str, ctrl: &mut dyn Controller) -> Result<ControllerTrace, String> {
    let ep = world.drive(world.evaluation_spec(), ctrl)?;
    let points = ep
        .trace()
        .iter()
        .map(|r| TracePoint { t: r.t, s: r.s, e_y: r.e_y, e_psi: r.e_psi, delta_cmd: r.delta_cmd })
        .collect();
    Ok(ControllerTrace { controller: name.to_string(), points })
}

/// The traces of the baselines (`pp`, `mpc`, and any policy file), named by their keys.
pub fn baseline_traces(world: &World, baselines: &[Baseline]) -> Result<Vec<ControllerTrace>, String> {
    baselines.iter().map(|b| drive(world, &b.key, world.baseline(&b.spec)?.as_mut())).collect()
}

/// The trace of a learner's current policy, named after its method.
pub fn policy_trace(world: &World, learner: &Learner) -> Result<ControllerTrace, String> {
    drive(world, learner.method.name(), &mut policy_controller(world, learner))
}

/// Baseline and policy traces after 1-based task `k` (clamped), learning each method's tasks
/// `0..k` afresh without the evaluations: the same policies as in the full protocol, which only
/// reads the learner between tasks.
pub fn traces_after_task(
    world: &World,
    tasks: &[Task],
    methods: &[Method],
    seed: u64,
    k: usize,
) -> Result<Vec<ControllerTrace>, String> {
    use rayon::prelude::*;
    let k = clamp_task(k, tasks.len());
    let mut out = baseline_traces(world, &builtin())?;
    let policies: Vec<Result<ControllerTrace, String>> = methods
        .par_iter()
        .map(|m| policy_trace(world, &Learner::after_tasks(*m, &world.scenario.learner, seed, tasks, k)))
        .collect();
    for p in policies {
        out.push(p?);
    }
    Ok(out)
}

/// The CSV text: header `controller,t,s,e_y,e_psi,delta_cmd`, then every controller's rows in
/// order, numbers as shortest round-trip decimals.
pub fn to_csv(traces: &[ControllerTrace]) -> String {
    let mut s = String::from("controller,t,s,e_y,e_psi,delta_cmd\n");
    for tr in traces {
        for p in &tr.points {
            let _ = writeln!(s, "{},{},{},{},{},{}", tr.controller, p.t, p.s, p.e_y, p.e_psi, p.delta_cmd);
        }
    }
    s
}

/// Parse [`to_csv`]'s text back (controllers in order of first appearance); the error names
/// the line.
pub fn parse_csv(text: &str) -> Result<Vec<ControllerTrace>, String> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, "controller,t,s,e_y,e_psi,delta_cmd")) => {}
        _ => return Err("line 1: expected the header `controller,t,s,e_y,e_psi,delta_cmd`".into()),
    }
    let mut out: Vec<ControllerTrace> = Vec::new();
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let bad = || format!("line {}: expected a controller and 5 numbers", i + 1);
        if cells.len() != 6 {
            return Err(bad());
        }
        let v: Vec<f64> =
            cells[1..].iter().map(|c| c.parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
        let point = TracePoint { t: v[0], s: v[1], e_y: v[2], e_psi: v[3], delta_cmd: v[4] };
        match out.iter_mut().find(|t| t.controller == cells[0]) {
            Some(t) => t.points.push(point),
            None => out.push(ControllerTrace { controller: cells[0].to_string(), points: vec![point] }),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_and_rejects_garbage() {
        let p = TracePoint { t: 0.02, s: 1.0 / 3.0, e_y: -1e-3, e_psi: 0.1, delta_cmd: 0.05 };
        let traces = vec![
            ControllerTrace { controller: "pp".into(), points: vec![p, p] },
            ControllerTrace { controller: "naive".into(), points: vec![p] },
        ];
        assert_eq!(parse_csv(&to_csv(&traces)).unwrap(), traces);
        assert!(parse_csv("t,s\n").is_err());
        let err = parse_csv("controller,t,s,e_y,e_psi,delta_cmd\npp,1,2,x,4,5\n").unwrap_err();
        assert!(err.starts_with("line 2"), "{err}");
        assert_eq!(clamp_task(39, 4), 4);
        assert_eq!(clamp_task(0, 4), 1);
        assert_eq!(file_name(4), "trace_task_4.csv");
    }
}
