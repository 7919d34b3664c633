//! Running workbench scripts in tests: a tiny scenario (the quick road with short sections, a
//! small network, coarse control) on which a whole shipped script runs in tens of
//! milliseconds, and a runner that keeps every save and load inside a test's folder.

use lpt_scenario::world::World;
use lpt_scenario::{QUICK_TOML, Scenario};
use lpt_workbench::{Command, Script, ScriptFailure, Workbench};
use std::path::Path;
use std::sync::OnceLock;

/// The quick scenario cut down: sections of 60-70 m, a 5-8-8-1 network trained one epoch,
/// a 10-step MPC at 20 Hz, a coarser road table. Same section names, methods and four runs.
pub fn tiny_scenario() -> Scenario {
    let mut text = QUICK_TOML.to_string();
    for (from, to) in [
        ("end = 320.0", "end = 60.0"),
        ("end = 775.0", "end = 400.0"),
        ("end = 1222.0", "end = 850.0"),
        ("hidden = [64, 64]", "hidden = [8, 8]"),
        ("epochs = 5", "epochs = 1"),
        ("horizon = 20", "horizon = 10"),
        ("control_period = 0.02", "control_period = 0.05"),
        ("sample_step = 0.1", "sample_step = 0.5"),
    ] {
        assert!(text.contains(from), "quick.toml has `{from}`");
        text = text.replacen(from, to, 1);
    }
    Scenario::from_toml_str(&text, "tiny.toml").expect("the tiny scenario is valid")
}

/// `script` with every save and load path moved into `dir` (a file name made of the path's
/// letters), so a mutated path cannot write outside the test's folder.
pub fn confined(mut script: Script, dir: &Path) -> Script {
    for (_, c) in &mut script.commands {
        if let Command::Save(p) | Command::Load(p) = c {
            let name: String = p.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
            *p = dir.join(format!("{name}.json")).display().to_string();
        }
    }
    script
}

/// A fresh workbench on the tiny scenario (its road is built once per test process).
pub fn tiny_workbench() -> Workbench {
    static WORLD: OnceLock<World> = OnceLock::new();
    let world = WORLD.get_or_init(|| World::new(tiny_scenario()).expect("tiny world"));
    Workbench::new(world.clone()).expect("tiny workbench")
}

/// Run a script on a fresh tiny workbench as `lpt run` does (to the first failure), saves
/// confined to `dir`.
pub fn run_tiny(script: Script, dir: &Path) -> (Workbench, Result<(), ScriptFailure>) {
    let mut wb = tiny_workbench();
    let r = confined(script, dir).run(&mut wb, None, |_| Ok(()));
    (wb, r)
}

/// Run every command of a script on a fresh tiny workbench, going on after a failure (so the
/// later commands run too, in whatever state the failures left); the failures, in order.
pub fn run_tiny_every_line(script: Script, dir: &Path) -> Vec<ScriptFailure> {
    let mut wb = tiny_workbench();
    let script = confined(script, dir);
    let mut failures = Vec::new();
    for c in script.commands {
        let one = Script { name: script.name.clone(), commands: vec![c] };
        if let Err(f) = one.run(&mut wb, None, |_| Ok(())) {
            failures.push(f);
        }
    }
    failures
}
