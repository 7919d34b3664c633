//! An EVAL written outside `src/learn/`: the evaluated memory takes any [`Evaluator`] (README,
//! "Adding a method"). Adding it to the built-ins is this file's type in
//! `src/learn/memory/eval/` plus its line in `Eval::evaluator`.

use lpt_learn::memory::{
    Decision, EpisodicMemory, Eval, EvalContext, Evaluator, MemoryConfig, MemoryFull, MemoryOffer, PointEval,
    RejectReason, Selection, State,
};

/// Prefer the faster sample: `EVAL(s, a) = -vx`.
struct Fastest;

impl PointEval for Fastest {
    fn eval(&self, state: &State, _action: f64) -> f64 {
        -state[2]
    }
}

/// A task-level evaluator: the rank of the sample's |a| within its task (0 = smallest).
struct AbsRank;

impl Evaluator for AbsRank {
    fn score_task(&self, samples: &[(State, f64)], _ctx: &EvalContext) -> Vec<f64> {
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.sort_by(|&i, &j| samples[i].1.abs().total_cmp(&samples[j].1.abs()));
        let mut rank = vec![0.0; samples.len()];
        for (r, &i) in order.iter().enumerate() {
            rank[i] = r as f64;
        }
        rank
    }
}

fn memory(full: MemoryFull) -> EpisodicMemory {
    let selection = Selection::Evaluated { eta: 0.01, scales: [1.0; 5], full, offer: MemoryOffer::default() };
    EpisodicMemory::new(MemoryConfig { capacity: 10, selection, eval: Eval::Zero, seed: 1 }).unwrap()
}

#[test]
fn a_custom_point_eval_decides_eq_9() {
    let mut m = memory(MemoryFull::HighestEval);
    // Two similar samples (0.05 apart): the faster one stays, whichever comes first.
    let data = vec![([0.0, 0.0, 5.0, 0.0, 0.0], 0.1), ([0.0, 0.0, 5.05, 0.0, 0.0], 0.2)];
    m.offer_task_with(0, &data, &Fastest);
    assert_eq!(m.len(), 1);
    assert_eq!(m.entry(0).state[2], 5.05);
    assert_eq!(m.entry(0).eval, -5.05);
    let slower = vec![([0.0, 0.0, 5.02, 0.0, 0.0], 0.0)];
    m.offer_task_with(1, &slower, &Fastest);
    let u = m.last_update().unwrap();
    assert!(matches!(&u.decisions[0], Decision::Rejected { reason: RejectReason::Dominated { .. }, .. }));
}

#[test]
fn a_custom_task_evaluator_sees_the_whole_task() {
    let mut m = memory(MemoryFull::Balanced);
    let data = vec![([0.0; 5], 0.3), ([0.05, 0.0, 0.0, 0.0, 0.0], -0.1), ([9.0, 0.0, 0.0, 0.0, 0.0], 0.2)];
    m.offer_task_with(0, &data, &AbsRank);
    // The first two are similar: the smaller |a| (rank 0) wins; the far one enters with rank 1.
    let kept: Vec<(f64, f64)> = m.entries().iter().map(|e| (e.action, e.eval)).collect();
    assert_eq!(kept, vec![(-0.1, 0.0), (0.2, 1.0)]);
}
