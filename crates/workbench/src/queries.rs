//! Read-only queries of the workbench state, as a UI shows it: the world and plan, the
//! status of every run and task, the methods with their learners and results, the selection,
//! the current episode (with the states a policy sees and their coverage), the overlays,
//! what is running ([`Activity`]) and the event log.

use super::jobs::{Collecting, Job, LearnPhase};
use super::{Event, MethodEvaluation, Overlay, Workbench};
use lpt_collect::tasks::{RunRecord, RunSpec, Task};
use lpt_learn::dataset::STATE_DIM;
use lpt_learn::learner::Learner;
use lpt_learn::memory::EpisodicMemory;
use lpt_learn::memory::diagnostics::MemoryDiagnostics;
use lpt_learn::policy_controller::observed_states;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::{Episode, EpisodeMetrics, TraceRow};
use lpt_sim::road::Road;
use lpt_study::coverage::Coverage;
use lpt_study::experiment::MethodResult;
use std::sync::Arc;

/// Status of a planned run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    Planned,
    /// Being driven now.
    Collecting,
    /// Kept as task `task` with this many samples (train + test).
    Kept {
        task: usize,
        samples: usize,
    },
    Dropped {
        reason: String,
    },
}

/// Status of a collected task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskStatus {
    Collected,
    /// Being learned (or evaluated after learning) now.
    Learning,
    Learned,
}

/// What is running, for a status bar: a label and progress `done / total` in the label's units.
#[derive(Debug, Clone, PartialEq)]
pub struct Activity {
    pub label: String,
    pub done: usize,
    pub total: usize,
}

impl Workbench {
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn scenario(&self) -> &Scenario {
        &self.world.scenario
    }
    pub fn road(&self) -> &Arc<Road> {
        &self.world.road
    }
    /// Every planned run, in stream order.
    pub fn plan(&self) -> &[RunSpec] {
        &self.plan
    }
    /// Records of the runs collected so far (a prefix of the plan).
    pub fn runs(&self) -> &[RunRecord] {
        &self.stream.runs
    }
    /// The plant and the MPCs where they are not the scenario's car and the true model, for the
    /// next run to collect (else the last): `phase loaded: car mass=2600.0, friction 0.8 | MPC
    /// nominal`; `None` when the car driven is `[vehicle]` on its road and every MPC knows it.
    pub fn plant_note(&self) -> Option<String> {
        let spec = self.plan.get(self.stream.runs.len()).or(self.plan.last());
        let mut parts = Vec::new();
        if let Some(p) = spec.and_then(|s| s.phase.as_ref()) {
            let mut phase = format!("phase {}", p.name);
            if p.car != "[vehicle]" {
                phase.push_str(&format!(": car {}", p.car));
            }
            if p.friction != 1.0 || !p.section_friction.is_empty() {
                let sections: String = p.section_friction.iter().map(|(k, v)| format!(", {k} {v}")).collect();
                phase.push_str(&format!(", friction {}{sections}", p.friction));
            }
            parts.push(phase);
        }
        let mpc = &self.world.scenario.mpc;
        let collect = mpc.collecting_model();
        if !mpc.both_true() {
            let mut m = format!("MPC {}", mpc.model.label());
            if collect != &mpc.model {
                m.push_str(&format!(" (collects: {})", collect.label()));
            }
            parts.push(m);
        }
        (!parts.is_empty()).then(|| parts.join(" | "))
    }

    /// Every planned run with its status (`Collecting`: being driven in the slices, or claimed
    /// by a pool worker and not received yet).
    pub fn run_statuses(&self) -> Vec<(&RunSpec, RunStatus)> {
        let committed = self.stream.runs.len();
        let collecting: Vec<usize> = match &self.job {
            Some(Job::Collect { runs: Collecting::Serial(Some(c)), .. }) => vec![c.spec.id],
            Some(Job::Collect { done, runs: Collecting::Pool(pool), .. }) => {
                pool.in_flight(*done).map(|i| committed + i - done).collect()
            }
            _ => Vec::new(),
        };
        self.plan
            .iter()
            .map(|spec| {
                let status = match self.stream.runs.get(spec.id) {
                    Some(r) if r.kept => {
                        let task = r.task.unwrap_or(0);
                        let t = &self.stream.tasks[task];
                        RunStatus::Kept { task, samples: t.train.len() + t.test.len() }
                    }
                    Some(r) => RunStatus::Dropped { reason: r.reason.clone().unwrap_or_default() },
                    None if collecting.contains(&spec.id) => RunStatus::Collecting,
                    None => RunStatus::Planned,
                };
                (spec, status)
            })
            .collect()
    }
    /// Tasks kept so far.
    pub fn tasks(&self) -> &[Task] {
        &self.stream.tasks
    }
    pub fn task_status(&self, k: usize) -> TaskStatus {
        if k < self.learned {
            TaskStatus::Learned
        } else if matches!(&self.job, Some(Job::Learn { task, .. }) if *task == k) {
            TaskStatus::Learning
        } else {
            TaskStatus::Collected
        }
    }
    /// Tasks learned by every method.
    pub fn learned(&self) -> usize {
        self.learned
    }
    /// The methods, in the scenario's order.
    pub fn methods(&self) -> Vec<Method> {
        self.learners.iter().map(|l| l.method).collect()
    }
    pub fn learners(&self) -> &[Learner] {
        &self.learners
    }
    /// The autopsy of the current episode (`autopsy`) with the method that drove it, until the
    /// next episode starts.
    pub fn autopsy(&self) -> Option<(&str, &lpt_study::autopsy::Autopsy)> {
        self.autopsy.as_ref().map(|(m, a)| (m.as_str(), a))
    }
    /// Fault injection, for tests of what the engine does with a state no command produces
    /// (NaN weights, a poisoned sample): change the learners' and the stream's values in
    /// place. Nothing is checked; a save of the result is refused on load.
    #[doc(hidden)]
    pub fn inject_fault(&mut self, fault: impl FnOnce(&mut [Learner], &mut lpt_collect::tasks::TaskStream)) {
        fault(&mut self.learners, &mut self.stream)
    }
    /// Per method (same order as `methods()`).
    pub fn results(&self) -> &[MethodResult] {
        &self.results
    }
    pub fn result(&self, method: Method) -> Option<&MethodResult> {
        self.results.iter().find(|r| r.method == method)
    }
    pub fn selected_method(&self) -> Method {
        self.learners[self.selected].method
    }
    pub fn selected_index(&self) -> usize {
        self.selected
    }
    pub fn selected_learner(&self) -> &Learner {
        &self.learners[self.selected]
    }
    pub fn selected_result(&self) -> &MethodResult {
        &self.results[self.selected]
    }
    /// B_k after each learned task, for method index `i`.
    pub fn b_curve(&self, i: usize) -> Vec<f64> {
        let b = &self.results[i].b;
        (0..b.len()).map(|k| b.average_mse(k)).collect()
    }
    /// Closed-loop tests after each learned task for method index `i`: (task, completed,
    /// max |e_y|).
    pub fn closed_loop_max_ey(&self, i: usize) -> Vec<(usize, bool, f64)> {
        self.results[i]
            .closed_loop
            .iter()
            .map(|c| (c.task, c.metrics.completed, c.metrics.max_abs_ey))
            .collect()
    }
    /// The last closed-loop test of method index `i`.
    pub fn last_test(&self, i: usize) -> Option<&EpisodeMetrics> {
        self.last_test[i].as_ref()
    }
    /// The last `evaluate`.
    pub fn evaluation(&self) -> Option<&[MethodEvaluation]> {
        self.evaluation.as_deref()
    }
    /// Episodic memory of the selected method (`None` for methods without one).
    pub fn memory(&self) -> Option<&EpisodicMemory> {
        self.selected_learner().memory.as_ref()
    }
    /// The diagnostics of the selected method's memory after its last evaluated task
    /// ([`lpt_learn::memory::diagnostics`]); `None` without memory or before a test.
    pub fn memory_diagnostics(&self) -> Option<&MemoryDiagnostics> {
        let method = self.selected_learner().method;
        self.results().iter().find(|r| r.method == method)?.memory.last()
    }
    pub fn memory_of(&self, method: Method) -> Option<&EpisodicMemory> {
        self.learners.iter().find(|l| l.method == method)?.memory.as_ref()
    }
    /// The selected controller (for the next episode).
    pub fn controller(&self) -> &str {
        &self.controller
    }
    /// Every controller name `controller` accepts: `pp`, `mpc`, then the methods.
    pub fn controller_names(&self) -> Vec<String> {
        let mut v: Vec<String> = lpt_scenario::world::BASELINES.iter().map(|s| s.to_string()).collect();
        v.extend(self.learners.iter().map(|l| l.method.name().to_string()));
        v
    }
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref().map(|e| &e.episode)
    }
    /// Controller of the current episode.
    pub fn episode_controller(&self) -> Option<&str> {
        self.episode.as_ref().map(|e| e.controller_name.as_str())
    }
    pub fn episode_trace(&self) -> &[TraceRow] {
        self.episode().map_or(&[], |e| e.trace())
    }
    /// The current episode's states as a policy sees them: at every control step
    /// `[x_ref, y_ref, vx, vy, r]` ([`observed_states`]), whoever drives it.
    pub fn episode_states(&self) -> Vec<[f64; STATE_DIM]> {
        observed_states(&self.world.road, self.world.scenario.tasks.lookahead, self.episode_trace())
    }
    /// Coverage of the current episode (see [`lpt_study::coverage`]) against the training
    /// states of the tasks learned so far, when a learned policy drives it; `None` for a
    /// baseline, without an episode, a learned task or a step.
    pub fn episode_coverage(&self) -> Option<Coverage> {
        self.episode_coverage_of(&self.episode_states())
    }
    /// [`Self::episode_coverage`] from the episode's states already computed by
    /// [`Self::episode_states`] (a frame needs both; this spares a second pass).
    pub fn episode_coverage_of(&self, states: &[[f64; STATE_DIM]]) -> Option<Coverage> {
        if !self.episode_driven_by_policy() {
            return None;
        }
        self.coverage.coverage(states, self.learned)
    }
    /// A learned policy (not a baseline) drives the current episode.
    pub fn episode_driven_by_policy(&self) -> bool {
        self.episode.as_ref().is_some_and(|e| e.policy.is_some())
    }
    /// Control steps taken by the current episode.
    pub fn episode_steps(&self) -> usize {
        self.episode.as_ref().map_or(0, |e| e.steps)
    }
    /// Simulated time of the current episode, s (0 without one).
    pub fn sim_time(&self) -> f64 {
        self.episode().map_or(0.0, |e| e.time())
    }
    /// Baseline runs of the current episode's spec (see [`set_overlays`](Self::set_overlays)).
    pub fn overlays(&self) -> &[Overlay] {
        &self.overlays
    }
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }
    /// A `learn` job is running (its finished tasks are learned; the current one is not yet).
    pub fn is_learning(&self) -> bool {
        matches!(self.job, Some(Job::Learn { .. }))
    }
    /// What is running, with its progress.
    pub fn activity(&self) -> Option<Activity> {
        let n_tasks = self.stream.tasks.len();
        Some(match self.job.as_ref()? {
            Job::Collect { done, total, runs } => {
                let run = self.stream.runs.len();
                let what = match runs {
                    Collecting::Serial(None) => String::new(),
                    Collecting::Serial(Some(c)) => format!(
                        " {}@{} {} t={:.1} s",
                        c.spec.section,
                        c.spec.speed,
                        c.spec.profile,
                        c.episode.time()
                    ),
                    Collecting::Pool(pool) => {
                        let n = pool.threads();
                        format!(" on {n} thread{}", if n == 1 { "" } else { "s" })
                    }
                };
                Activity {
                    label: format!("collecting run {}/{}{what}", run + 1, self.plan.len()),
                    done: *done,
                    total: *total,
                }
            }
            Job::Learn { done, total, task, phase, .. } => {
                let what = match phase {
                    LearnPhase::Train(i) => {
                        let l = &self.learners[*i];
                        let (s, t) = l.progress().unwrap_or((0, 0));
                        format!("{} step {s}/{t}", l.method.name())
                    }
                    LearnPhase::Test(i, _) => format!("testing {}", self.learners[*i].method.name()),
                };
                // The step counts within the task; the bar (done / total) counts the job's tasks.
                let job = if *total > 1 {
                    format!(" (task {} of the {total} this job learns)", done + 1)
                } else {
                    String::new()
                };
                Activity {
                    label: format!("learning task {}/{n_tasks}: {what}{job}", task + 1),
                    done: *done,
                    total: *total,
                }
            }
            Job::Autopsy(job) => {
                let (done, total) = job.progress();
                let m = job.method().name();
                let label = if job.examining() {
                    format!("autopsy: examining {m}'s drive")
                } else {
                    format!("autopsy: re-learning {m} task {}/{total}", (done + 1).min(total))
                };
                Activity { label, done, total }
            }
            Job::Evaluate { next, .. } => Activity {
                label: format!("evaluating {}", self.learners.get(*next).map_or("", |l| l.method.name())),
                done: *next,
                total: self.learners.len(),
            },
            Job::Drive { remaining, done } => Activity {
                label: format!("driving episode (step {})", self.episode_steps()),
                done: *done,
                total: remaining.map_or(0, |r| r + done),
            },
        })
    }
    /// Every event so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_scenario::QUICK_TOML;

    /// quick.toml with `mpc` lines in `[mpc]` and `phases` before `[learner]`.
    fn workbench(mpc: &str, phases: &str) -> Workbench {
        let text = QUICK_TOML.replacen("[mpc]\n", &format!("[mpc]\n{mpc}\n"), 1);
        let at = text.find("[learner]").unwrap();
        let text = format!("{}{phases}\n{}", &text[..at], &text[at..]);
        Workbench::from_scenario(Scenario::from_toml_str(&text, "plant.toml").unwrap()).unwrap()
    }

    /// Nothing to say on the scenario's car with the true model; a phase's car and friction
    /// and a stale MPC are named.
    #[test]
    fn the_plant_note_names_what_differs() {
        assert_eq!(workbench("", "").plant_note(), None);
        let phases = "[[tasks.phases]]\nname = \"wet\"\nfriction = 0.8\nsection_friction = { S2 = 0.7 }\n";
        assert_eq!(workbench("", phases).plant_note().as_deref(), Some("phase wet, friction 0.8, S2 0.7"));
        let heavy = "[[tasks.phases]]\nname = \"heavy\"\nvehicle = { mass = 2600.0 }\n";
        assert_eq!(
            workbench("model = \"nominal\"\ncollect_model = \"true\"", heavy).plant_note().as_deref(),
            Some("phase heavy: car mass=2600.0 | MPC nominal (collects: true)")
        );
        assert_eq!(workbench("model = \"adaptive\"", "").plant_note().as_deref(), Some("MPC adaptive"));
    }
}
