//! A loss term evaluated with the network: the glue between the tape and the MLP.
//!
//! For each evaluation site of a term (its own points, or explicit coordinates such as
//! `h(x_front, t)`), the network runs once over the batch with exactly the jets the tape reads
//! there; the tape turns the leaf columns into the term value; reverse gives the leaf
//! adjoints, which go back through the network into the parameter gradient.
//!
//! Pointwise terms evaluated at their own points (PDE residuals, initial and boundary
//! conditions) can instead run together in one fused pass ([`FusedTerms`]): the tape runs on
//! each chunk of points between the network's forward and backward (see
//! [`crate::exec::fused`]). Both ways give the same value and gradient up to rounding.

use faer::{Mat, Par};

use crate::compile::tape::{Level, Tape, lower_term};
use crate::exec::fused::{Chunk, FusedBatch, FusedPass};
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
        self.evaluate_scaled(net, batch, window, grad, <F as Float>::one())
    }

    /// As [`TermEngine::evaluate`], but the gradient added is `scale` times the term's (the
    /// value returned is the term's own).
    pub fn evaluate_scaled(
        &mut self,
        net: &Net<F>,
        batch: &TermBatch<F>,
        window: F,
        grad: Option<&mut [F]>,
        scale: F,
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
            self.run.reverse_weighted(&self.tape, &inp, &mut adj, scale);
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

/// One thread's state of one term in a fused pass: the tape buffers for a chunk and the
/// term's running sums.
#[derive(Clone, Debug)]
pub struct ChunkTape<F> {
    run: TapeRun<F>,
    leaf_adj: Vec<Vec<F>>,
    total: F,
    count: F,
}

impl<F: Float> Default for ChunkTape<F> {
    fn default() -> Self {
        ChunkTape {
            run: TapeRun::default(),
            leaf_adj: vec![],
            total: <F as Float>::zero(),
            count: <F as Float>::zero(),
        }
    }
}

impl<F: Float> TermEngine<F> {
    /// Whether the term can run in a fused pass: it is pointwise (no integral couples its
    /// points) and reads the network at its own points only.
    pub fn fusable(&self, batch: &TermBatch<F>) -> bool {
        self.tape.level != Level::Group
            && self.sites.len() == 1
            && self.sites[0].site == 0
            && batch.coords.len() == self.n_coords
            && batch.coords.iter().all(|c| c.len() == batch.n)
    }

    /// The jets the network computes at the term's own points.
    fn own_jets(&self) -> &JetSet {
        &self.sites[0].jets
    }

    /// The tape on one chunk of a fused pass: adds the chunk's sums to `st` and, with
    /// `grad`, leaves the unnormalised output adjoint in `chunk.out`.
    fn run_chunk(
        &self,
        st: &mut ChunkTape<F>,
        batch: &TermBatch<F>,
        window: F,
        chunk: Chunk<'_, F>,
        grad: bool,
    ) -> bool {
        let (start, len) = (chunk.start, chunk.len);
        let rows = chunk.comps * len;
        fn slice<F>(c: &[F], start: usize, len: usize) -> &[F] {
            if c.is_empty() {
                c
            } else {
                &c[start..start + len]
            }
        }
        let coords: Vec<&[F]> = (batch.coords.iter())
            .map(|c| slice(c, start, len))
            .collect();
        let inputs: Vec<&[F]> = (batch.inputs.iter())
            .map(|c| slice(c, start, len))
            .collect();
        let out = chunk.out;
        {
            let leaves: Vec<&[F]> = (self.leaf_map.iter())
                .map(|&(_, j, k)| &out[j * rows + k * len..][..len])
                .collect();
            let inp = TapeInputs {
                n_points: len,
                coords: &coords,
                inputs: &inputs,
                leaves: &leaves,
                window,
                groups: None,
            };
            let (total, count) = st.run.forward_sums(&self.tape, &inp);
            st.total += total;
            st.count += count;
            if !grad || count == <F as Float>::zero() {
                return false;
            }
            st.leaf_adj.resize_with(self.leaf_map.len(), Vec::new);
            for a in &mut st.leaf_adj {
                a.clear();
                a.resize(len, <F as Float>::zero());
            }
            let mut adj: Vec<&mut [F]> = st.leaf_adj.iter_mut().map(Vec::as_mut_slice).collect();
            st.run
                .reverse_scaled(&self.tape, &inp, &mut adj, <F as Float>::one());
        }
        out.fill(<F as Float>::zero());
        for (&(_, j, k), a) in self.leaf_map.iter().zip(&st.leaf_adj) {
            for (d, &v) in out[j * rows + k * len..][..len].iter_mut().zip(a) {
                *d += v;
            }
        }
        true
    }
}

/// Several fusable terms ([`TermEngine::fusable`]) evaluated in one fused pass of the
/// network.
pub struct FusedTerms<F: Float> {
    pass: FusedPass<F>,
    /// `states[t][i]`: thread t's state of the i-th term of the pass.
    states: Vec<Vec<ChunkTape<F>>>,
}

impl<F: Float> FusedTerms<F> {
    /// Fused passes on the threads of `par`.
    pub fn new(par: Par) -> Self {
        FusedTerms {
            pass: FusedPass::new(par),
            states: vec![],
        }
    }

    /// Sets the chunk size in stacked rows (see [`FusedPass::with_chunk_rows`]).
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.pass = self.pass.with_chunk_rows(rows);
        self
    }

    fn batches<'a>(terms: &'a [(&'a TermEngine<F>, &'a TermBatch<F>)]) -> Vec<FusedBatch<'a, F>> {
        terms
            .iter()
            .map(|(e, b)| FusedBatch {
                inputs: b.coords.iter().map(Vec::as_slice).collect(),
                jets: e.own_jets(),
            })
            .collect()
    }

    /// The value of each of `terms` (each a fusable engine with its batch) at `window`,
    /// written to `values`; with `grad`, ADDS the gradient of their sum to `grad`.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
        terms: &[(&TermEngine<F>, &TermBatch<F>)],
        window: F,
        grad: Option<&mut [F]>,
        values: &mut [F],
    ) {
        let zero = <F as Float>::zero();
        let sums = self.sums(net, terms, window, grad.is_some());
        let mut scales = vec![zero; terms.len()];
        for ((v, sc), (total, count)) in values.iter_mut().zip(&mut scales).zip(sums) {
            if count != zero {
                *v = total / count;
                *sc = <F as Float>::one() / count;
            } else {
                *v = zero;
            }
        }
        if let Some(g) = grad {
            self.add_gradient(&scales, g);
        }
    }

    /// One fused pass over `terms`: each batch's sum of gate · weight · body and its number
    /// of counted points. With `grad`, each batch's unnormalised gradient is kept for
    /// [`FusedTerms::add_gradient`].
    pub fn sums(
        &mut self,
        net: &Net<F>,
        terms: &[(&TermEngine<F>, &TermBatch<F>)],
        window: F,
        grad: bool,
    ) -> Vec<(F, F)> {
        let zero = <F as Float>::zero();
        self.states.resize_with(self.pass.threads(), Vec::new);
        for st in &mut self.states {
            st.resize_with(terms.len(), ChunkTape::default);
            for c in st.iter_mut() {
                c.total = zero;
                c.count = zero;
            }
        }
        let batches = Self::batches(terms);
        self.pass.run(
            net,
            &batches,
            &mut self.states,
            |st, chunk: Chunk<'_, F>| {
                let i = chunk.batch;
                let (e, b) = terms[i];
                e.run_chunk(&mut st[i], b, window, chunk, grad)
            },
        );
        (0..terms.len())
            .map(|i| {
                let (mut total, mut count) = (zero, zero);
                for st in &self.states {
                    total += st[i].total;
                    count += st[i].count;
                }
                (total, count)
            })
            .collect()
    }

    /// After [`FusedTerms::sums`] with `grad`, ADDS Σ_b scales[b] · ∇(sum of batch b) to
    /// `grad`.
    pub fn add_gradient(&self, scales: &[F], grad: &mut [F]) {
        self.pass.add_gradient(scales, grad);
    }

    /// The GEMMs alone of the fused pass over `terms`, run exactly as
    /// [`FusedTerms::evaluate`] runs them: the floor of a fused step, for benchmarks.
    pub fn run_gemms(&mut self, net: &Net<F>, terms: &[(&TermEngine<F>, &TermBatch<F>)]) {
        self.pass.run_gemm_only(net, &Self::batches(terms));
    }
}
