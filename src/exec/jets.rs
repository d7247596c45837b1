//! Which Taylor-jet components of the network a batch needs: value and derivatives of order
//! ≤ 2 (mixed included) with respect to the physical inputs.
//!
//! A [`JetSet`] is what the compiled program asks for; it fixes the order of the components in
//! the network's output matrix. Second-order components need the first-order components of
//! their indices (a_ij = σ''(z) z_i z_j + σ'(z) z_ij); those are carried internally even if the
//! set does not request them, and then simply not returned (`JetPlan`).

use std::fmt;

/// One derivative multi-index over the network inputs (input indices are 0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Deriv {
    /// The value itself.
    Value,
    /// ∂/∂x_i.
    D1(usize),
    /// ∂²/∂x_i∂x_j, stored with i ≤ j (build it with [`Deriv::d2`]).
    D2(usize, usize),
}

impl Deriv {
    /// ∂²/∂x_i∂x_j with the indices put in canonical order.
    pub fn d2(i: usize, j: usize) -> Deriv {
        Deriv::D2(i.min(j), i.max(j))
    }

    /// Differentiation order (0, 1 or 2).
    pub fn order(self) -> usize {
        match self {
            Deriv::Value => 0,
            Deriv::D1(_) => 1,
            Deriv::D2(..) => 2,
        }
    }

    /// The largest input index this component differentiates by, if any.
    pub(crate) fn max_input(self) -> Option<usize> {
        match self {
            Deriv::Value => None,
            Deriv::D1(i) => Some(i),
            Deriv::D2(i, j) => Some(i.max(j)),
        }
    }
}

impl fmt::Display for Deriv {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Deriv::Value => write!(f, "value"),
            Deriv::D1(i) => write!(f, "d{i}"),
            Deriv::D2(i, j) => write!(f, "d{i}d{j}"),
        }
    }
}

/// Why a list of components is not a valid jet set.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum JetSetError {
    /// The list is empty or does not start with [`Deriv::Value`].
    #[error("a jet set must start with the value component")]
    ValueNotFirst,
    /// A component appears twice (∂x∂t and ∂t∂x are the same component).
    #[error("jet component {0} appears twice")]
    Duplicate(Deriv),
}

/// An ordered list of jet components, value first, no duplicates. The k-th component is
/// block k of every output column of the network.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct JetSet {
    comps: Vec<Deriv>,
}

impl JetSet {
    /// Checks and builds a set; `D2` indices are canonicalised (i ≤ j).
    pub fn new(comps: impl IntoIterator<Item = Deriv>) -> Result<JetSet, JetSetError> {
        let comps: Vec<Deriv> = comps
            .into_iter()
            .map(|d| match d {
                Deriv::D2(i, j) => Deriv::d2(i, j),
                d => d,
            })
            .collect();
        if comps.first() != Some(&Deriv::Value) {
            return Err(JetSetError::ValueNotFirst);
        }
        for (k, d) in comps.iter().enumerate() {
            if comps[..k].contains(d) {
                return Err(JetSetError::Duplicate(*d));
            }
        }
        Ok(JetSet { comps })
    }

    /// Value only.
    pub fn value() -> JetSet {
        JetSet {
            comps: vec![Deriv::Value],
        }
    }

    /// Value and every first derivative, inputs in order: [value, ∂0, ∂1, …].
    pub fn first_order(n_in: usize) -> JetSet {
        JetSet {
            comps: std::iter::once(Deriv::Value)
                .chain((0..n_in).map(Deriv::D1))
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
        let d = match d {
            Deriv::D2(i, j) => Deriv::d2(i, j),
            d => d,
        };
        self.comps.iter().position(|&c| c == d)
    }

    /// The largest input index any component refers to.
    pub fn max_input(&self) -> Option<usize> {
        self.comps.iter().filter_map(|d| d.max_input()).max()
    }
}

/// The components actually propagated: the requested ones in order, then any first-order
/// component a second-order one needs but the set did not request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct JetPlan {
    /// All propagated components; `comps[..n_out]` are the requested ones.
    pub comps: Vec<Deriv>,
    /// How many leading components are returned.
    pub n_requested: usize,
    /// (component, input index) for every first-order component.
    pub first: Vec<(usize, usize)>,
    /// (component, component of ∂i, component of ∂j) for every second-order component.
    pub second: Vec<(usize, usize, usize)>,
}

impl JetPlan {
    pub(crate) fn new(set: &JetSet) -> JetPlan {
        let mut comps = set.comps.clone();
        for d in &set.comps {
            if let Deriv::D2(i, j) = *d {
                for a in [i, j] {
                    if !comps.contains(&Deriv::D1(a)) {
                        comps.push(Deriv::D1(a));
                    }
                }
            }
        }
        let pos = |d: Deriv| comps.iter().position(|&c| c == d).expect("closed set");
        let mut first = Vec::new();
        let mut second = Vec::new();
        for (k, d) in comps.iter().enumerate() {
            match *d {
                Deriv::Value => {}
                Deriv::D1(i) => first.push((k, i)),
                Deriv::D2(i, j) => second.push((k, pos(Deriv::D1(i)), pos(Deriv::D1(j)))),
            }
        }
        JetPlan {
            n_requested: set.len(),
            comps,
            first,
            second,
        }
    }

    /// Number of propagated components.
    pub(crate) fn len(&self) -> usize {
        self.comps.len()
    }
}
