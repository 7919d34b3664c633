//! Validation of a restored memory: its entries, its decision log and its counts against the
//! tasks offered to it, and its entries against the samples they name.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{Counts, EntryRef, EpisodicMemory, NO_HISTORY, SampleSource, Selection};
use lpt_base::check::{Checked, ensure};

impl EpisodicMemory {
    /// `Ok` when the memory is consistent with the tasks offered to it, `offered[k]` for the
    /// `k`-th update (one per offered task: the learned ones whose learning did not diverge),
    /// `train_lens[t]` the number of training samples of learned task `t`: at most `capacity` entries with ascending ids below the next id, every entry and
    /// every entry named in the decision log pointing at an offered task's sample, one update
    /// per task with as many decisions as the selection offers, counts that sum the
    /// decisions, sizes within the capacity, the last update's size the memory's and the next
    /// id the number of entries the log made. Else the
    /// refusal naming the field under `path`. Stored states, actions and scores are data here
    /// (that each entry holds the sample it names is [`Self::check_entries_match`]'s check).
    pub fn validate(&self, train_lens: &[usize], offered: &[usize], path: &str) -> Checked {
        lpt_base::check::check_rng(
            &self.rng,
            &ChaCha8Rng::seed_from_u64(self.config.seed),
            &format!("{path}.rng"),
        )?;
        let cap = self.config.capacity;
        let n = self.entries.len();
        ensure(n <= cap, || {
            (format!("{path}.entries"), format!("{n} entries in a memory of capacity {cap}"))
        })?;
        let mut last_id = None;
        for (i, e) in self.entries.iter().enumerate() {
            let at = format!("{path}.entries[{i}]");
            ensure(last_id.is_none_or(|l| e.id > l), || {
                (format!("{at}.id"), format!("id {} after id {last_id:?} (ids ascend)", e.id))
            })?;
            last_id = Some(e.id);
            self.check_ref(&e.reference(), train_lens, &at)?;
        }
        let tasks = offered.len();
        ensure(self.updates.len() == tasks, || {
            (format!("{path}.updates"), format!("{} updates for {tasks} offered tasks", self.updates.len()))
        })?;
        for ((i, u), &k) in self.updates.iter().enumerate().zip(offered) {
            let at = format!("{path}.updates[{i}]");
            let len = train_lens.get(k).copied();
            ensure(u.task == k && len.is_some(), || {
                (format!("{at}.task"), format!("task {}, the update of task {k}", u.task))
            })?;
            ensure(Some(u.available) == len, || {
                (format!("{at}.available"), format!("{} samples, task {k} has {len:?}", u.available))
            })?;
            let offered = match self.config.selection {
                Selection::Random { per_task } => per_task.min(u.available),
                Selection::Evaluated { offer, .. } => offer.count(u.available),
            };
            ensure(u.decisions.len() == offered, || {
                (
                    format!("{at}.decisions"),
                    format!("{} decisions for {offered} offered samples", u.decisions.len()),
                )
            })?;
            let mut counts = Counts::default();
            for (j, d) in u.decisions.iter().enumerate() {
                let at = format!("{at}.decisions[{j}]");
                ensure(d.task() == k && d.sample() < u.available, || {
                    (
                        at.clone(),
                        format!("sample {} of task {}, not one of task {k}'s samples", d.sample(), d.task()),
                    )
                })?;
                for r in d.refs() {
                    self.check_ref(r, train_lens.get(..=k).unwrap_or(train_lens), &at)?;
                }
                counts.add(d);
            }
            ensure(u.counts == counts, || {
                (format!("{at}.counts"), format!("{:?}, the decisions give {counts:?}", u.counts))
            })?;
            ensure(u.len_after <= cap, || {
                (format!("{at}.len_after"), format!("{} entries in a memory of capacity {cap}", u.len_after))
            })?;
        }
        let after = self.updates.last().map_or(0, |u| u.len_after);
        ensure(after == n, || {
            (format!("{path}.entries"), format!("{n} entries, the last update left {after}"))
        })?;
        // Every entry ever made took the next id: one per inserting or replacing decision.
        let made: usize = self.updates.iter().map(|u| u.counts.inserted + u.counts.replaced).sum();
        ensure(self.next_id == made as u64, || {
            (format!("{path}.next_id"), format!("{}, the decision log made {made} entries", self.next_id))
        })
    }

    /// Every entry holds the state, action and history of the training sample it names, bit for bit
    /// (`train[k]` = task k's training samples; run after [`validate`](Self::validate), which
    /// checks that the names are in range), and an EVAL score >= 0 (not NaN). The entry's
    /// copy is what the memory trains on and the export writes: one that differs from its
    /// sample would attribute data to the wrong sample.
    pub fn check_entries_match<S: SampleSource + ?Sized>(&self, train: &[&S], path: &str) -> Checked {
        for (i, e) in self.entries.iter().enumerate() {
            let at = format!("{path}.entries[{i}]");
            let named = train.get(e.task).filter(|t| e.sample < t.n_samples()).map(|t| t.sample(e.sample));
            let Some((state, action)) = named else {
                return Err((
                    format!("{at}.sample"),
                    format!("sample {} of task {}: not held", e.sample, e.task),
                ));
            };
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
            ensure(e.state.iter().zip(&state).all(|(a, b)| same(*a, *b)), || {
                (
                    format!("{at}.state"),
                    format!("{:?}, sample {} of task {} is {state:?}", e.state, e.sample, e.task),
                )
            })?;
            ensure(same(e.action, action), || {
                (
                    format!("{at}.action"),
                    format!("{:?}, sample {} of task {} has {action:?}", e.action, e.sample, e.task),
                )
            })?;
            let history = train.get(e.task).map(|t| t.history(e.sample)).unwrap_or(NO_HISTORY);
            ensure(e.history.iter().zip(&history).all(|(a, b)| same(*a, *b)), || {
                (
                    format!("{at}.history"),
                    format!("{:?}, sample {} of task {} has {history:?}", e.history, e.sample, e.task),
                )
            })?;
            // A score is a square, or 0: >= 0, and +inf when the square overflows.
            ensure(e.eval >= 0.0, || (format!("{at}.eval"), format!("{:e}: an EVAL score is >= 0", e.eval)))?;
        }
        Ok(())
    }

    /// An entry reference (at `path`) names an id already given and a training sample of one
    /// of the tasks of `train_lens`.
    fn check_ref(&self, r: &EntryRef, train_lens: &[usize], path: &str) -> Checked {
        ensure(r.id < self.next_id, || {
            (format!("{path}.id"), format!("id {} not given yet (next id {})", r.id, self.next_id))
        })?;
        ensure(r.task < train_lens.len() && r.sample < train_lens[r.task], || {
            (
                format!("{path}.sample"),
                format!(
                    "sample {} of task {}: not a training sample of the {} tasks offered",
                    r.sample,
                    r.task,
                    train_lens.len()
                ),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::memory::fixtures::*;
    use crate::memory::*;

    #[test]
    fn validate_accepts_what_updates_make_and_names_what_is_wrong() {
        let data: Vec<(State, f64)> = (0..30).map(|i| (at(i as f64), 0.01 * i as f64)).collect();
        let mut ev = evaluated(8, 0.5);
        let mut rnd = random(8, 5, 3);
        for m in [&mut ev, &mut rnd] {
            m.offer_task(0, &data);
            m.offer_task(1, &data[..20]);
            assert_eq!(m.validate(&[30, 20], &[0, 1], "m"), Ok(()));
        }
        let refusal = |m: &EpisodicMemory, lens: &[usize]| {
            let offered: Vec<usize> = (0..lens.len()).collect();
            m.validate(lens, &offered, "m").unwrap_err().0
        };
        // Tasks offered: one update per task, each of the task's size.
        assert_eq!(refusal(&ev, &[30]), "m.updates");
        assert_eq!(refusal(&ev, &[30, 21]), "m.updates[1].available");
        assert_eq!(refusal(&rnd, &[30, 20, 5]), "m.updates");
        let mut m = ev.clone();
        m.config.capacity = 2;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries");
        let mut m = ev.clone();
        m.entries[1].id = m.entries[0].id;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[1].id");
        let mut m = ev.clone();
        m.entries[0].task = 2;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].sample");
        let mut m = ev.clone();
        m.entries[0].sample = 30;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].sample");
        let mut m = ev.clone();
        m.next_id = 0;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries[0].id");
        let mut m = ev.clone();
        m.next_id = u64::MAX;
        assert_eq!(refusal(&m, &[30, 20]), "m.next_id");
        let mut m = ev.clone();
        m.updates[1].counts.inserted += 1;
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[1].counts");
        let mut m = ev.clone();
        m.updates[0].decisions.pop();
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[0].decisions");
        let mut m = rnd.clone();
        m.updates[1].decisions[0] =
            Decision::Rejected { task: 0, sample: 0, reason: RejectReason::QuotaReached };
        assert_eq!(refusal(&m, &[30, 20]), "m.updates[1].decisions[0]");
        let mut m = ev.clone();
        m.updates[1].len_after -= 1;
        assert_eq!(refusal(&m, &[30, 20]), "m.entries");
        // The structure alone: a changed state is caught by `check_entries_match`.
        let mut m = ev.clone();
        m.entries[0].state[0] = f64::NAN;
        assert_eq!(m.validate(&[30, 20], &[0, 1], "m"), Ok(()));
        let train: [&[(State, f64)]; 2] = [&data, &data[..20]];
        for mem in [&ev, &rnd] {
            assert_eq!(mem.check_entries_match(&train, "m"), Ok(()));
        }
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[0].state");
        let mut m = ev.clone();
        m.entries[2].action += 1e-12;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[2].action");
        let mut m = ev.clone();
        m.entries[2].history[1] = 0.5;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[2].history");
        let mut m = ev.clone();
        m.entries[1].eval = -1.0;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[1].eval");
        let mut m = ev.clone();
        m.entries[0].sample = 999;
        assert_eq!(m.check_entries_match(&train, "m").unwrap_err().0, "m.entries[0].sample");
    }
}
