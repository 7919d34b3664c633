//! The task stream (paper III-IV.A): MPC drives every planned run; failed runs are dropped
//! with their reason; each kept run, relabelled (eq. 5) and split into train and test by
//! contiguous blocks, is one task.
//!
//! The plan is every (section, speed, profile, repetition) of the scenario's `tasks.entries`,
//! shuffled with the seed when `tasks.shuffle` is set; a run's id is its position in the
//! stream. Each run starts with a seeded lateral offset in [-initial_offset, initial_offset]
//! and, with `tasks.excitation`, a seeded heading offset, and may be disturbed by seeded kicks
//! and steering noise while it drives ([`crate::excitation`]); all of it is recorded per run.
//! Runs are independent and deterministic, so collecting them in parallel (rayon, results
//! merged in id order) gives exactly the serial result.

use super::dataset::{Dataset, Sample, split_blocks};
use super::relabel::{LoggedStep, relabel_segments};
use crate::episode::EpisodeSpec;
use crate::excitation::{Disturbance, Kick};
use crate::world::World;
use rand::RngExt;
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One planned run of the stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Position in the stream.
    pub id: usize,
    pub section: String,
    pub speed: f64,
    pub profile: String,
    pub repetition: usize,
    /// Initial lateral offset, m.
    pub initial_offset: f64,
    /// Initial heading offset, rad.
    #[serde(default)]
    pub initial_heading: f64,
    /// Kicks and steering noise while driving (`None`: undisturbed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<Disturbance>,
}

/// A run after driving it: kept (a task) or dropped with the failure reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub spec: RunSpec,
    pub kept: bool,
    /// Failure reason of a dropped run.
    pub reason: Option<String>,
    /// Index of the task among kept runs.
    pub task: Option<usize>,
    /// What the disturbance did during the run.
    #[serde(default)]
    pub excitation: ExcitationLog,
}

/// The disturbance as it happened in one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExcitationLog {
    /// Kicks applied, in time order.
    pub kicks: Vec<Kick>,
    /// Root mean square of the steering noise added, rad (0 without noise).
    pub noise_rms: f64,
}

/// A driven run: its relabelled samples and what the disturbance did.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivenRun {
    pub samples: Vec<Sample>,
    pub excitation: ExcitationLog,
}

/// A learning task: one kept run's relabelled samples, split into train and test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Index among tasks (0-based).
    pub index: usize,
    /// The run it came from.
    pub run: RunSpec,
    pub train: Dataset,
    pub test: Dataset,
}

impl Task {
    /// Short label, e.g. `S2@7.5 sine:1.5:80`.
    pub fn label(&self) -> String {
        format!("{}@{} {}", self.run.section, self.run.speed, self.run.profile)
    }
}

/// All runs of the stream and the tasks kept from them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskStream {
    pub runs: Vec<RunRecord>,
    pub tasks: Vec<Task>,
}

/// The runs the scenario plans, in stream order.
pub fn plan(world: &World) -> Vec<RunSpec> {
    let s = &world.scenario;
    let mut combos = Vec::new();
    for e in &s.tasks.entries {
        for &speed in &e.speeds {
            for profile in &e.profiles {
                for repetition in 0..e.repetitions {
                    combos.push((e.section.clone(), speed, profile.clone(), repetition));
                }
            }
        }
    }
    if s.tasks.shuffle {
        combos.shuffle(&mut crate::seed::rng(s.seed, "task-order", 0));
    }
    combos
        .into_iter()
        .enumerate()
        .map(|(id, (section, speed, profile, repetition))| {
            let mut rng = crate::seed::rng(s.seed, "run-offset", id as u64);
            let initial_offset = s.tasks.initial_offset * (2.0 * rng.random::<f64>() - 1.0);
            let ex = &s.tasks.excitation;
            let initial_heading = if ex.initial_heading > 0.0 {
                let mut rng = crate::seed::rng(s.seed, "run-heading", id as u64);
                ex.initial_heading * (2.0 * rng.random::<f64>() - 1.0)
            } else {
                0.0
            };
            let disturbance =
                Disturbance::from_config(ex, crate::seed::derive(s.seed, "run-excitation", id as u64));
            RunSpec { id, section, speed, profile, repetition, initial_offset, initial_heading, disturbance }
        })
        .collect()
}

/// The episode a planned run drives.
pub fn run_episode_spec(run: &RunSpec) -> EpisodeSpec {
    EpisodeSpec {
        section: run.section.clone(),
        speed: run.speed,
        profile: run.profile.clone(),
        initial_offset: run.initial_offset,
        initial_heading: run.initial_heading,
        disturbance: run.disturbance,
    }
}

/// The relabelled samples of a finished collection episode (the label is the executed
/// command, noise included; the path breaks at every kick) and its excitation log: `Ok` when
/// it completed, `Err(reason)` otherwise.
pub fn episode_samples(world: &World, ep: &crate::episode::Episode) -> Result<DrivenRun, String> {
    if let Some(Err(f)) = ep.outcome() {
        return Err(f.to_string());
    }
    let trace = ep.trace();
    let log: Vec<LoggedStep> =
        trace.iter().map(|r| LoggedStep { state: r.state(), delta_cmd: r.delta_cmd }).collect();
    let breaks: Vec<usize> = trace.iter().enumerate().filter(|(_, r)| r.kicked).map(|(i, _)| i).collect();
    let samples = relabel_segments(&log, &breaks, world.scenario.tasks.lookahead)
        .into_iter()
        .map(|(state, action)| Sample { state, action })
        .collect();
    let noise_rms = if trace.is_empty() {
        0.0
    } else {
        (trace.iter().map(|r| r.noise * r.noise).sum::<f64>() / trace.len() as f64).sqrt()
    };
    Ok(DrivenRun { samples, excitation: ExcitationLog { kicks: ep.kicks().to_vec(), noise_rms } })
}

/// Drive one run with a fresh MPC; `Ok` when it completed, `Err(reason)` otherwise.
pub fn drive_run(world: &World, run: &RunSpec) -> Result<DrivenRun, String> {
    let mut mpc = world.baseline("mpc")?;
    let ep = world.drive(run_episode_spec(run), mpc.as_mut())?;
    episode_samples(world, &ep)
}

impl TaskStream {
    /// An empty stream.
    pub fn new() -> Self {
        TaskStream { runs: Vec::new(), tasks: Vec::new() }
    }

    /// Append one driven run: a completed run with at least 10 samples becomes the next task
    /// (split into train and test by contiguous blocks); any other run is dropped with its reason.
    pub fn push_run(&mut self, world: &World, spec: RunSpec, result: Result<DrivenRun, String>) {
        let t = &world.scenario.tasks;
        let (result, excitation) = match result {
            Ok(run) => (Ok(run.samples), run.excitation),
            Err(e) => (Err(e), ExcitationLog::default()),
        };
        match result {
            Ok(samples) if samples.len() >= 10 => {
                let (train_idx, test_idx) = split_blocks(samples.len(), t.test_fraction, t.test_blocks);
                let pick = |idx: &[usize]| Dataset { samples: idx.iter().map(|&i| samples[i]).collect() };
                let index = self.tasks.len();
                self.runs.push(RunRecord {
                    spec: spec.clone(),
                    kept: true,
                    reason: None,
                    task: Some(index),
                    excitation,
                });
                self.tasks.push(Task { index, run: spec, train: pick(&train_idx), test: pick(&test_idx) });
            }
            Ok(samples) => self.runs.push(RunRecord {
                spec,
                kept: false,
                reason: Some(format!("too few samples ({})", samples.len())),
                task: None,
                excitation,
            }),
            Err(reason) => {
                self.runs.push(RunRecord { spec, kept: false, reason: Some(reason), task: None, excitation })
            }
        }
    }
}

impl Default for TaskStream {
    fn default() -> Self {
        Self::new()
    }
}

/// Turn driven runs into the stream: keep completed runs as tasks, split by contiguous blocks.
fn assemble(world: &World, runs: Vec<RunSpec>, results: Vec<Result<DrivenRun, String>>) -> TaskStream {
    let mut stream = TaskStream::new();
    for (spec, result) in runs.into_iter().zip(results) {
        stream.push_run(world, spec, result);
    }
    stream
}

/// Collect the whole stream. `parallel` uses rayon; the result is identical either way.
pub fn collect(world: &World, parallel: bool) -> TaskStream {
    let runs = plan(world);
    let results: Vec<_> = if parallel {
        runs.par_iter().map(|r| drive_run(world, r)).collect()
    } else {
        runs.iter().map(|r| drive_run(world, r)).collect()
    };
    assemble(world, runs, results)
}

/// Collect only the first `n` planned runs (for stepping through the stream).
pub fn collect_first(world: &World, n: usize) -> TaskStream {
    let runs: Vec<RunSpec> = plan(world).into_iter().take(n).collect();
    let results = runs.iter().map(|r| drive_run(world, r)).collect();
    assemble(world, runs, results)
}
