//! The spec's trainable constants (`param`) as the optimisers see them.
//!
//! Each param is one unconstrained number ρ, and its value is the logistic map of ρ onto
//! its open interval: p = lo + (hi − lo) · σ(ρ), σ(ρ) = 1 / (1 + e^−ρ). So every value an
//! optimiser can reach is inside the bounds, and dp/dρ = (hi − lo) · σ(ρ) (1 − σ(ρ)) turns the
//! loss's gradient by the value (what the tapes give) into the gradient by ρ (what the
//! optimisers step). The trained vector of a run is the network's weights followed by these
//! ρ, in the params' graph order.

use crate::exec::Float;
use crate::lang::Model;

/// The params of a run: their unconstrained numbers, bounds and current values.
#[derive(Clone, Debug, PartialEq)]
pub struct Params<F> {
    raw: Vec<F>,
    bounds: Vec<(f64, f64)>,
    values: Vec<F>,
}

fn sigmoid(r: f64) -> f64 {
    1.0 / (1.0 + (-r).exp())
}

impl<F: Float> Params<F> {
    /// The params of `m` at their initial values.
    pub fn new(m: &Model) -> Params<F> {
        let bounds: Vec<(f64, f64)> = m.params.iter().map(|p| (p.lo, p.hi)).collect();
        let raw = (m.params.iter())
            .map(|p| {
                let s = (p.init - p.lo) / (p.hi - p.lo);
                F::from_f64((s / (1.0 - s)).ln())
            })
            .collect();
        let mut out = Params {
            raw,
            bounds,
            values: vec![],
        };
        out.refresh();
        out
    }

    /// How many params.
    pub fn len(&self) -> usize {
        self.raw.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.raw.is_empty()
    }

    /// The unconstrained numbers, as the optimisers step them.
    pub fn raw(&self) -> &[F] {
        &self.raw
    }

    /// Sets the unconstrained numbers (an optimiser's step, a checkpoint, a rollback).
    pub fn set_raw(&mut self, raw: &[F]) {
        self.raw.copy_from_slice(raw);
        self.refresh();
    }

    /// Steps the unconstrained numbers in place with `step`, then updates the values.
    pub fn update(&mut self, step: impl FnOnce(&mut [F])) {
        step(&mut self.raw);
        self.refresh();
    }

    /// The current values, in the graph's units, as the tapes read them.
    pub fn values(&self) -> &[F] {
        &self.values
    }

    /// The current values in f64.
    pub fn values_f64(&self) -> Vec<f64> {
        (self.raw.iter().zip(&self.bounds))
            .map(|(&r, &(lo, hi))| lo + (hi - lo) * sigmoid(r.to_f64()))
            .collect()
    }

    /// The current values in the units `m`'s spec wrote them in (a `deg` param in degrees),
    /// as tables and reports show them.
    pub fn shown(&self, m: &Model) -> Vec<f64> {
        (m.params.iter().zip(self.values_f64()))
            .map(|(p, v)| p.unit.show(v))
            .collect()
    }

    /// Turns the loss's gradient by the values into its gradient by the unconstrained
    /// numbers, in place.
    pub fn chain(&self, grad: &mut [F]) {
        for ((g, &r), &(lo, hi)) in grad.iter_mut().zip(&self.raw).zip(&self.bounds) {
            let s = sigmoid(r.to_f64());
            *g = F::from_f64(g.to_f64() * (hi - lo) * s * (1.0 - s));
        }
    }

    fn refresh(&mut self) {
        self.values = self.values_f64().into_iter().map(F::from_f64).collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two() -> Params<f64> {
        let mut p = Params {
            raw: vec![0.0, 0.0],
            bounds: vec![(1.0, 3.0), (-1.0, 0.0)],
            values: vec![],
        };
        p.refresh();
        p
    }

    #[test]
    fn values_stay_inside_their_bounds() {
        let mut p = two();
        assert_eq!(p.values(), &[2.0, -0.5]);
        p.set_raw(&[30.0, -30.0]);
        assert!(p.values()[0] < 3.0 && p.values()[0] > 2.999);
        assert!(p.values()[1] > -1.0 && p.values()[1] < -0.999);
    }

    #[test]
    fn chain_matches_a_finite_difference_of_the_map() {
        let mut p = two();
        p.set_raw(&[0.7, -1.3]);
        let mut g = vec![1.0, 1.0];
        p.chain(&mut g);
        for k in 0..2 {
            let h = 1e-6;
            let mut raw = p.raw().to_vec();
            raw[k] += h;
            let mut q = p.clone();
            q.set_raw(&raw);
            let fd = (q.values()[k] - p.values()[k]) / h;
            assert!((fd - g[k]).abs() < 1e-6, "{fd} vs {}", g[k]);
        }
    }
}
