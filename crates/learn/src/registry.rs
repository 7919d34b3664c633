//! Named extension points open to other crates: a continual-learning method ([`Strategy`]),
//! a full-memory rule ([`FullRule`]) or an EVAL ([`Evaluator`]) defined outside this crate is
//! registered once under its name and is then chosen by that name like a built-in one: in a
//! scenario file, on the command line, in results and in saves.
//!
//! A [`Registered`] item is a `Copy` handle (its name and a `'static` reference), compared,
//! ordered and hashed by name and saved as its name; reading a saved name back finds it in the
//! kind's registry ([`Kind::registry`]), so a save that names an item this program has not
//! registered is refused with the name.
//!
//! [`Strategy`]: crate::strategies::Strategy
//! [`FullRule`]: crate::memory::full::FullRule
//! [`Evaluator`]: crate::memory::Evaluator

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::sync::RwLock;

/// The items of one kind registered so far, in registration order.
pub struct Registry<T: ?Sized + 'static> {
    items: RwLock<Vec<Registered<T>>>,
}

/// An extension point with a registry: the trait object type of its items.
pub trait Kind: Sync + 'static {
    /// What an item of this kind is called in messages (`method`, `full-memory rule`, `EVAL`).
    const WHAT: &'static str;
    /// The registry of this kind.
    fn registry() -> &'static Registry<Self>;
    /// Built-in items of this kind besides the closed enum's (they are found like registered
    /// ones but need no registration), and the names the enum's variants take.
    fn built_in() -> (Vec<Registered<Self>>, Vec<&'static str>);
}

/// A registered item: its name and the item.
pub struct Registered<T: ?Sized + 'static> {
    name: &'static str,
    item: &'static T,
}

impl<T: ?Sized + 'static> Clone for Registered<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T: ?Sized + 'static> Copy for Registered<T> {}

impl<T: ?Sized + 'static> Registered<T> {
    /// An item under a name (for a kind's built-in list; others come from [`Registry::register`]).
    pub const fn new(name: &'static str, item: &'static T) -> Self {
        Registered { name, item }
    }

    /// The item's name.
    pub fn name(self) -> &'static str {
        self.name
    }

    /// The item.
    pub fn item(self) -> &'static T {
        self.item
    }
}

impl<T: ?Sized + 'static> Registry<T> {
    /// An empty registry (for a `static`).
    pub const fn new() -> Self {
        Registry { items: RwLock::new(Vec::new()) }
    }

    fn read(&self) -> Vec<Registered<T>> {
        self.items.read().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

impl<T: ?Sized + 'static> Default for Registry<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Kind + ?Sized> Registry<T> {
    /// Every item beyond the closed enum's: the kind's built-in ones, then those registered.
    pub fn all(&self) -> Vec<Registered<T>> {
        let mut all = T::built_in().0;
        all.extend(self.read());
        all
    }

    /// The item of this name beyond the closed enum's.
    pub fn find(&self, name: &str) -> Option<Registered<T>> {
        self.all().into_iter().find(|r| r.name == name)
    }

    /// Register `item` under `name`. `same(a, b)` says whether two items under one name are
    /// the same (registering the same again returns the first); a name of lower-case letters,
    /// digits and `-` only, not a built-in one's, and not another item's.
    pub fn register(
        &self,
        name: &'static str,
        item: &'static T,
        same: impl Fn(&T, &T) -> bool,
    ) -> Result<Registered<T>, String> {
        let what = T::WHAT;
        let valid = !name.is_empty()
            && !name.starts_with('-')
            && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
        if !valid {
            return Err(format!("{what} name `{name}`: use lower-case letters, digits and `-`"));
        }
        let (built_in, variants) = T::built_in();
        if variants.contains(&name) || built_in.iter().any(|r| r.name == name) {
            return Err(format!("{what} `{name}` is built in"));
        }
        let mut items = self.items.write().unwrap_or_else(|e| e.into_inner());
        if let Some(r) = items.iter().find(|r| r.name == name) {
            return if same(r.item, item) {
                Ok(*r)
            } else {
                Err(format!("{what} `{name}` is already registered"))
            };
        }
        let r = Registered { name, item };
        items.push(r);
        Ok(r)
    }
}

impl<T: ?Sized + 'static> std::fmt::Debug for Registered<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Registered({:?})", self.name)
    }
}

impl<T: ?Sized + 'static> PartialEq for Registered<T> {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl<T: ?Sized + 'static> Eq for Registered<T> {}

impl<T: ?Sized + 'static> std::hash::Hash for Registered<T> {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name.hash(state);
    }
}

impl<T: ?Sized + 'static> PartialOrd for Registered<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl<T: ?Sized + 'static> Ord for Registered<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.name.cmp(other.name)
    }
}

impl<T: ?Sized + 'static> Serialize for Registered<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name)
    }
}

impl<'de, T: Kind + ?Sized> Deserialize<'de> for Registered<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        T::registry().find(&name).ok_or_else(|| {
            serde::de::Error::custom(format!("{} `{name}` is not registered in this program", T::WHAT))
        })
    }
}

/// Make a trait object type a [`Kind`] with its own registry: `kind!(dyn Trait, "what it is
/// called", built_in)`, `built_in` the expression [`Kind::built_in`] returns.
macro_rules! kind {
    ($t:ty, $what:literal, $built_in:expr) => {
        impl $crate::registry::Kind for $t {
            const WHAT: &'static str = $what;
            fn registry() -> &'static $crate::registry::Registry<Self> {
                static REGISTRY: $crate::registry::Registry<$t> = $crate::registry::Registry::new();
                &REGISTRY
            }
            fn built_in() -> (Vec<$crate::registry::Registered<Self>>, Vec<&'static str>) {
                $built_in
            }
        }
    };
}
pub(crate) use kind;
