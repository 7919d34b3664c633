//! Snapshots: the workbench state as a [`Snapshot`], rebuilding a workbench from one, and the
//! `save` / `load` commands that write and read them through the file format in
//! [`super::save`].
//!
//! Input-path module: `unwrap`, `expect`, indexing and `panic!` are denied here (a CI gate
//! checks it); each exception is an `#[expect(..., reason = "...")]` at its site.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)
)]

use super::current_episode::CurrentEpisode;
use super::{EpisodeSnapshot, Event, Result, Snapshot, Workbench, WorkbenchError, save};
use lpt_base::check::{Checked, ensure};
use lpt_scenario::world::World;
use lpt_sim::episode::EpisodeSpec;
use std::path::Path;

impl Workbench {
    /// The state as saved (requires no running job for an exact snapshot; running work is not
    /// part of it).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            scenario: self.world.scenario.clone(),
            stream: self.stream.clone(),
            learners: self.learners.clone(),
            results: self.results.clone(),
            last_test: self.last_test.clone(),
            evaluation: self.evaluation.clone(),
            learned: self.learned,
            method: self.selected_method(),
            controller: self.controller.clone(),
            episode: self.episode.as_ref().map(|e| EpisodeSnapshot {
                spec: e.episode.spec.clone(),
                controller: e.controller_name.clone(),
                policy: e.policy.clone(),
                steps: e.steps,
            }),
        }
    }

    /// The snapshot's document (what a save holds after its header, before compression):
    /// equal states give equal bytes, floats compared bit for bit.
    pub fn snapshot_bytes(&self) -> Vec<u8> {
        #[expect(clippy::expect_used, reason = "MessagePack encodes any plain-data Snapshot")]
        save::document(&self.snapshot()).expect("a snapshot encodes (every field is plain data)")
    }

    /// Rebuild a workbench from a snapshot, re-simulating the current episode to its step.
    ///
    /// The snapshot is checked as a whole first: its scenario as a scenario file is
    /// ([`lpt_scenario::Scenario::validate`]), then every part against the workbench that
    /// scenario makes (each type checks itself: the task stream, every learner with its policy,
    /// optimiser and memory, the results, the episode). A refusal names the field by its path
    /// in the saved document (``inconsistent snapshot at `learners[1].adam.m`: ...``); an accepted
    /// snapshot is one the commands could have produced, as far as sizes, indices and counters
    /// go, so nothing that later uses it (learning, evaluating, an episode, drawing) panics.
    /// Values that every run keeps finite are checked (weights, Adam's moments, samples: a NaN
    /// weight is refused); recorded outcomes are data (a failed episode's NaN metric loads).
    pub fn from_snapshot(s: Snapshot) -> std::result::Result<Self, String> {
        s.scenario
            .validate()
            .map_err(|(field, message)| inconsistent(&format!("scenario.{field}"), &message))?;
        let world = World::new(s.scenario.clone()).map_err(|e| inconsistent("scenario", &e))?;
        let mut wb = Workbench::new(world).map_err(|e| inconsistent("scenario", &e))?;
        wb.check_snapshot(&s).map_err(|(path, message)| inconsistent(&path, &message))?;
        wb.selected = wb.method_index(s.method).map_err(|e| e.to_string())?;
        wb.stream = s.stream;
        wb.learners = s.learners;
        wb.results = s.results;
        wb.last_test = s.last_test;
        wb.evaluation = s.evaluation;
        wb.learned = s.learned;
        wb.controller = s.controller;
        wb.coverage.extend_to(&wb.stream.tasks, wb.learned);
        if let Some(e) = s.episode {
            wb.episode = Some(wb.restore_episode(e)?);
        }
        Ok(wb)
    }

    /// Every part of a snapshot against this fresh workbench of its scenario: one learner,
    /// result and last test (and evaluation, if any) per method, the stream a prefix of the
    /// plan ([`TaskStream::check_against`](lpt_collect::tasks::TaskStream::check_against)),
    /// no more tasks learned than collected, each learner one this workbench's could have
    /// become ([`Learner::check_restored`](lpt_learn::learner::Learner::check_restored)) with
    /// its results ([`MethodResult::check_against`](lpt_study::experiment::MethodResult::check_against)),
    /// the selected method and controller among this scenario's, the episode's controller and
    /// policy.
    fn check_snapshot(&self, s: &Snapshot) -> Checked {
        let n = self.learners.len();
        let lists =
            [("learners", s.learners.len()), ("results", s.results.len()), ("last_test", s.last_test.len())];
        for (field, len) in lists.into_iter().chain(s.evaluation.as_ref().map(|e| ("evaluation", e.len()))) {
            ensure(len == n, || (field.into(), format!("{len} entries for the scenario's {n} methods")))?;
        }
        for (i, ((e, l), saved)) in
            s.evaluation.iter().flatten().zip(&self.learners).zip(&s.learners).enumerate()
        {
            ensure(e.method == l.method.name(), || {
                (
                    format!("evaluation[{i}].method"),
                    format!("`{}`, the method here is `{}`", e.method, l.method.name()),
                )
            })?;
            // Its counters against what they count: tasks learned by then, the metrics each
            // count defines, the memory's size when nothing was learned since.
            ensure(e.learned <= s.learned, || {
                (
                    format!("evaluation[{i}].learned"),
                    format!("{} tasks, {} are learned", e.learned, s.learned),
                )
            })?;
            let defined = [
                ("B", e.b.is_some(), 1),
                ("bwt", e.bwt.is_some(), 2),
                ("forgetting", e.forgetting.is_some(), 2),
            ];
            for (field, present, from) in defined {
                ensure(present == (e.learned >= from), || {
                    (
                        format!("evaluation[{i}].{field}"),
                        format!(
                            "{} after {} learned tasks",
                            if present { "present" } else { "absent" },
                            e.learned
                        ),
                    )
                })?;
            }
            let size = saved.memory.as_ref().map_or(0, |m| m.len());
            ensure(e.learned != s.learned || e.memory_size == size, || {
                (
                    format!("evaluation[{i}].memory_size"),
                    format!("{}, the memory holds {size}", e.memory_size),
                )
            })?;
        }
        s.stream.check_against(&self.plan, "stream")?;
        let tasks = &s.stream.tasks;
        // No task holds more samples than its run could drive (its time-out in control steps).
        for (k, t) in tasks.iter().enumerate() {
            use lpt_collect::tasks::StreamSource;
            let world = self.world.run_world(&t.run);
            let spec = lpt_collect::tasks::run_episode_spec(&t.run);
            let bound = lpt_sim::episode::max_steps(&world.config, &world.road, &spec)
                .map_err(|e| (format!("stream.tasks[{k}].run"), e))?;
            let n = t.train.samples.len().saturating_add(t.test.samples.len());
            ensure(n <= bound, || {
                (
                    format!("stream.tasks[{k}].train"),
                    format!("{n} samples; its run drives at most {bound} control steps"),
                )
            })?;
        }
        ensure(s.learned <= tasks.len(), || {
            ("learned".into(), format!("{} tasks learned of {} collected", s.learned, tasks.len()))
        })?;
        let drives = [self.world.scenario.evaluation.validation.len(), self.world.tests.len()];
        for (i, ((l, r), fresh)) in s.learners.iter().zip(&s.results).zip(&self.learners).enumerate() {
            let learned = tasks.get(..s.learned).unwrap_or(tasks); // s.learned <= tasks.len(), above
            l.check_restored(fresh, learned, &format!("learners[{i}]"))?;
            // The memory's size after each learned task: its update's, or unchanged after a
            // task whose learning diverged (not offered to the memory).
            let sizes = match &l.memory {
                Some(m) => {
                    let mut updates = m.updates().iter().peekable();
                    let mut size = 0;
                    (0..s.learned)
                        .map(|k| {
                            if let Some(u) = updates.next_if(|u| u.task == k) {
                                size = u.len_after;
                            }
                            size
                        })
                        .collect()
                }
                None => vec![0; s.learned],
            };
            r.check_against(l.method, tasks.len(), &sizes, drives, &format!("results[{i}]"))?;
            if let Some(m) = &l.memory {
                lpt_learn::memory::diagnostics::check_against_log(
                    &r.memory,
                    m,
                    &format!("results[{i}].memory"),
                )?;
            }
        }
        self.method_index(s.method).map_err(|e| ("method".to_string(), e.to_string()))?;
        self.check_controller(&s.controller).map_err(|e| ("controller".to_string(), e.to_string()))?;
        if let Some(e) = &s.episode {
            self.check_controller(&e.controller)
                .map_err(|err| ("episode.controller".to_string(), err.to_string()))?;
            let baseline = lpt_scenario::world::BASELINES.contains(&e.controller.as_str());
            match &e.policy {
                Some(p) if !baseline => p.check_against(&self.world.scenario.learner, "episode.policy")?,
                None if baseline => {}
                _ => {
                    let what = if baseline { "a policy for a baseline" } else { "no policy for a method" };
                    return Err(("episode.policy".into(), format!("{what} (controller `{}`)", e.controller)));
                }
            }
        }
        Ok(())
    }

    /// The saved episode, started again and re-simulated to its saved step (refused when the
    /// episode cannot take that many steps, so this always ends).
    fn restore_episode(&mut self, e: EpisodeSnapshot) -> std::result::Result<CurrentEpisode, String> {
        // The only episode a workbench holds is one the `episode` command started: constant
        // speed within the scenario range, from the centre line, undisturbed.
        let [lo, hi] = lpt_sim::episode::SPEED_RANGE;
        let commanded = EpisodeSpec::constant(&e.spec.section, e.spec.speed);
        if e.spec != commanded || !(lo..=hi).contains(&e.spec.speed) {
            return Err(inconsistent(
                "episode.spec",
                &format!(
                    "{:?} is not an episode the `episode` command starts (constant profile, no offset, \
                     heading or disturbance, speed in [{lo}, {hi}] m/s)",
                    e.spec
                ),
            ));
        }
        let (controller, policy) =
            self.make_controller(&e.controller, e.policy).map_err(|e| e.to_string())?;
        let mut cur = self
            .start_episode(e.spec, e.controller, controller, policy)
            .map_err(|err| inconsistent("episode.spec", &err.to_string()))?;
        let most = cur.episode.max_steps();
        if e.steps > most {
            return Err(inconsistent(
                "episode.steps",
                &format!("{} steps, this episode ends within {most}", e.steps),
            ));
        }
        while cur.steps < e.steps {
            if cur.episode.is_done() {
                return Err(inconsistent(
                    "episode.steps",
                    &format!("{} steps, the episode ended after {}", e.steps, cur.steps),
                ));
            }
            cur.step();
        }
        Ok(cur)
    }

    /// `save NAME`: a save into a folder that does not exist is refused (but `saves/`, where
    /// bare names go, is created).
    pub(super) fn save(&mut self, name: &str) -> Result<()> {
        let path = save::resolve(name);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && !dir.is_dir()
            && dir != std::path::Path::new(save::SAVES_DIR)
        {
            return Err(WorkbenchError::Save(format!(
                "{}: the folder {} does not exist (create it first)",
                path.display(),
                dir.display()
            )));
        }
        let bytes = save::to_bytes(&self.snapshot()).map_err(WorkbenchError::Save)?;
        lpt_base::files::write_atomic(&path, &bytes).map_err(WorkbenchError::Save)?;
        self.events.push(Event::Saved { path: path.display().to_string(), bytes: bytes.len() as u64 });
        Ok(())
    }

    pub(super) fn load(&mut self, name: &str) -> Result<()> {
        let path = save::locate(name).map_err(WorkbenchError::Load)?;
        let loaded = Self::load_file(&path).map_err(WorkbenchError::Load)?;
        let events = std::mem::take(&mut self.events);
        let overlays = self.overlays_enabled;
        *self = loaded;
        self.events = events;
        self.set_overlays(overlays);
        self.events.push(Event::Loaded {
            path: path.display().to_string(),
            tasks: self.stream.tasks.len(),
            learned: self.learned,
        });
        Ok(())
    }

    /// Read a save file into a new workbench. Errors name the file. Reading never writes.
    pub fn load_file(path: &Path) -> std::result::Result<Self, String> {
        let snap = save::read(path)?;
        Self::from_snapshot(snap).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// The refusal of a snapshot whose content is inconsistent, naming the field by its path.
fn inconsistent(path: &str, message: &str) -> String {
    format!("inconsistent snapshot at `{path}`: {message}")
}
