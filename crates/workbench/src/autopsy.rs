//! `autopsy`: why the ended episode a method's policy drove went as it did
//! ([`lpt_study::autopsy`], the same examination as `lpt autopsy`).
//!
//! The examination needs the method's policy after every task learned. The workbench keeps only
//! the current one, so the job re-learns the method from scratch on the stream's tasks, in the
//! `advance` slices (a budget unit is a training step, as in `learn`): learning is
//! deterministic, so the re-learned policy after the last task is the one that drove, bit for
//! bit (checked). The examination itself (the MPC replayed over the drive and driven once more,
//! the policies' fits) runs on a thread of its own over copies of what it reads, so no slice
//! waits for it; later slices collect it. The result stays until the next episode starts
//! ([`Workbench::autopsy`]).

use super::{Event, Result, Workbench, invalid};
use lpt_learn::dataset::Policy;
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_study::autopsy::{Autopsy, AutopsySettings, Drive, Learning, examine};
use std::thread::JoinHandle;

/// An autopsy in progress: the method re-learning its tasks.
pub(super) struct AutopsyJob {
    /// The learner whose policy drove.
    index: usize,
    relearning: Learner,
    /// The re-learned policy after each task so far.
    policies: Vec<Policy>,
    /// Tasks to re-learn (the method's learned tasks when the episode was driven).
    tasks: usize,
    /// The examination, once every task is re-learned.
    examining: Option<JoinHandle<std::result::Result<Autopsy, String>>>,
}

impl AutopsyJob {
    /// (tasks re-learned, tasks to re-learn).
    pub(super) fn progress(&self) -> (usize, usize) {
        if self.examining.is_some() { (self.tasks, self.tasks) } else { (self.policies.len(), self.tasks) }
    }

    /// Every task is re-learned and the drive is being examined.
    pub(super) fn examining(&self) -> bool {
        self.examining.is_some()
    }

    pub(super) fn method(&self) -> Method {
        self.relearning.method
    }
}

impl Workbench {
    /// The autopsy job of the current episode (the caller runs it), or why there is none.
    pub(super) fn start_autopsy(&self) -> Result<Box<AutopsyJob>> {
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
        Ok(Box::new(AutopsyJob { index, relearning, policies: Vec::new(), tasks, examining: None }))
    }

    /// One slice of an autopsy: `budget` training steps of the re-learning, then (when every
    /// task is re-learned) the examination started, then collected when it is done. Returns the
    /// job while it runs and the budget used, or why it failed.
    pub(super) fn step_autopsy(
        &mut self,
        mut job: Box<AutopsyJob>,
        budget: usize,
    ) -> std::result::Result<(Option<Box<AutopsyJob>>, usize), String> {
        if let Some(handle) = job.examining.take() {
            if !handle.is_finished() {
                // Nothing to do in this slice but wait a little (the slice's budget is spent).
                job.examining = Some(handle);
                std::thread::sleep(std::time::Duration::from_millis(1));
                return Ok((Some(job), budget.max(1)));
            }
            let outcome = handle.join().unwrap_or_else(|_| Err("autopsy: the examination panicked".into()));
            self.keep_autopsy(job.index, outcome?);
            return Ok((None, 1));
        }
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
            return Ok((Some(job), used));
        }
        self.start_examining(&mut job)?;
        Ok((Some(job), 1))
    }

    /// Check the re-learned policy against the one that drove and start examining the episode
    /// on a thread of its own, over copies of the drive, the tasks and the memory.
    fn start_examining(&mut self, job: &mut AutopsyJob) -> std::result::Result<(), String> {
        let learner = &self.learners[job.index];
        let e = self.episode.as_ref().ok_or("the episode is gone")?;
        if job.policies.last() != Some(&learner.policy) {
            return Err(format!(
                "autopsy: re-learning {} did not give the policy that drove (a save from another build?)",
                learner.method.name()
            ));
        }
        let world = self.world.clone();
        let road = e.episode.road().clone();
        let trace = e.episode.trace().to_vec();
        let spec = e.episode.spec.clone();
        let failure = e.episode.metrics().failure;
        let tasks = self.stream.tasks.clone();
        let memory = learner.memory.as_ref().map(|m| m.entries().to_vec());
        let policies = std::mem::take(&mut job.policies);
        job.examining = Some(std::thread::spawn(move || {
            let lookahead = world.scenario.tasks.lookahead;
            let drive = Drive { world: &world, road: &road, trace: &trace, spec, failure, lookahead };
            let learning = Learning { tasks: &tasks, policies: &policies, memory: memory.as_deref() };
            examine(&drive, &learning, &AutopsySettings::default())
        }));
        Ok(())
    }

    /// Keep the examination of learner `index`'s drive and report it.
    fn keep_autopsy(&mut self, index: usize, a: Autopsy) {
        let learner = &self.learners[index];
        self.events.push(Event::Autopsy {
            method: learner.method.name().to_string(),
            task: a.task,
            verdict: a.verdict.to_string(),
            because: a.because.clone(),
            s: a.critical.s,
            t: a.critical.t,
        });
        self.autopsy = Some((learner.method.name().to_string(), a));
    }
}
