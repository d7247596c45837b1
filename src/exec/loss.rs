//! A loss term evaluated with the network: the glue between the tape and the MLP.
//!
//! For each evaluation site of a term (its own points, or explicit coordinates such as
//! `h(x_front, t)`), the network runs once over the batch with exactly the jets the tape reads
//! there; the tape turns the leaf columns into the term value; reverse gives the leaf
//! adjoints, which go back through the network into the weights' gradient, and the params'
//! adjoints, which are their gradient.
//!
//! A gradient is one flat vector over everything trained: the network's weights in
//! [`Net::params`] order, then the spec's params (`param`), in the order of their values.
//!
//! Pointwise terms evaluated at their own points (PDE residuals, initial and boundary
//! conditions) can instead run together in one fused pass ([`FusedTerms`]): the tape runs on
//! each chunk of points between the network's forward and backward (see
//! [`crate::exec::fused`]). Both ways give the same value and gradient up to rounding.

use faer::{Mat, Par};

use crate::compile::tape::{Level, Tape};
use crate::compile::{JetSet, LeafSlot, TermProgram};
use crate::exec::fused::{Chunk, FusedBatch, FusedPass};
use crate::exec::{Float, Net, TapeInputs, TapeRun, Workspace};
use crate::expr::eval::{Point, PointEval};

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

struct SiteRun<F: Float> {
    site: usize,
    jets: JetSet,
    ws: Workspace<F>,
    coord_eval: Option<PointEval>,
    coords: Vec<Vec<F>>,
    adjoint: Mat<F>,
}

/// One compiled loss term, ready to run with a network.
pub struct TermEngine<F: Float> {
    /// The term's tape.
    pub tape: Tape,
    run: TapeRun<F>,
    sites: Vec<SiteRun<F>>,
    /// For each tape leaf: where its column is.
    leaf_map: Vec<LeafSlot>,
    leaf_adj: Vec<Vec<F>>,
    n_coords: usize,
}

impl<F: Float> TermEngine<F> {
    /// The engine of one compiled term; the network runs with `par`.
    pub fn new(p: &TermProgram, par: Par) -> TermEngine<F> {
        let sites = (p.sites.iter())
            .map(|s| SiteRun {
                site: s.site,
                jets: s.jets.clone(),
                ws: Workspace::new(par),
                coord_eval: s.coords.clone(),
                coords: vec![],
                adjoint: Mat::zeros(0, 0),
            })
            .collect();
        TermEngine {
            tape: p.tape.clone(),
            run: TapeRun::default(),
            sites,
            leaf_map: p.leaves.clone(),
            leaf_adj: vec![vec![]; p.leaves.len()],
            n_coords: p.n_coords,
        }
    }

    /// The jets the network computes at each of the term's sites (one network pass each).
    pub fn site_jets(&self) -> impl Iterator<Item = &JetSet> {
        self.sites.iter().map(|s| &s.jets)
    }

    /// The body's value at every point of the last evaluation.
    pub fn body_values(&self) -> &[F] {
        self.run.slot(self.tape.body)
    }

    /// Appends each point's weight · body · gate at the last evaluation to `out`: the term's
    /// integrand, whose mean is its value (a pointwise term: integral terms have none).
    pub fn point_values(&self, n: usize, out: &mut Vec<f64>) {
        assert!(
            self.tape.level != Level::Group,
            "an integral term has no value per point"
        );
        // A scalar slot has one entry, read at every point.
        let at = |s: &[F], i: usize| s[if s.len() == 1 { 0 } else { i }].to_f64();
        let (body, weight) = (
            self.run.slot(self.tape.body),
            self.run.slot(self.tape.weight),
        );
        let gate = self.tape.gate.map(|g| self.run.slot(g));
        out.extend((0..n).map(|i| {
            let g = gate.map_or(1.0, |g| at(g, i));
            at(weight, i) * at(body, i) * g
        }));
    }

    /// The term value at `window` with the params at `params`; with `grad` (the network's
    /// weights, then the params), also ADDS its gradient to `grad`.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
        params: &[F],
        batch: &TermBatch<F>,
        window: F,
        grad: Option<&mut [F]>,
    ) -> F {
        self.evaluate_scaled(net, params, batch, window, grad, <F as Float>::one())
    }

    /// As [`TermEngine::evaluate`], but the gradient added is `scale` times the term's (the
    /// value returned is the term's own).
    pub fn evaluate_scaled(
        &mut self,
        net: &Net<F>,
        params: &[F],
        batch: &TermBatch<F>,
        window: F,
        grad: Option<&mut [F]>,
        scale: F,
    ) -> F {
        let n = batch.n;
        let params64: Vec<f64> = params.iter().map(|p| p.to_f64()).collect();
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
                        params: &params64,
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
            .map(|l| self.sites[l.site].ws.output_jet(l.output, l.comp))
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
            params,
            groups,
        };
        let value = self.run.forward(&self.tape, &inp);
        let Some(grad) = grad else { return value };
        let (grad, param_grad) = grad.split_at_mut(net.n_params());
        for a in self.leaf_adj.iter_mut() {
            a.clear();
            a.resize(n, <F as Float>::zero());
        }
        {
            let mut adj: Vec<&mut [F]> = self.leaf_adj.iter_mut().map(Vec::as_mut_slice).collect();
            (self.run).reverse_weighted(&self.tape, &inp, &mut adj, param_grad, scale);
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
            for (l, slot) in self.leaf_map.iter().enumerate() {
                if slot.site != si {
                    continue;
                }
                let (j, k) = (slot.output, slot.comp);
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
    /// The params' adjoints summed over this thread's chunks (unnormalised, as the sums).
    param_adj: Vec<F>,
    total: F,
    count: F,
}

impl<F: Float> Default for ChunkTape<F> {
    fn default() -> Self {
        ChunkTape {
            run: TapeRun::default(),
            leaf_adj: vec![],
            param_adj: vec![],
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
        at: (F, &[F]),
        chunk: Chunk<'_, F>,
        grad: bool,
    ) -> bool {
        let (window, params) = at;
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
                .map(|l| &out[l.output * rows + l.comp * len..][..len])
                .collect();
            let inp = TapeInputs {
                n_points: len,
                coords: &coords,
                inputs: &inputs,
                leaves: &leaves,
                window,
                params,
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
            let one = <F as Float>::one();
            (st.run).reverse_scaled(&self.tape, &inp, &mut adj, &mut st.param_adj, one);
        }
        out.fill(<F as Float>::zero());
        for (l, a) in self.leaf_map.iter().zip(&st.leaf_adj) {
            for (d, &v) in out[l.output * rows + l.comp * len..][..len]
                .iter_mut()
                .zip(a)
            {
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
    /// The network's weight count at the last pass (where the params' gradient starts).
    n_net: usize,
}

impl<F: Float> FusedTerms<F> {
    /// Fused passes on the threads of `par`.
    pub fn new(par: Par) -> Self {
        FusedTerms {
            pass: FusedPass::new(par),
            states: vec![],
            n_net: 0,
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

    /// The value of each of `terms` (each a fusable engine with its batch) at `window` and
    /// `params`, written to `values`; with `grad` (weights, then params), ADDS the gradient
    /// of their sum to `grad`.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
        params: &[F],
        terms: &[(&TermEngine<F>, &TermBatch<F>)],
        window: F,
        grad: Option<&mut [F]>,
        values: &mut [F],
    ) {
        let zero = <F as Float>::zero();
        let sums = self.sums(net, params, terms, window, grad.is_some());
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
        params: &[F],
        terms: &[(&TermEngine<F>, &TermBatch<F>)],
        window: F,
        grad: bool,
    ) -> Vec<(F, F)> {
        let zero = <F as Float>::zero();
        self.n_net = net.n_params();
        self.states.resize_with(self.pass.threads(), Vec::new);
        for st in &mut self.states {
            st.resize_with(terms.len(), ChunkTape::default);
            for c in st.iter_mut() {
                c.total = zero;
                c.count = zero;
                c.param_adj.clear();
                c.param_adj.resize(params.len(), zero);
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
                e.run_chunk(&mut st[i], b, (window, params), chunk, grad)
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
    /// `grad` (the weights, then the params).
    pub fn add_gradient(&self, scales: &[F], grad: &mut [F]) {
        let (weights, params) = grad.split_at_mut(self.n_net);
        self.pass.add_gradient(scales, weights);
        for (b, &sc) in scales.iter().enumerate() {
            for st in &self.states {
                for (g, &a) in params.iter_mut().zip(&st[b].param_adj) {
                    *g += sc * a;
                }
            }
        }
    }

    /// The GEMMs alone of the fused pass over `terms`, run exactly as
    /// [`FusedTerms::evaluate`] runs them: the floor of a fused step, for benchmarks.
    pub fn run_gemms(&mut self, net: &Net<F>, terms: &[(&TermEngine<F>, &TermBatch<F>)]) {
        self.pass.run_gemm_only(net, &Self::batches(terms));
    }
}
