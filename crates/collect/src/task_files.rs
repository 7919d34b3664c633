//! The on-disk form of a collected task stream (`lpt collect --out DIR`), readable back by
//! `lpt experiment --tasks DIR`, and by any other tool:
//!
//! - `DIR/tasks.json`: a list with one object per planned run: `id`, `section`, `speed`,
//!   `profile`, `repetition`, `initial_offset`, `initial_heading`, `disturbance` (the kick and
//!   noise settings with the run's seed, or absent), `kicks` (each applied kick: `t`,
//!   `lateral`, `heading`), `noise_rms`, `kept`, `reason`, `task` (index among kept runs or
//!   null), `train`, `test`, `samples` (sample counts), and in a stream with phases `phase`
//!   (its `index`, `name`, `car` and road `friction`, [`super::tasks::PhaseTag`]);
//! - per kept run `DIR/task_NNN_train.csv` and `DIR/task_NNN_test.csv` (NNN = the run id) with
//!   the header `x_ref,y_ref,vx,vy,r,delta` (SI units, shortest round-trip decimals, so reading
//!   back gives the same bits); when the samples carry history (`learner.inputs`,
//!   [`crate::history`]) three more columns, `h_steer,h_r,h_ay`.
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use super::dataset::{Dataset, Sample};
use super::history::is_no_history;
use super::tasks::{ExcitationLog, PhaseTag, RunRecord, RunSpec, Task, TaskStream};
use anyhow::{Context, bail};
use lpt_sim::excitation::{Disturbance, Kick};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// One row of `tasks.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFileEntry {
    pub id: usize,
    pub section: String,
    pub speed: f64,
    pub profile: String,
    pub repetition: usize,
    pub initial_offset: f64,
    #[serde(default)]
    pub initial_heading: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<Disturbance>,
    #[serde(default)]
    pub kicks: Vec<Kick>,
    #[serde(default)]
    pub noise_rms: f64,
    pub kept: bool,
    pub reason: Option<String>,
    pub task: Option<usize>,
    pub train: usize,
    pub test: usize,
    pub samples: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<PhaseTag>,
}

pub const CSV_HEADER: &str = "x_ref,y_ref,vx,vy,r,delta";

fn csv_name(id: usize, part: &str) -> String {
    format!("task_{id:03}_{part}.csv")
}

/// The header of a task file whose samples carry history (`learner.inputs`).
pub const CSV_HEADER_WITH_HISTORY: &str = "x_ref,y_ref,vx,vy,r,delta,h_steer,h_r,h_ay";

fn write_csv(path: &Path, data: &Dataset) -> anyhow::Result<()> {
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("{}: cannot create", path.display()))?,
    );
    let history = data.samples.iter().any(|s| !is_no_history(&s.history));
    writeln!(w, "{}", if history { CSV_HEADER_WITH_HISTORY } else { CSV_HEADER })?;
    for s in &data.samples {
        let [a, b, c, d, e] = s.state;
        write!(w, "{a},{b},{c},{d},{e},{}", s.action)?;
        if history {
            let [h0, h1, h2] = s.history;
            write!(w, ",{h0},{h1},{h2}")?;
        }
        writeln!(w)?;
    }
    w.flush()?;
    Ok(())
}

fn read_csv(path: &Path) -> anyhow::Result<Dataset> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines();
    let header = match lines.next() {
        Some(h) if h == CSV_HEADER || h == CSV_HEADER_WITH_HISTORY => h,
        _ => bail!("{}:1: expected the header `{CSV_HEADER}` or `{CSV_HEADER_WITH_HISTORY}`", path.display()),
    };
    let width = header.split(',').count();
    let mut samples = Vec::new();
    for (i, line) in lines.enumerate() {
        let at = format!("{}:{}", path.display(), i + 2);
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != width {
            bail!("{at}: {} cells, expected {width} (`{header}`)", cells.len());
        }
        let mut v = [0.0; 9];
        let mut column = 1;
        for ((slot, cell), name) in v.iter_mut().zip(&cells).zip(header.split(',')) {
            match cell.parse::<f64>() {
                Ok(x) if x.is_finite() => *slot = x,
                _ => bail!("{at}:{column}: field `{name}`: `{cell}` is not a finite number"),
            }
            column += cell.len() + 1;
        }
        let [a, b, c, d, e, action, h0, h1, h2] = v;
        samples.push(Sample { state: [a, b, c, d, e], action, history: [h0, h1, h2] });
    }
    Ok(Dataset { samples })
}

/// Write a stream to `dir` (created if needed).
pub fn write_stream(dir: &Path, stream: &TaskStream) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut entries = Vec::new();
    for rec in &stream.runs {
        let task = rec.task.and_then(|i| stream.tasks.get(i));
        let (train, test) = task.map_or((0, 0), |t| (t.train.len(), t.test.len()));
        let s = &rec.spec;
        entries.push(TaskFileEntry {
            id: s.id,
            section: s.section.clone(),
            speed: s.speed,
            profile: s.profile.clone(),
            repetition: s.repetition,
            initial_offset: s.initial_offset,
            initial_heading: s.initial_heading,
            disturbance: s.disturbance,
            kicks: rec.excitation.kicks.clone(),
            noise_rms: rec.excitation.noise_rms,
            kept: rec.kept,
            reason: rec.reason.clone(),
            task: rec.task,
            train,
            test,
            samples: train + test,
            phase: s.phase.clone(),
        });
        if let Some(t) = task {
            write_csv(&dir.join(csv_name(s.id, "train")), &t.train)?;
            write_csv(&dir.join(csv_name(s.id, "test")), &t.test)?;
        }
    }
    let path = dir.join("tasks.json");
    std::fs::write(&path, serde_json::to_string_pretty(&entries)? + "\n")
        .with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}

/// Read a stream written by [`write_stream`].
pub fn read_stream(dir: &Path) -> anyhow::Result<TaskStream> {
    let path = dir.join("tasks.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let entries: Vec<TaskFileEntry> =
        serde_json::from_str(&text).with_context(|| format!("{}: not a task list", path.display()))?;
    let mut runs = Vec::new();
    let mut tasks = Vec::new();
    for (i, e) in entries.into_iter().enumerate() {
        let at = |field: &str| format!("{}: [{i}].{field}", path.display());
        if !(e.speed.is_finite() && e.speed > 0.0) {
            bail!("{}: {:?} is not a finite positive number", at("speed"), e.speed);
        }
        for (field, v) in [("initial_offset", e.initial_offset), ("initial_heading", e.initial_heading)] {
            if !v.is_finite() {
                bail!("{}: {v:?} is not a finite number", at(field));
            }
        }
        if !e.kept && e.task.is_some() {
            bail!("{}: a dropped run has no task", at("task"));
        }
        let spec = RunSpec {
            id: e.id,
            section: e.section,
            speed: e.speed,
            profile: e.profile,
            repetition: e.repetition,
            initial_offset: e.initial_offset,
            initial_heading: e.initial_heading,
            disturbance: e.disturbance,
            phase: e.phase,
        };
        let task = if e.kept {
            let index = tasks.len();
            if e.task != Some(index) {
                bail!(
                    "{}: {:?} for run {}, expected {index} (kept runs are numbered in order)",
                    at("task"),
                    e.task,
                    e.id
                );
            }
            let (train_csv, test_csv) = (csv_name(e.id, "train"), csv_name(e.id, "test"));
            let named_by_id = || format!("{}: {}: the kept run's samples", at("id"), e.id);
            let train = read_csv(&dir.join(&train_csv)).with_context(named_by_id)?;
            let test = read_csv(&dir.join(&test_csv)).with_context(named_by_id)?;
            for (field, said, has, held_by) in [
                ("train", e.train, train.len(), train_csv.clone()),
                ("test", e.test, test.len(), test_csv.clone()),
                ("samples", e.samples, train.len() + test.len(), format!("{train_csv} + {test_csv}")),
            ] {
                if said != has {
                    bail!("{}: says {said}, {held_by} holds {has} samples", at(field));
                }
            }
            if train.samples.is_empty() || test.samples.is_empty() {
                bail!("{}: a kept run needs training and test samples", at("samples"));
            }
            tasks.push(Task { index, run: spec.clone(), train, test });
            Some(index)
        } else {
            None
        };
        let excitation = ExcitationLog { kicks: e.kicks, noise_rms: e.noise_rms };
        runs.push(RunRecord { spec, kept: e.kept, reason: e.reason, task, excitation });
    }
    Ok(TaskStream { runs, tasks })
}
