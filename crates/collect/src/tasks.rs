//! The task stream (paper III-IV.A): MPC drives every planned run; failed runs are dropped
//! with their reason; each kept run, relabelled (eq. 5) and split into train and test by
//! contiguous blocks, is one task.
//!
//! The plan is every (section, speed, profile, repetition) of the scenario's `tasks.entries`,
//! shuffled with the seed when `tasks.shuffle` is set; a run's id is its position in the
//! stream. Each run starts with a seeded lateral offset in [-initial_offset, initial_offset]
//! and, with `tasks.excitation`, a seeded heading offset, and may be disturbed by seeded kicks
//! and steering noise while it drives ([`lpt_sim::excitation`]); all of it is recorded per run.
//! Runs are independent and deterministic, so collecting them in parallel (rayon, results
//! merged in id order) gives exactly the serial result.

use super::dataset::{Dataset, Sample, split_blocks};
use super::history::{DEFAULT_HISTORY_STEPS, HistorySpec, Inputs, history_of_log};
use super::relabel::{LoggedStep, relabel_segments};
use crate::config::TaskStreamConfig;
use lpt_base::check::{Checked, ensure};
use lpt_sim::episode::EpisodeSpec;
use lpt_sim::excitation::{Disturbance, Kick};
use lpt_sim::world::World;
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
    /// The phase whose car and road friction drive it; `None` in a stream without phases.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<PhaseTag>,
}

impl RunSpec {
    /// Short label: `S2@7.5 sine:1.5:80`, and in a stream with phases the phase's name first,
    /// `[wet] S2@7.5 sine:1.5:80`.
    pub fn label(&self) -> String {
        let run = format!("{}@{} {}", self.section, self.speed, self.profile);
        match &self.phase {
            Some(p) => format!("[{}] {run}", p.name),
            None => run,
        }
    }
}

/// What a run's phase is: which one, its car and its road's friction, written out so that a
/// task row says what it was driven with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTag {
    /// Index into `tasks.phases`.
    pub index: usize,
    /// The phase's name.
    pub name: String,
    /// The car: `[vehicle]`, a preset's name, or the fields that differ from `[vehicle]`
    /// (`mass=2600, cg_height=0.5`).
    pub car: String,
    /// The road's relative friction in this phase (the road's own where the phase sets none).
    pub friction: f64,
    /// Per section, the phase's own friction where it sets one.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub section_friction: std::collections::BTreeMap<String, f64>,
}

impl PhaseTag {
    /// The tag of phase `index` of `tasks`, whose scenario's car is `base`.
    pub fn of(
        tasks: &TaskStreamConfig,
        index: usize,
        base: &lpt_sim::vehicle::VehicleConfig,
        road_friction: f64,
    ) -> Option<Self> {
        let phase = tasks.phases.get(index)?;
        let car = match &phase.vehicle {
            None => "[vehicle]".to_string(),
            Some(v) => car_difference(base, v),
        };
        Some(PhaseTag {
            index,
            name: phase.name.clone(),
            car,
            friction: phase.friction.unwrap_or(road_friction),
            section_friction: phase.section_friction.clone(),
        })
    }
}

/// How `car` differs from `base`: `[vehicle]` when equal, the preset's name when it has one
/// (and nothing else differs), else the differing fields (`mass=2600, tyre_front.pdy1=0.8`).
fn car_difference(base: &lpt_sim::vehicle::VehicleConfig, car: &lpt_sim::vehicle::VehicleConfig) -> String {
    let flat = |v: &lpt_sim::vehicle::VehicleConfig| {
        let mut out = std::collections::BTreeMap::new();
        flatten("", &serde_json::to_value(v).unwrap_or_default(), &mut out);
        out
    };
    let (a, b) = (flat(base), flat(car));
    let changed: Vec<String> = b
        .iter()
        .filter(|(k, v)| k.as_str() != "preset" && a.get(*k) != Some(*v))
        .map(|(k, v)| format!("{k}={v}"))
        .chain(
            a.keys().filter(|k| k.as_str() != "preset" && !b.contains_key(*k)).map(|k| format!("{k}=(none)")),
        )
        .collect();
    let unchanged_preset =
        car.preset.as_deref().filter(|p| lpt_sim::vehicle::presets::preset(p).as_ref() == Some(car));
    match (unchanged_preset, changed.is_empty()) {
        (_, true) => "[vehicle]".into(),
        (Some(p), false) => p.to_string(),
        (None, false) => changed.join(", "),
    }
}

/// The leaves of a JSON value by dotted path (a zero of either sign as `0.0`).
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut std::collections::BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        // -0.0 and 0.0 are one value (a preset may compute the one a file writes as the other).
        serde_json::Value::Number(n) if n.as_f64() == Some(0.0) => {
            out.insert(prefix.to_string(), "0.0".into());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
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
    /// Short label, e.g. `S2@7.5 sine:1.5:80` ([`RunSpec::label`]).
    pub fn label(&self) -> String {
        self.run.label()
    }
}

/// All runs of the stream and the tasks kept from them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskStream {
    pub runs: Vec<RunRecord>,
    pub tasks: Vec<Task>,
}

/// What collecting the task stream needs: the simulator world whose MPC drives the runs, the
/// stream's settings and the master seed (a scenario's world is one).
pub trait StreamSource: Sync {
    /// The world the runs are driven in.
    fn world(&self) -> &World;
    /// The world a run is driven in: its phase's car and road friction (by default, and for
    /// a stream without phases, [`StreamSource::world`]).
    fn run_world(&self, run: &RunSpec) -> &World {
        let _ = run;
        self.world()
    }
    /// The stream's settings.
    fn stream(&self) -> &TaskStreamConfig;
    /// What history the samples carry (`learner.inputs`; by default none, the paper's inputs).
    fn history(&self) -> HistorySpec {
        let config = &self.world().config;
        HistorySpec {
            inputs: Inputs::Paper,
            steps: DEFAULT_HISTORY_STEPS,
            period: config.simulation.control_period,
            nominal: lpt_sim::vehicle::bicycle::LinearBicycle::from_config(&config.vehicle),
        }
    }
    /// The master seed every run's randomness derives from.
    fn seed(&self) -> u64;
}

/// One planned run before it has an id: phase index, section, speed, profile, repetition.
type Combo = (Option<usize>, String, f64, String, usize);

/// Every (section, speed, profile, repetition) of `entries`, in the listed order, for `phase`.
fn combos_of(entries: &[crate::config::TaskEntry], phase: Option<usize>) -> Vec<Combo> {
    let mut combos = Vec::new();
    for e in entries {
        for &speed in &e.speeds {
            for profile in &e.profiles {
                for repetition in 0..e.repetitions {
                    combos.push((phase, e.section.clone(), speed, profile.clone(), repetition));
                }
            }
        }
    }
    combos
}

/// The stream's runs before they are numbered. Without phases: the entries' runs, shuffled
/// with the seed (`task-order`, 0) when `tasks.shuffle` is set. With phases: each phase's runs
/// so (phase p with `task-order`, p), one phase after the other; a phase scheduled
/// `interleave` joins the group before it, the group shuffled together (`phase-interleave`,
/// p) or, unshuffled, alternating run by run.
fn ordered_combos(tasks: &TaskStreamConfig, seed: u64) -> Vec<Combo> {
    if tasks.phases.iter().all(|p| p.takes_over()) {
        let mut combos = combos_of(&tasks.entries, None);
        if tasks.shuffle {
            combos.shuffle(&mut lpt_base::seed::rng(seed, "task-order", 0));
        }
        return combos;
    }
    let mut groups: Vec<Vec<Combo>> = Vec::new();
    for (p, phase) in tasks.phases.iter().enumerate().filter(|(_, p)| !p.takes_over()) {
        let mut combos = combos_of(phase.entries(tasks), Some(p));
        if tasks.shuffle {
            combos.shuffle(&mut lpt_base::seed::rng(seed, "task-order", p as u64));
        }
        match (phase.schedule, groups.last_mut()) {
            (crate::config::PhaseSchedule::Interleave, Some(group)) => {
                if tasks.shuffle {
                    group.extend(combos);
                    group.shuffle(&mut lpt_base::seed::rng(seed, "phase-interleave", p as u64));
                } else {
                    *group = alternate(std::mem::take(group), combos);
                }
            }
            _ => groups.push(combos),
        }
    }
    groups.into_iter().flatten().collect()
}

/// `a` and `b` taken in turn (a first), the longer one's rest at the end.
fn alternate<T>(a: Vec<T>, b: Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut a, mut b) = (a.into_iter(), b.into_iter());
    loop {
        match (a.next(), b.next()) {
            (None, None) => return out,
            (x, y) => out.extend(x.into_iter().chain(y)),
        }
    }
}

/// The runs the scenario plans, in stream order.
pub fn plan(source: &impl StreamSource) -> Vec<RunSpec> {
    let (tasks, seed) = (source.stream(), source.seed());
    let world = source.world();
    let road_friction = world.config.road.friction.unwrap_or(1.0);
    let tags: Vec<Option<PhaseTag>> = (0..tasks.phases.len())
        .map(|p| PhaseTag::of(tasks, p, &world.config.vehicle, road_friction))
        .collect();
    ordered_combos(tasks, seed)
        .into_iter()
        .enumerate()
        .map(|(id, (phase, section, speed, profile, repetition))| {
            let mut rng = lpt_base::seed::rng(seed, "run-offset", id as u64);
            let initial_offset = tasks.initial_offset * (2.0 * rng.random::<f64>() - 1.0);
            let ex = &tasks.excitation;
            let initial_heading = if ex.initial_heading > 0.0 {
                let mut rng = lpt_base::seed::rng(seed, "run-heading", id as u64);
                ex.initial_heading * (2.0 * rng.random::<f64>() - 1.0)
            } else {
                0.0
            };
            let disturbance =
                Disturbance::from_config(ex, lpt_base::seed::derive(seed, "run-excitation", id as u64));
            // The last phase that takes over at or before this run, else the run's own.
            let over = (tasks.phases.iter().enumerate())
                .filter(|(_, p)| p.from_run.is_some_and(|from| from <= id))
                .max_by_key(|(i, p)| (p.from_run, *i))
                .map(|(i, _)| i);
            let phase = over.or(phase).and_then(|p| tags.get(p).cloned().flatten());
            RunSpec {
                id,
                section,
                speed,
                profile,
                repetition,
                initial_offset,
                initial_heading,
                disturbance,
                phase,
            }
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
pub fn episode_samples(
    source: &impl StreamSource,
    ep: &lpt_sim::episode::Episode,
) -> Result<DrivenRun, String> {
    if let Some(Err(f)) = ep.outcome() {
        return Err(f.to_string());
    }
    let trace = ep.trace();
    let log: Vec<LoggedStep> =
        trace.iter().map(|r| LoggedStep { state: r.state(), delta_cmd: r.delta_cmd }).collect();
    let breaks: Vec<usize> = trace.iter().enumerate().filter(|(_, r)| r.kicked).map(|(i, _)| i).collect();
    let history = source.history();
    let rows: Vec<(lpt_sim::vehicle::VehicleState, f64)> =
        log.iter().map(|l| (l.state, l.delta_cmd)).collect();
    let histories = history_of_log(&rows, &breaks, &history);
    let samples = relabel_segments(&log, &breaks, source.stream().lookahead)
        .into_iter()
        .map(|(row, state, action)| Sample { state, action, history: histories[row] })
        .collect();
    let noise_rms = if trace.is_empty() {
        0.0
    } else {
        (trace.iter().map(|r| r.noise * r.noise).sum::<f64>() / trace.len() as f64).sqrt()
    };
    Ok(DrivenRun { samples, excitation: ExcitationLog { kicks: ep.kicks().to_vec(), noise_rms } })
}

/// Drive one run with a fresh MPC; `Ok` when it completed, `Err(reason)` otherwise.
pub fn drive_run(source: &impl StreamSource, run: &RunSpec) -> Result<DrivenRun, String> {
    let world = source.run_world(run);
    let mut mpc = world.collecting_mpc();
    let ep = world.drive(run_episode_spec(run), mpc.as_mut())?;
    episode_samples(source, &ep)
}

impl TaskStream {
    /// `Ok` when the stream is what collecting a prefix of `plan` gives: run `i` the planned
    /// run `i`, the kept runs numbering the tasks in order (a dropped run has none), as many
    /// tasks as kept runs, task `k` with index `k`, the spec of the run that made it and at
    /// least 10 samples of which one or more for training (as a kept run has), every sample
    /// finite. Else the refusal naming the field under `path`.
    pub fn check_against(&self, plan: &[RunSpec], path: &str) -> Checked {
        ensure(self.runs.len() <= plan.len(), || {
            (format!("{path}.runs"), format!("{} runs, the scenario plans {}", self.runs.len(), plan.len()))
        })?;
        let mut kept = 0;
        for (i, (r, p)) in self.runs.iter().zip(plan).enumerate() {
            let at = format!("{path}.runs[{i}]");
            ensure(&r.spec == p, || {
                (format!("{at}.spec"), format!("differs from the scenario's planned run {i}"))
            })?;
            let want = r.kept.then_some(kept);
            ensure(r.task == want, || {
                let is = r.task.map_or("no task".into(), |t| format!("task {t}"));
                let must =
                    want.map_or("a dropped run has none".into(), |t| format!("this kept run makes task {t}"));
                (format!("{at}.task"), format!("{is}; {must}"))
            })?;
            if let Some(k) = want {
                ensure(self.tasks.get(k).is_none_or(|t| t.run == r.spec), || {
                    (
                        format!("{path}.tasks[{k}].run"),
                        format!("differs from run {i}, which it was kept from"),
                    )
                })?;
                kept += 1;
            }
        }
        ensure(self.tasks.len() == kept, || {
            (format!("{path}.tasks"), format!("{} tasks for {kept} kept runs", self.tasks.len()))
        })?;
        for (k, t) in self.tasks.iter().enumerate() {
            ensure(t.index == k, || {
                (format!("{path}.tasks[{k}].index"), format!("{}, not its position {k}", t.index))
            })?;
            let (train, test) = (t.train.len(), t.test.len());
            ensure(train >= 1 && train + test >= 10, || {
                (
                    format!("{path}.tasks[{k}].train"),
                    format!(
                        "{train} training and {test} test samples (a task has 10 or more, 1 or more for training)"
                    ),
                )
            })?;
            // Samples are finite, as a task folder's must be (a run whose state stops being
            // finite fails, and a failed run is dropped).
            for (part, data) in [("train", &t.train), ("test", &t.test)] {
                let bad = data
                    .samples
                    .iter()
                    .position(|x| !(x.action.is_finite() && x.state.iter().all(|v| v.is_finite())));
                ensure(bad.is_none(), || {
                    let j = bad.unwrap_or_default();
                    (
                        format!("{path}.tasks[{k}].{part}.samples[{j}]"),
                        format!("{:?}: a sample is finite", data.samples[j]),
                    )
                })?;
            }
        }
        Ok(())
    }

    /// An empty stream.
    pub fn new() -> Self {
        TaskStream { runs: Vec::new(), tasks: Vec::new() }
    }

    /// Append one driven run: a completed run with at least 10 samples becomes the next task
    /// (split into train and test by contiguous blocks); any other run is dropped with its reason.
    pub fn push_run(&mut self, source: &impl StreamSource, spec: RunSpec, result: Result<DrivenRun, String>) {
        let t = source.stream();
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
fn assemble(
    source: &impl StreamSource,
    runs: Vec<RunSpec>,
    results: Vec<Result<DrivenRun, String>>,
) -> TaskStream {
    let mut stream = TaskStream::new();
    for (spec, result) in runs.into_iter().zip(results) {
        stream.push_run(source, spec, result);
    }
    stream
}

/// Collect the whole stream. `parallel` uses rayon; the result is identical either way.
pub fn collect(source: &impl StreamSource, parallel: bool) -> TaskStream {
    let runs = plan(source);
    let results: Vec<_> = if parallel {
        runs.par_iter().map(|r| drive_run(source, r)).collect()
    } else {
        runs.iter().map(|r| drive_run(source, r)).collect()
    };
    assemble(source, runs, results)
}

/// Collect only the first `n` planned runs (for stepping through the stream).
pub fn collect_first(source: &impl StreamSource, n: usize) -> TaskStream {
    let runs: Vec<RunSpec> = plan(source).into_iter().take(n).collect();
    let results = runs.iter().map(|r| drive_run(source, r)).collect();
    assemble(source, runs, results)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stream of the quick scenario's first three planned runs: kept, dropped, kept.
    fn stream() -> (Vec<RunSpec>, TaskStream) {
        let world = crate::testing::QuickStream::new();
        let plan = plan(&world);
        let samples: Vec<Sample> = (0..20).map(|i| Sample::new([i as f64; 5], 0.0)).collect();
        let mut s = TaskStream::new();
        let driven = || Ok(DrivenRun { samples: samples.clone(), excitation: ExcitationLog::default() });
        s.push_run(&world, plan[0].clone(), driven());
        s.push_run(&world, plan[1].clone(), Err("off road".into()));
        s.push_run(&world, plan[2].clone(), driven());
        (plan, s)
    }

    #[test]
    fn check_against_the_plan_names_the_field() {
        let (plan, s) = stream();
        assert_eq!(s.check_against(&plan, "s"), Ok(()));
        assert_eq!(s.check_against(&plan[..2], "s").unwrap_err().0, "s.runs");
        let refusal = |f: &dyn Fn(&mut TaskStream)| {
            let mut bad = s.clone();
            f(&mut bad);
            bad.check_against(&plan, "s").unwrap_err().0
        };
        assert_eq!(refusal(&|b| b.runs[1].spec.speed = f64::NAN), "s.runs[1].spec");
        assert_eq!(refusal(&|b| b.runs[0].task = None), "s.runs[0].task");
        assert_eq!(refusal(&|b| b.runs[1].task = Some(1)), "s.runs[1].task");
        assert_eq!(refusal(&|b| b.runs[2].kept = false), "s.runs[2].task");
        assert_eq!(refusal(&|b| b.tasks[0].run = plan[2].clone()), "s.tasks[0].run");
        assert_eq!(refusal(&|b| drop(b.tasks.pop())), "s.tasks");
        assert_eq!(refusal(&|b| b.tasks[1].index = 0), "s.tasks[1].index");
        assert_eq!(refusal(&|b| b.tasks[1].train.samples.clear()), "s.tasks[1].train");
        // Samples are finite, in both parts.
        assert_eq!(refusal(&|b| b.tasks[0].test.samples[0].action = f64::NAN), "s.tasks[0].test.samples[0]");
        assert_eq!(
            refusal(&|b| b.tasks[1].train.samples[2].state[4] = f64::INFINITY),
            "s.tasks[1].train.samples[2]"
        );
    }

    fn phase(name: &str) -> crate::config::PhaseConfig {
        crate::config::PhaseConfig {
            name: name.into(),
            vehicle: None,
            friction: None,
            section_friction: Default::default(),
            entries: None,
            schedule: crate::config::PhaseSchedule::After,
            test: None,
            from_run: None,
        }
    }

    /// One phase repeating the stream is the stream without phases, run for run, with the
    /// phase's tag; a second phase `after` follows it with its own shuffle and the next ids.
    #[test]
    fn phases_after_each_other_keep_the_first_phase_as_the_stream_without_phases() {
        let mut source = crate::testing::QuickStream::new();
        let without = plan(&source);
        let mut wet = phase("wet");
        wet.friction = Some(0.8);
        wet.vehicle =
            Some(lpt_sim::vehicle::VehicleConfig { mass: 2600.0, ..source.world.config.vehicle.clone() });
        source.stream.phases = vec![phase("dry"), wet];
        let with = plan(&source);
        let n = without.len();
        assert_eq!(with.len(), 2 * n);
        for (a, b) in without.iter().zip(&with) {
            assert_eq!(RunSpec { phase: None, ..b.clone() }, *a);
            let tag = b.phase.as_ref().unwrap();
            assert_eq!(
                (tag.index, tag.name.as_str(), tag.car.as_str(), tag.friction),
                (0, "dry", "[vehicle]", 1.0)
            );
        }
        for (i, b) in with[n..].iter().enumerate() {
            assert_eq!(b.id, n + i);
            let tag = b.phase.as_ref().unwrap();
            assert_eq!(
                (tag.index, tag.name.as_str(), tag.car.as_str(), tag.friction),
                (1, "wet", "mass=2600.0", 0.8)
            );
        }
        // The second phase's order is its own shuffle (task-order, 1) of the listed runs.
        let mut listed = combos_of(&source.stream.entries, Some(1));
        listed.shuffle(&mut lpt_base::seed::rng(7, "task-order", 1));
        let second: Vec<_> = with[n..].iter().map(|r| (r.speed, r.profile.clone())).collect();
        let want: Vec<_> = listed.into_iter().map(|(_, _, speed, profile, _)| (speed, profile)).collect();
        assert_eq!(second, want);
        // The stream's world drives a run of phase 0; the run world of a phase-1 run is its own
        // (the default of the trait: the stream's world).
        assert!(std::ptr::eq(source.run_world(&with[n]), source.world()));
    }

    /// A phase that takes over (`from_run`) plans no runs: the runs before it are the stream's
    /// as planned, bit for bit; from its run on, the same runs on its car. A later takeover
    /// takes over from the earlier one; the checks refuse what would not make sense.
    #[test]
    fn a_phase_that_takes_over_retags_the_runs_from_its_run_on() {
        let mut source = crate::testing::QuickStream::new();
        let without = plan(&source);
        let n = without.len();
        let mut heavy = phase("heavy");
        heavy.from_run = Some(2);
        heavy.vehicle =
            Some(lpt_sim::vehicle::VehicleConfig { mass: 2600.0, ..source.world.config.vehicle.clone() });
        let mut wet = phase("wet");
        wet.from_run = Some(4);
        wet.friction = Some(0.8);
        source.stream.phases = vec![heavy, wet];
        let with = plan(&source);
        assert_eq!(with.len(), n);
        assert_eq!(with[..2], without[..2]);
        for (a, b) in without.iter().zip(&with).skip(2) {
            assert_eq!(RunSpec { phase: None, ..b.clone() }, *a);
            let tag = b.phase.as_ref().unwrap();
            let want = if b.id < 4 { (0, "heavy", "mass=2600.0", 1.0) } else { (1, "wet", "[vehicle]", 0.8) };
            assert_eq!((tag.index, tag.name.as_str(), tag.car.as_str(), tag.friction), want);
        }
        // After a planning phase: its runs, then the takeover's tag from its run on.
        let mut over = phase("over");
        over.from_run = Some(n + 1);
        source.stream.phases = vec![phase("dry"), phase("again"), over.clone()];
        let with = plan(&source);
        assert_eq!(with.len(), 2 * n);
        assert_eq!(with[n].phase.as_ref().unwrap().name, "again");
        assert!(with[n + 1..].iter().all(|r| r.phase.as_ref().unwrap().index == 2));
        let road = source.world.config.road.clone();
        let refused = |phases: Vec<crate::config::PhaseConfig>| {
            let mut t = source.stream.clone();
            t.phases = phases;
            let mut c = lpt_base::settings::Checker::default();
            t.check(&mut c, &road, 0.02);
            let (field, message) = c.done().unwrap_err();
            format!("{field}: {message}")
        };
        let mut late = over.clone();
        late.from_run = Some(2 * n);
        assert!(refused(vec![phase("dry"), phase("again"), late]).contains("from_run"));
        assert!(
            refused(vec![phase("dry"), over.clone(), phase("again")]).contains("comes after every phase")
        );
        let mut own = over;
        own.entries = Some(Vec::new());
        assert!(refused(vec![phase("dry"), own]).contains("plans no runs"));
    }

    /// `interleave` mixes a phase's runs with the group before it: alternating without the
    /// shuffle, shuffled together with it; every run once, the ids in stream order.
    #[test]
    fn an_interleaved_phase_mixes_with_the_one_before() {
        let mut source = crate::testing::QuickStream::new();
        let mut b = phase("b");
        b.schedule = crate::config::PhaseSchedule::Interleave;
        source.stream.phases = vec![phase("a"), b];
        source.stream.shuffle = false;
        let phases: Vec<usize> = plan(&source).iter().map(|r| r.phase.as_ref().unwrap().index).collect();
        assert_eq!(phases, [0, 1, 0, 1, 0, 1, 0, 1]);
        source.stream.shuffle = true;
        let shuffled = plan(&source);
        let phases: Vec<usize> = shuffled.iter().map(|r| r.phase.as_ref().unwrap().index).collect();
        assert_eq!(phases.iter().filter(|&&p| p == 1).count(), 4);
        assert_ne!(phases, [0, 0, 0, 0, 1, 1, 1, 1], "shuffled together");
        assert!(shuffled.iter().enumerate().all(|(i, r)| r.id == i));
        assert_eq!(plan(&source), shuffled, "deterministic by seed");
    }

    /// A phase's car is named by what differs from `[vehicle]`, or by its untouched preset.
    #[test]
    fn a_phase_tag_names_the_car_by_its_difference() {
        let base = lpt_sim::vehicle::presets::paper();
        let same = car_difference(&base, &base.clone());
        assert_eq!(same, "[vehicle]");
        let heavier = lpt_sim::vehicle::VehicleConfig { mass: 2600.0, cg_height: 0.5, ..base.clone() };
        assert_eq!(car_difference(&base, &heavier), "cg_height=0.5, mass=2600.0");
        let bmw = lpt_sim::vehicle::presets::preset("commonroad-bmw-320i").unwrap();
        assert_eq!(car_difference(&base, &bmw), "commonroad-bmw-320i");
        let changed_bmw = lpt_sim::vehicle::VehicleConfig { mass: 1.0, ..bmw };
        assert!(car_difference(&base, &changed_bmw).contains("mass=1.0"));
    }
}
