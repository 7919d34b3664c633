//! The autopsy of one closed-loop drive of a learned policy: where it failed (or peaked), what
//! the policy saw and did in the seconds before, what the MPC would have done from the same
//! states, what the policy had learned near them and which task taught it, and a verdict from
//! fixed rules.
//!
//! # Evidence
//!
//! The drive is a trace of control steps. Its **critical step** is the last one when the drive
//! failed, else the step of largest `|e_y|` (the peak). At every step up to it:
//!
//! - `policy`: the command the policy gave (`delta_cmd` less any injected steering noise);
//! - `mpc`: the command of the scenario's MPC from the same observation, the counterfactual
//!   (the MPC is fed every step of the trace from the start, so its warm start and estimator
//!   are those of a shadow drive; its command is never applied);
//! - `demand = vx^2 |kappa(s)| / (f(s) mu g)`: the lateral acceleration the road's curvature
//!   asks at the car's speed, over the grip limit ([`VehicleConfig::grip_limit`](lpt_sim::vehicle::VehicleConfig::grip_limit) times the
//!   road's relative friction `f(s)`);
//! - `train`: the nearest training sample of the tasks learned (its task, index and label) and
//!   its distance `d` in scaled state space (the metric of [`crate::coverage`]);
//! - `memory`: the nearest episodic-memory entry (none without a memory), the same metric.
//!
//! **Experience's own spacing** `d_ref`: the 99th percentile (nearest rank) of the distance from
//! the held-out test samples of the learned tasks (up to [`REFERENCE_QUERIES`], evenly strided)
//! to their nearest training sample: how far a fresh state of the same drives lies from
//! experience. A state is **inside experience** when `d <= outside_factor d_ref`.
//!
//! **The excursion** begins at the first step outside experience after the drive's last
//! **settled stretch** before the critical step: a run of consecutive steps inside experience
//! lasting at least `settle` seconds (a car weaving across its line passes through states
//! inside experience for a moment; those moments do not end an excursion). The **onset** is the
//! last step of that stretch (the step whose command led out). When the critical step lies in
//! the stretch itself there is no excursion and the onset is the critical step; when the drive
//! has no settled stretch before it there is no onset. The **MPC's drive** of the
//! same episode is the reference of where the road itself leads: its state at the arc length
//! where the excursion began, measured the same way.
//!
//! The **window** shown is the steps within `window` seconds before the critical step, widened
//! back to the onset.
//!
//! **Knowledge at the onset.** The `neighbours` training samples nearest to the onset state
//! (tasks learned, ties by task then index) form the neighbourhood `N`. For each earlier policy
//! `pi_j` (after task `j = 1..k`): `mse_j` = its mean squared error (rad^2) on the samples of `N`
//! from tasks `<= j` (none yet: unknown), against the learner's **fresh fit** `F_j`: the lower
//! median over tasks `i <= j` of `b[i][i]`, the test MSE of task `i` just after learning it
//! (how well this learner fits the data it has just learned, untouched by forgetting). The
//! policy **knew** the neighbourhood after task `j` when `mse_j <= known_factor F_j`.
//!
//! # Verdict (the first rule that holds)
//!
//! 1. `beyond the tyres`: `demand >= tyre_share` at some window step: at that speed no steering
//!    could have held the curve.
//! 2. `outside experience`: there is no onset (outside from the first step), or the MPC's own
//!    drive is outside experience where the excursion began: the road led out of what was
//!    learned, not the policy's error.
//! 3. `never learned`: no policy `pi_1 .. pi_k` knew the onset's neighbourhood.
//! 4. `forgotten after task m`: some earlier policy knew it and `pi_k` does not; `m` is the first
//!    task after the last one that knew it (the task whose learning lost it).
//! 5. `compounding`: the onset was inside experience and known: each step close to what was
//!    learned, the errors adding up.
//!
//! Every threshold is an [`AutopsySettings`] field (`lpt autopsy --help` names the flags).

use lpt_collect::tasks::Task;
use lpt_learn::dataset::{Dataset, Policy, STATE_DIM, Sample};
use lpt_learn::learner::Learner;
use lpt_learn::memory::Entry;
use lpt_learn::policy_controller::observed_state;
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_sim::control::Observation;
use lpt_sim::episode::{EpisodeMetrics, EpisodeSpec, TraceRow, percentile};
use lpt_sim::road::{Projection, Road};
use serde::Serialize;

use crate::coverage::CoverageIndex;

/// Most held-out samples measured for experience's own spacing `d_ref`.
pub const REFERENCE_QUERIES: usize = 4000;

/// The autopsy's thresholds (module docs); every one a flag of `lpt autopsy`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AutopsySettings {
    /// Seconds of drive before the critical step examined.
    pub window: f64,
    /// Training samples in the neighbourhood of the onset state.
    pub neighbours: usize,
    /// A policy knew the neighbourhood when its MSE there is at most this times the fresh fit.
    pub known_factor: f64,
    /// A state is outside experience beyond this times experience's own spacing.
    pub outside_factor: f64,
    /// Seconds inside experience that make a settled stretch.
    pub settle: f64,
    /// Beyond the tyres at this share of the grip limit.
    pub tyre_share: f64,
}

impl Default for AutopsySettings {
    fn default() -> Self {
        AutopsySettings {
            window: 2.0,
            neighbours: 32,
            known_factor: 3.0,
            outside_factor: 2.0,
            settle: 0.5,
            tyre_share: 1.0,
        }
    }
}

/// The drive examined: its road, trace and outcome, on the world it was driven in.
pub struct Drive<'a> {
    /// The world of the drive (the scenario's, or a further test's): its car and MPC.
    pub world: &'a World,
    pub road: &'a Road,
    pub trace: &'a [TraceRow],
    /// The episode driven (the MPC drives it again as the reference).
    pub spec: EpisodeSpec,
    /// Why it failed; `None` when it completed.
    pub failure: Option<String>,
    /// The policy's preview distance, m.
    pub lookahead: f64,
}

/// What the policy had learned: the tasks, its policy after each, its memory.
pub struct Learning<'a> {
    /// The stream's tasks (at least the first `policies.len()`).
    pub tasks: &'a [Task],
    /// The policy after task 1, 2, .., k; the last one drove.
    pub policies: &'a [Policy],
    /// The episodic memory of the policy that drove (`None` without one).
    pub memory: Option<&'a [Entry]>,
}

/// A training sample or memory entry nearest to a state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Nearest {
    /// Distance in scaled state space.
    pub distance: f64,
    /// Its task (1-based, as the Tasks table shows it).
    pub task: usize,
    /// The task's label (run: section@speed profile).
    pub label: String,
    /// Its index in the task's training set.
    pub sample: usize,
    /// Its steering label, rad.
    pub action: f64,
    /// The memory entry's id (memory entries only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
}

/// One control step of the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowStep {
    pub t: f64,
    pub s: f64,
    pub e_y: f64,
    /// Road curvature at s, 1/m.
    pub curvature: f64,
    pub vx: f64,
    /// vx^2 |kappa| over the grip limit at s.
    pub demand: f64,
    /// The policy's command, rad.
    pub policy: f64,
    /// The MPC's command from the same observation, rad.
    pub mpc: f64,
    /// The policy's observed state [x_ref, y_ref, vx, vy, r].
    pub state: [f64; STATE_DIM],
    pub train: Option<Nearest>,
    pub memory: Option<Nearest>,
}

/// Where the drive failed or peaked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Critical {
    /// `failed` or `peak`.
    pub kind: &'static str,
    pub failure: Option<String>,
    pub t: f64,
    pub s: f64,
    pub e_y: f64,
    pub curvature: f64,
    pub vx: f64,
    /// Measured lateral acceleration (vx r + dvy/dt from the trace), m/s^2.
    pub lateral_acceleration: f64,
    /// The grip limit at s (f mu g), m/s^2.
    pub grip: f64,
    /// The road's demand vx^2 |kappa| over the grip limit.
    pub demand: f64,
}

impl Critical {
    /// One sentence: where, how far off, the road's curvature and what it asked of the grip.
    pub fn describe(&self) -> String {
        format!(
            "{} at t {:.2} s, s {:.1} m{}: e_y {:+.3} m, curvature {:+.4} 1/m, vx {:.2} m/s, a_y {:.2} m/s^2 against f mu g {:.2} (the road asks {:.2} of it)",
            self.kind,
            self.t,
            self.s,
            self.failure.as_deref().map(|f| format!(" ({f})")).unwrap_or_default(),
            self.e_y,
            self.curvature,
            self.vx,
            self.lateral_acceleration,
            self.grip,
            self.demand
        )
    }
}

/// What an earlier policy knew of the onset's neighbourhood.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Knowledge {
    /// The policy after this task (1-based).
    pub after_task: usize,
    /// Neighbourhood samples from tasks learned by then.
    pub samples: usize,
    /// Its MSE on them, rad^2 (`None` when there are none yet).
    pub mse: Option<f64>,
    /// The fresh fit F_j (lower median of `b[i][i]`, i <= j), rad^2.
    pub fresh: f64,
    /// `mse <= known_factor F_j`.
    pub known: Option<bool>,
}

/// The verdict's rule and what it names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "rule", rename_all = "kebab-case")]
pub enum Verdict {
    BeyondTheTyres,
    OutsideExperience,
    NeverLearned,
    /// Lost when learning this task (1-based); `taught_by`: the first task after which it was known.
    Forgotten {
        after_task: usize,
        taught_by: usize,
    },
    Compounding,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Verdict::BeyondTheTyres => write!(f, "beyond the tyres"),
            Verdict::OutsideExperience => write!(f, "outside experience"),
            Verdict::NeverLearned => write!(f, "never learned"),
            Verdict::Forgotten { after_task, .. } => write!(f, "forgotten after task {after_task}"),
            Verdict::Compounding => write!(f, "compounding"),
        }
    }
}

/// The autopsy of one drive (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Autopsy {
    /// The policy after this task (1-based) drove.
    pub task: usize,
    pub settings: AutopsySettings,
    pub critical: Critical,
    pub window: Vec<WindowStep>,
    /// Index into `window` of the onset; `None` when the drive was never inside experience.
    pub onset: Option<usize>,
    /// Index into `window` of the excursion's first step (`None`: the critical state is inside).
    pub excursion: Option<usize>,
    /// Experience's own spacing d_ref.
    pub reference_distance: f64,
    /// The MPC's drive where the excursion began: arc length and distance from experience
    /// (`None` without an excursion, or where the MPC's drive did not reach).
    pub mpc_reference: Option<(f64, f64)>,
    /// The onset's neighbourhood by task (1-based task, samples).
    pub neighbourhood: Vec<(usize, usize)>,
    /// Per earlier policy, what it knew of the neighbourhood.
    pub knowledge: Vec<Knowledge>,
    pub verdict: Verdict,
    /// The verdict's evidence in one sentence.
    pub because: String,
}

impl Autopsy {
    /// The onset step (`None` when the drive was never inside experience).
    pub fn onset_step(&self) -> Option<&WindowStep> {
        self.onset.map(|i| &self.window[i])
    }

    /// The memory entries nearest to the window's states (ids, each once, in window order).
    pub fn nearest_memory_ids(&self) -> Vec<u64> {
        let mut ids: Vec<u64> = Vec::new();
        for id in self.window.iter().filter_map(|w| w.memory.as_ref().and_then(|m| m.id)) {
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
        ids
    }
}

/// The index of the critical step: the last one of a failed drive, else the first of the
/// largest `|e_y|`.
pub fn critical_step(trace: &[TraceRow], failed: bool) -> Option<usize> {
    if trace.is_empty() {
        return None;
    }
    if failed {
        return Some(trace.len() - 1);
    }
    let mut best = 0;
    for (i, r) in trace.iter().enumerate() {
        if r.e_y.abs() > trace[best].e_y.abs() {
            best = i;
        }
    }
    Some(best)
}

/// The MPC's command at every step of `trace[..=end]`, fed the observations the trace records.
fn counterfactual(world: &World, road: &Road, trace: &[TraceRow], end: usize) -> Result<Vec<f64>, String> {
    let mut mpc = world.baseline("mpc")?;
    mpc.reset();
    let dt = world.scenario.simulation.control_period;
    let mut prev = 0.0;
    let mut out = Vec::with_capacity(end + 1);
    for row in &trace[..=end] {
        let state = row.state();
        let obs = Observation {
            t: row.t,
            state: &state,
            road,
            projection: Projection { s: row.s, e_y: row.e_y },
            e_psi: row.e_psi,
            prev_delta_cmd: prev,
            speed_ref: row.v_ref,
            dt,
        };
        out.push(mpc.steer(&obs).delta_cmd);
        prev = commanded(row);
    }
    Ok(out)
}

/// The command the controller gave at a row (the executed one less injected noise).
fn commanded(row: &TraceRow) -> f64 {
    if row.noise != 0.0 { row.delta_cmd - row.noise } else { row.delta_cmd }
}

/// The nearest memory entry to `state` (scaled by `scales`), ties to the earlier entry.
fn nearest_entry(
    entries: &[Entry],
    scales: &[f64; STATE_DIM],
    state: &[f64; STATE_DIM],
) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, e) in entries.iter().enumerate() {
        let d2: f64 = (0..STATE_DIM).map(|j| ((e.state[j] - state[j]) / scales[j]).powi(2)).sum();
        if d2.is_finite() && best.is_none_or(|(_, b)| d2 < b) {
            best = Some((i, d2));
        }
    }
    best.map(|(i, d2)| (i, d2.sqrt()))
}

/// The `n` training samples of `tasks` nearest to `state` (scaled by `scales`) as (task 0-based,
/// sample index), nearest first, ties by task then index.
fn neighbourhood(
    tasks: &[Task],
    scales: &[f64; STATE_DIM],
    state: &[f64; STATE_DIM],
    n: usize,
) -> Vec<(usize, usize)> {
    let mut all: Vec<(f64, usize, usize)> = Vec::new();
    for (t, task) in tasks.iter().enumerate() {
        for (i, s) in task.train.samples.iter().enumerate() {
            let d2: f64 = (0..STATE_DIM).map(|j| ((s.state[j] - state[j]) / scales[j]).powi(2)).sum();
            if d2.is_finite() {
                all.push((d2, t, i));
            }
        }
    }
    let by = |a: &(f64, usize, usize), b: &(f64, usize, usize)| {
        a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2)))
    };
    if all.len() > n && n > 0 {
        all.select_nth_unstable_by(n - 1, by);
        all.truncate(n);
    }
    all.sort_by(by);
    all.into_iter().take(n).map(|(_, t, i)| (t, i)).collect()
}

/// Experience's own spacing: P99 of the nearest-training distance of the held-out samples.
fn reference_distance(index: &CoverageIndex, tasks: &[Task]) -> f64 {
    let total: usize = tasks.iter().map(|t| t.test.len()).sum();
    let stride = total.div_ceil(REFERENCE_QUERIES).max(1);
    let mut d: Vec<f64> = tasks
        .iter()
        .flat_map(|t| t.test.samples.iter())
        .step_by(stride)
        .filter_map(|s| index.nearest_distance(&s.state, tasks.len()))
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    percentile(&d, 0.99)
}

/// What each earlier policy knew of the neighbourhood `near` (0-based task, sample).
fn knowledge(learning: &Learning, near: &[(usize, usize)], known_factor: f64) -> Vec<Knowledge> {
    let tasks = learning.tasks;
    let mut fits: Vec<f64> = Vec::new();
    learning
        .policies
        .iter()
        .enumerate()
        .map(|(j, policy)| {
            fits.push(policy.mse(&tasks[j].test));
            let mut sorted = fits.clone();
            sorted.sort_by(f64::total_cmp);
            let fresh = sorted[(sorted.len() - 1) / 2];
            let samples: Vec<Sample> =
                near.iter().filter(|(t, _)| *t <= j).map(|&(t, i)| tasks[t].train.samples[i]).collect();
            let count = samples.len();
            let mse = (count > 0).then(|| policy.mse(&Dataset::new(samples)));
            Knowledge {
                after_task: j + 1,
                samples: count,
                mse,
                fresh,
                known: mse.map(|m| m <= known_factor * fresh),
            }
        })
        .collect()
}

/// Where the drive stood against experience, for the verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excursion {
    /// Largest demand (vx^2 |kappa| / f mu g) in the window.
    pub max_demand: f64,
    /// Whether some step up to the critical one was inside experience (an onset exists).
    pub onset: bool,
    /// The MPC's own distance from experience where the excursion began.
    pub mpc_distance: Option<f64>,
    /// Experience's own spacing d_ref.
    pub reference: f64,
}

/// The verdict from the evidence (module docs, "Verdict"), with its reason.
pub fn verdict(settings: &AutopsySettings, ex: &Excursion, knowledge: &[Knowledge]) -> (Verdict, String) {
    if ex.max_demand >= settings.tyre_share {
        return (
            Verdict::BeyondTheTyres,
            format!(
                "the road asked {:.2} of the grip limit (vx^2 kappa / f mu g) in the window, at least {}",
                ex.max_demand, settings.tyre_share
            ),
        );
    }
    let limit = settings.outside_factor * ex.reference;
    if !ex.onset {
        return (
            Verdict::OutsideExperience,
            format!(
                "no state of the drive up to the critical step was within {limit:.3} (= {} x the held-out spacing) of a training sample",
                settings.outside_factor
            ),
        );
    }
    if let Some(d) = ex.mpc_distance.filter(|d| *d > limit) {
        return (
            Verdict::OutsideExperience,
            format!(
                "where the excursion began, even the MPC's drive lies {d:.3} from experience (beyond {limit:.3}): the road led out of what was learned"
            ),
        );
    }
    let known: Vec<usize> =
        knowledge.iter().filter(|k| k.known == Some(true)).map(|k| k.after_task).collect();
    let last = knowledge.last();
    let Some(&first_known) = known.first() else {
        let mse = last.and_then(|k| k.mse).unwrap_or(f64::NAN);
        let fresh = last.map_or(f64::NAN, |k| k.fresh);
        return (
            Verdict::NeverLearned,
            format!(
                "no policy after tasks 1..{} fitted the onset's neighbourhood within {} x the fresh fit (last: MSE {mse:.2e} against {fresh:.2e})",
                knowledge.len(),
                settings.known_factor
            ),
        );
    };
    if last.is_some_and(|k| k.known != Some(true)) {
        let last_known = known.last().copied().unwrap_or(first_known);
        let lost = last_known + 1;
        return (
            Verdict::Forgotten { after_task: lost, taught_by: first_known },
            format!(
                "the onset's neighbourhood was known after task {first_known} (last after task {last_known}), not after task {lost} and since, up to task {}",
                knowledge.len()
            ),
        );
    }
    (
        Verdict::Compounding,
        "the onset was inside experience and the policy fits its neighbourhood: small errors near experience, adding up"
            .into(),
    )
}

/// The autopsy of `drive` by the last policy of `learning` (module docs).
pub fn examine(drive: &Drive, learning: &Learning, settings: &AutopsySettings) -> Result<Autopsy, String> {
    let k = learning.policies.len();
    let Some(policy) = learning.policies.last() else { return Err("no policy: no task learned".into()) };
    if learning.tasks.len() < k {
        return Err(format!("{k} policies but only {} tasks", learning.tasks.len()));
    }
    let tasks = &learning.tasks[..k];
    let trace = drive.trace;
    let end = critical_step(trace, drive.failure.is_some()).ok_or("the drive has no step")?;
    let scales = policy.scaling.state_scales;
    let mut index = CoverageIndex::new(policy.scaling);
    index.extend_to(tasks, k);
    let reference = reference_distance(&index, tasks);
    let limit = settings.outside_factor * reference;
    let observed = |row: &TraceRow| observed_state(drive.road, drive.lookahead, &row.state(), row.s).0;
    let distance: Vec<Option<f64>> =
        trace[..=end].iter().map(|r| index.nearest_distance(&observed(r), k)).collect();
    let inside: Vec<bool> = distance.iter().map(|d| d.is_some_and(|d| d <= limit)).collect();
    let (onset_at, excursion_at) = excursion(&inside[..=end], settle_steps(settings.settle, drive.world));
    let mpc_reference = match excursion_at {
        Some(i) => mpc_distance_at(drive, &index, k, trace[i].s)?,
        None => None,
    };
    let mpc = counterfactual(drive.world, drive.road, trace, end)?;
    let car = &drive.world.scenario.vehicle;
    let grip_at = |s: f64| car.grip_limit() * drive.road.friction_at(s);
    let t_end = trace[end].t;
    let by_time = trace[..=end].iter().position(|r| r.t >= t_end - settings.window - 1e-9).unwrap_or(end);
    let start = onset_at.map_or(by_time, |o| o.min(by_time));
    let window: Vec<WindowStep> = (start..=end)
        .map(|i| window_step(drive, learning, &index, &trace[i], mpc[i], grip_at(trace[i].s)))
        .collect();
    let onset = onset_at.map(|i| i - start);
    let knowledge = match onset {
        Some(o) => {
            let near = neighbourhood(tasks, &scales, &window[o].state, settings.neighbours);
            (knowledge(learning, &near, settings.known_factor), near)
        }
        None => (Vec::new(), Vec::new()),
    };
    let (knowledge, near) = knowledge;
    let mut by_task: Vec<(usize, usize)> = Vec::new();
    for &(t, _) in &near {
        match by_task.iter_mut().find(|(task, _)| *task == t + 1) {
            Some(e) => e.1 += 1,
            None => by_task.push((t + 1, 1)),
        }
    }
    by_task.sort();
    let ex = Excursion {
        max_demand: window.iter().map(|w| w.demand).fold(0.0, f64::max),
        onset: onset.is_some(),
        mpc_distance: mpc_reference.map(|(_, d)| d),
        reference,
    };
    let (verdict, because) = verdict(settings, &ex, &knowledge);
    Ok(Autopsy {
        task: k,
        settings: *settings,
        critical: critical(drive, end, grip_at(trace[end].s)),
        window,
        onset,
        excursion: excursion_at.filter(|&i| i >= start).map(|i| i - start),
        reference_distance: reference,
        mpc_reference,
        neighbourhood: by_task,
        knowledge,
        verdict,
        because,
    })
}

/// Control steps that make `seconds` (at least one).
fn settle_steps(seconds: f64, world: &World) -> usize {
    let period = world.scenario.simulation.control_period;
    ((seconds / period).round() as usize).max(1)
}

/// (onset, excursion's first step) of a drive whose steps up to the critical one (the last) are
/// `inside` experience or not, a settled stretch being `settle` consecutive inside steps
/// (module docs).
pub fn excursion(inside: &[bool], settle: usize) -> (Option<usize>, Option<usize>) {
    let Some(end) = inside.len().checked_sub(1) else { return (None, None) };
    // The last settled stretch: scan back over runs of outside, then of inside steps.
    let mut i = end + 1;
    while i > 0 {
        // Skip outside steps.
        while i > 0 && !inside[i - 1] {
            i -= 1;
        }
        let run_end = i; // exclusive
        while i > 0 && inside[i - 1] {
            i -= 1;
        }
        if run_end > i && run_end - i >= settle {
            let last = run_end - 1;
            return if last == end { (Some(end), None) } else { (Some(last), Some(last + 1)) };
        }
    }
    (None, Some(0))
}

/// The MPC's drive of the episode at arc length `s`: (its s, its distance from experience);
/// `None` when the MPC's drive did not reach `s`.
fn mpc_distance_at(
    drive: &Drive,
    index: &CoverageIndex,
    k: usize,
    s: f64,
) -> Result<Option<(f64, f64)>, String> {
    let mut mpc = drive.world.baseline("mpc")?;
    let episode = drive.world.drive(drive.spec.clone(), mpc.as_mut())?;
    let rows = episode.trace();
    let i = rows.partition_point(|r| r.s < s);
    let Some(row) = rows.get(i) else { return Ok(None) };
    let state = observed_state(drive.road, drive.lookahead, &row.state(), row.s).0;
    Ok(index.nearest_distance(&state, k).map(|d| (row.s, d)))
}

/// One step of the window: the evidence at trace row `row`.
fn window_step(
    drive: &Drive,
    learning: &Learning,
    index: &CoverageIndex,
    row: &TraceRow,
    mpc: f64,
    grip: f64,
) -> WindowStep {
    let tasks = learning.tasks;
    let k = learning.policies.len();
    let scales = learning.policies[k - 1].scaling.state_scales;
    let curvature = drive.road.sample(row.s).curvature;
    let (state, _) = observed_state(drive.road, drive.lookahead, &row.state(), row.s);
    let train = index.nearest_sample(&state, k).map(|n| Nearest {
        distance: n.distance,
        task: n.task + 1,
        label: tasks[n.task].label(),
        sample: n.sample,
        action: tasks[n.task].train.samples[n.sample].action,
        id: None,
    });
    let memory = learning
        .memory
        .and_then(|m| nearest_entry(m, &scales, &state).map(|(j, d)| (&m[j], d)))
        .map(|(e, d)| Nearest {
            distance: d,
            task: e.task + 1,
            label: tasks.get(e.task).map(Task::label).unwrap_or_default(),
            sample: e.sample,
            action: e.action,
            id: Some(e.id),
        });
    WindowStep {
        t: row.t,
        s: row.s,
        e_y: row.e_y,
        curvature,
        vx: row.vx,
        demand: row.vx * row.vx * curvature.abs() / grip,
        policy: commanded(row),
        mpc,
        state,
        train,
        memory,
    }
}

/// The critical step `end` of the drive.
fn critical(drive: &Drive, end: usize, grip: f64) -> Critical {
    let trace = drive.trace;
    let row = &trace[end];
    let dvy = if end > 0 { (row.vy - trace[end - 1].vy) / (row.t - trace[end - 1].t).max(1e-9) } else { 0.0 };
    let curvature = drive.road.sample(row.s).curvature;
    Critical {
        kind: if drive.failure.is_some() { "failed" } else { "peak" },
        failure: drive.failure.clone(),
        t: row.t,
        s: row.s,
        e_y: row.e_y,
        curvature,
        vx: row.vx,
        lateral_acceleration: row.vx * row.r + dvy,
        grip,
        demand: row.vx * row.vx * curvature.abs() / grip,
    }
}

/// A closed-loop test re-driven for its autopsy: the policy after `task` (1-based) on the
/// evaluation test or the further test `test`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Examined {
    pub method: String,
    pub seed: u64,
    /// The further test's name; `None`: the scenario's evaluation test.
    pub test: Option<String>,
    pub metrics: EpisodeMetrics,
    pub autopsy: Autopsy,
}

/// Re-learn `method` on `tasks` (deterministic: the learner any run of this scenario and seed
/// had) through the largest of `after` (1-based tasks), and examine the closed-loop test after
/// each of `after` on the evaluation test or the further test `test`.
pub fn examine_run(
    world: &World,
    tasks: &[Task],
    method: Method,
    test: Option<&str>,
    after: &[usize],
    settings: &AutopsySettings,
) -> Result<Vec<Examined>, String> {
    let drive_world = match test {
        None => world,
        Some(name) => {
            &world
                .tests
                .iter()
                .find(|t| t.name == name)
                .ok_or_else(|| {
                    let names: Vec<&str> = world.tests.iter().map(|t| t.name.as_str()).collect();
                    format!("no further test `{name}` (the scenario has: {})", names.join(", "))
                })?
                .world
        }
    };
    let last = after.iter().copied().max().unwrap_or(0);
    if last == 0 || last > tasks.len() {
        return Err(format!("tasks 1..={} can be examined, not {last}", tasks.len()));
    }
    let seed = world.scenario.seed;
    let mut learner = Learner::new(method, &world.scenario.learner, seed);
    let mut policies = Vec::with_capacity(last);
    let mut out = Vec::new();
    for k in 0..last {
        learner.learn_task(tasks, k);
        policies.push(learner.policy.clone());
        if !after.contains(&(k + 1)) {
            continue;
        }
        let mut ctrl = crate::experiment::controller_of(drive_world, method, &learner.policy);
        let spec = drive_world.evaluation_spec();
        let episode = drive_world.drive(spec.clone(), &mut ctrl)?;
        let metrics = episode.metrics();
        let drive = Drive {
            world: drive_world,
            road: episode.road(),
            trace: episode.trace(),
            spec,
            failure: metrics.failure.clone(),
            lookahead: ctrl.lookahead,
        };
        let entries = learner.memory.as_ref().map(|m| m.entries());
        let learning = Learning { tasks, policies: &policies, memory: entries };
        let autopsy = examine(&drive, &learning, settings)?;
        out.push(Examined {
            method: method.name().to_string(),
            seed,
            test: test.map(str::to_string),
            metrics,
            autopsy,
        });
    }
    Ok(out)
}

/// The autopsy as text: the verdict, the critical step, the window (every `stride`-th step and
/// the onset) and the knowledge at the onset.
pub fn to_text(a: &Autopsy, title: &str) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "{title}: verdict {}", a.verdict);
    let _ = writeln!(o, "  because {}", a.because);
    let _ = writeln!(o, "  {}", a.critical.describe());
    let _ = writeln!(
        o,
        "  experience: held-out spacing d_ref {:.3}, inside within {:.3}; {}; {}",
        a.reference_distance,
        a.settings.outside_factor * a.reference_distance,
        match a.onset_step() {
            Some(on) => format!("onset (last step inside) at t {:.2} s, s {:.1} m", on.t, on.s),
            None => "never inside experience up to the critical step".into(),
        },
        match (a.excursion.map(|i| &a.window[i]), a.mpc_reference) {
            _ if a.onset.is_none() => "outside it from the first step".to_string(),
            (None, _) => "the critical state is inside experience".to_string(),
            (Some(x), Some((s, d))) => {
                format!(
                    "left it at t {:.2} s, where the MPC's own drive (s {s:.1} m) lies {d:.3} from it",
                    x.t
                )
            }
            (Some(x), None) => format!("left it at t {:.2} s (the MPC's drive did not get there)", x.t),
        }
    );
    let _ = writeln!(
        o,
        "  {:>6} {:>7} {:>7} {:>6} {:>8} {:>8} {:>8} {:>6}  {:<34} {:>6}  {:<30}",
        "t s",
        "e_y m",
        "kappa",
        "demand",
        "policy",
        "mpc",
        "diff",
        "d_tr",
        "nearest training: task label a",
        "d_mem",
        "nearest memory entry"
    );
    let stride = (a.window.len() / 20).max(1);
    for (i, w) in a.window.iter().enumerate() {
        if i % stride != 0 && Some(i) != a.onset && Some(i) != a.excursion && i + 1 != a.window.len() {
            continue;
        }
        let near = |n: &Option<Nearest>| {
            n.as_ref().map_or(("-".to_string(), "-".to_string()), |n| {
                (format!("{:.3}", n.distance), format!("{} {} a {:+.3}", n.task, n.label, n.action))
            })
        };
        let (dt, lt) = near(&w.train);
        let (dm, lm) = near(&w.memory);
        let _ = writeln!(
            o,
            "{} {:>6.2} {:>+7.3} {:>+7.4} {:>6.2} {:>+8.4} {:>+8.4} {:>+8.4} {:>6}  {:<34} {:>6}  {:<30}",
            if Some(i) == a.onset {
                ">"
            } else if Some(i) == a.excursion {
                "x"
            } else {
                " "
            },
            w.t,
            w.e_y,
            w.curvature,
            w.demand,
            w.policy,
            w.mpc,
            w.policy - w.mpc,
            dt,
            lt,
            dm,
            lm
        );
    }
    let hood: Vec<String> = a.neighbourhood.iter().map(|(t, n)| format!("task {t}: {n}")).collect();
    let _ =
        writeln!(o, "  the onset's {} nearest training samples: {}", a.settings.neighbours, hood.join(", "));
    let _ = writeln!(o, "  knowledge of them (known: MSE <= {} x the fresh fit F):", a.settings.known_factor);
    let marks: Vec<String> = a
        .knowledge
        .iter()
        .map(|k| match k.known {
            Some(true) => "+".to_string(),
            Some(false) => "-".to_string(),
            None => ".".to_string(),
        })
        .collect();
    let _ = writeln!(
        o,
        "    after tasks 1..{}: {} (+ known, - not, . none seen yet)",
        a.knowledge.len(),
        marks.concat()
    );
    let seen: Vec<&Knowledge> = a.knowledge.iter().filter(|k| k.mse.is_some()).collect();
    let first_known = seen.iter().position(|k| k.known == Some(true));
    for (i, k) in seen.iter().enumerate() {
        if Some(i) != first_known && i + 3 < seen.len() {
            continue;
        }
        let _ = writeln!(
            o,
            "    after task {}: MSE {:.2e} on {} samples, F {:.2e}",
            k.after_task,
            k.mse.unwrap_or(f64::NAN),
            k.samples,
            k.fresh
        );
    }
    o
}

#[cfg(test)]
mod tests;
