//! Adaptive term weights from gradient norms (a phase's `balance = grad_norm(every, alpha)`):
//! every `every` steps, each active term k gets the target weight mean_j ‖∇L_j‖ / ‖∇L_k‖, so
//! that every term pulls on the parameters as hard as the average term, and its weight moves
//! there as λ_k ← alpha · λ_k + (1 − alpha) · target (Wang, Wang & Perdikaris 2023; the jaxpi
//! library's `grad_norm` scheme uses the mean, as here, so balanced terms keep weight 1).
//!
//! A term whose gradient is zero (e.g. a data term before its first row enters the window)
//! has no target: its weight stays, and it does not count in the mean.

use serde::{Deserialize, Serialize};

/// The balance weight of every loss term of a model (1 until a balanced phase moves it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Balancer {
    /// λ_k by loss-term index (exact text in checkpoints, so a resumed run is identical).
    #[serde(with = "crate::exec::exact::vec")]
    pub weights: Vec<f64>,
}

impl Balancer {
    /// Every weight 1.
    pub fn new(n_terms: usize) -> Balancer {
        Balancer {
            weights: vec![1.0; n_terms],
        }
    }

    /// One update from the `active` terms' own gradient norms (in the order of `active`).
    pub fn update(&mut self, active: &[usize], norms: &[f64], alpha: f64) {
        let live: Vec<(usize, f64)> = (active.iter().copied())
            .zip(norms.iter().copied())
            .filter(|&(_, n)| n > 0.0 && n.is_finite())
            .collect();
        if live.is_empty() {
            return;
        }
        let mean = live.iter().map(|&(_, n)| n).sum::<f64>() / live.len() as f64;
        for (k, n) in live {
            let target = mean / n;
            self.weights[k] = alpha * self.weights[k] + (1.0 - alpha) * target;
        }
    }

    /// Whether a phase with this balance updates before its step `step` (0-based).
    pub fn due(every: u64, step: u64) -> bool {
        step % every == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_move_towards_mean_norm_over_own_norm() {
        // Terms 0, 2, 3 active with norms 1, 4, 0 (term 3 has no gradient yet); term 1 idle.
        let mut b = Balancer::new(4);
        b.update(&[0, 2, 3], &[1.0, 4.0, 0.0], 0.9);
        // mean over the live terms = 2.5: targets 2.5 and 0.625.
        assert!((b.weights[0] - (0.9 + 0.1 * 2.5)).abs() < 1e-15);
        assert!((b.weights[2] - (0.9 + 0.1 * 0.625)).abs() < 1e-15);
        assert_eq!((b.weights[1], b.weights[3]), (1.0, 1.0));
        // alpha = 0 jumps to the target; equal norms keep weight 1.
        let mut c = Balancer::new(2);
        c.update(&[0, 1], &[3.0, 3.0], 0.0);
        assert_eq!(c.weights, vec![1.0, 1.0]);
        c.update(&[0, 1], &[1.0, 3.0], 0.0);
        assert_eq!(c.weights, vec![2.0, 2.0 / 3.0]);
    }

    #[test]
    fn updates_fall_on_multiples_of_every() {
        let due: Vec<u64> = (0..250).filter(|&s| Balancer::due(100, s)).collect();
        assert_eq!(due, vec![0, 100, 200]);
    }
}
