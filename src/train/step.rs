//! One evaluation of the loss: draw every active term's points, run the terms on the
//! network, sum the values, and accumulate the gradient. The pointwise terms at their own
//! points run together in one fused pass ([`FusedTerms`]); the others (data at explicit
//! coordinates, integrals over a grid) each run their own batched passes. Engines and
//! batches are built once and reused, so a step allocates little after the first.

use faer::Par;

use super::sample::{SampleError, sample_term};
use crate::exec::loss::{FusedTerms, TermBatch, TermEngine};
use crate::exec::{Float, Net};
use crate::spec::Model;

/// Engines and batches of every loss term of a model.
pub struct LossRunner<F: Float> {
    engines: Vec<TermEngine<F>>,
    batches: Vec<TermBatch<F>>,
    fused: FusedTerms<F>,
    /// The value of each term at the last evaluation (0 for inactive terms).
    pub values: Vec<F>,
}

impl<F: Float> LossRunner<F> {
    /// Compiles every term of `m`; networks run with `par`.
    pub fn new(m: &Model, par: Par) -> LossRunner<F> {
        let n = m.losses.len();
        LossRunner {
            engines: (0..n).map(|k| TermEngine::new(m, k, par)).collect(),
            batches: (0..n).map(|_| TermBatch::default()).collect(),
            fused: FusedTerms::new(par),
            values: vec![<F as Float>::zero(); n],
        }
    }

    /// Draws fresh points for the `active` terms.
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

    /// Points of term `k` in its current batch.
    pub fn batch_len(&self, k: usize) -> usize {
        self.batches[k].n
    }

    /// Total loss over `active` terms on the current batches; with `grad`, its gradient is
    /// written (not added) there.
    pub fn evaluate(
        &mut self,
        net: &Net<F>,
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
        let terms: Vec<_> = (fused.iter())
            .map(|&k| (&self.engines[k], &self.batches[k]))
            .collect();
        let mut fused_values = vec![<F as Float>::zero(); fused.len()];
        self.fused
            .evaluate(net, &terms, w, grad.as_deref_mut(), &mut fused_values);
        for (&k, v) in fused.iter().zip(fused_values) {
            self.values[k] = v;
        }
        for &k in &single {
            let v = self.engines[k].evaluate(net, &self.batches[k], w, grad.as_deref_mut());
            self.values[k] = v;
        }
        // Summed in the order of `active`, whichever way each term ran.
        let mut total = <F as Float>::zero();
        for &k in active {
            total += self.values[k];
        }
        total
    }

    /// The Euclidean norm of each `active` term's gradient on the current batches, in the
    /// order of `active` (a diagnostic: one more evaluation per term; `scratch` holds one
    /// gradient). [`LossRunner::values`] is left at the last term's evaluation.
    pub fn term_gradient_norms(
        &mut self,
        net: &Net<F>,
        active: &[usize],
        window: f64,
        scratch: &mut [F],
    ) -> Vec<f64> {
        active
            .iter()
            .map(|&k| {
                self.evaluate(net, &[k], window, Some(&mut *scratch));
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
        active
            .iter()
            .partition(|&&k| self.engines[k].fusable(&self.batches[k]))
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
