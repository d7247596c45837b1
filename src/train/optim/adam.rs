//! Adam, with PyTorch's `torch.optim.Adam` semantics (no weight decay, no AMSGrad).
//!
//! Per step t (from 1), for each parameter with gradient g:
//! m ← β1·m + (1−β1)·g, v ← β2·v + (1−β2)·g², then
//! p ← p − (lr / (1−β1^t)) · m / (√v / √(1−β2^t) + ε),
//! i.e. ε is added after the square root of the bias-corrected v̂, as PyTorch does. The
//! learning rate is an argument of each step so that schedules live outside the optimiser.
//! The moments are kept in the parameters' float type, as PyTorch keeps them in the
//! parameter dtype; the bias corrections are computed in f64 (PyTorch computes them as
//! Python floats) and rounded once.

use serde::{Deserialize, Serialize};

use crate::exec::Float;
use crate::exec::exact;

/// Adam's hyper-parameters other than the learning rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Decay of the first-moment average (PyTorch default 0.9).
    pub beta1: f64,
    /// Decay of the second-moment average (PyTorch default 0.999).
    pub beta2: f64,
    /// Added to √v̂ in the denominator (PyTorch default 1e-8).
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// A setting outside Adam's domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid Adam setting: {0}")]
pub struct AdamConfigError(String);

impl AdamConfig {
    /// Checks the ranges PyTorch checks: 0 ≤ β < 1 and ε ≥ 0, all finite.
    pub fn validate(&self) -> Result<(), AdamConfigError> {
        for (name, b) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(AdamConfigError(format!("{name} = {b} is not in [0, 1)")));
            }
        }
        if !(self.eps >= 0.0 && self.eps.is_finite()) {
            return Err(AdamConfigError(format!(
                "eps = {} is not a finite number ≥ 0",
                self.eps
            )));
        }
        Ok(())
    }
}

/// Everything Adam carries from one step to the next; checkpointed bit-exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "F: Float")]
pub struct AdamState<F> {
    /// First-moment running average, one per parameter.
    #[serde(with = "exact::vec")]
    pub m: Vec<F>,
    /// Second-moment running average, one per parameter.
    #[serde(with = "exact::vec")]
    pub v: Vec<F>,
    /// Steps taken so far (the t of the bias corrections).
    pub step: u64,
}

impl<F: Float> AdamState<F> {
    /// The state before the first step: zero moments.
    pub fn new(n_params: usize) -> Self {
        AdamState {
            m: vec![<F as Float>::zero(); n_params],
            v: vec![<F as Float>::zero(); n_params],
            step: 0,
        }
    }
}

/// The Adam optimiser over a flat parameter vector.
#[derive(Clone, Debug)]
pub struct Adam<F> {
    config: AdamConfig,
    state: AdamState<F>,
}

impl<F: Float> Adam<F> {
    /// A fresh optimiser for `n_params` parameters.
    pub fn new(n_params: usize, config: AdamConfig) -> Result<Self, AdamConfigError> {
        Self::resume(config, AdamState::new(n_params))
    }

    /// Continues from a saved state (its length fixes the parameter count).
    pub fn resume(config: AdamConfig, state: AdamState<F>) -> Result<Self, AdamConfigError> {
        config.validate()?;
        assert_eq!(
            state.m.len(),
            state.v.len(),
            "Adam moments differ in length"
        );
        Ok(Adam { config, state })
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    /// The state to checkpoint.
    pub fn state(&self) -> &AdamState<F> {
        &self.state
    }

    /// Takes one step of size `lr` along the gradient `grad` of the loss at `params`.
    ///
    /// # Panics
    /// If `params` or `grad` does not have the optimiser's length (a bug, not a user error).
    pub fn step(&mut self, params: &mut [F], grad: &[F], lr: f64) {
        self.step_groups(&mut [(params, lr)], grad);
    }

    /// One step over a vector held in parts, each with its own step size: the parts in
    /// order are the optimiser's vector, `grad` its gradient, and the moments are shared as
    /// for one vector (a part at rate 0 keeps its values; its moments still follow).
    ///
    /// # Panics
    /// If the parts or `grad` do not have the optimiser's length (a bug, not a user error).
    pub fn step_groups(&mut self, groups: &mut [(&mut [F], f64)], grad: &[F]) {
        let n = self.state.m.len();
        let total: usize = groups.iter().map(|(p, _)| p.len()).sum();
        assert!(
            total == n && grad.len() == n,
            "Adam over {n} parameters given {total} parameters and {} gradients",
            grad.len()
        );
        self.state.step += 1;
        let AdamConfig { beta1, beta2, eps } = self.config;
        // The exponent saturates long before i32::MAX steps matter: β^t is 0 in f64 by then.
        let t = i32::try_from(self.state.step).unwrap_or(i32::MAX);
        let bias1 = 1.0 - beta1.powi(t);
        let bias2_sqrt = (1.0 - beta2.powi(t)).sqrt();
        let bias2_sqrt = F::from_f64(bias2_sqrt);
        let (one_minus_b1, b2, one_minus_b2, eps) = (
            F::from_f64(1.0 - beta1),
            F::from_f64(beta2),
            F::from_f64(1.0 - beta2),
            F::from_f64(eps),
        );
        let AdamState { m, v, .. } = &mut self.state;
        let mut start = 0;
        for (params, lr) in groups.iter_mut() {
            let len = params.len();
            let step_size = F::from_f64(*lr / bias1);
            let (g, m, v) = (
                &grad[start..start + len],
                &mut m[start..start + len],
                &mut v[start..start + len],
            );
            start += len;
            for (((p, &g), m), v) in params.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                // PyTorch updates m by lerp towards g and groups the other products as
                // below; follow its rounding so f32 runs track PyTorch's as closely as
                // possible.
                *m += (g - *m) * one_minus_b1;
                *v = *v * b2 + one_minus_b2 * (g * g);
                let denom = v.sqrt() / bias2_sqrt + eps;
                *p -= step_size * (*m / denom);
            }
        }
    }
}
