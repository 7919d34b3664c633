//! `ewc`: Elastic Weight Consolidation (Kirkpatrick et al., 2017), diagonal Fisher.

use super::{Context, Info, Strategy};
use lpt_base::check::{Checked, ensure};
use lpt_collect::tasks::Task;
use serde::{Deserialize, Serialize};

/// Training samples used to estimate EWC's diagonal Fisher per task.
const EWC_FISHER_SAMPLES: usize = 512;

/// EWC: g on the current minibatch plus the quadratic penalty's gradient,
///
/// g <- g + lambda F (theta - theta*)  (componentwise, lambda = `ewc_lambda`),
///
/// F the diagonal empirical Fisher summed over the tasks learned so far and theta* the
/// parameters after the last of them ([`EwcAnchor`], taken after each task). No memory.
pub struct Ewc;

impl Strategy for Ewc {
    fn info(&self) -> Info {
        Info { name: "ewc", paper_label: "EWC", relative_cost: 2 }
    }
    fn gradient(&self, ctx: &mut Context<'_>) -> f64 {
        let loss = ctx.gradient_of_scratch(false);
        if let Some(e) = &*ctx.ewc {
            let theta = ctx.policy.mlp.params();
            let lambda = ctx.cfg.ewc_lambda;
            for (((g, f), a), t) in ctx.scratch.g.iter_mut().zip(&e.fisher).zip(&e.anchor).zip(theta) {
                *g += lambda * f * (t - a);
            }
        }
        loss
    }
    fn after_task(&self, ctx: &mut Context<'_>, task: &Task) {
        accumulate_fisher(ctx, task);
    }
    fn keeps_state(&self, offered_tasks: usize) -> bool {
        offered_tasks > 0
    }
}

/// EWC state: summed diagonal Fisher and the parameters after the last task (saved as the
/// learner's `ewc` field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct EwcAnchor {
    pub(crate) fisher: Vec<f64>,
    pub(crate) anchor: Vec<f64>,
}

impl EwcAnchor {
    /// `Ok` when both vectors hold `n` values (a network of `n` parameters), else the refusal
    /// naming `at.fisher` or `at.anchor`.
    pub(crate) fn check_against(&self, n: usize, at: &str) -> Checked {
        for (name, v) in [("fisher", &self.fisher), ("anchor", &self.anchor)] {
            ensure(v.len() == n, || {
                (format!("{at}.{name}"), format!("{} values for a network of {n} parameters", v.len()))
            })?;
        }
        Ok(())
    }
}

/// Diagonal empirical Fisher F_i = mean_n (d l_n / d theta_i)^2 over evenly spaced training
/// samples, l_n the squared error of sample n (scaled units); summed over tasks, with the
/// anchor moved to the current parameters.
fn accumulate_fisher(ctx: &mut Context<'_>, task: &Task) {
    let n = ctx.policy.mlp.n_params();
    let data = &task.train.samples;
    let stride = (data.len() / EWC_FISHER_SAMPLES).max(1);
    let mut fisher = vec![0.0; n];
    let mut count = 0usize;
    for s in data.iter().step_by(stride) {
        ctx.scratch.samples.clear();
        ctx.scratch.samples.push(*s);
        ctx.gradient_of_scratch(true);
        for (f, g) in fisher.iter_mut().zip(&ctx.scratch.g_ref) {
            *f += g * g;
        }
        count += 1;
    }
    for f in &mut fisher {
        *f /= count.max(1) as f64;
    }
    let anchor = ctx.policy.mlp.params().to_vec();
    match ctx.ewc {
        Some(e) => {
            for (a, f) in e.fisher.iter_mut().zip(&fisher) {
                *a += f;
            }
            e.anchor = anchor;
        }
        None => *ctx.ewc = Some(EwcAnchor { fisher, anchor }),
    }
}
