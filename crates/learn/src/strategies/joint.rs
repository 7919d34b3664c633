//! `joint`: training on every task seen so far, an upper-bound reference.

use super::{Info, Pool, Strategy};

/// Joint: g on minibatches drawn from the training samples of every task seen so far (the
/// pool reshuffled per pass), with the step budget of the current task alone
/// (`epochs * ceil(n_train / batch_size)`); no memory.
pub struct Joint;

impl Strategy for Joint {
    fn info(&self) -> Info {
        Info { name: "joint", paper_label: "Joint", relative_cost: 2 }
    }
    fn pool(&self) -> Pool {
        Pool::TasksSoFar
    }
}
