//! Snapshots: the workbench state as a [`Snapshot`], rebuilding a workbench from one, and the
//! `save` / `load` commands that write and read them through the file format in
//! [`super::save`].

use super::{EpisodeSnapshot, Event, Result, Snapshot, Workbench, WorkbenchError, save};
use crate::world::World;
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
        save::document(&self.snapshot()).expect("a snapshot encodes (every field is plain data)")
    }

    /// Rebuild a workbench from a snapshot, re-simulating the current episode to its step.
    pub fn from_snapshot(s: Snapshot) -> std::result::Result<Self, String> {
        let world = World::new(s.scenario.clone())?;
        let mut wb = Workbench::new(world)?;
        let n = wb.learners.len();
        if s.learners.len() != n || s.results.len() != n || s.last_test.len() != n {
            return Err(format!(
                "the snapshot holds {} learners for {n} methods in its scenario",
                s.learners.len()
            ));
        }
        for (i, (l, r)) in s.learners.iter().zip(&s.results).enumerate() {
            let want = wb.learners[i].method;
            if l.method != want || r.method != want {
                return Err(format!(
                    "learner {i} is `{}`, the scenario says `{}`",
                    l.method.name(),
                    want.name()
                ));
            }
            if l.learned != s.learned || r.b.len() != s.learned || l.busy() {
                return Err(format!(
                    "learner `{}` is inconsistent with {} learned tasks",
                    want.name(),
                    s.learned
                ));
            }
        }
        if s.stream.runs.len() > wb.plan.len()
            || s.stream.runs.iter().zip(&wb.plan).any(|(r, p)| &r.spec != p)
            || s.learned > s.stream.tasks.len()
        {
            return Err("the collected runs do not match the scenario's plan".into());
        }
        wb.selected = wb.method_index(s.method).map_err(|e| e.to_string())?;
        wb.check_controller(&s.controller).map_err(|e| e.to_string())?;
        wb.stream = s.stream;
        wb.learners = s.learners;
        wb.results = s.results;
        wb.last_test = s.last_test;
        wb.evaluation = s.evaluation;
        wb.learned = s.learned;
        wb.controller = s.controller;
        wb.coverage.extend_to(&wb.stream.tasks, wb.learned);
        if let Some(e) = s.episode {
            wb.check_controller(&e.controller).map_err(|e| e.to_string())?;
            let (controller, policy) =
                wb.make_controller(&e.controller, e.policy).map_err(|e| e.to_string())?;
            let mut cur =
                wb.start_episode(e.spec, e.controller, controller, policy).map_err(|e| e.to_string())?;
            while cur.steps < e.steps {
                if cur.episode.is_done() {
                    return Err(format!("the episode ended before its saved step {}", e.steps));
                }
                cur.step();
            }
            wb.episode = Some(cur);
        }
        Ok(wb)
    }

    pub(super) fn save(&mut self, name: &str) -> Result<()> {
        let path = save::resolve(name);
        let bytes = save::to_bytes(&self.snapshot()).map_err(WorkbenchError::Save)?;
        save::write_atomic(&path, &bytes).map_err(WorkbenchError::Save)?;
        self.events.push(Event::Saved { path: path.display().to_string(), bytes: bytes.len() as u64 });
        Ok(())
    }

    pub(super) fn load(&mut self, name: &str) -> Result<()> {
        let path = save::resolve(name);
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

    /// Read a save file into a new workbench. Errors name the file.
    pub fn load_file(path: &Path) -> std::result::Result<Self, String> {
        let snap = save::read(path)?;
        Self::from_snapshot(snap).map_err(|e| format!("{}: {e}", path.display()))
    }
}
