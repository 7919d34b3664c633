//! Realistic data for benchmarks, tests and screenshots: the quick scenario's road, real MPC
//! and PP episodes on S1, plus a synthetic stream, learning curves and a filled memory (seeded,
//! so renders are reproducible).

use super::view_model::{Job, MethodSeries, Overlay, TaskRow, TaskStatus, ViewModel};
use lpt_learn::memory::{EpisodicMemory, Eval, MemoryConfig, Selection, State};
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_sim::episode::{EpisodeSpec, TraceRow};
use lpt_sim::road::Road;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Owned data a [`ViewModel`] can borrow.
pub struct DemoData {
    pub scenario: String,
    pub road: Road,
    pub section_range: [f64; 2],
    /// MPC on S1 at 10 m/s (the active controller).
    pub mpc: Vec<TraceRow>,
    /// Pure pursuit on the same episode.
    pub pp: Vec<TraceRow>,
    pub runs: Vec<TaskRow>,
    pub methods: Vec<MethodSeries>,
    pub memory: EpisodicMemory,
    /// Tasks learned.
    pub learned: usize,
}

impl DemoData {
    /// `n_tasks` tasks (plus a dropped run after every six), `learned` of them learned by
    /// three methods, and a memory of `n_tasks * per_task` entries.
    pub fn new(n_tasks: usize, learned: usize, per_task: usize) -> DemoData {
        let world = World::new(Scenario::quick()).expect("quick scenario builds");
        let spec = EpisodeSpec::constant("S1", 10.0);
        let drive = |name: &str| {
            let mut c = world.baseline(name).expect("baseline exists");
            world.drive(spec.clone(), c.as_mut()).expect("S1 exists").trace().to_vec()
        };
        let (mpc, pp) = (drive("mpc"), drive("pp"));
        let s1 = world.road.section("S1").expect("S1 exists");
        let section_range = [s1.start, s1.end];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut runs = Vec::new();
        let mut task = 0;
        let mut run = 0;
        while task < n_tasks {
            let label = format!(
                "S{}@{} {}",
                2 + run % 2,
                [6.0, 7.5, 9.0][run % 3],
                ["constant", "sine:1:60"][run % 2]
            );
            if run % 7 == 6 {
                runs.push(TaskRow {
                    status: TaskStatus::Dropped("lateral error 2.1 m > 2 m".into()),
                    ..TaskRow::planned(run, label)
                });
                run += 1;
                continue;
            }
            let status = if task < learned { TaskStatus::Learned } else { TaskStatus::Kept };
            runs.push(TaskRow {
                run,
                task: Some(task),
                label,
                status,
                train: 800 + rng.random_range(0..200),
                test: 200 + rng.random_range(0..50),
                phase: None,
            });
            task += 1;
            run += 1;
        }
        let methods = ["naive", "agem", "agem-me"]
            .iter()
            .enumerate()
            .map(|(m, name)| {
                let b: Vec<f64> = (0..learned)
                    .map(|k| {
                        1e-3 * (1.0 + 3.0 / (1.0 + m as f64)) * (0.5 + (k as f64 * 0.7).sin().abs())
                            / (1.0 + 0.1 * k as f64)
                    })
                    .collect();
                let max_abs_ey: Vec<f64> = (0..learned)
                    .map(|k| 0.15 + 0.4 / (1.0 + m as f64) * (1.0 + (k as f64).cos()) / 2.0)
                    .collect();
                let completed = max_abs_ey.iter().map(|e| *e < 0.5).collect();
                MethodSeries { name: name.to_string(), b, max_abs_ey, completed }
            })
            .collect();
        let capacity = (n_tasks * per_task).max(1);
        let mut memory = EpisodicMemory::new(MemoryConfig {
            capacity,
            selection: Selection::Random { per_task },
            eval: Eval::SteeringEffort,
            seed: 5,
        })
        .expect("valid memory config");
        for t in 0..task {
            let speed = [6.0, 7.5, 9.0][t % 3];
            let data: Vec<(State, f64)> = (0..per_task * 2)
                .map(|_| {
                    let y = rng.random_range(-0.6..0.6);
                    let state = [
                        2.0 + rng.random_range(-0.1..0.1),
                        y,
                        speed + rng.random_range(-0.3..0.3),
                        rng.random_range(-0.2..0.2),
                        rng.random_range(-0.3..0.3),
                    ];
                    (state, 0.4 * y + rng.random_range(-0.02..0.02))
                })
                .collect();
            memory.offer_task(t, data.as_slice());
        }
        DemoData {
            scenario: world.scenario.name.clone(),
            road: (*world.road).clone(),
            section_range,
            mpc,
            pp,
            runs,
            methods,
            memory,
            learned: learned.min(task),
        }
    }

    /// The view halfway through the MPC episode, `agem-me` selected, a learning job running.
    pub fn view_model(&self) -> ViewModel<'_> {
        let half = &self.mpc[..self.mpc.len() / 2];
        ViewModel {
            scenario: self.scenario.clone(),
            method: "agem-me".into(),
            controller: "mpc".into(),
            selected_controller: "mpc".into(),
            episode_where: Some("S1@10".into()),
            plant: None,
            tasks_learned: self.learned,
            tasks_total: self.runs.iter().filter(|r| r.task.is_some()).count(),
            sim_time: half.last().map_or(0.0, |r| r.t),
            playing: true,
            job: Some(Job {
                elapsed_s: Some(21),
                remaining_s: Some(26),
                ..Job::new(format!("learning task {}", self.learned), Some(0.45))
            }),
            message: "collected task 3".into(),
            road: Some(&self.road),
            section_range: Some(self.section_range),
            trace: half,
            overlays: vec![
                Overlay { name: "pp", trace: &self.pp },
                Overlay { name: "mpc", trace: &self.mpc },
            ],
            vehicle: None,
            preview: None,
            runs: self.runs.clone(),
            methods: self.methods.clone(),
            further_tests: Vec::new(),
            memory: Some(&self.memory),
            memory_diagnostics: None,
            episode_states: Default::default(),
            results: Vec::new(),
            autopsy: None,
        }
    }
}
