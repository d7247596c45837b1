//! How the network propagates a [`JetSet`]: second-order components need the first-order
//! components of their indices (a_ij = σ''(z) z_i z_j + σ'(z) z_ij); those are carried
//! internally even if the set does not request them, and then simply not returned.
//! (The set itself, what a compiled term asks for, is [`crate::compile::JetSet`]; the engine
//! computes orders up to [`crate::compile::MAX_JET_ORDER`], which the set enforces.)

use crate::compile::JetSet;
use crate::expr::Deriv;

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
        let mut comps = set.comps().to_vec();
        for d in set.comps().iter().filter(|d| d.order() == 2) {
            for a in d.indices() {
                if !comps.contains(&Deriv::d1(a)) {
                    comps.push(Deriv::d1(a));
                }
            }
        }
        let pos = |d: Deriv| comps.iter().position(|&c| c == d).expect("closed set");
        let mut first = Vec::new();
        let mut second = Vec::new();
        for (k, d) in comps.iter().enumerate() {
            let mut idx = d.indices();
            match (idx.next(), idx.next()) {
                (None, _) => {}
                (Some(i), None) => first.push((k, i)),
                (Some(i), Some(j)) => second.push((k, pos(Deriv::d1(i)), pos(Deriv::d1(j)))),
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
