//! Collecting on a worker pool: the planned runs of a `collect` job are driven in the
//! background on rayon's global pool (the pool `lpt collect` uses), and the job commits their
//! results strictly in plan order.
//!
//! Every planned run is independent and fully determined by its [`RunSpec`] and the world, so
//! a run driven on a worker gives exactly the bits of the same run driven in a UI slice. The
//! workers claim runs in plan order from a shared counter (one worker per pool thread, never
//! more than the runs to drive) and send each result back with its position; the job keeps the
//! results that arrive early and hands them to the stream only when every earlier run has been
//! handed over. The stream, the events and everything downstream are therefore bit-identical
//! to serial collection whatever the timing or the thread count.
//!
//! Abandoning the work (`stop`, a finished or failed job, dropping the workbench) raises a
//! cancel flag that every worker checks before claiming a run and between two control steps of
//! an episode, so abandoned work ends within one MPC step and its results are never received.

use lpt_collect::tasks::{DrivenRun, RunSpec, StreamSource, episode_samples, run_episode_spec};
use lpt_scenario::world::World;
use lpt_sim::control::Controller;
use lpt_sim::episode::Episode;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::Instant;

/// A run ready to drive: its episode and a fresh MPC.
pub(super) struct CollectRun {
    pub(super) spec: RunSpec,
    pub(super) episode: Episode,
    pub(super) mpc: Box<dyn Controller>,
}

impl CollectRun {
    /// Set up a planned run. `Err` fails the whole job (no MPC); `Ok(Err(reason))` is a run
    /// whose episode cannot start, recorded as dropped.
    pub(super) fn start(world: &World, spec: RunSpec) -> Result<Result<Self, (RunSpec, String)>, String> {
        let world = world.run_world(&spec);
        match world.episode(run_episode_spec(&spec)) {
            Ok(episode) => {
                let mut mpc = world.collecting_mpc();
                mpc.reset();
                Ok(Ok(CollectRun { spec, episode, mpc }))
            }
            Err(e) => Ok(Err((spec, e))),
        }
    }

    /// One control step.
    pub(super) fn step(&mut self) {
        self.episode.step(self.mpc.as_mut());
    }
}

/// A run driven to its end: the result `finish_run` takes and the control steps it cost
/// (at least 1, the budget units it stands for); `Err` fails the job.
pub(super) type Outcome = Result<(Result<DrivenRun, String>, usize), String>;

/// What the workers share: the runs of the job, the next one to claim and the cancel flag.
struct Shared {
    world: World,
    runs: Vec<RunSpec>,
    next: AtomicUsize,
    cancel: AtomicBool,
}

/// Background collection of `runs` (a contiguous stretch of the plan), received in order.
/// Dropping it cancels the workers.
pub(super) struct CollectPool {
    shared: Arc<Shared>,
    rx: Receiver<(usize, Outcome)>,
    /// Results received ahead of their turn, by position in `runs`.
    early: BTreeMap<usize, Outcome>,
    threads: usize,
}

impl CollectPool {
    /// Start driving `runs` in the background on rayon's global pool.
    pub(super) fn spawn(world: &World, runs: Vec<RunSpec>) -> Self {
        let threads = rayon::current_num_threads().clamp(1, runs.len().max(1));
        let shared = Arc::new(Shared {
            world: world.clone(),
            runs,
            next: AtomicUsize::new(0),
            cancel: AtomicBool::new(false),
        });
        let (tx, rx) = channel();
        for _ in 0..threads {
            let (shared, tx) = (Arc::clone(&shared), tx.clone());
            rayon::spawn(move || work(&shared, &tx));
        }
        CollectPool { shared, rx, early: BTreeMap::new(), threads }
    }

    /// Worker threads driving runs.
    pub(super) fn threads(&self) -> usize {
        self.threads
    }

    /// Positions (in `runs`) claimed by a worker and not finished, as far as received.
    pub(super) fn in_flight(&self, committed: usize) -> impl Iterator<Item = usize> + '_ {
        let claimed = self.shared.next.load(Ordering::Relaxed).min(self.shared.runs.len());
        (committed..claimed).filter(|i| !self.early.contains_key(i))
    }

    /// The result of run `i` if it has arrived, without waiting.
    pub(super) fn try_take(&mut self, i: usize) -> Option<Outcome> {
        while let Ok((j, o)) = self.rx.try_recv() {
            self.early.insert(j, o);
        }
        self.early.remove(&i)
    }

    /// The result of run `i`, waiting for it until `deadline` (`None`: as long as it takes).
    /// `None` when the deadline passed first. A worker that vanished without its result (it
    /// cannot, short of a panic, which aborts) fails the job.
    pub(super) fn take(&mut self, i: usize, deadline: Option<Instant>) -> Option<Outcome> {
        loop {
            if let Some(o) = self.try_take(i) {
                return Some(o);
            }
            let got = match deadline {
                None => self.rx.recv().map_err(|_| RecvTimeoutError::Disconnected),
                Some(d) => self.rx.recv_timeout(d.saturating_duration_since(Instant::now())),
            };
            match got {
                Ok((j, o)) => {
                    self.early.insert(j, o);
                }
                Err(RecvTimeoutError::Timeout) => return None,
                Err(RecvTimeoutError::Disconnected) => {
                    return Some(Err(format!(
                        "collect: the worker driving run {} ended without a result",
                        i + 1
                    )));
                }
            }
        }
    }
}

impl Drop for CollectPool {
    fn drop(&mut self) {
        self.shared.cancel.store(true, Ordering::Relaxed);
    }
}

/// A worker: claim the next run in plan order, drive it, send it back; until the runs are
/// claimed, the job is cancelled or nobody listens.
fn work(shared: &Shared, tx: &Sender<(usize, Outcome)>) {
    while !shared.cancel.load(Ordering::Relaxed) {
        let i = shared.next.fetch_add(1, Ordering::Relaxed);
        let Some(spec) = shared.runs.get(i) else { return };
        let Some(outcome) = drive(shared, spec.clone()) else { return };
        if tx.send((i, outcome)).is_err() {
            return;
        }
    }
}

/// Drive one run exactly as a serial `collect` slice does; `None` when cancelled.
fn drive(shared: &Shared, spec: RunSpec) -> Option<Outcome> {
    let mut run = match CollectRun::start(&shared.world, spec) {
        Err(e) => return Some(Err(e)),
        Ok(Err((_, e))) => return Some(Ok((Err(e), 1))),
        Ok(Ok(run)) => run,
    };
    let mut steps = 0;
    while !run.episode.is_done() {
        if shared.cancel.load(Ordering::Relaxed) {
            return None;
        }
        run.step();
        steps += 1;
    }
    Some(Ok((episode_samples(&shared.world, &run.episode), steps.max(1))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_scenario::Scenario;

    /// Dropping the pool cancels its workers: they let go of the shared state soon after.
    #[test]
    fn dropping_the_pool_cancels_the_workers() {
        let world = World::new(Scenario::quick()).unwrap();
        let runs = lpt_collect::tasks::plan(&world);
        let pool = CollectPool::spawn(&world, runs);
        let shared = Arc::downgrade(&pool.shared);
        drop(pool);
        // Each worker stops within one control step; wait for that without a time limit in
        // the assertion (the loop ends as soon as they have).
        while shared.strong_count() > 0 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}
