//! `naive` (the paper's Non-LL): plain sequential training.

use super::{Info, Strategy};

/// Non-LL: g = d/dtheta of the MSE of eq. 6 on the current task's minibatch, applied as it is;
/// no memory, nothing kept between tasks.
pub struct Naive;

impl Strategy for Naive {
    fn info(&self) -> Info {
        Info { name: "naive", paper_label: "Non-LL", relative_cost: 2 }
    }
}
