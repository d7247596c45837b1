//! One evaluation of the loss: draw every active term's points, run the terms on the
//! network, sum the values, and accumulate the gradient. The pointwise terms at their own
//! points run together in one fused pass ([`FusedTerms`]); the others (data at explicit
//! coordinates, integrals over a grid) each run their own batched passes. Engines and
//! batches are built once and reused, so a step allocates little after the first.

use faer::Par;

use crate::compile::Program;
use crate::exec::loss::{FusedTerms, TermBatch, TermEngine};
use crate::exec::{Float, Net};
use crate::lang::Model;
use crate::lang::model::{Causal, PointSet, Rad};
use crate::train::phases::adaptive::{self, Drawn, Due};
use crate::train::phases::causal;
use crate::train::phases::sample::{SampleError, sample_interior, sample_term, scaled, time_span};

/// How a causal term is split: its weights, the time coordinate and the window's start.
#[derive(Clone, Copy, Debug)]
struct Slabs {
    causal: Causal,
    time: usize,
    t_lo: f64,
}

/// Engines and batches of every loss term of a model.
pub struct LossRunner<F: Float> {
    engines: Vec<TermEngine<F>>,
    batches: Vec<TermBatch<F>>,
    fused: FusedTerms<F>,
    /// Causal terms: how each is split, and its points by slab at the last evaluation.
    slabs: Vec<Option<Slabs>>,
    slab_batches: Vec<Vec<TermBatch<F>>>,
    /// The value of each term at the last evaluation (0 for inactive terms).
    pub values: Vec<F>,
    /// Causal terms: the slab weights of the last evaluation (empty for other terms).
    pub causal_weights: Vec<Vec<f64>>,
    /// The factor of each term in the total (its balance weight; 1 unless a phase balances).
    pub term_scales: Vec<F>,
    /// Terms redrawn by their residual (`adaptive(...)`): when their points were drawn.
    drawn: Vec<Option<Drawn>>,
    /// RAR-D terms whose last redraw added points: when the points before it were drawn,
    /// and how many they were (so a dropped step can take its points off again).
    added: Vec<Option<(Drawn, usize)>>,
    /// The candidates of the last residual-based redraw, and their integrands.
    pool: TermBatch<F>,
    eps: Vec<f64>,
}

impl<F: Float> LossRunner<F> {
    /// Engines for every term of `program`, the compiled `m`; networks run with `par`.
    pub fn new(m: &Model, program: &Program, par: Par) -> LossRunner<F> {
        let n = m.losses.len();
        let slabs = (m.losses.iter())
            .map(|t| {
                let time = m.time?;
                Some(Slabs {
                    causal: t.causal?,
                    time,
                    t_lo: m.coords[time].lo,
                })
            })
            .collect();
        LossRunner {
            engines: (0..n)
                .map(|k| TermEngine::new(&program.terms[k], par))
                .collect(),
            batches: (0..n).map(|_| TermBatch::default()).collect(),
            fused: FusedTerms::new(par),
            slabs,
            slab_batches: (0..n).map(|_| vec![]).collect(),
            values: vec![<F as Float>::zero(); n],
            causal_weights: vec![vec![]; n],
            term_scales: vec![<F as Float>::one(); n],
            drawn: vec![None; n],
            added: vec![None; n],
            pool: TermBatch::default(),
            eps: vec![],
        }
    }

    /// Draws fresh uniform points for the `active` terms, residual-redrawn terms too (a
    /// training step draws with [`LossRunner::sample_step`]).
    pub fn sample(
        &mut self,
        m: &Model,
        active: &[usize],
        window: f64,
        points: f64,
        uniform: &mut dyn FnMut() -> f64,
    ) -> Result<(), SampleError> {
        for &k in active {
            sample_term(m, k, window, points, uniform, &mut self.batches[k])?;
        }
        Ok(())
    }

    /// The points of a training step at global step `step` and `window` for the `active`
    /// terms: fresh uniform draws, in the order of `active`, for every term but those
    /// redrawn by their residual; then each of those, in the same order, redrawn with the
    /// network at `state` if due (see [`adaptive::due`]), else kept (stretched with a window
    /// that moved a little).
    pub fn sample_step(
        &mut self,
        m: &Model,
        active: &[usize],
        (step, window, points): (u64, f64, f64),
        state: (&Net<F>, &[F]),
        uniform: &mut dyn FnMut() -> f64,
    ) -> Result<(), SampleError> {
        for &k in active {
            if m.losses[k].adaptive.is_none() {
                sample_term(m, k, window, points, uniform, &mut self.batches[k])?;
            }
        }
        let span = |w: f64| time_span(m, w).map_or(0.0, |(_, lo, hi)| hi - lo);
        for &k in active {
            let Some(rad) = m.losses[k].adaptive else {
                continue;
            };
            match adaptive::due(&rad, self.drawn[k], step, window, span) {
                Due::Keep => {}
                Due::Stretch { then, now } => {
                    // A stretch needs a span, so the model has a time axis.
                    if let Some((time, lo, _)) = time_span(m, window) {
                        adaptive::stretch(&mut self.batches[k], time, lo, (then, now));
                    }
                    self.drawn[k] = self.drawn[k].map(|d| Drawn { window, ..d });
                }
                Due::Redraw => {
                    if !self.redraw(m, k, &rad, (step, window, points), state, uniform) {
                        // A stop request cut the draw short; the step is dropped.
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }

    /// Redraws term `k`'s held points at global step `step`: RAD replaces its n points by n
    /// of a pool drawn by the density; RAR-D adds `add` of them to the held points, which
    /// start as n uniform points (again whenever the window has jumped). False if a stop
    /// request cut the draw short.
    fn redraw(
        &mut self,
        m: &Model,
        k: usize,
        rad: &Rad,
        (step, window, points): (u64, f64, f64),
        state: (&Net<F>, &[F]),
        uniform: &mut dyn FnMut() -> f64,
    ) -> bool {
        let PointSet::Interior { n } = m.losses[k].points else {
            unreachable!("checked: adaptive terms draw interior points")
        };
        let n = scaled(n, points);
        let drawn = Some(Drawn { step, window });
        let restart = self.drawn[k].is_none_or(|d| d.window != window);
        if rad.add.is_some() && restart {
            sample_interior(m, n, window, uniform, &mut self.batches[k]);
            self.drawn[k] = drawn;
            self.added[k] = None;
            return self.batches[k].n == n;
        }
        let pool = scaled(rad.pool, points);
        sample_interior(m, pool, window, uniform, &mut self.pool);
        if self.pool.n < pool {
            return false;
        }
        adaptive::integrands(
            &mut self.engines[k],
            state,
            &self.pool,
            window,
            &mut self.eps,
        );
        let batch = &mut self.batches[k];
        match rad.add {
            None => adaptive::choose(rad, &self.pool, &self.eps, n, uniform, batch),
            Some(add) => {
                self.added[k] = self.drawn[k].map(|before| (before, batch.n));
                adaptive::append(
                    rad,
                    &self.pool,
                    &self.eps,
                    scaled(add, points),
                    uniform,
                    batch,
                );
            }
        }
        self.drawn[k] = drawn;
        true
    }

    /// The points term `k` holds between residual-based redraws and when they were drawn,
    /// if it holds any.
    pub fn held(&self, k: usize) -> Option<(Drawn, &[Vec<F>])> {
        Some((self.drawn[k]?, &self.batches[k].coords))
    }

    /// Term `k` holds the points `coords` (one column per coordinate), drawn at `drawn`.
    pub fn hold(&mut self, k: usize, drawn: Drawn, coords: Vec<Vec<F>>) {
        let b = &mut self.batches[k];
        b.n = coords.first().map_or(0, Vec::len);
        b.coords = coords;
        b.inputs.clear();
        b.group_coords.clear();
        b.grid_weights.clear();
        self.drawn[k] = Some(drawn);
    }

    /// Forgets the held points drawn at global step `step` (a step that was dropped), or
    /// all of them (`None`: a rollback): the next step redraws them. Points a dropped step
    /// added (RAR-D) are taken off again instead, so the held points are those of the step
    /// before it, as the checkpoint has them.
    pub fn forget_held(&mut self, step: Option<u64>) {
        for k in 0..self.drawn.len() {
            let Some(d) = self.drawn[k] else { continue };
            if step.is_some_and(|s| s != d.step) {
                continue;
            }
            match self.added[k].take() {
                Some((before, len)) if step.is_some() => {
                    adaptive::truncate(&mut self.batches[k], len);
                    self.drawn[k] = Some(before);
                }
                _ => self.drawn[k] = None,
            }
        }
    }

    /// Sets every term's factor in the total (see [`LossRunner::term_scales`]).
    pub fn set_term_scales(&mut self, weights: &[f64]) {
        for (s, &w) in self.term_scales.iter_mut().zip(weights) {
            *s = F::from_f64(w);
        }
    }

    /// Points of term `k` in its current batch.
    pub fn batch_len(&self, k: usize) -> usize {
        self.batches[k].n
    }

    /// Total loss over `active` terms on the current batches with the params at `params`,
    /// Σ scale_k · value_k (see [`LossRunner::term_scales`]); with `grad` (the network's
    /// weights, then the params' values), its gradient is written (not added) there.
    /// [`LossRunner::values`] keeps each term's own value.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
        params: &[F],
        active: &[usize],
        window: f64,
        mut grad: Option<&mut [F]>,
    ) -> F {
        if let Some(g) = grad.as_deref_mut() {
            g.iter_mut().for_each(|x| *x = <F as Float>::zero());
        }
        self.values
            .iter_mut()
            .for_each(|v| *v = <F as Float>::zero());
        let w = F::from_f64(window);
        let (fused, single) = self.split(active);
        self.evaluate_fused(net, params, &fused, window, grad.as_deref_mut());
        for &k in &single {
            let (batch, scale) = (&self.batches[k], self.term_scales[k]);
            let g = grad.as_deref_mut();
            let v = self.engines[k].evaluate_scaled(net, params, batch, w, g, scale);
            self.values[k] = v;
        }
        // Summed in the order of `active`, whichever way each term ran.
        // (A scale of 1 leaves a value exact, so unbalanced runs are unchanged.)
        let mut total = <F as Float>::zero();
        for &k in active {
            total += self.term_scales[k] * self.values[k];
        }
        total
    }

    /// The fused terms' values into `values`, and with `grad` their gradients added to it. A
    /// causal term enters the pass as one batch per time slab, so that each slab's gradient
    /// can be scaled by its weight once all slabs' losses are known.
    fn evaluate_fused(
        &mut self,
        net: &Net<F>,
        params: &[F],
        fused: &[usize],
        window: f64,
        grad: Option<&mut [F]>,
    ) {
        let zero = <F as Float>::zero();
        // Entries of the pass: (term, batch of the term or slab).
        let mut spans = Vec::with_capacity(fused.len());
        for &k in fused {
            match self.slabs[k] {
                Some(s) => {
                    let out = &mut self.slab_batches[k];
                    causal::split_by_slab(
                        &self.batches[k],
                        s.time,
                        s.t_lo,
                        window,
                        out,
                        s.causal.slabs,
                    );
                    spans.push((k, s.causal.slabs));
                }
                None => spans.push((k, 1)),
            }
        }
        let mut terms = Vec::new();
        for &(k, parts) in &spans {
            if self.slabs[k].is_some() {
                terms.extend(self.slab_batches[k].iter().map(|b| (&self.engines[k], b)));
            } else {
                debug_assert_eq!(parts, 1);
                terms.push((&self.engines[k], &self.batches[k]));
            }
        }
        let sums = self
            .fused
            .sums(net, params, &terms, F::from_f64(window), grad.is_some());
        let mut scales = vec![zero; sums.len()];
        let mut at = 0;
        for &(k, parts) in &spans {
            let part = &sums[at..at + parts];
            match self.slabs[k] {
                Some(s) => {
                    let sums64: Vec<(f64, f64)> =
                        part.iter().map(|(t, c)| (t.to_f64(), c.to_f64())).collect();
                    let (value, sc, weights) = causal::combine(&sums64, s.causal.eps);
                    self.values[k] = F::from_f64(value);
                    for (d, v) in scales[at..at + parts].iter_mut().zip(sc) {
                        *d = F::from_f64(v) * self.term_scales[k];
                    }
                    self.causal_weights[k] = weights;
                }
                None => {
                    let (total, count) = part[0];
                    if count != zero {
                        self.values[k] = total / count;
                        scales[at] = self.term_scales[k] / count;
                    }
                }
            }
            at += parts;
        }
        if let Some(g) = grad {
            self.fused.add_gradient(&scales, g);
        }
    }

    /// The Euclidean norm of each `active` term's own gradient (without its balance weight)
    /// on the current batches, in the order of `active` (one more evaluation per term;
    /// `scratch` holds one gradient). [`LossRunner::values`] is left at the last term's
    /// evaluation.
    pub fn term_gradient_norms(
        &mut self,
        net: &Net<F>,
        params: &[F],
        active: &[usize],
        window: f64,
        scratch: &mut [F],
    ) -> Vec<f64> {
        active
            .iter()
            .map(|&k| {
                let scale = std::mem::replace(&mut self.term_scales[k], <F as Float>::one());
                self.evaluate(net, params, &[k], window, Some(&mut *scratch));
                self.term_scales[k] = scale;
                scratch
                    .iter()
                    .map(|g| g.to_f64() * g.to_f64())
                    .sum::<f64>()
                    .sqrt()
            })
            .collect()
    }

    /// `active` split into the terms that run in the fused pass and those that run alone.
    fn split(&self, active: &[usize]) -> (Vec<usize>, Vec<usize>) {
        let (fused, single): (Vec<usize>, Vec<usize>) = active
            .iter()
            .partition(|&&k| self.engines[k].fusable(&self.batches[k]));
        // The checker admits causal weights only on pointwise terms at their own points.
        assert!(
            single.iter().all(|&k| self.slabs[k].is_none()),
            "a causal term must run in the fused pass"
        );
        (fused, single)
    }

    /// The GEMMs alone of the fused pass of one evaluation of `active` on the current
    /// batches, as [`LossRunner::evaluate`] runs them (for the benchmark's floor; the terms
    /// that run alone are timed by the caller).
    pub fn run_fused_gemms(&mut self, net: &Net<F>, active: &[usize]) {
        let (fused, _) = self.split(active);
        let terms: Vec<_> = (fused.iter())
            .map(|&k| (&self.engines[k], &self.batches[k]))
            .collect();
        self.fused.run_gemms(net, &terms);
    }

    /// Whether term `k` runs in the fused pass on its current batch.
    pub fn is_fused(&self, k: usize) -> bool {
        self.engines[k].fusable(&self.batches[k])
    }

    /// The tape of term `k` (for reports).
    pub fn engine(&self, k: usize) -> &TermEngine<F> {
        &self.engines[k]
    }
}
