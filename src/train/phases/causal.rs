//! Causal weights of a term (`causal(slabs = S, eps = e)` in a spec): its points are split by
//! time into S equal slabs of the window [t_lo, window], and slab i is weighted by
//! w_i = exp(-e · Σ_{j<i} L_j), where L_j is slab j's mean of weight · body (Wang, Sankaran
//! & Perdikaris, "Respecting causality is all you need for training physics-informed neural
//! networks", 2022). A later slab counts only once the ones before it are fitted.
//!
//! The term's value is Σ_i w_i · (sum of slab i) / (points of all slabs): with every w_i = 1
//! (e = 0) it is the term without causal weights. The weights are constants of the step.

use crate::exec::Float;
use crate::exec::loss::TermBatch;

/// The weight of each slab from the slabs' mean losses, in time order.
pub fn slab_weights(means: &[f64], eps: f64) -> Vec<f64> {
    let mut before = 0.0;
    means
        .iter()
        .map(|&l| {
            let w = (-eps * before).exp();
            before += l;
            w
        })
        .collect()
}

/// The slab of time `t` among `slabs` equal slabs of [t_lo, window]; times at or past the
/// window's end fall in the last slab, and a window of zero width has everything in slab 0.
pub fn slab_of(t: f64, t_lo: f64, window: f64, slabs: usize) -> usize {
    let width = window - t_lo;
    if !(width > 0.0) {
        return 0;
    }
    let s = ((t - t_lo) / width * slabs as f64).floor();
    (s.max(0.0) as usize).min(slabs - 1)
}

/// Splits a pointwise batch (its own coordinates only) into one batch per slab of the time
/// coordinate `time`, keeping the points' order within each slab.
pub fn split_by_slab<F: Float>(
    batch: &TermBatch<F>,
    time: usize,
    t_lo: f64,
    window: f64,
    out: &mut Vec<TermBatch<F>>,
    slabs: usize,
) {
    out.resize_with(slabs, TermBatch::default);
    let nc = batch.coords.len();
    for b in out.iter_mut() {
        b.n = 0;
        b.coords.resize(nc, vec![]);
        b.coords.iter_mut().for_each(Vec::clear);
        b.inputs.clear();
        b.group_coords.clear();
        b.grid_weights.clear();
    }
    for i in 0..batch.n {
        let s = slab_of(batch.coords[time][i].to_f64(), t_lo, window, slabs);
        let b = &mut out[s];
        for (dst, src) in b.coords.iter_mut().zip(&batch.coords) {
            dst.push(src[i]);
        }
        b.n += 1;
    }
}

/// A causal term's value and the gradient scale of each slab, from the slabs' sums of
/// weight · body and their point counts. Also returns the weights.
pub fn combine(sums: &[(f64, f64)], eps: f64) -> (f64, Vec<f64>, Vec<f64>) {
    let means: Vec<f64> = sums
        .iter()
        .map(|&(t, c)| if c > 0.0 { t / c } else { 0.0 })
        .collect();
    let w = slab_weights(&means, eps);
    let count: f64 = sums.iter().map(|s| s.1).sum();
    if count == 0.0 {
        return (0.0, vec![0.0; sums.len()], w);
    }
    let value = sums.iter().zip(&w).map(|(s, w)| w * s.0).sum::<f64>() / count;
    let scales = w.iter().map(|w| w / count).collect();
    (value, scales, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_fall_with_the_loss_before_each_slab() {
        let w = slab_weights(&[0.5, 1.0, 0.0, 2.0], 2.0);
        let want = [1.0, (-1.0f64).exp(), (-3.0f64).exp(), (-3.0f64).exp()];
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{w:?}");
        }
        assert_eq!(slab_weights(&[5.0, 7.0], 0.0), vec![1.0, 1.0]);
    }

    #[test]
    fn slabs_cover_the_window() {
        assert_eq!(slab_of(0.0, 0.0, 2.0, 4), 0);
        assert_eq!(slab_of(0.49, 0.0, 2.0, 4), 0);
        assert_eq!(slab_of(0.5, 0.0, 2.0, 4), 1);
        assert_eq!(slab_of(1.99, 0.0, 2.0, 4), 3);
        assert_eq!(slab_of(2.0, 0.0, 2.0, 4), 3);
        assert_eq!(slab_of(1.0, 1.0, 1.0, 4), 0);
    }

    #[test]
    fn combined_value_is_the_weighted_mean() {
        // Slab means 1 and 3 (sums 2 and 3 over 2 and 1 points), eps 0.5: weights 1, e^-0.5.
        let (v, sc, w) = combine(&[(2.0, 2.0), (3.0, 1.0)], 0.5);
        let w1 = (-0.5f64).exp();
        assert!((v - (2.0 + w1 * 3.0) / 3.0).abs() < 1e-15);
        assert!((sc[0] - 1.0 / 3.0).abs() < 1e-15 && (sc[1] - w1 / 3.0).abs() < 1e-15);
        assert_eq!(w[0], 1.0);
        // eps = 0: the plain mean.
        assert!((combine(&[(2.0, 2.0), (3.0, 1.0)], 0.0).0 - 5.0 / 3.0).abs() < 1e-15);
    }
}
