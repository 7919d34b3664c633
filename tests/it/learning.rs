//! The continual learner end to end on `scenarios/quick.toml` (the continual-learning protocol).

use lpt_collect::task_files::{read_stream, write_stream};
use lpt_collect::tasks::collect;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_study::experiment::{results_json, run_method};

fn quick() -> World {
    World::new(Scenario::quick()).unwrap()
}

#[test]
fn parallel_and_serial_collection_are_identical_and_files_round_trip() {
    let w = quick();
    let par = collect(&w, true);
    let ser = collect(&w, false);
    assert_eq!(par, ser);
    assert!(par.tasks.len() >= 4, "quick scenario keeps {} tasks", par.tasks.len());
    let dir = std::env::temp_dir().join(format!("lpt-tasks-{}", std::process::id()));
    write_stream(&dir, &par).unwrap();
    let back = read_stream(&dir).unwrap();
    assert_eq!(back, par, "reading a collection back gives the same bits");
    // A tasks.json that disagrees with its CSV files, or holds a non-finite speed, is refused
    // with the JSON path of the field.
    let json = std::fs::read_to_string(dir.join("tasks.json")).unwrap();
    let t0 = &par.tasks[0];
    let n = t0.train.len() + t0.test.len();
    for (from, to, needle) in [
        (
            format!("\"train\": {}", t0.train.len()),
            "\"train\": 99999999999".to_string(),
            "[0].train: says 99999999999, task_",
        ),
        (format!("\"samples\": {n}"), "\"samples\": 1".to_string(), "[0].samples: says 1"),
        (
            format!("\"speed\": {:?}", par.runs[0].spec.speed),
            "\"speed\": -1e308".to_string(),
            "[0].speed: -1e308",
        ),
    ] {
        assert!(json.contains(&from), "{from}");
        std::fs::write(dir.join("tasks.json"), json.replacen(&from, &to, 1)).unwrap();
        let e = format!("{:#}", read_stream(&dir).unwrap_err());
        assert!(e.contains("tasks.json") && e.contains(needle), "{e}");
    }
    // Found by tests/generated_tasks.rs: a changed run id names its tasks.json entry (it used
    // to name only a missing CSV file), and a bad CSV cell names line, column and field.
    std::fs::write(dir.join("tasks.json"), json.replacen("\"id\": 0", "\"id\": 4294967296", 1)).unwrap();
    let e = format!("{:#}", read_stream(&dir).unwrap_err());
    assert!(e.contains("tasks.json: [0].id: 4294967296") && e.contains("cannot read"), "{e}");
    std::fs::write(dir.join("tasks.json"), &json).unwrap();
    let csv_path = dir.join("task_000_train.csv");
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let first_row = csv.lines().nth(1).unwrap();
    let (x_ref, rest) = first_row.split_once(',').unwrap();
    let broken = format!("{x_ref},nan,{}", rest.split_once(',').unwrap().1);
    std::fs::write(&csv_path, csv.replacen(first_row, &broken, 1)).unwrap();
    let e = format!("{:#}", read_stream(&dir).unwrap_err());
    let place = format!("task_000_train.csv:2:{}: field `y_ref`: `nan`", x_ref.len() + 2);
    assert!(e.contains("[0].id: 0") && e.contains(&place), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_paper_methods_learn_policies_that_complete_the_test_episode() {
    let w = quick();
    let stream = collect(&w, true);
    for m in [Method::Naive, Method::Agem, Method::AgemMe] {
        let (r, learner, _) = run_method(&w, &stream.tasks, m, w.scenario.seed, &|_| {});
        let t = stream.tasks.len();
        assert_eq!(r.b.len(), t);
        assert_eq!(learner.learned, t);
        let last = &r.closed_loop.last().unwrap().metrics;
        assert!(last.completed, "{}: {:?}", m.name(), last.failure);
        // Learning works: the final average test MSE is far below the untrained scale (0.2 rad)^2.
        let b_final = r.b.average_mse(t - 1);
        assert!(b_final < 1e-3, "{}: B = {b_final}", m.name());
        if m.uses_memory() {
            assert!(r.memory_size.last().copied().unwrap() > 0);
        }
    }
}

#[test]
fn same_seed_gives_bit_identical_results_json() {
    let w = quick();
    let run = || {
        let stream = collect(&w, true);
        let results: Vec<_> = [Method::Naive, Method::AgemMe]
            .iter()
            .map(|m| run_method(&w, &stream.tasks, *m, w.scenario.seed, &|_| {}).0)
            .collect();
        serde_json::to_string(&results_json("quick", w.scenario.seed, &results, &[])).unwrap()
    };
    assert_eq!(run(), run());
}
