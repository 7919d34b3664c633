//! `autopsy`: why the ended episode a method's policy drove went as it did
//! ([`lpt_study::autopsy`], the same examination as `lpt autopsy`).
//!
//! The examination needs the method's policy after every task learned. The workbench keeps only
//! the current one, so the job re-learns the method from scratch on the stream's tasks, in the
//! `advance` slices (a budget unit is a training step, as in `learn`): learning is
//! deterministic, so the re-learned policy after the last task is the one that drove, bit for
//! bit (checked). The last slice examines the drive. The result stays until the next episode
//! starts ([`Workbench::autopsy`]).

use super::jobs::Job;
use super::{Event, Result, Workbench, invalid};
use lpt_learn::dataset::Policy;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_study::autopsy::{AutopsySettings, Drive, Learning, examine};

/// An autopsy in progress: the method re-learning its tasks.
pub(super) struct AutopsyJob {
    /// The learner whose policy drove.
    index: usize,
    relearning: Learner,
    /// The re-learned policy after each task so far.
    policies: Vec<Policy>,
    /// Tasks to re-learn (the method's learned tasks when the episode was driven).
    tasks: usize,
}

impl AutopsyJob {
    /// (tasks re-learned, tasks to re-learn).
    pub(super) fn progress(&self) -> (usize, usize) {
        (self.policies.len(), self.tasks)
    }

    pub(super) fn method(&self) -> Method {
        self.relearning.method
    }
}

impl Workbench {
    pub(super) fn start_autopsy(&mut self) -> Result<()> {
        let Some(e) = &self.episode else {
            return Err(invalid("no episode (drive one with a method's policy, then `autopsy`)"));
        };
        if !e.episode.is_done() {
            return Err(invalid("the episode is still running (`run` it to its end first)"));
        }
        let Ok(method) = Method::parse(&e.controller_name) else {
            return Err(invalid(format!(
                "the episode was driven by `{}`: an autopsy examines a learned policy's drive",
                e.controller_name
            )));
        };
        let index = self.method_index(method)?;
        let learner = &self.learners[index];
        if learner.learned == 0 {
            return Err(invalid(format!("{}: no task learned", method.name())));
        }
        if e.policy.as_ref() != Some(&learner.policy) {
            return Err(invalid(format!(
                "{} has learned since this episode: drive it again for its autopsy",
                method.name()
            )));
        }
        let relearning = Learner::new(method, &self.world.scenario.learner, self.world.scenario.seed);
        let tasks = learner.learned;
        self.job =
            Some(Job::Autopsy(Box::new(AutopsyJob { index, relearning, policies: Vec::new(), tasks })));
        Ok(())
    }

    /// One slice of an autopsy: `budget` training steps of the re-learning, then (when every
    /// task is re-learned) the examination.
    pub(super) fn step_autopsy(&mut self, mut job: Box<AutopsyJob>, budget: usize) -> (Option<Job>, usize) {
        let tasks = &self.stream.tasks;
        let k = job.policies.len();
        if k < job.tasks {
            let l = &mut job.relearning;
            if !l.busy() && l.learned == k {
                l.begin_task(tasks, k);
            }
            let before = l.stats.steps;
            let finished = l.advance(tasks, budget);
            let used = ((l.stats.steps - before) as usize).max(1);
            if finished {
                job.policies.push(job.relearning.policy.clone());
            }
            return (Some(Job::Autopsy(job)), used);
        }
        match self.finish_autopsy(&job) {
            Ok(()) => (None, 1),
            Err(e) => self.fail_job(e),
        }
    }

    /// Examine the episode with the re-learned policies and keep the result.
    fn finish_autopsy(&mut self, job: &AutopsyJob) -> std::result::Result<(), String> {
        let learner = &self.learners[job.index];
        let e = self.episode.as_ref().ok_or("the episode is gone")?;
        if job.policies.last() != Some(&learner.policy) {
            return Err(format!(
                "autopsy: re-learning {} did not give the policy that drove (a save from another build?)",
                learner.method.name()
            ));
        }
        let metrics = e.episode.metrics();
        let drive = Drive {
            world: &self.world,
            road: e.episode.road(),
            trace: e.episode.trace(),
            spec: e.episode.spec.clone(),
            failure: metrics.failure,
            lookahead: self.world.scenario.tasks.lookahead,
        };
        let memory = learner.memory.as_ref().map(|m| m.entries());
        let learning = Learning { tasks: &self.stream.tasks, policies: &job.policies, memory };
        let a = examine(&drive, &learning, &AutopsySettings::default())?;
        self.events.push(Event::Autopsy {
            method: learner.method.name().to_string(),
            task: a.task,
            verdict: a.verdict.to_string(),
            because: a.because.clone(),
            s: a.critical.s,
            t: a.critical.t,
        });
        self.autopsy = Some((learner.method.name().to_string(), a));
        Ok(())
    }
}
