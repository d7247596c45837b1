//! The jet set: which derivative components of which network outputs a set of expressions
//! reads. The network computes exactly these and nothing more.

use std::collections::{BTreeMap, BTreeSet};

use crate::expr::{Deriv, Graph, Id};

/// Derivative components needed per network output (all sites together).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct JetSet {
    /// output index → derivative multi-indices, the value always included.
    pub per_output: BTreeMap<usize, BTreeSet<Deriv>>,
}

impl JetSet {
    /// The union of components over outputs (what one stacked network pass must carry).
    pub fn union(&self) -> BTreeSet<Deriv> {
        self.per_output.values().flatten().copied().collect()
    }

    /// Highest derivative order.
    pub fn max_order(&self) -> u32 {
        self.union().iter().map(|d| d.order()).max().unwrap_or(0)
    }

    /// Human-readable form: `zh: value, dx, dt; u: value, dx`.
    pub fn describe(&self, g: &Graph) -> String {
        self.per_output
            .iter()
            .map(|(&o, ds)| {
                let comps: Vec<String> = ds.iter().map(|&d| component_name(g, d)).collect();
                format!("{}: {}", g.output_names[o], comps.join(", "))
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// `value`, `dx`, `dt`, `dxx`, `dxt`, ... (coordinate names in order).
pub fn component_name(g: &Graph, d: Deriv) -> String {
    if d.order() == 0 {
        return "value".into();
    }
    let mut s = String::from("d");
    for (c, &k) in d.0.iter().enumerate() {
        for _ in 0..k {
            s.push_str(&g.coord_names[c]);
        }
    }
    s
}

/// The jets read by `roots`. Every output that appears gets its value too: the network
/// always computes values, and derivative jets are built on them.
pub fn jet_set(g: &Graph, roots: &[Id]) -> JetSet {
    let mut js = JetSet::default();
    for l in g.leaves(roots) {
        let e = js.per_output.entry(l.output as usize).or_default();
        e.insert(Deriv::VALUE);
        e.insert(l.deriv);
    }
    js
}
