//! Jobs: the long-running work a command starts (collecting runs, learning tasks, evaluating
//! the methods, driving the current episode) and how [`Workbench::advance`] steps it in bounded
//! slices. Each job is a plain value ([`Job`]) holding exactly the progress made so far, so a
//! job can be paused between any two budget units.
//!
//! # Collecting
//!
//! By default a collect job drives its runs in the background on the worker pool
//! ([`super::collect_pool`]) and each `advance` commits the finished runs strictly in plan order,
//! a run costing its control steps in budget units: `advance(budget)` waits for the runs it
//! commits, so what it commits does not depend on timing, while `advance_for` waits at most
//! until its deadline. With [`Workbench::set_parallel_collect`]`(false)` (and always when the
//! workbench itself runs on a rayon worker thread, where waiting for the pool could deadlock)
//! the runs are driven one at a time inside the slices instead. Both give the same stream and
//! events, bit for bit.
//!
//! # Stop
//!
//! `stop` ends a collect job at once, at the next consistent point: the runs already committed
//! stay, and so do the runs already finished in plan order right after them (committed by
//! `stop`, with their events); everything else (runs in progress, finished runs behind an
//! unfinished one, runs not started) is abandoned and cancelled, never entering the stream. The
//! stream is always a prefix of the plan, so a later `collect` continues to the same final
//! stream as an uninterrupted one. `stop` marks a learn job to end after its current task, and
//! ends the other jobs at once (a stopped evaluation changes nothing: its numbers are kept only
//! once every method is evaluated).

use super::collect_pool::{CollectPool, CollectRun, Outcome};
use super::{Count, Event, MethodEvaluation, Result, Workbench, invalid};
use lpt_collect::tasks::{RunSpec, episode_samples};
use lpt_learn::metrics;
use lpt_learn::policy_controller::PolicyController;
use lpt_sim::episode::{Episode, EpisodeMetrics};
use lpt_study::experiment::{
    ClosedLoopRecord, FurtherDrives, closed_loop_record, policy_controller, push_test, test_row,
};
use std::time::Instant;

/// A closed-loop test of one learner's policy in progress.
pub(super) struct TestRun {
    row: Vec<f64>,
    /// The drive under way: the main test (stage 0), then each validation drive, then each
    /// further test, one after the other in the slices.
    episode: Episode,
    controller: PolicyController,
    stage: usize,
    /// The main test's record, once driven.
    main: Option<ClosedLoopRecord>,
    further: FurtherDrives,
}

pub(super) enum LearnPhase {
    /// Learner `i` is training on the task.
    Train(usize),
    /// Learner `i` is being evaluated.
    Test(usize, Option<Box<TestRun>>),
}

/// How a collect job drives its runs.
pub(super) enum Collecting {
    /// In the UI slices, one run at a time (the run being driven, if any).
    Serial(Option<Box<CollectRun>>),
    /// In the background on the worker pool; the job commits finished runs in plan order.
    Pool(Box<CollectPool>),
}

pub(super) enum Job {
    /// Collect the next `total` planned runs; `done` of them are committed to the stream.
    Collect {
        done: usize,
        total: usize,
        runs: Collecting,
    },
    Learn {
        done: usize,
        total: usize,
        task: usize,
        phase: LearnPhase,
        stop: bool,
    },
    /// Evaluate learner `next` onwards; the numbers are kept only when every learner is done,
    /// so a stopped evaluation changes nothing.
    Evaluate {
        next: usize,
        current: Option<Box<TestRun>>,
        evals: Vec<(MethodEvaluation, EpisodeMetrics)>,
    },
    /// Drive the current episode `remaining` more steps (`None`: to its end).
    Drive {
        remaining: Option<usize>,
        done: usize,
    },
    /// Re-learn the method that drove the current episode, then examine the episode.
    Autopsy(Box<super::autopsy::AutopsyJob>),
}

impl Workbench {
    pub(super) fn start_collect(&mut self, count: Count) -> Result<()> {
        let left = self.plan.len() - self.stream.runs.len();
        let total = match count {
            Count::All if left == 0 => {
                self.events.push(Event::Note {
                    message: format!(
                        "collect: nothing left ({} of {} runs collected)",
                        self.plan.len(),
                        self.plan.len()
                    ),
                });
                return Ok(());
            }
            Count::All => left,
            Count::N(n) if n > left => {
                return Err(invalid(format!(
                    "collect {n}: only {left} of {} planned runs are left to collect",
                    self.plan.len()
                )));
            }
            Count::N(n) => n,
        };
        let runs = if self.parallel_collect && rayon::current_thread_index().is_none() {
            let first = self.stream.runs.len();
            let runs = self.plan[first..first + total].to_vec();
            Collecting::Pool(Box::new(CollectPool::spawn(&self.world, runs)))
        } else {
            Collecting::Serial(None)
        };
        self.job = Some(Job::Collect { done: 0, total, runs });
        Ok(())
    }

    pub(super) fn start_learn(&mut self, count: Count) -> Result<()> {
        let n_tasks = self.stream.tasks.len();
        let left = n_tasks - self.learned;
        let total = match count {
            _ if n_tasks == 0 => return Err(invalid("learn: no task collected yet (run `collect` first)")),
            Count::All if left == 0 => {
                self.events.push(Event::Note {
                    message: format!("learn: nothing left (all {n_tasks} collected tasks learned)"),
                });
                return Ok(());
            }
            Count::All => left,
            Count::N(n) if n > left => {
                return Err(invalid(format!(
                    "learn {n}: only {left} collected task(s) not learned yet (collect more first)"
                )));
            }
            Count::N(n) => n,
        };
        self.job =
            Some(Job::Learn { done: 0, total, task: self.learned, phase: LearnPhase::Train(0), stop: false });
        Ok(())
    }

    pub(super) fn start_drive(&mut self, steps: Option<usize>) -> Result<()> {
        let Some(e) = &self.episode else {
            return Err(invalid("no episode (start one with `episode SECTION SPEED [CONTROLLER]`)"));
        };
        if e.episode.is_done() {
            self.events.push(Event::Note { message: "episode already ended".into() });
            return Ok(());
        }
        self.job = Some(Job::Drive { remaining: steps, done: 0 });
        Ok(())
    }

    pub(super) fn stop(&mut self) {
        match self.job.take() {
            None => self.events.push(Event::Note { message: "stop: nothing is running".into() }),
            Some(Job::Drive { done, .. }) => {
                self.events.push(Event::Stopped { what: format!("episode after {done} steps") });
                self.push_tick(done);
            }
            Some(Job::Evaluate { .. }) => self.events.push(Event::Stopped { what: "evaluate".into() }),
            Some(Job::Autopsy(_)) => self.events.push(Event::Stopped { what: "autopsy".into() }),
            Some(Job::Collect { done, total, runs }) => self.stop_collect(done, total, runs),
            Some(Job::Learn { done, total, task, phase, .. }) => {
                self.job = Some(Job::Learn { done, total, task, phase, stop: true });
            }
        }
    }

    /// `stop` of a collect job (see the module docs): commit the runs finished in plan order
    /// after the committed ones, abandon the rest (dropping the pool cancels its workers).
    fn stop_collect(&mut self, mut done: usize, total: usize, runs: Collecting) {
        if let Collecting::Pool(mut pool) = runs {
            while done < total {
                let Some(outcome) = pool.try_take(done) else { break };
                if self.commit_run(outcome).is_none() {
                    return;
                }
                done += 1;
            }
        }
        if done < total {
            self.events.push(Event::Stopped { what: format!("collect after {done} runs") });
        }
    }

    /// Hand a driven run (the next in plan order) to the stream; its cost in budget units, or
    /// `None` when it failed the job.
    fn commit_run(&mut self, outcome: Outcome) -> Option<usize> {
        match outcome {
            Ok((result, steps)) => {
                let spec = self.plan[self.stream.runs.len()].clone();
                self.finish_run(spec, result);
                Some(steps)
            }
            Err(e) => {
                self.fail_job(e);
                None
            }
        }
    }

    /// A collect slice driving the next run in the slice itself (serial collection).
    fn step_collect_serial(
        &mut self,
        done: usize,
        total: usize,
        current: Option<Box<CollectRun>>,
        budget: usize,
    ) -> (Option<Job>, usize) {
        let serial = |done, current| Some(Job::Collect { done, total, runs: Collecting::Serial(current) });
        let mut run = match current {
            Some(r) => r,
            None if done >= total => return (None, 0),
            None => match CollectRun::start(&self.world, self.plan[self.stream.runs.len()].clone()) {
                Ok(Ok(run)) => Box::new(run),
                Ok(Err((spec, e))) => {
                    self.finish_run(spec, Err(e));
                    return (serial(done + 1, None), 1);
                }
                Err(e) => return self.fail_job(e),
            },
        };
        let mut used = 0;
        while used < budget && !run.episode.is_done() {
            run.step();
            used += 1;
        }
        if run.episode.is_done() {
            let result = episode_samples(&self.world, &run.episode);
            self.finish_run(run.spec, result);
            (serial(done + 1, None), used.max(1))
        } else {
            (serial(done, Some(run)), used.max(1))
        }
    }

    /// A collect slice on the pool: commit finished runs in plan order until `budget` units
    /// are committed, waiting for each (until `deadline`, if any; when it passes, the slice
    /// ends using its whole budget).
    fn step_collect_pool(
        &mut self,
        mut done: usize,
        total: usize,
        mut pool: Box<CollectPool>,
        budget: usize,
        deadline: Option<Instant>,
    ) -> (Option<Job>, usize) {
        let mut used = 0;
        while done < total && used < budget {
            let Some(outcome) = pool.take(done, deadline) else {
                return (Some(Job::Collect { done, total, runs: Collecting::Pool(pool) }), budget.max(1));
            };
            let Some(steps) = self.commit_run(outcome) else { return (None, 1) };
            used += steps;
            done += 1;
        }
        let job = (done < total).then_some(Job::Collect { done, total, runs: Collecting::Pool(pool) });
        (job, used.max(1))
    }

    fn push_tick(&mut self, steps: usize) {
        if let Some(e) = &self.episode {
            let last = e.episode.trace().last();
            self.events.push(Event::Ticked {
                steps,
                total_steps: e.steps,
                t: e.episode.time(),
                s: last.map_or(f64::NAN, |r| r.s),
                e_y: last.map_or(0.0, |r| r.e_y),
            });
        }
    }

    /// Evaluation numbers of learner `i` for a test row and closed-loop metrics.
    fn method_evaluation(&self, i: usize, row: Option<&[f64]>, test: &EpisodeMetrics) -> MethodEvaluation {
        let k = self.learned;
        let mut rows: Vec<Vec<f64>> = self.results[i].b.rows().to_vec();
        if let (Some(row), true) = (row, k > 0) {
            rows[k - 1] = row.to_vec();
        }
        let (b, bwt, f) = if k > 0 {
            (
                Some(metrics::average_mse(&rows, k - 1)),
                metrics::backward_transfer(&rows, k - 1),
                metrics::forgetting(&rows, k - 1),
            )
        } else {
            (None, None, None)
        };
        let l = &self.learners[i];
        MethodEvaluation::new(l.method.name(), k, b, bwt, f, test, l.memory.as_ref().map_or(0, |m| m.len()))
    }

    /// Start the closed-loop test (and b row) of learner `i`. Costs one unit per task.
    fn begin_test(&self, i: usize) -> std::result::Result<(Box<TestRun>, usize), String> {
        let l = &self.learners[i];
        let row = test_row(&self.stream.tasks, l);
        let controller = policy_controller(&self.world, l);
        let episode = self.world.episode(self.world.evaluation_spec())?;
        let run =
            TestRun { row, episode, controller, stage: 0, main: None, further: FurtherDrives::default() };
        Ok((Box::new(run), self.stream.tasks.len().max(1)))
    }

    /// Record the finished drive of `t` (learner `i`'s) and start the next: the validation
    /// drives, then the further tests, as [`lpt_study::experiment::Checkpoint::evaluate`]
    /// drives them. `false` when every drive is done.
    fn next_drive(&mut self, i: usize, t: &mut TestRun) -> std::result::Result<bool, String> {
        let l = &self.learners[i];
        let validation = self.world.validation_specs();
        if t.stage == 0 || t.stage > validation.len() {
            // As `experiment::record`: coverage against the tasks learned.
            self.coverage.extend_to(&self.stream.tasks, l.learned);
            let record = closed_loop_record(l, &t.controller, &self.coverage, &t.episode);
            if t.stage == 0 {
                self.last_test[i] = Some(record.metrics.clone());
                t.main = Some(record);
            } else {
                t.further.tests.push(record);
            }
        } else {
            t.further.validation.push(t.episode.metrics());
        }
        t.stage += 1;
        let (world, spec) = match validation.get(t.stage - 1) {
            Some(spec) => (&self.world, spec.clone()),
            None => match self.world.tests.get(t.stage - 1 - validation.len()) {
                Some(test) => (&test.world, test.world.evaluation_spec()),
                None => return Ok(false),
            },
        };
        t.controller = policy_controller(world, l);
        lpt_sim::control::Controller::reset(&mut t.controller);
        t.episode = world.episode(spec)?;
        Ok(true)
    }

    /// Step a test; returns units used.
    fn step_test(t: &mut TestRun, budget: usize) -> usize {
        let mut used = 0;
        while used < budget && !t.episode.is_done() {
            t.episode.step(&mut t.controller);
            used += 1;
        }
        used.max(1)
    }

    fn fail_job(&mut self, message: String) -> (Option<Job>, usize) {
        self.events.push(Event::Failed { message: message.clone() });
        self.job_error = Some(message);
        (None, 1)
    }

    /// Advance a job by up to `budget` units; returns the job if unfinished and the units used.
    /// Only a collect job on the pool waits (for its runs, until `deadline` when given).
    pub(super) fn step_job(
        &mut self,
        job: Job,
        budget: usize,
        deadline: Option<Instant>,
    ) -> (Option<Job>, usize) {
        match job {
            Job::Drive { remaining, done } => self.step_drive(remaining, done, budget),
            Job::Collect { done, total, runs: Collecting::Serial(current) } => {
                self.step_collect_serial(done, total, current, budget)
            }
            Job::Collect { done, total, runs: Collecting::Pool(pool) } => {
                self.step_collect_pool(done, total, pool, budget, deadline)
            }
            Job::Learn { done, total, task, phase, stop } => {
                self.step_learn(done, total, task, phase, stop, budget)
            }
            Job::Evaluate { next, current, evals } => self.step_evaluate(next, current, evals, budget),
            Job::Autopsy(job) => match self.step_autopsy(job, budget) {
                Ok((job, used)) => (job.map(Job::Autopsy), used),
                Err(e) => self.fail_job(e),
            },
        }
    }

    /// [`Self::step_job`] for a drive: up to `budget` control steps of the current episode.
    fn step_drive(
        &mut self,
        remaining: Option<usize>,
        mut done: usize,
        budget: usize,
    ) -> (Option<Job>, usize) {
        let Some(e) = self.episode.as_mut() else { return (None, 1) };
        let want = remaining.map_or(budget, |r| r.min(budget));
        let mut used = 0;
        let mut ended = e.episode.is_done();
        while used < want && !ended {
            ended = e.step();
            used += 1;
        }
        done += used;
        let remaining = remaining.map(|r| r - used);
        if ended || remaining == Some(0) {
            if remaining.is_some() {
                self.push_tick(done);
            }
            if ended {
                let e = self.episode.as_ref().expect("episode");
                self.events.push(Event::EpisodeEnded {
                    controller: e.controller_name.clone(),
                    metrics: e.episode.metrics(),
                });
            }
            (None, used.max(1))
        } else {
            (Some(Job::Drive { remaining, done }), used.max(1))
        }
    }

    /// [`Self::step_job`] for learning: `budget` training steps of learner `i` in
    /// [`LearnPhase::Train`], then its test row of the task.
    fn step_learn(
        &mut self,
        done: usize,
        total: usize,
        task: usize,
        phase: LearnPhase,
        stop: bool,
        budget: usize,
    ) -> (Option<Job>, usize) {
        match phase {
            LearnPhase::Train(i) => {
                let l = &mut self.learners[i];
                if !l.busy() && l.learned == task {
                    l.begin_task(&self.stream.tasks, task);
                }
                let (before, diverged) = (l.stats.steps, l.stats.diverged.len());
                let finished = l.advance(&self.stream.tasks, budget);
                let used = ((l.stats.steps - before) as usize).max(1);
                if let Some(d) = l.stats.diverged.get(diverged) {
                    self.events.push(Event::LearningDiverged {
                        method: l.method.name().to_string(),
                        task: d.task,
                        step: d.step,
                        loss: d.loss,
                        cause: d.cause.to_string(),
                    });
                }
                let next = if finished {
                    if i + 1 < self.learners.len() {
                        LearnPhase::Train(i + 1)
                    } else {
                        LearnPhase::Test(0, None)
                    }
                } else {
                    LearnPhase::Train(i)
                };
                (Some(Job::Learn { done, total, task, phase: next, stop }), used)
            }
            LearnPhase::Test(i, None) => match self.begin_test(i) {
                Ok((t, used)) => {
                    (Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i, Some(t)), stop }), used)
                }
                Err(e) => self.fail_job(e),
            },
            LearnPhase::Test(i, Some(mut t)) => {
                let used = Self::step_test(&mut t, budget);
                if !t.episode.is_done() {
                    return (
                        Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i, Some(t)), stop }),
                        used,
                    );
                }
                match self.next_drive(i, &mut t) {
                    Ok(true) => {
                        return (
                            Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i, Some(t)), stop }),
                            used,
                        );
                    }
                    Ok(false) => {}
                    Err(e) => return self.fail_job(e),
                }
                let l = &self.learners[i];
                let Some(test) = t.main.take() else {
                    return self.fail_job("the main test was not driven".into());
                };
                let departed_before = self.results[i].memory.iter().any(|d| d.departs);
                push_test(&mut self.results[i], l, &self.stream.tasks, t.row, test, t.further);
                if let Some(d) = self.results[i].memory.last().filter(|d| d.departs && !departed_before) {
                    self.events.push(Event::MemoryDeparts {
                        method: l.method.name().into(),
                        task: l.learned.saturating_sub(1),
                        ks: d.action_ks_low.unwrap_or(f64::NAN),
                        ks_two_sided: d.action_ks.unwrap_or(f64::NAN),
                        memory_median: d.abs_action.p50,
                        data_median: d.data_abs_action.p50,
                    });
                }
                if i + 1 < self.learners.len() {
                    return (
                        Some(Job::Learn { done, total, task, phase: LearnPhase::Test(i + 1, None), stop }),
                        used,
                    );
                }
                self.learned = task + 1;
                let methods = (0..self.learners.len())
                    .map(|j| {
                        let m = self.last_test[j].clone().expect("just tested");
                        self.method_evaluation(j, None, &m)
                    })
                    .collect();
                self.events.push(Event::Learned {
                    task,
                    tasks: self.stream.tasks.len(),
                    label: self.stream.tasks[task].label(),
                    methods,
                });
                let done = done + 1;
                if done >= total || stop {
                    if stop && done < total {
                        self.events.push(Event::Stopped { what: format!("learn after {done} tasks") });
                    }
                    (None, used)
                } else {
                    (
                        Some(Job::Learn { done, total, task: task + 1, phase: LearnPhase::Train(0), stop }),
                        used,
                    )
                }
            }
        }
    }

    /// [`Self::step_job`] for an evaluation: learner `next`'s test runs, one learner after
    /// another.
    fn step_evaluate(
        &mut self,
        next: usize,
        current: Option<Box<TestRun>>,
        mut evals: Vec<(MethodEvaluation, EpisodeMetrics)>,
        budget: usize,
    ) -> (Option<Job>, usize) {
        match current {
            None => {
                if next >= self.learners.len() {
                    let (methods, tests): (Vec<_>, Vec<_>) = evals.into_iter().unzip();
                    for (slot, test) in self.last_test.iter_mut().zip(tests) {
                        *slot = Some(test);
                    }
                    self.events.push(Event::Evaluate {
                        learned: self.learned,
                        tasks: self.stream.tasks.len(),
                        methods: methods.clone(),
                    });
                    self.evaluation = Some(methods);
                    return (None, 0);
                }
                match self.begin_test(next) {
                    Ok((t, used)) => (Some(Job::Evaluate { next, current: Some(t), evals }), used),
                    Err(e) => self.fail_job(e),
                }
            }
            Some(mut t) => {
                let used = Self::step_test(&mut t, budget);
                if !t.episode.is_done() {
                    return (Some(Job::Evaluate { next, current: Some(t), evals }), used);
                }
                let metrics = t.episode.metrics();
                evals.push((self.method_evaluation(next, Some(&t.row), &metrics), metrics));
                (Some(Job::Evaluate { next: next + 1, current: None, evals }), used)
            }
        }
    }

    fn finish_run(
        &mut self,
        spec: RunSpec,
        result: std::result::Result<lpt_collect::tasks::DrivenRun, String>,
    ) {
        let label = spec.label();
        let run = spec.id;
        self.stream.push_run(&self.world, spec, result);
        let rec = self.stream.runs.last().expect("just pushed");
        let samples =
            rec.task.map_or(0, |t| self.stream.tasks[t].train.len() + self.stream.tasks[t].test.len());
        self.events.push(Event::Collected {
            run,
            planned: self.plan.len(),
            label,
            kept: rec.kept,
            task: rec.task,
            samples,
            reason: rec.reason.clone(),
        });
    }
}
