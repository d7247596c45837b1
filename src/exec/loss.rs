//! A loss term evaluated with the network: the glue between the tape and the MLP.
//!
//! For each evaluation site of a term (its own points, or explicit coordinates such as
//! `h(x_front, t)`), the network runs once over the batch with exactly the jets the tape reads
//! there; the tape turns the leaf columns into the term value; reverse gives the leaf
//! adjoints, which go back through the network into the parameter gradient.

use faer::{Mat, Par};

use crate::compile::tape::{Level, Tape, lower_term};
use crate::exec::{
    Deriv as NetDeriv, Float, JetSet, Net, NetConfig, TapeInputs, TapeRun, Workspace,
};
use crate::expr::Deriv;
use crate::expr::eval::{Point, PointEval};
use crate::spec::Model;
use crate::spec::model::{Activation as SpecActivation, PointSet};

/// The points of one loss term for one evaluation. Columns are in the float type of the run.
#[derive(Clone, Debug, Default)]
pub struct TermBatch<F> {
    /// Number of points (rows for a rows term; groups × grid for an integral term).
    pub n: usize,
    /// Coordinates of the term's own points, one column per coordinate (unused by rows
    /// terms, which leave it empty).
    pub coords: Vec<Vec<F>>,
    /// Data columns by graph input index (rows terms; other entries may be empty).
    pub inputs: Vec<Vec<F>>,
    /// Integral terms: coordinates at group level (one value per sampled time).
    pub group_coords: Vec<Vec<F>>,
    /// Integral terms: trapezoid weights of the grid.
    pub grid_weights: Vec<F>,
}

/// The network configuration a model asks for.
pub fn net_config(m: &Model) -> NetConfig {
    NetConfig {
        n_in: m.network.inputs.len(),
        n_out: m.network.outputs.len(),
        hidden: m.network.hidden.clone(),
        activation: match m.network.activation {
            SpecActivation::Tanh => crate::exec::Activation::Tanh,
            SpecActivation::Sin => crate::exec::Activation::Sin,
            SpecActivation::Softplus => crate::exec::Activation::Softplus,
        },
        input_lo: m.network.inputs.iter().map(|&c| m.coords[c].lo).collect(),
        input_hi: m.network.inputs.iter().map(|&c| m.coords[c].hi).collect(),
    }
}

/// A graph derivative multi-index as the network's jet component.
pub fn net_deriv(d: Deriv) -> NetDeriv {
    let mut idx = vec![];
    for (c, &k) in d.0.iter().enumerate() {
        for _ in 0..k {
            idx.push(c);
        }
    }
    match idx.as_slice() {
        [] => NetDeriv::Value,
        [i] => NetDeriv::D1(*i),
        [i, j] => NetDeriv::d2(*i, *j),
        _ => panic!("order > 2 is rejected by the checker"),
    }
}

struct SiteRun<F: Float> {
    site: usize,
    jets: JetSet,
    ws: Workspace<F>,
    coord_eval: Option<PointEval>,
    coords: Vec<Vec<F>>,
    adjoint: Mat<F>,
}

/// One loss term, compiled and ready to run with a network.
pub struct TermEngine<F: Float> {
    /// The term's tape.
    pub tape: Tape,
    run: TapeRun<F>,
    sites: Vec<SiteRun<F>>,
    /// For each tape leaf: (index into `sites`, output, jet component index).
    leaf_map: Vec<(usize, usize, usize)>,
    leaf_adj: Vec<Vec<F>>,
    n_coords: usize,
}

impl<F: Float> TermEngine<F> {
    /// Compiles term `k` of the model; the network runs with `par`.
    pub fn new(m: &Model, k: usize, par: Par) -> TermEngine<F> {
        let t = &m.losses[k];
        let integral = matches!(t.points, PointSet::Slices { .. });
        TermEngine::compile(m, t.body, t.weight, t.gate, integral, par)
    }

    /// An engine for any expression of the model's graph at the term's own points (a field
    /// such as `h`, for evaluation): its values are [`TermEngine::body_values`].
    pub fn for_field(m: &Model, field: crate::expr::Id, par: Par) -> TermEngine<F> {
        let mut g = m.graph.clone();
        let one = g.constant(1.0);
        let tape = lower_term(&g, field, one, None, false);
        TermEngine::from_tape(m, tape, par)
    }

    fn compile(
        m: &Model,
        body: crate::expr::Id,
        weight: crate::expr::Id,
        gate: Option<crate::expr::Id>,
        integral: bool,
        par: Par,
    ) -> TermEngine<F> {
        let tape = lower_term(&m.graph, body, weight, gate, integral);
        TermEngine::from_tape(m, tape, par)
    }

    fn from_tape(m: &Model, tape: Tape, par: Par) -> TermEngine<F> {
        let mut site_ids: Vec<usize> = tape.leaves.iter().map(|l| l.site as usize).collect();
        site_ids.sort();
        site_ids.dedup();
        let mut sites = vec![];
        for &s in &site_ids {
            let mut comps: Vec<Deriv> = tape
                .leaves
                .iter()
                .filter(|l| l.site as usize == s)
                .map(|l| l.deriv)
                .collect();
            comps.push(Deriv::VALUE);
            comps.sort();
            comps.dedup();
            let jets =
                JetSet::new(comps.into_iter().map(net_deriv)).expect("value first, order <= 2");
            let coord_eval = (s != 0).then(|| {
                PointEval::new(&m.graph, &m.graph.sites[s].coords)
                    .expect("site coordinates are network-free")
            });
            sites.push(SiteRun {
                site: s,
                jets,
                ws: Workspace::new(par),
                coord_eval,
                coords: vec![],
                adjoint: Mat::zeros(0, 0),
            });
        }
        let leaf_map = tape
            .leaves
            .iter()
            .map(|l| {
                let si = sites
                    .iter()
                    .position(|s| s.site == l.site as usize)
                    .expect("site");
                let k = sites[si]
                    .jets
                    .index_of(net_deriv(l.deriv))
                    .expect("component");
                (si, l.output as usize, k)
            })
            .collect();
        let n_leaves = tape.leaves.len();
        TermEngine {
            tape,
            run: TapeRun::default(),
            sites,
            leaf_map,
            leaf_adj: vec![vec![]; n_leaves],
            n_coords: m.coords.len(),
        }
    }

    /// The body's value at every point of the last evaluation.
    pub fn body_values(&self) -> &[F] {
        self.run.slot(self.tape.body)
    }

    /// The term value at `window`; with `grad`, also ADDS its gradient w.r.t. the network
    /// parameters to `grad`.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
        batch: &TermBatch<F>,
        window: F,
        grad: Option<&mut [F]>,
    ) -> F {
        let n = batch.n;
        // Network passes, one per site.
        for s in &mut self.sites {
            let cols: Vec<&[F]> = if s.site == 0 {
                batch.coords.iter().map(Vec::as_slice).collect()
            } else {
                let ev = s.coord_eval.as_mut().expect("explicit site");
                s.coords.resize(self.n_coords, vec![]);
                for c in s.coords.iter_mut() {
                    c.resize(n, <F as Float>::zero());
                }
                let mut pc = vec![0.0; batch.coords.len()];
                let mut pi = vec![0.0; batch.inputs.len()];
                for i in 0..n {
                    // Rows terms have no own coordinates: only data columns are read.
                    for (v, col) in pc.iter_mut().zip(&batch.coords) {
                        *v = col.get(i).map_or(0.0, |x| x.to_f64());
                    }
                    for (v, col) in pi.iter_mut().zip(&batch.inputs) {
                        *v = col.get(i).map_or(0.0, |x| x.to_f64());
                    }
                    let vals = ev.eval(Point {
                        coords: &pc,
                        window: window.to_f64(),
                        inputs: &pi,
                    });
                    for (c, v) in s.coords.iter_mut().zip(vals) {
                        c[i] = F::from_f64(v);
                    }
                }
                s.coords.iter().map(Vec::as_slice).collect()
            };
            net.forward(&mut s.ws, &cols, &s.jets)
                .expect("batch shapes match the network");
        }
        let leaves: Vec<&[F]> = self
            .leaf_map
            .iter()
            .map(|&(si, j, k)| self.sites[si].ws.output_jet(j, k))
            .collect();
        let coords: Vec<&[F]> = batch.coords.iter().map(Vec::as_slice).collect();
        let inputs: Vec<&[F]> = batch.inputs.iter().map(Vec::as_slice).collect();
        let gcoords: Vec<&[F]> = batch.group_coords.iter().map(Vec::as_slice).collect();
        let groups = (self.tape.level == Level::Group).then(|| crate::exec::Groups {
            coords: &gcoords,
            weights: &batch.grid_weights,
        });
        let inp = TapeInputs {
            n_points: n,
            coords: &coords,
            inputs: &inputs,
            leaves: &leaves,
            window,
            groups,
        };
        let value = self.run.forward(&self.tape, &inp);
        let Some(grad) = grad else { return value };
        for a in self.leaf_adj.iter_mut() {
            a.clear();
            a.resize(n, <F as Float>::zero());
        }
        {
            let mut adj: Vec<&mut [F]> = self.leaf_adj.iter_mut().map(Vec::as_mut_slice).collect();
            self.run.reverse(&self.tape, &inp, &mut adj);
        }
        drop(leaves);
        for (si, s) in self.sites.iter_mut().enumerate() {
            let rows = s.jets.len() * n;
            let n_out = net.config().n_out;
            if s.adjoint.nrows() != rows || s.adjoint.ncols() != n_out {
                s.adjoint = Mat::zeros(rows, n_out);
            } else {
                s.adjoint.fill(<F as Float>::zero());
            }
            for (l, &(lsi, j, k)) in self.leaf_map.iter().enumerate() {
                if lsi != si {
                    continue;
                }
                let col = s
                    .adjoint
                    .col_mut(j)
                    .try_as_col_major_mut()
                    .expect("contiguous column")
                    .as_slice_mut();
                col[k * n..(k + 1) * n].copy_from_slice(&self.leaf_adj[l]);
            }
            net.backward(&mut s.ws, s.adjoint.as_ref(), grad)
                .expect("adjoint matches the forward");
        }
        value
    }
}
