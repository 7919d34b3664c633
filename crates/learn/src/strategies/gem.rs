//! `gem`: Gradient Episodic Memory (Lopez-Paz and Ranzato, 2017).

use super::{Context, Info, MemoryKind, Strategy};
use crate::projection::gem_project;
use lpt_base::settings::Checker;

/// Ridge added to GEM's dual QP for numerical safety.
const GEM_RIDGE: f64 = 1e-6;

/// GEM's stored gradients and its QP's matrix, (parameters + planned runs) x planned runs
/// (paper: 2.5 x 10^5), 8 bytes each: the most a scenario may plan for.
pub const MAX_GEM_VALUES: usize = 50_000_000;

/// GEM: g on the current minibatch, then one gradient g_t per memory task t (on
/// `max(memory_batch / n_tasks, 8)` of its entries, the rows of G) and, when some
/// g . g_t < 0,
///
/// z = argmin ||z - g||^2  s.t.  z . g_t >= 0 for every t,
///
/// solved as the dual QP min_v 1/2 v' (G G' + ridge I) v + (G g)' v s.t. v >= `gem_margin`
/// (GEM's gamma), z = g + G' v (see [`gem_project`]); z replaces g when the QP is solved.
/// Memory = a random subset of `memory_per_task` samples per task.
pub struct Gem;

impl Strategy for Gem {
    fn info(&self) -> Info {
        Info { name: "gem", paper_label: "GEM", relative_cost: 8 }
    }
    fn memory(&self) -> MemoryKind {
        MemoryKind::Random
    }
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        let loss = ctx.gradient_of_scratch(false);
        if ctx.memory_len() > 0 {
            project(ctx);
        }
        loss
    }
    /// GEM keeps one gradient per task and a QP over the tasks: at most [`MAX_GEM_VALUES`].
    fn check_resources(&self, params: usize, runs: usize, c: &mut Checker) {
        let gem_values = (params as f64 + runs as f64) * runs as f64;
        c.check(
            gem_values <= MAX_GEM_VALUES as f64,
            "learner.methods",
            &format!(
                "gem keeps one gradient per task and a QP over the tasks: ({params} parameters + \
                 {runs} runs) x {runs} runs = {gem_values:.0} values, at most {MAX_GEM_VALUES}"
            ),
        );
    }
}

/// The GEM projection of `g` against one gradient per memory task.
fn project(ctx: &mut Context<'_>) {
    let mem = ctx.memory.expect("memory method");
    let mem_tasks = mem.tasks();
    let per_task = (ctx.cfg.memory_batch / mem_tasks.len().max(1)).max(8);
    let mut grads = Vec::with_capacity(mem_tasks.len());
    for t in mem_tasks {
        let pos = mem.sample_task_batch(t, per_task, ctx.rng);
        ctx.scratch.samples.clear();
        ctx.push_memory_samples(&pos);
        ctx.gradient_of_scratch(true);
        grads.push(ctx.scratch.g_ref.clone());
    }
    if let Ok(z) = gem_project(&ctx.scratch.g, &grads, ctx.cfg.gem_margin, GEM_RIDGE) {
        if z != ctx.scratch.g {
            ctx.stats.projections += 1;
        }
        ctx.scratch.g = z;
    }
}
