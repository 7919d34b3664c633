//! EVALs and a full-memory rule written outside `lpt-learn`: the evaluated memory takes any
//! [`Evaluator`], and one registered under a name is chosen in a scenario like a built-in one
//! (docs/learner.md, "Adding a method").

use lpt_learn::memory::full::{FullContext, FullDecision, FullRule, Novel};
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

/// A full rule that keeps what it has: every novel sample is rejected once the memory is full.
struct KeepAll;

impl FullRule for KeepAll {
    fn decide(&self, _ctx: &mut FullContext<'_>, _novel: &Novel) -> FullDecision {
        FullDecision::Reject(RejectReason::Full { highest: None })
    }
}

/// The quick scenario with `rules` (evaluated-memory settings) at the top of `[learner]`.
fn quick_with(rules: &str) -> String {
    assert!(
        !lpt_scenario::QUICK_TOML.contains("memory_full")
            && !lpt_scenario::QUICK_TOML.contains("memory_eval")
    );
    lpt_scenario::QUICK_TOML.replace("[learner]\n", &format!("[learner]\n{rules}\n"))
}

#[test]
fn registered_rules_are_named_in_a_scenario_and_saved_by_name() {
    let eval = lpt_learn::memory::eval::register("fastest-test", &Fastest).unwrap();
    let full = lpt_learn::memory::full::register("keep-all-test", &KeepAll).unwrap();
    assert_eq!(lpt_learn::memory::eval::register("fastest-test", &Fastest).unwrap(), eval);
    let refused = lpt_learn::memory::full::register("coverage", &KeepAll).unwrap_err();
    assert!(refused.contains("built in"), "{refused}");
    let rules = "memory_full = { custom = \"keep-all-test\" }\nmemory_eval = { custom = \"fastest-test\" }";
    let s = lpt_scenario::Scenario::from_toml_str(&quick_with(rules), "quick+rules.toml").unwrap();
    assert_eq!((s.learner.memory_full, s.learner.memory_eval), (full, eval));
    assert_eq!((full.name(), eval.name()), ("keep-all-test", "fastest-test"));
    let json = serde_json::to_value(&s.learner).unwrap();
    assert_eq!(json["memory_full"], serde_json::json!({ "custom": "keep-all-test" }));
    let back: lpt_learn::config::LearnerConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, s.learner);
    // The memory decides by them: the faster sample stays, and a full memory keeps all it has.
    let selection = Selection::Evaluated { eta: 0.01, scales: [1.0; 5], full, offer: MemoryOffer::default() };
    let mut m = EpisodicMemory::new(MemoryConfig { capacity: 1, selection, eval, seed: 1 }).unwrap();
    let data = vec![([0.0, 0.0, 5.0, 0.0, 0.0], 0.1), ([0.0, 0.0, 5.05, 0.0, 0.0], 0.2)];
    m.offer_task_with(0, &data, &eval);
    assert_eq!(m.entry(0).state[2], 5.05);
    m.offer_task_with(1, &vec![([9.0, 0.0, 0.0, 0.0, 0.0], 0.0)], &eval);
    let u = m.last_update().unwrap();
    assert!(matches!(&u.decisions[0], Decision::Rejected { reason: RejectReason::Full { .. }, .. }));
    // A name nobody registered is refused where it is written.
    let unknown = "memory_full = { custom = \"nobody\" }";
    let err = lpt_scenario::Scenario::from_toml_str(&quick_with(unknown), "q.toml").unwrap_err().to_string();
    assert!(err.contains("learner.memory_full") && err.contains("not registered"), "{err}");
}
