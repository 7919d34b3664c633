//! What a memory holds, against the experience it was drawn from: so nobody is fooled by a
//! memory again (as by the earlier `highest-eval` rule, which ratcheted towards zero steering).
//!
//! After each learned task, for a memory of `n` entries and the training data `D` of the tasks
//! offered to it (every learned task whose learning did not diverge):
//!
//! - `size`, `capacity`, the entries per task, and `filled_at`, the first task whose update
//!   found the memory full (a decision of a full memory, or full after it: eq. 9's evictions
//!   can leave a memory that filled mid-task a few entries short);
//! - quantiles (p10, p50, p90, max; nearest rank) of `|a|` and of each state coordinate, in
//!   memory and in `D` (`D` thinned to at most [`DATA_POINTS`] evenly spaced samples);
//! - `coverage_p95`: the 95th percentile over `D` (thinned to at most [`COVERAGE_POINTS`]) of
//!   the distance `min_j || s / scales - s_j / scales ||_2` to the nearest entry, in feature
//!   scales (the units of the closed-loop coverage);
//! - the label bias: for each entry `j` (at most [`BIAS_ENTRIES`], evenly spaced), `abar_j` = the mean label of the samples of its own
//!   task's data within eta of it (its similar set there, which holds the entry's own sample;
//!   its own task only, so the cost stays entries x task size); `label_bias` = mean_j (a_j -
//!   abar_j) and `label_shrink` = mean_j (|a_j| - |abar_j|) (negative: the memory keeps labels
//!   smaller than their neighbourhoods'); `None` without eta (random memories: eta 0 would
//!   make every neighbourhood the entry itself);
//! - the last update's evictions by cause;
//! - `action_ks`: the two-sample Kolmogorov-Smirnov statistic `sup_x |F_mem(x) - F_data(x)|`
//!   of `|a|`; `action_ks_low`: its one-sided part `sup_x (F_mem(x) - F_data(x))`, large when
//!   the memory holds more small steering than the data; and `departs` = `action_ks_low >
//!   DEPARTS_KS` under the default rule `learner.memory_warning = "less-steering"`
//!   ([`MemoryWarning`]; `"either"`: `action_ks > DEPARTS_KS`, a departure in either
//!   direction). One-sided by default because a memory spread over the state space holds relatively
//!   *more* cornering than the data (mostly near-straight driving, many samples per entry), so
//!   the two-sided statistic is large for a good memory too; the warning is for the direction
//!   that starves A-GEM's reference gradient of cornering. The test is on the effect size, not
//!   a p-value: with thousands of samples on each side every difference is significant. A
//!   random subset of the data of 2,000 entries has a statistic of about 0.03 (5 % critical
//!   value `1.36 sqrt(1/2000 + 1/n)`); the ratcheting memory of the earlier `highest-eval` rule about 0.5.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::{Decision, Entry, EpisodicMemory, ReplaceCause, SampleSource, Selection, State, finite};
use crate::state_index::{Among, Metric, Standardised, StateIndex};
use lpt_sim::episode::percentile;

/// Most data samples the quantiles and the KS statistic are computed on.
pub const DATA_POINTS: usize = 20_000;
/// Most data samples the memory's coverage is computed on.
pub const COVERAGE_POINTS: usize = 1_000;
/// Most entries the label bias is computed on.
pub const BIAS_ENTRIES: usize = 250;
/// `action_ks` above this: the memory's `|a|` departs from the data's.
pub const DEPARTS_KS: f64 = 0.2;

/// Which departure of the memory's `|a|` from its data's sets `departs` (and the warning):
/// `learner.memory_warning` (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MemoryWarning {
    /// The memory holds less steering than its data: `action_ks_low > DEPARTS_KS`.
    #[default]
    LessSteering,
    /// A departure either way: the two-sided `action_ks > DEPARTS_KS`.
    Either,
}

impl MemoryWarning {
    pub fn is_default(&self) -> bool {
        *self == MemoryWarning::default()
    }

    /// Whether `(two-sided, one-sided low)` KS statistics depart under this rule.
    pub fn departs(self, ks: Option<(f64, f64)>) -> bool {
        match self {
            MemoryWarning::LessSteering => ks.is_some_and(|k| k.1 > DEPARTS_KS),
            MemoryWarning::Either => ks.is_some_and(|k| k.0 > DEPARTS_KS),
        }
    }

    /// What a departure under this rule means, for a warning.
    pub fn meaning(self) -> &'static str {
        match self {
            MemoryWarning::LessSteering => "holds less steering than its data",
            MemoryWarning::Either => "departs from its data",
        }
    }
}

/// p10, p50, p90 and max (nearest rank) of some values; all NaN without values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub p10: f64,
    pub p50: f64,
    pub p90: f64,
    pub max: f64,
}

impl Quantiles {
    /// Of `v` (sorted in place; non-finite values are left out).
    pub fn of(v: &mut Vec<f64>) -> Self {
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return Quantiles { p10: f64::NAN, p50: f64::NAN, p90: f64::NAN, max: f64::NAN };
        }
        Quantiles {
            p10: percentile(v, 0.1),
            p50: percentile(v, 0.5),
            p90: percentile(v, 0.9),
            max: v[v.len() - 1],
        }
    }
}

/// Entries evicted by one update, by cause.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Evictions {
    /// By a better similar sample (eq. 9).
    pub similar: usize,
    /// By a novel sample, `highest-eval` rule.
    pub capacity: usize,
    /// By a novel sample of a less-represented task (`balanced`, random memory).
    pub balance: usize,
    /// By a novel sample farther out than the closest pair (`coverage`).
    pub coverage: usize,
    /// By an old entry that dominated a new sample (eq. 9, the other similar entries).
    pub collapsed: usize,
}

impl Evictions {
    /// The evictions of `decisions`.
    pub fn of(decisions: &[Decision]) -> Self {
        let mut e = Evictions::default();
        for d in decisions {
            let n = d.n_evicted();
            match d {
                Decision::Replaced { cause: ReplaceCause::Similar, .. } => e.similar += n,
                Decision::Replaced { cause: ReplaceCause::Capacity, .. } => e.capacity += n,
                Decision::Replaced { cause: ReplaceCause::Balance, .. } => e.balance += n,
                Decision::Replaced { cause: ReplaceCause::Coverage, .. } => e.coverage += n,
                _ => e.collapsed += n,
            }
        }
        e
    }
}

/// What a memory holds after one task: the cheap copy a checkpoint keeps, so the diagnostics
/// can be computed beside further training.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryView {
    pub entries: Vec<Entry>,
    pub capacity: usize,
    /// Of the evaluated selection; 0 for a random memory.
    pub eta: f64,
    pub scales: State,
    /// The evictions of the last update.
    pub evictions: Evictions,
    /// The first task after whose update the memory was full.
    pub filled_at: Option<usize>,
    /// The rule of `departs`.
    pub warning: MemoryWarning,
}

impl MemoryView {
    /// The view of `memory`, its standardisation `scales` (a random memory has none of its
    /// own: the learner's feature scales), its departures judged by the default rule.
    pub fn of(memory: &EpisodicMemory, scales: &State) -> Self {
        Self::with_warning(memory, scales, MemoryWarning::default())
    }

    /// [`MemoryView::of`] with its departures judged by `warning`.
    pub fn with_warning(memory: &EpisodicMemory, scales: &State, warning: MemoryWarning) -> Self {
        let (eta, scales) = match memory.config().selection {
            Selection::Evaluated { eta, scales, .. } => (eta, scales),
            Selection::Random { .. } => (0.0, *scales),
        };
        let capacity = memory.capacity();
        MemoryView {
            entries: memory.entries().to_vec(),
            capacity,
            eta,
            scales,
            evictions: memory.last_update().map(|u| Evictions::of(&u.decisions)).unwrap_or_default(),
            filled_at: memory
                .updates()
                .iter()
                .find(|u| u.len_after >= capacity || u.decisions.iter().any(Decision::met_a_full_memory))
                .map(|u| u.task),
            warning,
        }
    }
}

/// The diagnostics of one memory after one task (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemoryDiagnostics {
    pub size: usize,
    pub capacity: usize,
    /// `[task, entries]`, ascending by task.
    pub per_task: Vec<(usize, usize)>,
    pub filled_at: Option<usize>,
    pub abs_action: Quantiles,
    pub data_abs_action: Quantiles,
    /// Per state coordinate `[x_ref, y_ref, vx, vy, r]`.
    pub state: Vec<Quantiles>,
    pub data_state: Vec<Quantiles>,
    pub coverage_p95: Option<f64>,
    pub label_bias: Option<f64>,
    pub label_shrink: Option<f64>,
    pub evictions: Evictions,
    pub action_ks: Option<f64>,
    pub action_ks_low: Option<f64>,
    pub departs: bool,
    /// Histogram of `|a|` over [`HISTOGRAM_EDGES`] (the last bin open): fractions in memory
    /// and in the data.
    pub histogram: Vec<f64>,
    pub data_histogram: Vec<f64>,
}

impl MemoryDiagnostics {
    /// The counters against what they count, for diagnostics of a memory of `size` entries
    /// (as the results record it): `size` itself, at most `capacity`, the per-task counts
    /// summing to it, and both histograms one fraction in [0, 1] per bin of
    /// [`HISTOGRAM_EDGES`]. (A save's diagnostics are drawn by the TUI and summarised.)
    pub fn check(&self, size: usize, path: &str) -> lpt_base::check::Checked {
        use lpt_base::check::ensure;
        ensure(self.size == size, || {
            (format!("{path}.size"), format!("{}, the memory held {size}", self.size))
        })?;
        ensure(self.size <= self.capacity, || {
            (format!("{path}.capacity"), format!("{} for {} entries", self.capacity, self.size))
        })?;
        let counted: usize = self.per_task.iter().map(|(_, n)| *n).fold(0, usize::saturating_add);
        ensure(counted == self.size, || {
            (
                format!("{path}.per_task"),
                format!("{counted} entries counted by task, the memory held {}", self.size),
            )
        })?;
        for (name, h) in [("histogram", &self.histogram), ("data_histogram", &self.data_histogram)] {
            ensure(h.len() == HISTOGRAM_EDGES.len(), || {
                (
                    format!("{path}.{name}"),
                    format!("{} bins, the histogram has {}", h.len(), HISTOGRAM_EDGES.len()),
                )
            })?;
            let bad = h.iter().position(|f| !(0.0..=1.0).contains(f));
            ensure(bad.is_none(), || {
                let b = bad.unwrap_or_default();
                (format!("{path}.{name}[{b}]"), format!("{:e}: a fraction is in [0, 1]", h[b]))
            })?;
        }
        Ok(())
    }
}

/// The diagnostics after each learned task (`diags[k]` after task k) against the memory they
/// describe and its decision log: the capacity the memory's; `filled_at` and `evictions` what
/// the log up to task k gives (the first update that found the memory full; the evictions of
/// the last update at or before task k, as [`MemoryView::of`] took them); and the last
/// diagnostics' `per_task` the memory's entries by task now (the memory is what the last
/// task left). Else the refusal naming the field under `path` (`path[k].field`).
pub fn check_against_log(
    diags: &[MemoryDiagnostics],
    memory: &EpisodicMemory,
    path: &str,
) -> lpt_base::check::Checked {
    use lpt_base::check::ensure;
    let capacity = memory.capacity();
    let updates = memory.updates();
    let full_at = updates
        .iter()
        .find(|u| u.len_after >= capacity || u.decisions.iter().any(Decision::met_a_full_memory))
        .map(|u| u.task);
    for (k, d) in diags.iter().enumerate() {
        let at = |field: &str| format!("{path}[{k}].{field}");
        ensure(d.capacity == capacity, || {
            (at("capacity"), format!("{}, the memory's is {capacity}", d.capacity))
        })?;
        let filled = full_at.filter(|t| *t <= k);
        ensure(d.filled_at == filled, || {
            let what = filled.map_or("never full by then".to_string(), |t| format!("full since task {t}"));
            (at("filled_at"), format!("{:?}; the decision log says {what}", d.filled_at))
        })?;
        let evictions = updates
            .iter()
            .rev()
            .find(|u| u.task <= k)
            .map(|u| Evictions::of(&u.decisions))
            .unwrap_or_default();
        ensure(d.evictions == evictions, || {
            (at("evictions"), format!("{:?}; the decision log gives {evictions:?}", d.evictions))
        })?;
    }
    if let Some((k, d)) = diags.iter().enumerate().next_back() {
        let now = memory.composition();
        ensure(d.per_task == now, || {
            (format!("{path}[{k}].per_task"), format!("{:?}; the memory holds {now:?} by task", d.per_task))
        })?;
    }
    Ok(())
}

/// Bin edges of the `|a|` histograms, rad: [0, 0.005), [0.005, 0.01), ..., [0.2, inf).
pub const HISTOGRAM_EDGES: [f64; 7] = [0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2];

/// Fractions of `sorted` (ascending) in each bin of [`HISTOGRAM_EDGES`].
fn histogram(sorted: &[f64]) -> Vec<f64> {
    let n = sorted.len().max(1) as f64;
    (0..HISTOGRAM_EDGES.len())
        .map(|b| {
            let lo = sorted.partition_point(|&x| x < HISTOGRAM_EDGES[b]);
            let hi = HISTOGRAM_EDGES.get(b + 1).map_or(sorted.len(), |&e| sorted.partition_point(|&x| x < e));
            (hi - lo) as f64 / n
        })
        .collect()
}

/// `(sup_x |F_a(x) - F_b(x)|, sup_x (F_a(x) - F_b(x)))` of two ascending samples (the
/// two-sided and the one-sided Kolmogorov-Smirnov statistics); `None` if either is empty.
pub fn ks_statistic(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (mut i, mut j, mut d, mut above) = (0usize, 0usize, 0.0f64, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        let diff = i as f64 / a.len() as f64 - j as f64 / b.len() as f64;
        d = d.max(diff.abs());
        above = above.max(diff);
    }
    Some((d, above))
}

/// The diagnostics of `view` against `data`, `(task, its training data)` of the tasks offered
/// to it.
pub fn diagnose(view: &MemoryView, data: &[(usize, &dyn SampleSource)]) -> MemoryDiagnostics {
    let total: usize = data.iter().map(|(_, d)| d.n_samples()).sum();
    let all = || data.iter().flat_map(|(_, d)| (0..d.n_samples()).map(move |i| d.sample(i)));
    let thinned = |most: usize| {
        let stride = total.div_ceil(most.max(1)).max(1);
        all().step_by(stride).filter(|(s, a)| finite(s, *a)).collect::<Vec<_>>()
    };
    let sample = thinned(DATA_POINTS);
    let entries = &view.entries;

    let mut mem_a: Vec<f64> = entries.iter().map(|e| e.action.abs()).collect();
    let mut data_a: Vec<f64> = sample.iter().map(|(_, a)| a.abs()).collect();
    let abs_action = Quantiles::of(&mut mem_a);
    let data_abs_action = Quantiles::of(&mut data_a);
    let ks = ks_statistic(&mem_a, &data_a);
    let state = (0..5).map(|k| Quantiles::of(&mut entries.iter().map(|e| e.state[k]).collect())).collect();
    let data_state = (0..5).map(|k| Quantiles::of(&mut sample.iter().map(|(s, _)| s[k]).collect())).collect();

    let metric = Standardised::new(&view.scales);
    let coverage_p95 = (!entries.is_empty()).then(|| {
        let mut index = StateIndex::new(metric);
        index.extend(entries.iter().map(|e| (e.id, 0, e.state)));
        let mut d: Vec<f64> = thinned(COVERAGE_POINTS)
            .iter()
            .map(|(s, _)| {
                // A non-finite state is infinitely far (every distance NaN, ignored by a minimum).
                let finite = s.iter().all(|v| v.is_finite());
                let nearest = index.nearest(s, &Among::ALL, None).filter(|_| finite);
                nearest.map_or(f64::INFINITY, |n| n.dist).sqrt()
            })
            .collect();
        d.sort_by(f64::total_cmp);
        (!d.is_empty()).then(|| percentile(&d, 0.95))
    });

    let (label_bias, label_shrink) =
        if view.eta > 0.0 && !entries.is_empty() { label_bias(view, data, &metric) } else { (None, None) };

    let per_task = super::task_counts(entries);
    MemoryDiagnostics {
        size: entries.len(),
        capacity: view.capacity,
        per_task: per_task.into_iter().collect(),
        filled_at: view.filled_at,
        abs_action,
        data_abs_action,
        state,
        data_state,
        coverage_p95: coverage_p95.flatten(),
        label_bias,
        label_shrink,
        evictions: view.evictions,
        action_ks: ks.map(|k| k.0),
        action_ks_low: ks.map(|k| k.1),
        departs: view.warning.departs(ks),
        histogram: histogram(&mem_a),
        data_histogram: histogram(&data_a),
    }
}

/// `(mean (a_j - abar_j), mean (|a_j| - |abar_j|))` over the entries with a neighbour in their
/// task's data (see the module docs).
fn label_bias(
    view: &MemoryView,
    data: &[(usize, &dyn SampleSource)],
    metric: &Standardised,
) -> (Option<f64>, Option<f64>) {
    label_bias_indexing(view, data, metric, INDEXED_ASKS)
}

/// [`label_bias`] with tasks asked by at least `indexed_asks` sampled entries indexed.
fn label_bias_indexing(
    view: &MemoryView,
    data: &[(usize, &dyn SampleSource)],
    metric: &Standardised,
    indexed_asks: usize,
) -> (Option<f64>, Option<f64>) {
    // A task asked by many sampled entries gets an index of its finite samples (built when the
    // first of them asks), so each similar set costs a range query; a task asked by a few is
    // scanned, which is cheaper than building an index for them. Either finds the same set.
    let stride = view.entries.len().div_ceil(BIAS_ENTRIES).max(1);
    let mut asks: BTreeMap<usize, usize> = BTreeMap::new();
    for e in view.entries.iter().step_by(stride) {
        *asks.entry(e.task).or_default() += 1;
    }
    let mut indexes: Vec<(usize, StateIndex<Standardised>)> = Vec::new();
    label_bias_over(view, data, |e, d, similar| {
        if asks.get(&e.task).is_none_or(|&k| k < indexed_asks) {
            similar.extend((0..d.n_samples()).filter(|&i| {
                let (s, a) = d.sample(i);
                finite(&s, a) && metric.dist(&e.state, &s) <= view.eta
            }));
            return;
        }
        let at = indexes.iter().position(|(t, _)| *t == e.task).unwrap_or_else(|| {
            let mut index = StateIndex::new(*metric);
            index.extend((0..d.n_samples()).filter_map(|i| {
                let (s, a) = d.sample(i);
                finite(&s, a).then_some((i as u64, 0, s))
            }));
            indexes.push((e.task, index));
            indexes.len() - 1
        });
        indexes[at].1.within(&e.state, view.eta, |i, _| similar.push(i as usize));
    })
}

/// A task whose similar sets this many sampled entries ask for is indexed, not scanned
/// (building an index costs about as much as a dozen scans).
const INDEXED_ASKS: usize = 12;

/// The label bias with the similar set of an entry in its task's data found by `similar`
/// (the indices of its finite samples within eta, in any order): they are summed in data
/// order, so any way of finding them gives the same bits.
fn label_bias_over(
    view: &MemoryView,
    data: &[(usize, &dyn SampleSource)],
    mut similar: impl FnMut(&Entry, &dyn SampleSource, &mut Vec<usize>),
) -> (Option<f64>, Option<f64>) {
    let (mut bias, mut shrink, mut n) = (0.0, 0.0, 0usize);
    let stride = view.entries.len().div_ceil(BIAS_ENTRIES).max(1);
    let mut members: Vec<usize> = Vec::new();
    for e in view.entries.iter().step_by(stride) {
        let Some((_, d)) = data.iter().find(|(t, _)| *t == e.task) else { continue };
        members.clear();
        similar(e, *d, &mut members);
        members.sort_unstable();
        if members.is_empty() {
            continue;
        }
        let sum = members.iter().fold(0.0, |sum, &i| sum + d.sample(i).1);
        let mean = sum / members.len() as f64;
        bias += e.action - mean;
        shrink += e.action.abs() - mean.abs();
        n += 1;
    }
    if n == 0 { (None, None) } else { (Some(bias / n as f64), Some(shrink / n as f64)) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::memory::{Eval, MemoryConfig, MemoryFull, MemoryOffer};

    #[test]
    fn ks_statistic_by_hand() {
        assert_eq!(ks_statistic(&[1.0, 2.0], &[1.0, 2.0]), Some((0.0, 0.0)));
        assert_eq!(ks_statistic(&[0.0, 0.0], &[1.0, 1.0]), Some((1.0, 1.0)));
        assert_eq!(ks_statistic(&[1.0, 1.0], &[0.0, 0.0]), Some((1.0, 0.0)));
        // F_a jumps to 1/2 at 1, F_b is 1/4 there; at 2: 1 vs 1/4; at 3: 1 vs 3/4.
        assert_eq!(ks_statistic(&[1.0, 2.0], &[1.0, 3.0, 3.0, 4.0]), Some((0.75, 0.75)));
        assert_eq!(ks_statistic(&[], &[1.0]), None);
    }

    #[test]
    fn quantiles_and_histogram_by_hand() {
        let mut v: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        v.push(f64::NAN);
        let q = Quantiles::of(&mut v);
        assert_eq!((q.p10, q.p50, q.p90, q.max), (1.0, 5.0, 9.0, 10.0));
        let h = histogram(&[0.0, 0.004, 0.007, 0.03, 0.3]);
        assert_eq!(h, vec![0.4, 0.2, 0.0, 0.2, 0.0, 0.0, 0.2]);
    }

    /// Tasks of a car that drives straight half the time and corners the other half: |a| is
    /// spread over [0, 0.3] and tied to the lateral state, as in driving data.
    fn driving_tasks(n_tasks: usize, per_task: usize) -> Vec<Vec<(State, f64)>> {
        (0..n_tasks)
            .map(|k| {
                (0..per_task)
                    .map(|i| {
                        let t = (i as f64 + 0.37 * k as f64) * 0.05;
                        let y = 0.4 * (t * 0.7).sin().max(0.0) * (1.0 + 0.1 * k as f64);
                        let state = [2.0, y, 5.0 + 0.5 * k as f64 + 0.01 * (t * 3.1).cos(), 0.1 * y, 0.3 * y];
                        (state, 0.75 * y)
                    })
                    .collect()
            })
            .collect()
    }

    fn run(full: MemoryFull) -> (EpisodicMemory, Vec<MemoryDiagnostics>) {
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let mut m = EpisodicMemory::new(MemoryConfig {
            capacity: 40,
            selection: Selection::Evaluated { eta: 0.0005, scales, full, offer: MemoryOffer::default() },
            eval: Eval::SteeringEffort,
            seed: 5,
        })
        .unwrap();
        let tasks = driving_tasks(16, 1500);
        let mut diags = Vec::new();
        for (k, t) in tasks.iter().enumerate() {
            m.offer_task(k, t);
            let data: Vec<(usize, &dyn SampleSource)> =
                tasks[..=k].iter().enumerate().map(|(j, t)| (j, t as &dyn SampleSource)).collect();
            diags.push(diagnose(&MemoryView::of(&m, &scales), &data));
        }
        (m, diags)
    }

    /// The label bias found through each task's index (every task indexed, the default mix, none)
    /// is the one a scan of the task finds, bit for bit (and not trivially zero).
    #[test]
    fn the_indexed_label_bias_is_the_scanned_one() {
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let (m, _) = run(MemoryFull::Coverage);
        let tasks = driving_tasks(16, 1500);
        let data: Vec<(usize, &dyn SampleSource)> =
            tasks.iter().enumerate().map(|(j, t)| (j, t as &dyn SampleSource)).collect();
        let view = MemoryView::of(&m, &scales);
        let metric = Standardised::new(&scales);
        let scanned = label_bias_over(&view, &data, |e, d, similar| {
            similar.extend((0..d.n_samples()).filter(|&i| {
                let (s, a) = d.sample(i);
                finite(&s, a) && metric.dist(&e.state, &s) <= view.eta
            }))
        });
        let bits = |(a, b): (Option<f64>, Option<f64>)| (a.map(f64::to_bits), b.map(f64::to_bits));
        let indexed = label_bias_indexing(&view, &data, &metric, 0);
        assert_eq!(bits(indexed), bits(scanned));
        assert_eq!(bits(label_bias(&view, &data, &metric)), bits(scanned));
        assert_eq!(bits(label_bias_indexing(&view, &data, &metric, usize::MAX)), bits(scanned));
        assert!(indexed.0.is_some_and(|b| b != 0.0), "{indexed:?}");
    }

    /// The earlier rule: `highest-eval` with EVAL = a^2 ratchets the memory towards zero
    /// steering, and the diagnostics say so (|a| quantiles, KS statistic, `departs`). (On real
    /// driving data the balanced rule does not depart: README, "The evaluated memory's rules".)
    #[test]
    fn a_ratcheting_memory_is_flagged() {
        let (m, ratchet) = run(MemoryFull::HighestEval);
        let last = ratchet.last().unwrap();
        assert_eq!(last.size, 40);
        assert!(last.filled_at.is_some_and(|t| t < 10), "{:?}", last.filled_at);
        assert!(last.evictions.capacity > 0, "{:?}", last.evictions);
        assert!(
            last.abs_action.p90 < 0.5 * last.data_abs_action.p90,
            "{:?} {:?}",
            last.abs_action,
            last.data_abs_action
        );
        assert!(last.departs && last.action_ks_low.unwrap() > DEPARTS_KS, "{:?}", last.action_ks_low);
        assert!(m.validate(&[1500; 16], &(0..16).collect::<Vec<_>>(), "m").is_ok());
    }

    /// The two rules of `learner.memory_warning` on KS statistics by hand: a memory that holds
    /// less straight driving than its data (two-sided 0.4, memory < data 0.01, as the coverage
    /// memory of `paper-strict`) warns only under `either`; a ratcheting one (0.5, 0.5) under
    /// both; a faithful one (0.03, 0.02) under neither.
    #[test]
    fn the_warning_rule_decides_which_departure_warns() {
        use MemoryWarning::{Either, LessSteering};
        let spread = Some((0.4, 0.01));
        assert!(!LessSteering.departs(spread) && Either.departs(spread));
        assert!(LessSteering.departs(Some((0.5, 0.5))) && Either.departs(Some((0.5, 0.5))));
        assert!(!LessSteering.departs(Some((0.03, 0.02))) && !Either.departs(Some((0.03, 0.02))));
        assert!(!Either.departs(None));
        // Through the diagnostics: the ratcheting memory's view under either rule.
        let (m, _) = run(MemoryFull::HighestEval);
        let tasks = driving_tasks(16, 1500);
        let data: Vec<(usize, &dyn SampleSource)> =
            tasks.iter().enumerate().map(|(j, t)| (j, t as &dyn SampleSource)).collect();
        let scales = [2.0, 0.5, 10.0, 0.5, 0.5];
        let d = diagnose(&MemoryView::with_warning(&m, &scales, Either), &data);
        let ks = d.action_ks.zip(d.action_ks_low);
        assert_eq!(d.departs, Either.departs(ks));
        assert_eq!(diagnose(&MemoryView::of(&m, &scales), &data).departs, LessSteering.departs(ks));
        assert!(d.departs, "{ks:?}");
    }
}
