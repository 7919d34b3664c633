//! CSV export of an episodic memory (`lpt memory`), and the `export METHOD PATH` command (a
//! policy as ONNX or safetensors, [`lpt_interchange`]).
//!
//! Entries (`MEMORY_HEADER`): one row per entry, in memory order:
//! `id,task,sample,x_ref,y_ref,vx,vy,r,delta,eval` (floats in Rust's shortest round-trip form,
//! e.g. `9.8e-16`; task and sample 0-based; the state in the
//! vehicle frame, m and m/s and rad/s; `delta` the commanded steering, rad; `eval` the EVAL
//! score given on entry).
//!
//! Decision log (`LOG_HEADER`): one row per offered sample and per eviction it caused, in the
//! order the decisions were taken, `update` numbering the memory updates (one per learned
//! task) from 0:
//! `update,task,sample,decision,reason,entry_id,by_id,evictor_id,evictor_task,evictor_sample,evicted_id,evicted_task,evicted_sample`
//! - `decision` is `inserted`, `replaced` or `rejected`;
//! - `reason`: for `replaced` the cause (`similar`, `capacity`, `balance`), for `rejected` why
//!   (`dominated`, `full`, `quota-reached`, `non-finite`), empty for `inserted`;
//! - `entry_id`: the new entry (inserted / replaced);
//! - `by_id`: for `rejected`, the entry that dominated the sample or the highest-EVAL entry of a
//!   full memory;
//! - `evictor_*` / `evicted_*`: one eviction (empty when the decision evicted nothing; a
//!   decision with several evictions has several rows).

use lpt_interchange::{Format, Origin};
use lpt_learn::dataset::Policy;
use lpt_learn::memory::{Decision, EntryRef, EpisodicMemory, RejectReason, ReplaceCause};
use lpt_scenario::Scenario;
use std::io::Write;

pub const MEMORY_HEADER: &str = "id,task,sample,x_ref,y_ref,vx,vy,r,delta,eval";
pub const LOG_HEADER: &str = "update,task,sample,decision,reason,entry_id,by_id,evictor_id,evictor_task,evictor_sample,evicted_id,evicted_task,evicted_sample";

/// Write the entries as CSV.
pub fn write_memory_csv(w: &mut impl Write, mem: &EpisodicMemory) -> std::io::Result<()> {
    writeln!(w, "{MEMORY_HEADER}")?;
    for e in mem.entries() {
        let [x, y, vx, vy, r] = e.state;
        writeln!(
            w,
            "{},{},{},{x:?},{y:?},{vx:?},{vy:?},{r:?},{:?},{:?}",
            e.id, e.task, e.sample, e.action, e.eval
        )?;
    }
    Ok(())
}

fn cause_name(c: ReplaceCause) -> &'static str {
    match c {
        ReplaceCause::Similar => "similar",
        ReplaceCause::Capacity => "capacity",
        ReplaceCause::Balance => "balance",
        ReplaceCause::Coverage => "coverage",
    }
}

/// Write the decision log as CSV; returns the number of decisions.
pub fn write_log_csv(w: &mut impl Write, mem: &EpisodicMemory) -> std::io::Result<usize> {
    writeln!(w, "{LOG_HEADER}")?;
    let mut n = 0;
    for (u, update) in mem.updates().iter().enumerate() {
        for d in &update.decisions {
            n += 1;
            let (decision, reason, entry, by): (&str, &str, Option<EntryRef>, Option<EntryRef>) = match d {
                Decision::Inserted { entry } => ("inserted", "", Some(*entry), None),
                Decision::Replaced { entry, cause, .. } => {
                    ("replaced", cause_name(*cause), Some(*entry), None)
                }
                Decision::Rejected { reason, .. } => match reason {
                    RejectReason::Dominated { by, .. } => ("rejected", "dominated", None, Some(*by)),
                    RejectReason::Full { highest } => ("rejected", "full", None, *highest),
                    RejectReason::QuotaReached => ("rejected", "quota-reached", None, None),
                    RejectReason::Crowded { nearest } => ("rejected", "crowded", None, *nearest),
                    RejectReason::NonFinite => ("rejected", "non-finite", None, None),
                },
            };
            let id = |e: Option<EntryRef>| e.map_or(String::new(), |e| e.id.to_string());
            let head =
                format!("{u},{},{},{decision},{reason},{},{}", d.task(), d.sample(), id(entry), id(by));
            let ev = d.evictions();
            if ev.is_empty() {
                writeln!(w, "{head},,,,,,")?;
            }
            for (a, b) in ev {
                writeln!(w, "{head},{},{},{},{},{},{}", a.id, a.task, a.sample, b.id, b.task, b.sample)?;
            }
        }
    }
    Ok(n)
}

/// The decision-log path for an entries path: `mem.csv` -> `mem.log.csv`, `mem` -> `mem.log.csv`.
pub fn log_path(out: &std::path::Path) -> std::path::PathBuf {
    let s = out.to_string_lossy();
    match s.strip_suffix(".csv") {
        Some(stem) => format!("{stem}.log.csv").into(),
        None => format!("{s}.log.csv").into(),
    }
}

impl super::Workbench {
    /// `export METHOD PATH`: the method's current policy as ONNX or safetensors (by the
    /// extension), with its metadata ([`metadata`]).
    pub(super) fn export_policy(&mut self, method: &str, path: &str) -> super::Result<()> {
        let m = lpt_learn::strategy::Method::parse(method).map_err(super::WorkbenchError::Invalid)?;
        let learner = self
            .learners
            .get(self.method_index(m)?)
            .ok_or_else(|| super::WorkbenchError::Invalid(format!("no learner `{method}`")))?;
        let file = std::path::Path::new(path);
        let format = lpt_interchange::Format::of_path(file).ok_or_else(|| {
            super::WorkbenchError::Invalid(format!("{path}: must end in .onnx or .safetensors"))
        })?;
        let origin = lpt_interchange::Origin { method: m.name().into(), tasks: learner.learned };
        let written = write_file(file, &learner.policy, format, &self.world.scenario, &origin)
            .map_err(super::WorkbenchError::Save)?;
        self.events.push(super::Event::Note {
            message: format!(
                "exported {} after task {} to {path} ({written} bytes)",
                m.name(),
                learner.learned
            ),
        });
        Ok(())
    }
}

/// The metadata of a policy of `scenario` from `origin`: the input contract, the scenario
/// (name, hash, seed), the method and task, the car's steering limit.
pub fn metadata(scenario: &Scenario, origin: &Origin) -> Vec<(String, String)> {
    let l = &scenario.learner;
    let mut m = lpt_interchange::onnx::contract_with(scenario.tasks.lookahead, l.inputs, l.history_steps);
    m.extend(
        [
            ("lpt.scenario", scenario.name.clone()),
            ("lpt.scenario_hash", scenario.seedless_hash()),
            ("lpt.seed", scenario.seed.to_string()),
            ("lpt.method", origin.method.clone()),
            ("lpt.task", origin.tasks.to_string()),
            ("lpt.max_steer", scenario.vehicle.steering.max_angle.to_string()),
            ("lpt.hidden", format!("{:?}", scenario.learner.hidden)),
        ]
        .map(|(k, v)| (k.to_string(), v)),
    );
    m
}

/// Write `policy` of `scenario` to `path` in `format` with its [`metadata`], atomically
/// ([`lpt_base::files::write_atomic`]); the number of bytes written.
pub fn write_file(
    path: &std::path::Path,
    policy: &Policy,
    format: Format,
    scenario: &Scenario,
    origin: &Origin,
) -> Result<usize, String> {
    let bytes = lpt_interchange::encode(policy, format, &metadata(scenario, origin));
    lpt_base::files::write_atomic(path, &bytes)?;
    Ok(bytes.len())
}
