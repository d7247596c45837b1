//! The jet set: which derivative components of the network a compiled term reads. The
//! network computes exactly these and nothing more.
//!
//! A [`JetSet`] fixes the order of the components in the network's output matrix (component
//! k is block k of every output column). The engine propagates derivatives up to order
//! [`MAX_JET_ORDER`]; a set asking for more is refused here, at compile time.

use std::collections::BTreeMap;

use crate::expr::{Deriv, Graph, Id};

/// Highest derivative order the network's forward and backward passes carry.
pub const MAX_JET_ORDER: u32 = 2;

/// Why a list of components is not a valid jet set.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum JetSetError {
    /// The list is empty or does not start with [`Deriv::VALUE`].
    #[error("a jet set must start with the value component")]
    ValueNotFirst,
    /// A component appears twice.
    #[error("jet component {0} appears twice")]
    Duplicate(Deriv),
    /// A component of higher order than the engine computes.
    #[error(
        "jet component {0} has derivative order {order}; the network computes order {MAX_JET_ORDER} at most",
        order = .0.order()
    )]
    OrderTooHigh(Deriv),
}

/// An ordered list of jet components, value first, no duplicates, order ≤
/// [`MAX_JET_ORDER`].
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct JetSet {
    comps: Vec<Deriv>,
}

impl JetSet {
    /// Checks and builds a set.
    pub fn new(comps: impl IntoIterator<Item = Deriv>) -> Result<JetSet, JetSetError> {
        let comps: Vec<Deriv> = comps.into_iter().collect();
        if comps.first() != Some(&Deriv::VALUE) {
            return Err(JetSetError::ValueNotFirst);
        }
        for (k, d) in comps.iter().enumerate() {
            if comps[..k].contains(d) {
                return Err(JetSetError::Duplicate(*d));
            }
            if d.order() > MAX_JET_ORDER {
                return Err(JetSetError::OrderTooHigh(*d));
            }
        }
        Ok(JetSet { comps })
    }

    /// Value only.
    pub fn value() -> JetSet {
        JetSet {
            comps: vec![Deriv::VALUE],
        }
    }

    /// Value and every first derivative, inputs in order: [value, ∂0, ∂1, …].
    pub fn first_order(n_in: usize) -> JetSet {
        JetSet {
            comps: std::iter::once(Deriv::VALUE)
                .chain((0..n_in).map(Deriv::d1))
                .collect(),
        }
    }

    /// The components in output order.
    pub fn comps(&self) -> &[Deriv] {
        &self.comps
    }

    /// Number of components (K: the output matrix has K·N rows).
    pub fn len(&self) -> usize {
        self.comps.len()
    }

    /// Never true (value is always present); here for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.comps.is_empty()
    }

    /// Position of a component in the output, if requested.
    pub fn index_of(&self, d: Deriv) -> Option<usize> {
        self.comps.iter().position(|&c| c == d)
    }

    /// The largest input index any component refers to.
    pub fn max_input(&self) -> Option<usize> {
        self.comps.iter().filter_map(|d| d.max_index()).max()
    }

    /// Highest derivative order of the set.
    pub fn max_order(&self) -> u32 {
        self.comps.iter().map(|d| d.order()).max().unwrap_or(0)
    }
}

/// The jets read by `roots`, per network output, each in derivative order (value, dx, dt,
/// dxx, …). Every output that appears gets its value too: the network always computes values,
/// and derivative jets are built on them.
pub fn jets_read(g: &Graph, roots: &[Id]) -> Result<BTreeMap<usize, JetSet>, JetSetError> {
    let mut comps: BTreeMap<usize, Vec<Deriv>> = BTreeMap::new();
    for l in g.leaves(roots) {
        comps.entry(l.output as usize).or_default().push(l.deriv);
    }
    comps
        .into_iter()
        .map(|(o, ds)| Ok((o, sorted_set(ds)?)))
        .collect()
}

/// The set of `comps` plus the value, sorted and deduplicated.
pub(crate) fn sorted_set(mut comps: Vec<Deriv>) -> Result<JetSet, JetSetError> {
    comps.push(Deriv::VALUE);
    comps.sort();
    comps.dedup();
    JetSet::new(comps)
}
