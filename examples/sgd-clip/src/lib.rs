//! `sgd-clip`, a continual-learning method defined outside `lpt`: the plain gradient with
//! its norm clipped. It reads its setting from its own table in the scenario,
//!
//! ```toml
//! [learner.method_settings.sgd-clip]
//! clip = 0.5    # the largest gradient norm (scaled units); optional, default 1
//! ```
//!
//! and keeps a state across tasks (the tasks it learned and the steps it clipped), saved with
//! the learner and checked when a save is loaded.

use lpt_base::settings::Checker;
use lpt_collect::tasks::Task;
use lpt_learn::strategies::{Context, Info, Strategy};
use lpt_learn::strategy::{Method, register};
use serde_json::json;

/// g <- g min(1, c / ||g||), c = `clip` (default 1): a step never moves the weights further
/// than `clip` would, whatever one minibatch says.
pub struct SgdClip;

/// The clipping norm of `settings` (`clip`, default 1).
fn clip_of(settings: Option<&toml::Table>) -> f64 {
    settings.and_then(|t| t.get("clip")).and_then(toml::Value::as_float).unwrap_or(1.0)
}

impl Strategy for SgdClip {
    fn info(&self) -> Info {
        Info { name: "sgd-clip", paper_label: "SGD-clip", relative_cost: 2 }
    }

    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        let loss = ctx.gradient_of_scratch(false);
        let clip = clip_of(ctx.settings());
        let g = ctx.g_mut();
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > clip {
            g.iter_mut().for_each(|x| *x *= clip / norm);
            ctx.count_projection();
            let state = ctx.state_mut().get_or_insert_with(|| json!({ "tasks": 0, "clipped": 0 }));
            state["clipped"] = json!(state["clipped"].as_u64().unwrap_or(0) + 1);
        }
        loss
    }

    fn after_task(&self, ctx: &mut Context<'_>, _task: &Task) {
        let state = ctx.state_mut().get_or_insert_with(|| json!({ "tasks": 0, "clipped": 0 }));
        state["tasks"] = json!(state["tasks"].as_u64().unwrap_or(0) + 1);
    }

    fn check_settings(&self, settings: Option<&toml::Table>, c: &mut Checker, path: &str) {
        for (key, value) in settings.into_iter().flatten() {
            match (key.as_str(), value.as_float()) {
                ("clip", Some(v)) => c.range(v, 1e-9, 1e9, &format!("{path}.clip")),
                ("clip", None) => c.fail(&format!("{path}.clip"), "must be a number"),
                _ => c.fail(&format!("{path}.{key}"), "unknown setting (known: clip)"),
            }
        }
    }

    fn check_state(&self, state: Option<&serde_json::Value>, offered_tasks: usize) -> Result<(), String> {
        let tasks = state.map_or(Some(0), |s| s["tasks"].as_u64());
        match tasks {
            Some(n) if n as usize == offered_tasks => Ok(()),
            _ => Err(format!("{state:?}: the tasks learned must be {offered_tasks}")),
        }
    }
}

/// Register `sgd-clip` (again: the same method).
pub fn register_sgd_clip() -> Method {
    register(&SgdClip).expect("`sgd-clip` is no built-in method's name")
}
