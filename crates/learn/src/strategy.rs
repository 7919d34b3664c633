//! Continual-learning methods, selectable by name: [`Method`], what saves, scenario files and
//! `results.json` name; what each does is its [`Strategy`], one file per method in
//! [`super::strategies`] (which also says how to add one). Methods defined outside this crate
//! join the built-in ones through [`register`] and are then named like them everywhere.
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

use super::strategies::{IN_CRATE, MemoryKind, Strategy, strategy};
use crate::registry::{Kind, Registered, Registry, kind};
use serde::{Deserialize, Serialize};

/// A continual-learning method: one of the built-in ones, or one registered from outside the
/// crate ([`register`]). Saves store a built-in method by its variant name (`AgemMe`), a
/// registered one as `{"Custom": NAME}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Method {
    Naive,
    Agem,
    AgemMe,
    Gem,
    Replay,
    Ewc,
    Joint,
    /// A method registered with [`register`].
    Custom(CustomMethod),
}

/// A method beyond [`Method`]'s variants: this crate's ([`IN_CRATE`]) or one registered
/// from outside ([`register`]); compared, ordered and saved by name.
pub type CustomMethod = Registered<dyn Strategy>;

kind!(dyn Strategy, "method", {
    let in_crate = IN_CRATE.iter().map(|&s| Registered::new(s.info().name, s)).collect();
    (in_crate, Method::BUILT_IN.iter().map(|m| m.name()).collect())
});

/// The registry of methods beyond [`Method`]'s variants.
fn methods() -> &'static Registry<dyn Strategy> {
    <dyn Strategy as Kind>::registry()
}

/// Register a method defined outside this crate under its strategy's name (`info().name`):
/// from then on [`Method::parse`], scenario files (`learner.methods`), `lpt experiment`'s
/// results and saves know it like a built-in one. Registering a strategy of the same
/// [`Info`](super::strategies::Info) again returns the method registered first; a name that is
/// a built-in method's, another registered one's (with other info), or not made of lower-case
/// letters, digits and `-` is refused.
pub fn register(strategy: &'static dyn Strategy) -> Result<Method, String> {
    methods().register(strategy.info().name, strategy, |a, b| a.info() == b.info()).map(Method::Custom)
}

impl Method {
    /// The built-in methods, in a stable order.
    pub const BUILT_IN: [Method; 7] = [
        Method::Naive,
        Method::Agem,
        Method::AgemMe,
        Method::Gem,
        Method::Replay,
        Method::Ewc,
        Method::Joint,
    ];

    /// Every method: the built-in ones, then those registered, in registration order.
    pub fn all() -> Vec<Method> {
        Method::BUILT_IN.iter().copied().chain(methods().all().into_iter().map(Method::Custom)).collect()
    }

    /// The names of [`Method::all`], comma-separated (for help texts and errors).
    pub fn names() -> String {
        Method::all().iter().map(|m| m.name()).collect::<Vec<_>>().join(", ")
    }

    /// The method's strategy (the registry [`strategy`]).
    pub fn strategy(self) -> &'static dyn Strategy {
        strategy(self)
    }

    /// The name users type (`naive`, `agem`, `agem-me`, `gem`, `replay`, `ewc`, `joint`, or a
    /// registered method's).
    pub fn name(self) -> &'static str {
        self.strategy().info().name
    }

    /// The paper's label where it has one.
    pub fn paper_label(self) -> &'static str {
        self.strategy().info().paper_label
    }

    /// Parse a user-typed name.
    pub fn parse(text: &str) -> Result<Method, String> {
        Method::all()
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| format!("unknown method `{text}` (expected one of {})", Method::names()))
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
        for m in Method::BUILT_IN {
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

    /// A strategy registered from outside: parsed by name, saved as `{"Custom": NAME}` and read
    /// back to the same method; names of built-ins, duplicates and bad names refused.
    #[test]
    fn registered_methods_join_the_built_in_ones() {
        use crate::strategies::Info;
        /// A strategy of the plain gradient under a name and label.
        struct Named(&'static str, &'static str);
        impl Strategy for Named {
            fn info(&self) -> Info {
                Info { name: self.0, paper_label: self.1, relative_cost: 1 }
            }
        }
        static PLAIN: Named = Named("plain-test", "plain");
        let m = register(&PLAIN).unwrap();
        assert_eq!(
            register(&Named("plain-test", "plain")).unwrap(),
            m,
            "registering twice is the same method"
        );
        assert!(register(&Named("plain-test", "other")).unwrap_err().contains("already registered"));
        assert!(register(&Named("Agem", "")).unwrap_err().contains("lower-case"));
        assert!(register(&Named("agem", "")).unwrap_err().contains("built in"));
        assert_eq!(Method::parse("plain-test"), Ok(m));
        assert_eq!(m.paper_label(), "plain");
        assert!(Method::all().contains(&m) && Method::names().contains("plain-test"));
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, r#"{"Custom":"plain-test"}"#);
        assert_eq!(serde_json::from_str::<Method>(&json).unwrap(), m);
        assert_eq!(serde_json::to_string(&Method::AgemMe).unwrap(), r#""AgemMe""#, "built-ins as before");
        let unknown = serde_json::from_str::<Method>(r#"{"Custom":"nobody"}"#).unwrap_err().to_string();
        assert!(unknown.contains("not registered"), "{unknown}");
    }
}
