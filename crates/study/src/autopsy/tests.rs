use super::*;
use lpt_collect::tasks::{TaskStream, drive_run, plan};
use lpt_learn::learner::Learner;
use lpt_learn::strategy::Method;
use lpt_sim::episode::{Episode, EpisodeSpec};

fn known(after_task: usize, known: Option<bool>) -> Knowledge {
    Knowledge { after_task, samples: 4, mse: known.map(|_| 1.0), fresh: 1.0, known }
}

fn ex(max_demand: f64, onset: bool, mpc_distance: Option<f64>) -> Excursion {
    Excursion { max_demand, onset, mpc_distance, reference: 0.1 }
}

#[test]
fn verdict_rules_apply_in_their_order() {
    let s = AutopsySettings::default();
    let taught_then_lost =
        [known(1, None), known(2, Some(true)), known(3, Some(true)), known(4, Some(false))];
    // The tyres first, whatever the rest says.
    assert_eq!(verdict(&s, &ex(1.2, false, Some(9.0)), &taught_then_lost).0, Verdict::BeyondTheTyres);
    // Then experience: never inside it, or the MPC's own drive outside it (2 x 0.1 = 0.2).
    assert_eq!(verdict(&s, &ex(0.9, false, None), &taught_then_lost).0, Verdict::OutsideExperience);
    assert_eq!(verdict(&s, &ex(0.9, true, Some(0.21)), &taught_then_lost).0, Verdict::OutsideExperience);
    // Inside experience: knew it after tasks 2 and 3, lost it learning task 4.
    for mpc in [None, Some(0.19)] {
        assert_eq!(
            verdict(&s, &ex(0.9, true, mpc), &taught_then_lost).0,
            Verdict::Forgotten { after_task: 4, taught_by: 2 }
        );
    }
    // Known, lost, relearned, lost again: the last loss counts, the first teacher too.
    let twice = [known(1, Some(true)), known(2, Some(false)), known(3, Some(true)), known(4, Some(false))];
    assert_eq!(
        verdict(&s, &ex(0.0, true, None), &twice).0,
        Verdict::Forgotten { after_task: 4, taught_by: 1 }
    );
    let never = [known(1, None), known(2, Some(false)), known(3, Some(false))];
    assert_eq!(verdict(&s, &ex(0.0, true, None), &never).0, Verdict::NeverLearned);
    let kept = [known(1, Some(false)), known(2, Some(true))];
    assert_eq!(verdict(&s, &ex(0.0, true, None), &kept).0, Verdict::Compounding);
    assert_eq!(Verdict::Forgotten { after_task: 4, taught_by: 2 }.to_string(), "forgotten after task 4");
}

/// The excursion starts after the last settled stretch: a weave through experience does not
/// end it.
#[test]
fn the_excursion_starts_after_the_last_settled_stretch() {
    let at = |s: &str| s.chars().map(|c| c == 'i').collect::<Vec<bool>>();
    // Settled for 4 steps, out, a moment back in (2 < 3), out to the end.
    assert_eq!(excursion(&at("iiiiooioo"), 3), (Some(3), Some(4)));
    // The same moment with settle 1 is a stretch of its own.
    assert_eq!(excursion(&at("iiiiooioo"), 1), (Some(6), Some(7)));
    // Inside at the end, settled: no excursion.
    assert_eq!(excursion(&at("ooiii"), 3), (Some(4), None));
    // Never settled: no onset.
    assert_eq!(excursion(&at("oioio"), 2), (None, Some(0)));
    assert_eq!(excursion(&[], 2), (None, None));
}

#[test]
fn the_critical_step_is_the_failure_or_the_peak() {
    let mut w = world();
    let mut mpc = w.baseline("mpc").unwrap();
    let base = w.drive(w.evaluation_spec(), mpc.as_mut()).unwrap().trace()[0];
    w.scenario.seed += 1;
    let row = |e_y: f64| TraceRow { e_y, ..base };
    let trace = [row(0.1), row(-0.4), row(0.4), row(0.2)];
    assert_eq!(critical_step(&trace, true), Some(3));
    assert_eq!(critical_step(&trace, false), Some(1), "the first of equal peaks");
    assert_eq!(critical_step(&[], false), None);
}

/// The quick scenario's world.
fn world() -> World {
    World::new(lpt_scenario::Scenario::quick()).unwrap()
}

/// The experience of one collection run (the scenario's excitation) on `section` at `speed`.
fn task(world: &World, index: usize, section: &str, speed: f64) -> Task {
    let mut spec = plan(world).into_iter().next().unwrap();
    spec.section = section.into();
    spec.speed = speed;
    spec.profile = "constant".into();
    let mut stream = TaskStream::new();
    stream.push_run(world, spec.clone(), drive_run(world, &spec));
    let mut t = stream.tasks.pop().expect("the run completes");
    t.index = index;
    t
}

/// The policies of a naive learner after each of `tasks`, each task learned for 40 epochs
/// (the quick scenario's 5 leave the curve entries underfitted).
fn policies(world: &World, tasks: &[Task]) -> Vec<Policy> {
    let cfg = lpt_learn::config::LearnerConfig { epochs: 40, ..world.scenario.learner.clone() };
    let mut learner = Learner::new(Method::Naive, &cfg, 3);
    (0..tasks.len())
        .map(|k| {
            learner.learn_task(tasks, k);
            learner.policy.clone()
        })
        .collect()
}

/// The autopsy of the last policy's drive on S1 at `speed`.
fn autopsy_on_s1(world: &World, tasks: &[Task], policies: &[Policy], speed: f64) -> (Autopsy, Episode) {
    let mut ctrl = crate::experiment::controller_of(world, Method::Naive, policies.last().unwrap());
    let spec = EpisodeSpec::constant("S1", speed);
    let episode = world.drive(spec.clone(), &mut ctrl).unwrap();
    let failure = episode.metrics().failure;
    let drive = Drive {
        world,
        road: episode.road(),
        trace: episode.trace(),
        spec,
        failure,
        lookahead: world.scenario.tasks.lookahead,
    };
    let learning = Learning { tasks, policies, memory: None };
    let a = examine(&drive, &learning, &AutopsySettings::default()).unwrap();
    (a, episode)
}

/// A policy that learned S1 at 6 m/s only, driven at 10 m/s: every state of the window is
/// 4 m/s (0.4 feature scales) from anything it saw.
#[test]
fn a_state_never_seen_is_outside_experience() {
    let w = world();
    let tasks = [task(&w, 0, "S1", 6.0)];
    let p = policies(&w, &tasks);
    let (a, _) = autopsy_on_s1(&w, &tasks, &p, 10.0);
    println!("{}", to_text(&a, "never seen"));
    assert_eq!(a.verdict, Verdict::OutsideExperience, "{}", a.because);
    assert_eq!(a.onset, None, "never inside experience");
    assert!(a.window[0].train.as_ref().unwrap().distance > 0.3);
}

/// Trained on S1 at 10 m/s, then on the same states with the opposite labels (contrary data):
/// the first policy knew the neighbourhood of the onset, the second lost it.
#[test]
fn contrary_data_is_forgetting() {
    let w = world();
    let first = task(&w, 0, "S1", 10.0);
    let flip =
        |d: &Dataset| Dataset::new(d.samples.iter().map(|s| Sample { action: -s.action, ..*s }).collect());
    let contrary =
        Task { index: 1, run: first.run.clone(), train: flip(&first.train), test: flip(&first.test) };
    let tasks = [first, contrary];
    let p = policies(&w, &tasks);
    let (a, _) = autopsy_on_s1(&w, &tasks, &p, 10.0);
    println!("{}", to_text(&a, "contrary"));
    assert_eq!(a.verdict, Verdict::Forgotten { after_task: 2, taught_by: 1 }, "{}", a.because);
    assert_eq!(a.knowledge[0].known, Some(true));
}

/// Learned on S1 at 10 m/s, driven there on a road of a fifth of the friction: its first curve
/// asks more lateral acceleration than the tyres have.
#[test]
fn a_road_beyond_the_grip_is_beyond_the_tyres() {
    let w = world();
    let tasks = [task(&w, 0, "S1", 10.0)];
    let p = policies(&w, &tasks);
    let mut icy = lpt_scenario::Scenario::quick();
    icy.road.friction = Some(0.2);
    let icy = World::new(icy).unwrap();
    let (a, episode) = autopsy_on_s1(&icy, &tasks, &p, 10.0);
    println!("{}", to_text(&a, "beyond the tyres"));
    assert!(!episode.metrics().completed, "friction 0.2 at 10 m/s must fail");
    assert_eq!(a.verdict, Verdict::BeyondTheTyres, "{}", a.because);
}

/// Labels biased by 5 mrad: the policy learns the bias and drifts off the line slowly, every
/// step near what it learned and fitting it.
#[test]
fn a_slow_drift_is_compounding() {
    let w = world();
    let mut t = task(&w, 0, "S1", 10.0);
    for s in t.train.samples.iter_mut().chain(t.test.samples.iter_mut()) {
        s.action += 0.005;
    }
    let tasks = [t];
    let p = policies(&w, &tasks);
    let (a, _) = autopsy_on_s1(&w, &tasks, &p, 10.0);
    println!("{}", to_text(&a, "drift"));
    assert_eq!(a.verdict, Verdict::Compounding, "{}", a.because);
}

/// The MPC's counterfactual from a trace the MPC drove is the MPC's own command, step by step.
#[test]
fn the_counterfactual_of_an_mpc_drive_is_its_own_command() {
    let w = world();
    let mut mpc = w.baseline("mpc").unwrap();
    let episode = w.drive(w.evaluation_spec(), mpc.as_mut()).unwrap();
    let trace = episode.trace();
    let replay = counterfactual(&w, episode.road(), trace, trace.len() - 1).unwrap();
    for (r, c) in trace.iter().zip(&replay) {
        assert_eq!(commanded(r), *c, "t {}", r.t);
    }
}
