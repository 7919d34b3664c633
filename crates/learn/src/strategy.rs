//! Continual-learning methods, selectable by name: [`Method`], what saves, scenario files and
//! `results.json` name; what each does is its [`Strategy`], one file per method in
//! [`super::strategies`] (which also says how to add one).
//!
//! | name      | paper    | update rule per minibatch step |
//! |-----------|----------|--------------------------------|
//! | `naive`   | Non-LL   | g on the current task |
//! | `agem`    | LL-no-ME | g projected against g_ref of a random memory batch (eq. 4); random memory |
//! | `agem-me` | LL-ME    | the same projection; memory by evaluation (eq. 8-11) |
//! | `gem`     |          | g projected by the GEM dual QP against one gradient per memory task |
//! | `replay`  |          | g on the current batch joined with a random memory batch |
//! | `ewc`     |          | g + lambda F (theta - theta*) (diagonal Fisher, summed over tasks) |
//! | `joint`   |          | g on batches drawn from all tasks seen so far (same step budget) |

use super::strategies::{MemoryKind, Strategy, strategy};
use serde::{Deserialize, Serialize};

/// A continual-learning method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Method {
    Naive,
    Agem,
    AgemMe,
    Gem,
    Replay,
    Ewc,
    Joint,
}

impl Method {
    /// Every method, in a stable order.
    pub const ALL: [Method; 7] = [
        Method::Naive,
        Method::Agem,
        Method::AgemMe,
        Method::Gem,
        Method::Replay,
        Method::Ewc,
        Method::Joint,
    ];

    /// The method's strategy (the registry [`strategy`]).
    pub fn strategy(self) -> &'static dyn Strategy {
        strategy(self)
    }

    /// The name users type (`naive`, `agem`, `agem-me`, `gem`, `replay`, `ewc`, `joint`).
    pub fn name(self) -> &'static str {
        self.strategy().info().name
    }

    /// The paper's label where it has one.
    pub fn paper_label(self) -> &'static str {
        self.strategy().info().paper_label
    }

    /// Parse a user-typed name.
    pub fn parse(text: &str) -> Result<Method, String> {
        Method::ALL.iter().copied().find(|m| m.name() == text).ok_or_else(|| {
            let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
            format!("unknown method `{text}` (expected one of {})", names.join(", "))
        })
    }

    /// Parse a comma-separated list, keeping order, rejecting duplicates.
    pub fn parse_list(text: &str) -> Result<Vec<Method>, String> {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let m = Method::parse(part)?;
            if out.contains(&m) {
                return Err(format!("method `{part}` listed twice"));
            }
            out.push(m);
        }
        if out.is_empty() {
            return Err("no method given".into());
        }
        Ok(out)
    }

    /// Does this method keep an episodic memory?
    pub fn uses_memory(self) -> bool {
        self.strategy().memory() != MemoryKind::None
    }

    /// A rough training cost relative to naive (gradient passes per step, plus the evaluated
    /// memory's update for agem-me; measured: agem-me > agem ~ replay > ewc ~ naive). Only the
    /// order in which methods start uses it (longest first, so the cores finish together);
    /// no result depends on it.
    pub fn relative_cost(self) -> u32 {
        self.strategy().info().relative_cost
    }

    /// Positions of `methods` in the order to start them: most costly first, ties in the
    /// given order.
    pub fn start_order(methods: &[Method]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..methods.len()).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(methods[i].relative_cost()));
        order
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_order_is_costliest_first_and_stable() {
        let m = [Method::Naive, Method::Agem, Method::AgemMe];
        assert_eq!(Method::start_order(&m), vec![2, 1, 0]);
        let m = [Method::Ewc, Method::Naive, Method::Gem, Method::Replay, Method::Agem];
        assert_eq!(Method::start_order(&m), vec![2, 3, 4, 0, 1]);
        assert!(Method::start_order(&[]).is_empty());
    }

    #[test]
    fn names_round_trip_and_errors_list_the_choices() {
        for m in Method::ALL {
            assert_eq!(Method::parse(m.name()).unwrap(), m);
        }
        let err = Method::parse("sgd").unwrap_err();
        assert!(err.contains("agem-me"), "{err}");
        assert_eq!(
            Method::parse_list("naive, agem,agem-me").unwrap(),
            vec![Method::Naive, Method::Agem, Method::AgemMe]
        );
        assert!(Method::parse_list("agem,agem").is_err());
    }
}
