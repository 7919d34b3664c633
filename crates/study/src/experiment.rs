//! The paper's protocol for one method (IV.B-C): learn the tasks in stream order; after each
//! task k evaluate the `b[k][j]` row (test MSE on every task j, rad^2) and drive the closed-loop
//! test episode with the policy, measuring its coverage ([`super::coverage`]) against the
//! training states of tasks 0..=k. Also the `results.json` document of `lpt experiment`.

use super::coverage::CoverageIndex;
use lpt_base::check::{Checked, ensure};
use lpt_collect::tasks::Task;
use lpt_learn::dataset::Policy;
use lpt_learn::learner::{Learner, LearnerStats};
use lpt_learn::memory::SampleSource;
use lpt_learn::memory::diagnostics::{MemoryDiagnostics, MemoryView, diagnose};
use lpt_learn::metrics::MetricsMatrix;
use lpt_learn::policy_controller::PolicyController;
use lpt_learn::strategy::Method;
use lpt_scenario::world::World;
use lpt_sim::episode::{Episode, EpisodeMetrics};
use serde::{Deserialize, Serialize};

/// Closed-loop test after learning a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopRecord {
    /// The task just learned (0-based).
    pub task: usize,
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
    /// Coverage of the test episode: the 95th percentile over its steps of the distance (in
    /// scaled state space) from the policy's observed state to the nearest training state of
    /// the tasks learned so far ([`coverage`](super::coverage)); `None` when undefined (no
    /// training state or no step) and in saves older than it.
    #[serde(default)]
    pub coverage: Option<f64>,
    /// The largest of those distances.
    #[serde(default)]
    pub coverage_max: Option<f64>,
}

/// Everything measured for one method over the stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    pub method: Method,
    /// `b[k][j]`: test MSE on task j after learning task k.
    pub b: MetricsMatrix,
    pub closed_loop: Vec<ClosedLoopRecord>,
    /// Memory size after each task (0 without memory).
    pub memory_size: Vec<usize>,
    /// Per task, the scenario's validation drives (empty without any).
    #[serde(default)]
    pub validation: Vec<Vec<EpisodeMetrics>>,
    /// Per task, the further tests (`[[evaluation.tests]]`) in the scenario's order; empty
    /// when the scenario has none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tests: Vec<Vec<ClosedLoopRecord>>,
    /// Per task, what the episodic memory holds against the data
    /// ([`MemoryDiagnostics`]); empty without memory (and in saves before the diagnostics existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub memory: Vec<MemoryDiagnostics>,
    pub stats: LearnerStats,
}

impl MethodResult {
    pub fn new(method: Method) -> Self {
        MethodResult {
            method,
            b: MetricsMatrix::new(),
            closed_loop: Vec::new(),
            memory_size: Vec::new(),
            validation: Vec::new(),
            tests: Vec::new(),
            memory: Vec::new(),
            stats: LearnerStats::default(),
        }
    }

    /// The first task after which the memory's `|a|` departed from the data's
    /// ([`MemoryDiagnostics::departs`], under `learner.memory_warning`), its KS statistics
    /// there (two-sided, memory < data), and on how many tasks it did.
    pub fn memory_departure(&self) -> Option<(usize, [f64; 2], usize)> {
        let n = self.memory.iter().filter(|d| d.departs).count();
        let k = self.memory.iter().position(|d| d.departs)?;
        let d = &self.memory[k];
        Some((k, [d.action_ks.unwrap_or(f64::NAN), d.action_ks_low.unwrap_or(f64::NAN)], n))
    }

    /// `Ok` when these are the results of `method` after learning one task per entry of
    /// `memory_sizes` (the learner's memory size after each) from a stream of `n_tasks`, with
    /// `validation_drives` validation drives and `further_tests` further tests per test: the b
    /// matrix checked by [`MetricsMatrix::check`], one closed-loop test (of its task), one set
    /// of validation drives and (with further tests) one of further tests per learned task, the
    /// same memory sizes. Else the refusal naming the field under `path`. Metric values are not
    /// looked at.
    pub fn check_against(
        &self,
        method: Method,
        n_tasks: usize,
        memory_sizes: &[usize],
        [validation_drives, further_tests]: [usize; 2],
        path: &str,
    ) -> Checked {
        let learned = memory_sizes.len();
        ensure(self.method == method, || {
            (
                format!("{path}.method"),
                format!("`{}`, its learner is `{}`", self.method.name(), method.name()),
            )
        })?;
        self.b.check(learned, n_tasks, &format!("{path}.b"))?;
        ensure(self.closed_loop.len() == learned, || {
            (
                format!("{path}.closed_loop"),
                format!("{} tests for {learned} learned tasks", self.closed_loop.len()),
            )
        })?;
        for (k, c) in self.closed_loop.iter().enumerate() {
            ensure(c.task == k, || {
                (format!("{path}.closed_loop[{k}].task"), format!("task {}, the test after task {k}", c.task))
            })?;
        }
        ensure(self.memory_size == memory_sizes, || {
            (
                format!("{path}.memory_size"),
                format!("{:?}, the learner's memory gives {memory_sizes:?}", self.memory_size),
            )
        })?;
        ensure(self.validation.len() == learned, || {
            (
                format!("{path}.validation"),
                format!("{} entries for {learned} learned tasks", self.validation.len()),
            )
        })?;
        ensure(self.memory.is_empty() || self.memory.len() == learned, || {
            (
                format!("{path}.memory"),
                format!("{} diagnostics for {learned} learned tasks", self.memory.len()),
            )
        })?;
        for (k, (d, size)) in self.memory.iter().zip(memory_sizes).enumerate() {
            d.check(*size, &format!("{path}.memory[{k}]"))?;
        }
        for (k, v) in self.validation.iter().enumerate() {
            ensure(v.len() == validation_drives, || {
                (
                    format!("{path}.validation[{k}]"),
                    format!("{} drives, the scenario has {validation_drives}", v.len()),
                )
            })?;
        }
        let expected = if further_tests == 0 { 0 } else { learned };
        ensure(self.tests.len() == expected, || {
            (format!("{path}.tests"), format!("{} entries, expected {expected}", self.tests.len()))
        })?;
        for (k, v) in self.tests.iter().enumerate() {
            ensure(v.len() == further_tests && v.iter().all(|r| r.task == k), || {
                (
                    format!("{path}.tests[{k}]"),
                    format!("{} tests, the scenario has {further_tests}, each of task {k}", v.len()),
                )
            })?;
        }
        Ok(())
    }

    /// The `methods.NAME` object of `results.json`.
    pub fn to_json(&self) -> serde_json::Value {
        let t = self.b.len();
        let cl: Vec<serde_json::Value> = self.closed_loop.iter().map(ClosedLoopRecord::to_json).collect();
        let mut doc = serde_json::json!({
            "label": self.method.paper_label(),
            "b": self.b.rows(),
            "B": (0..t).map(|k| self.b.average_mse(k)).collect::<Vec<_>>(),
            "bwt": (0..t).map(|k| self.b.backward_transfer(k)).collect::<Vec<_>>(),
            "forgetting": (0..t).map(|k| self.b.forgetting(k)).collect::<Vec<_>>(),
            "closed_loop": cl,
            "memory_size": self.memory_size,
            "steps": self.stats.steps,
            "projections": self.stats.projections,
        });
        if !self.stats.diverged.is_empty() {
            doc["diverged"] = serde_json::json!(
                self.stats
                    .diverged
                    .iter()
                    .map(|d| serde_json::json!({
                        "task": d.task,
                        "step": d.step,
                        "loss": d.loss,
                        "cause": d.cause.to_string(),
                    }))
                    .collect::<Vec<_>>()
            );
        }
        if !self.memory.is_empty() {
            doc["memory"] = serde_json::to_value(&self.memory).expect("diagnostics serialise");
        }
        if self.validation.iter().any(|v| !v.is_empty()) {
            doc["validation"] = serde_json::json!(
                self.validation
                    .iter()
                    .map(|drives| drives.iter().map(validation_json).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            );
        }
        doc
    }

    /// The `tests` object of `results.json`: for each further test (by the names `names`, in
    /// the scenario's order), its record after each task.
    pub fn tests_json(&self, names: &[String]) -> serde_json::Value {
        let by_name: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let per_task =
                    self.tests.iter().filter_map(|t| t.get(i)).map(ClosedLoopRecord::to_json).collect();
                (name.clone(), serde_json::Value::Array(per_task))
            })
            .collect();
        serde_json::Value::Object(by_name)
    }

    /// The further test `i` after each task.
    pub fn test_records(&self, i: usize) -> impl Iterator<Item = &ClosedLoopRecord> {
        self.tests.iter().filter_map(move |t| t.get(i))
    }
}

impl ClosedLoopRecord {
    /// One closed-loop test in `results.json`.
    pub fn to_json(&self) -> serde_json::Value {
        let m = &self.metrics;
        serde_json::json!({
            "task": self.task,
            "completed": m.completed,
            "failure": m.failure,
            "mean_abs_ey": m.mean_abs_ey,
            "max_abs_ey": m.max_abs_ey,
            "rms_ey": m.rms_ey,
            "max_abs_epsi": m.max_abs_epsi,
            "mean_abs_steer_rate": m.mean_abs_steer_rate,
            "coverage": self.coverage,
            "coverage_max": self.coverage_max,
        })
    }
}

/// One validation drive in `results.json`: outcome and tracking error.
fn validation_json(m: &EpisodeMetrics) -> serde_json::Value {
    serde_json::json!({
        "completed": m.completed,
        "failure": m.failure,
        "mean_abs_ey": m.mean_abs_ey,
        "max_abs_ey": m.max_abs_ey,
    })
}

/// The learner's policy as a controller named after its method.
pub fn policy_controller(world: &World, learner: &Learner) -> PolicyController {
    controller_of(world, learner.method, &learner.policy)
}

/// `policy` as a controller named after `method`, with the scenario's lookahead and limit.
pub fn controller_of(world: &World, method: Method, policy: &Policy) -> PolicyController {
    PolicyController::new(
        method.name().to_string(),
        policy.clone(),
        world.scenario.tasks.lookahead,
        world.scenario.vehicle.steering.max_angle,
        world.history_spec(),
    )
}

/// The b row: the policy's test MSE on every task.
pub fn test_row(tasks: &[Task], learner: &Learner) -> Vec<f64> {
    policy_row(tasks, &learner.policy)
}

fn policy_row(tasks: &[Task], policy: &Policy) -> Vec<f64> {
    tasks.iter().map(|t| policy.mse(&t.test)).collect()
}

/// The drives after a task beside the main closed-loop test.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FurtherDrives {
    /// The scenario's validation drives.
    pub validation: Vec<EpisodeMetrics>,
    /// The further tests (`[[evaluation.tests]]`), with coverage.
    pub tests: Vec<ClosedLoopRecord>,
}

/// The policy on each of the scenario's validation drives and further tests (their coverage
/// against the first `learned` tasks of `index`). The workbench drives the same episodes in
/// its slices.
fn further_with(
    world: &World,
    method: Method,
    policy: &Policy,
    learned: usize,
    index: &CoverageIndex,
) -> FurtherDrives {
    let mut ctrl = controller_of(world, method, policy);
    let validation = world
        .validation_specs()
        .into_iter()
        .map(|spec| world.drive(spec, &mut ctrl).expect("validation section exists").metrics())
        .collect();
    let tests = world
        .tests
        .iter()
        .map(|t| {
            let mut ctrl = controller_of(&t.world, method, policy);
            let episode = t.world.drive(t.world.evaluation_spec(), &mut ctrl).expect("test section exists");
            test_record(learned, &ctrl, index, &episode)
        })
        .collect();
    FurtherDrives { validation, tests }
}

/// The record of a finished closed-loop test `episode` of `learner`'s policy, driven by
/// `controller` (its [`policy_controller`]): the metrics and the coverage against the training
/// states of the tasks it has learned (`index` must hold at least those).
pub fn closed_loop_record(
    learner: &Learner,
    controller: &PolicyController,
    index: &CoverageIndex,
    episode: &Episode,
) -> ClosedLoopRecord {
    test_record(learner.learned, controller, index, episode)
}

/// [`closed_loop_record`] of a policy that has learned `learned` tasks.
fn test_record(
    learned: usize,
    controller: &PolicyController,
    index: &CoverageIndex,
    episode: &Episode,
) -> ClosedLoopRecord {
    let cov = index.trace_coverage(episode.road(), controller.lookahead, episode.trace(), learned);
    ClosedLoopRecord {
        task: learned.saturating_sub(1),
        metrics: episode.metrics(),
        coverage: cov.map(|c| c.p95),
        coverage_max: cov.map(|c| c.max),
    }
}

/// Push a test's b row, closed-loop record, validation drives and further tests, with the
/// learner's memory size and statistics, into `result`. [`record`] and the workbench's test
/// phase both end here.
pub fn push_test(
    result: &mut MethodResult,
    learner: &Learner,
    tasks: &[Task],
    row: Vec<f64>,
    test: ClosedLoopRecord,
    further: FurtherDrives,
) {
    let checkpoint = Checkpoint::of(learner);
    let memory = checkpoint.memory_diagnostics(tasks);
    checkpoint.push(result, Evaluation { row, test, further, memory });
}

/// Record the evaluation after the learner's latest task into `result`: the b row and the
/// closed-loop test with its coverage (`index` is first extended to the tasks learned).
pub fn record(
    world: &World,
    tasks: &[Task],
    learner: &Learner,
    index: &mut CoverageIndex,
    result: &mut MethodResult,
) {
    index.extend_to(tasks, learner.learned);
    let checkpoint = Checkpoint::of(learner);
    let evaluation = checkpoint.evaluate(world, tasks, index);
    checkpoint.push(result, evaluation);
}

/// The learner as the evaluation after a task sees it: its policy and counters, without the
/// memory, optimiser or job (cheap to copy, so the evaluation can run beside further training).
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub method: Method,
    pub policy: Policy,
    /// Tasks learned.
    pub learned: usize,
    /// Episodic-memory entries (0 without memory).
    pub memory_size: usize,
    /// What the memory holds (without its decision log), for its diagnostics.
    pub memory: Option<MemoryView>,
    pub stats: LearnerStats,
}

/// The evaluation after one task: the b row, the closed-loop test, the validation drives and
/// further tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub row: Vec<f64>,
    pub test: ClosedLoopRecord,
    pub further: FurtherDrives,
    /// The memory's diagnostics; `None` without memory.
    pub memory: Option<MemoryDiagnostics>,
}

impl Checkpoint {
    pub fn of(learner: &Learner) -> Self {
        Checkpoint {
            method: learner.method,
            policy: learner.policy.clone(),
            learned: learner.learned,
            memory_size: learner.memory.as_ref().map_or(0, |m| m.len()),
            memory: learner.memory.as_ref().map(|m| {
                MemoryView::with_warning(m, &learner.cfg.feature_scales, learner.cfg.memory_warning)
            }),
            stats: learner.stats.clone(),
        }
    }

    /// The diagnostics of the memory against the training data of the tasks offered to it
    /// (the learned ones whose learning did not diverge); `None` without memory.
    pub fn memory_diagnostics(&self, tasks: &[Task]) -> Option<MemoryDiagnostics> {
        let view = self.memory.as_ref()?;
        let data: Vec<(usize, &dyn SampleSource)> = tasks[..self.learned]
            .iter()
            .filter(|t| !self.stats.diverged.iter().any(|d| d.task == t.index))
            .map(|t| (t.index, &t.train.samples as &dyn SampleSource))
            .collect();
        Some(diagnose(view, &data))
    }

    /// The b row, the closed-loop test episode (with its coverage against the first
    /// `learned` tasks of `index`) and the validation drives. A pure function of the
    /// checkpoint, so evaluations may run in any order or in parallel.
    pub fn evaluate(&self, world: &World, tasks: &[Task], index: &CoverageIndex) -> Evaluation {
        let row = policy_row(tasks, &self.policy);
        let mut ctrl = controller_of(world, self.method, &self.policy);
        let episode = world.drive(world.evaluation_spec(), &mut ctrl).expect("evaluation section exists");
        let test = test_record(self.learned, &ctrl, index, &episode);
        let memory = self.memory_diagnostics(tasks);
        let further = further_with(world, self.method, &self.policy, self.learned, index);
        Evaluation { row, test, further, memory }
    }

    /// Append `evaluation` (of this checkpoint) to `result`.
    pub fn push(&self, result: &mut MethodResult, evaluation: Evaluation) {
        result.b.push_row(evaluation.row);
        result.closed_loop.push(evaluation.test);
        result.validation.push(evaluation.further.validation);
        if !evaluation.further.tests.is_empty() {
            result.tests.push(evaluation.further.tests);
        }
        result.memory_size.push(self.memory_size);
        // A result restored from a save before the diagnostics has none for its first tasks:
        // it stays without (its entries must match the tasks one to one).
        if result.memory.len() + 1 == result.memory_size.len() {
            result.memory.extend(evaluation.memory);
        }
        result.stats = self.stats.clone();
    }
}

/// Wall-clock timing of a method's run (reported apart from the deterministic results).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MethodTiming {
    /// Time spent in training steps and memory updates, s.
    pub train_seconds: f64,
    /// Time spent evaluating (b rows and closed-loop tests), s.
    pub eval_seconds: f64,
    /// Current-task training samples per second of training time.
    pub samples_per_second: f64,
}

/// Run the whole protocol for one method; `on_task(k)` is called after each task.
pub fn run_method(
    world: &World,
    tasks: &[Task],
    method: Method,
    seed: u64,
    on_task: &(dyn Fn(usize) + Sync),
) -> (MethodResult, Learner, MethodTiming) {
    run_method_observed(world, tasks, method, seed, &|k, _| on_task(k))
}

/// [`run_method`] that also shows the learner to `on_task(k, learner)` after each task `k`
/// (0-based) is learned.
///
/// Training is sequential; the evaluation after task k runs on a [`Checkpoint`] as a rayon
/// task beside the training of the next tasks (the coverage index is grown in the training
/// thread and shared by snapshot), and the evaluations are pushed in task order, so the result
/// is the same as evaluating in line, whatever the threads.
pub fn run_method_observed(
    world: &World,
    tasks: &[Task],
    method: Method,
    seed: u64,
    on_task: &(dyn Fn(usize, &Learner) + Sync),
) -> (MethodResult, Learner, MethodTiming) {
    let mut learner = Learner::new(method, &world.scenario.learner, seed);
    let mut index = CoverageIndex::new(learner.policy.scaling);
    let mut timing = MethodTiming::default();
    type Slot = std::sync::Mutex<Option<(Checkpoint, Evaluation, f64)>>;
    let slots: Vec<Slot> = tasks.iter().map(|_| std::sync::Mutex::new(None)).collect();
    rayon::scope(|scope| {
        for (k, slot) in slots.iter().enumerate() {
            let t0 = std::time::Instant::now();
            learner.learn_task(tasks, k);
            index.extend_to(tasks, learner.learned);
            timing.train_seconds += t0.elapsed().as_secs_f64();
            let checkpoint = Checkpoint::of(&learner);
            let snapshot = index.clone();
            scope.spawn(move |_| {
                let t = std::time::Instant::now();
                let evaluation = checkpoint.evaluate(world, tasks, &snapshot);
                *slot.lock().expect("not poisoned") =
                    Some((checkpoint, evaluation, t.elapsed().as_secs_f64()));
            });
            on_task(k, &learner);
        }
    });
    let mut result = MethodResult::new(method);
    for slot in slots {
        let (checkpoint, evaluation, seconds) =
            slot.into_inner().expect("not poisoned").expect("every evaluation ran");
        checkpoint.push(&mut result, evaluation);
        timing.eval_seconds += seconds;
    }
    timing.samples_per_second = learner.stats.samples as f64 / timing.train_seconds.max(1e-9);
    (result, learner, timing)
}

/// The `results.json` document: deterministic, no wall-clock figures.
pub fn results_json(
    scenario: &str,
    seed: u64,
    methods: &[MethodResult],
    baselines: &[(String, EpisodeMetrics)],
) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for r in methods {
        m.insert(r.method.name().to_string(), r.to_json());
    }
    let mut b = serde_json::Map::new();
    for (name, metrics) in baselines {
        b.insert(name.clone(), serde_json::to_value(metrics).expect("metrics serialise"));
    }
    serde_json::json!({ "scenario": scenario, "seed": seed, "methods": m, "baselines": b })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pipelined protocol (evaluations beside training) gives exactly the result of
    /// evaluating in line after each task.
    #[test]
    fn pipelined_evaluation_equals_in_line_evaluation() {
        let world = World::new(lpt_scenario::Scenario::quick()).unwrap();
        let stream = lpt_collect::tasks::collect(&world, true);
        let tasks = &stream.tasks[..stream.tasks.len().min(4)];
        for method in [Method::Naive, Method::AgemMe] {
            let mut learner = Learner::new(method, &world.scenario.learner, 5);
            let mut index = CoverageIndex::new(learner.policy.scaling);
            let mut in_line = MethodResult::new(method);
            for k in 0..tasks.len() {
                learner.learn_task(tasks, k);
                record(&world, tasks, &learner, &mut index, &mut in_line);
            }
            let (pipelined, last, _) = run_method(&world, tasks, method, 5, &|_| {});
            assert_eq!(pipelined, in_line, "{method:?}");
            assert_eq!(last.policy.mlp.params(), learner.policy.mlp.params());
        }
    }

    /// A record saved before coverage existed loads with `None`; a new one round-trips.
    #[test]
    fn closed_loop_records_without_coverage_still_load() {
        let old = r#"{"task": 3, "completed": true, "failure": null, "mean_abs_ey": 0.01,
            "max_abs_ey": 0.05, "rms_ey": 0.02, "max_abs_epsi": 0.03, "mean_abs_steer_rate": 0.1,
            "distance": 320.0, "duration": 32.0, "steps": 1600, "fallbacks": 0}"#;
        let r: ClosedLoopRecord = serde_json::from_str(old).unwrap();
        assert_eq!((r.task, r.coverage, r.coverage_max), (3, None, None));
        assert_eq!(r.metrics.steps, 1600);
        let new = ClosedLoopRecord { coverage: Some(0.42), coverage_max: Some(0.5), ..r };
        let json = serde_json::to_string(&new).unwrap();
        assert!(json.contains(r#""coverage":0.42"#), "{json}");
        assert_eq!(serde_json::from_str::<ClosedLoopRecord>(&json).unwrap(), new);
    }

    #[test]
    fn check_against_names_the_field() {
        let metrics = EpisodeMetrics {
            completed: true,
            failure: None,
            mean_abs_ey: f64::NAN,
            max_abs_ey: 0.0,
            rms_ey: 0.0,
            max_abs_epsi: 0.0,
            mean_abs_steer_rate: 0.0,
            distance: 0.0,
            duration: 0.0,
            steps: 0,
            fallbacks: 0,
        };
        let record =
            |task| ClosedLoopRecord { task, metrics: metrics.clone(), coverage: None, coverage_max: None };
        let mut r = MethodResult::new(Method::Agem);
        for k in 0..2 {
            r.b.push_row(vec![0.5; 3]);
            r.closed_loop.push(record(k));
            r.memory_size.push(4 * (k + 1));
            r.validation.push(vec![metrics.clone()]);
        }
        let check = |r: &MethodResult| r.check_against(Method::Agem, 3, &[4, 8], [1, 0], "r");
        assert_eq!(check(&r), Ok(()));
        assert_eq!(r.check_against(Method::Naive, 3, &[4, 8], [1, 0], "r").unwrap_err().0, "r.method");
        assert_eq!(r.check_against(Method::Agem, 3, &[4], [1, 0], "r").unwrap_err().0, "r.b.rows");
        assert_eq!(r.check_against(Method::Agem, 3, &[4, 8], [0, 0], "r").unwrap_err().0, "r.validation[0]");
        let mut bad = r.clone();
        bad.closed_loop[1].task = 0;
        assert_eq!(check(&bad).unwrap_err().0, "r.closed_loop[1].task");
        let mut bad = r.clone();
        bad.closed_loop.pop();
        assert_eq!(check(&bad).unwrap_err().0, "r.closed_loop");
        let mut bad = r.clone();
        bad.memory_size[1] = 9;
        assert_eq!(check(&bad).unwrap_err().0, "r.memory_size");
        let mut bad = r;
        bad.validation.push(Vec::new());
        assert_eq!(check(&bad).unwrap_err().0, "r.validation");
    }
}
