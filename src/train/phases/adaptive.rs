//! Residual-based redraws of a term's interior points (`adaptive(...)`, the RAD and RAR-D of
//! Wu et al. 2023; see [`Rad`]): when one is due, a pool of uniform candidates is drawn in
//! the window, the term's own compiled evaluation gives its integrand ε = |weight · body ·
//! gate| at each candidate with the current network, and points are drawn from the pool with
//! replacement with probability ∝ ε^k / mean(ε^k) + c: the term's n points (RAD), or `add`
//! more to those it holds (RAR-D, whose points start as n uniform ones). The points are
//! kept, and trained on every step, until the next redraw; a window that widens a little
//! (a ramp) stretches them with it ([`stretch`]).
//!
//! Every draw comes from the run's generator, so a run is reproducible from its seed; the
//! points held between redraws are checkpointed (they depend on the network at the redraw,
//! which a resumed run no longer has).

use serde::{Deserialize, Serialize};

use crate::exec::loss::{TermBatch, TermEngine};
use crate::exec::{Float, Net, exact};
use crate::lang::model::Rad;

/// Candidates evaluated per pass of the network: bounds the memory of a large pool.
pub const POOL_CHUNK: usize = 2048;

/// When a term's held points were drawn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Drawn {
    /// The global step of the redraw.
    pub step: u64,
    /// The window the candidates were drawn in.
    #[serde(with = "exact::scalar")]
    pub window: f64,
}

/// How far the window's time span may move from the one the held points cover, as a
/// fraction of the larger span, for the points to be stretched with it instead of redrawn:
/// a ramp's steps (the window widening a little each step) stretch them, a new stage or
/// phase (a jump) redraws them. Redrawing at every step of a ramp would cost a pass over
/// the pool per step.
pub const STRETCH_LIMIT: f64 = 0.05;

/// What a term does with its held points at a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Due {
    /// Trains on them as they are.
    Keep,
    /// Moves their times with the window ([`stretch`]).
    Stretch {
        /// The span the points cover.
        then: f64,
        /// The window's span now.
        now: f64,
    },
    /// Draws new ones.
    Redraw,
}

/// What a term whose held points cover `drawn` (`None`: holds none) does at global step
/// `step` and `window`, with `span(w)` the time span of window w: redraw at every multiple
/// of `every` and on a jump of the window; stretch the points with a window that moved by
/// at most [`STRETCH_LIMIT`] (points of the old window would leave the new part
/// untrained); keep them otherwise.
pub fn due(
    rad: &Rad,
    drawn: Option<Drawn>,
    step: u64,
    window: f64,
    span: impl Fn(f64) -> f64,
) -> Due {
    let Some(d) = drawn else { return Due::Redraw };
    if step.is_multiple_of(rad.every) {
        return Due::Redraw;
    }
    if d.window == window {
        return Due::Keep;
    }
    let (then, now) = (span(d.window), span(window));
    if then > 0.0 && (now - then).abs() <= STRETCH_LIMIT * then.max(now) {
        Due::Stretch { then, now }
    } else {
        Due::Redraw
    }
}

/// Moves the times (coordinate `time`, from `lo`) of `batch`'s points from a span `then` to
/// `now`: each point keeps its fraction of the window, so the points cover the new window
/// as they covered the old, denser where they were drawn denser.
pub fn stretch<F: Float>(batch: &mut TermBatch<F>, time: usize, lo: f64, (then, now): (f64, f64)) {
    let f = now / then;
    for t in &mut batch.coords[time] {
        *t = F::from_f64(lo + (t.to_f64() - lo) * f);
    }
}

/// The unnormalised probabilities ε_i^k / mean(ε^k) + c of the candidates with integrands
/// `eps`. |ε| is used, scaled by its largest value first so no power overflows. A pool
/// with no finite positive residual, or any non-finite one, is drawn uniformly.
pub fn density(eps: &[f64], k: f64, c: f64) -> Vec<f64> {
    let top = eps.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    if !top.is_finite() || top <= 0.0 || eps.iter().any(|e| !e.is_finite()) {
        return vec![1.0; eps.len()];
    }
    let mut w: Vec<f64> = eps.iter().map(|e| (e.abs() / top).powf(k)).collect();
    // The largest is 1, so the mean is at least 1/len.
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    w.iter_mut().for_each(|x| *x = *x / mean + c);
    w
}

/// `n` indices drawn with replacement with probabilities ∝ `weights` (not all zero), one
/// `uniform` number each, by bisection of the cumulative sums.
pub fn draw_indices(weights: &[f64], n: usize, uniform: &mut dyn FnMut() -> f64) -> Vec<usize> {
    let mut cdf = Vec::with_capacity(weights.len());
    let mut total = 0.0;
    for &w in weights {
        total += w;
        cdf.push(total);
    }
    let last = weights.len() - 1;
    (0..n)
        .map(|_| {
            let u = uniform() * total;
            cdf.partition_point(|&x| x <= u).min(last)
        })
        .collect()
}

/// The integrand at every point of `pool` (the candidates), by the term's own `engine`
/// on chunks of [`POOL_CHUNK`] points, into `eps`.
pub fn integrands<F: Float>(
    engine: &mut TermEngine<F>,
    (net, params): (&Net<F>, &[F]),
    pool: &TermBatch<F>,
    window: f64,
    eps: &mut Vec<f64>,
) {
    eps.clear();
    let mut chunk = TermBatch::<F>::default();
    let mut start = 0;
    while start < pool.n {
        let end = (start + POOL_CHUNK).min(pool.n);
        chunk.n = end - start;
        chunk.coords = (pool.coords.iter())
            .map(|c| c[start..end].to_vec())
            .collect();
        engine.evaluate(net, params, &chunk, F::from_f64(window), None);
        engine.point_values(chunk.n, eps);
        start = end;
    }
}

/// Fills `out` with `n` of the `pool`'s points, drawn by `rad`'s density of `eps` (RAD).
pub fn choose<F: Float>(
    rad: &Rad,
    pool: &TermBatch<F>,
    eps: &[f64],
    n: usize,
    uniform: &mut dyn FnMut() -> f64,
    out: &mut TermBatch<F>,
) {
    *out = TermBatch {
        coords: vec![vec![]; pool.coords.len()],
        ..TermBatch::default()
    };
    append(rad, pool, eps, n, uniform, out);
}

/// Adds `n` of the `pool`'s points, drawn by `rad`'s density of `eps`, to the points of
/// `out` (RAR-D).
pub fn append<F: Float>(
    rad: &Rad,
    pool: &TermBatch<F>,
    eps: &[f64],
    n: usize,
    uniform: &mut dyn FnMut() -> f64,
    out: &mut TermBatch<F>,
) {
    let picked = draw_indices(&density(eps, rad.k, rad.c), n, uniform);
    for (dst, src) in out.coords.iter_mut().zip(&pool.coords) {
        dst.extend(picked.iter().map(|&i| src[i]));
    }
    out.n += n;
}

/// Keeps the first `len` points of `batch` (undoes [`append`]).
pub fn truncate<F: Float>(batch: &mut TermBatch<F>, len: usize) {
    batch.coords.iter_mut().for_each(|c| c.truncate(len));
    batch.n = len.min(batch.n);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::record::rng::TrainRng;

    fn rad(every: u64) -> Rad {
        Rad {
            every,
            pool: 10,
            k: 1.0,
            c: 1.0,
            add: None,
        }
    }

    #[test]
    fn redraws_fall_on_multiples_of_every_and_on_a_jump_of_the_window() {
        let r = rad(5);
        let at = |step, window| Some(Drawn { step, window });
        // The span of a window over [0, 2] in time.
        let span = |w: f64| w.clamp(0.0, 2.0);
        assert_eq!(due(&r, None, 3, 1.0, span), Due::Redraw);
        assert_eq!(due(&r, at(0, 1.0), 4, 1.0, span), Due::Keep);
        assert_eq!(due(&r, at(0, 1.0), 5, 1.0, span), Due::Redraw);
        assert_eq!(due(&r, at(5, 1.0), 7, 0.5, span), Due::Redraw);
        // A ramp's step: stretched, up to 5 % of the span either way.
        let s = |then, now| Due::Stretch { then, now };
        assert_eq!(due(&r, at(5, 1.0), 7, 1.05, span), s(1.0, 1.05));
        assert_eq!(due(&r, at(5, 1.0), 7, 0.96, span), s(1.0, 0.96));
        assert_eq!(due(&r, at(5, 1.0), 7, 1.06, span), Due::Redraw);
        // Past the domain's end the span does not move; from an empty one nothing stretches.
        assert_eq!(due(&r, at(5, 2.0), 7, 3.0, span), s(2.0, 2.0));
        assert_eq!(due(&r, at(5, 0.0), 7, 0.01, span), Due::Redraw);
    }

    #[test]
    fn a_stretch_keeps_every_point_s_fraction_of_the_window() {
        // Time is coordinate 1, from 1; the span goes from 2 to 3.
        let mut b = TermBatch::<f64> {
            n: 3,
            coords: vec![vec![5.0, 6.0, 7.0], vec![1.0, 2.0, 3.0]],
            ..TermBatch::default()
        };
        stretch(&mut b, 1, 1.0, (2.0, 3.0));
        assert_eq!(b.coords, vec![vec![5.0, 6.0, 7.0], vec![1.0, 2.5, 4.0]]);
    }

    #[test]
    fn the_density_is_eps_to_the_k_over_its_mean_plus_c() {
        let w = density(&[1.0, -3.0, 0.0, 2.0], 2.0, 0.5);
        // ε^2 = 1, 9, 0, 4; mean 3.5.
        let want = [1.0 / 3.5 + 0.5, 9.0 / 3.5 + 0.5, 0.5, 4.0 / 3.5 + 0.5];
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{w:?}");
        }
        assert_eq!(density(&[0.0, 0.0], 1.0, 0.0), vec![1.0, 1.0]);
        assert_eq!(density(&[1.0, f64::NAN], 1.0, 0.0), vec![1.0, 1.0]);
        // Huge residuals and powers: scaled, not overflowed.
        let big = density(&[1e300, 1e299], 4.0, 0.0);
        assert!((big[0] / big[1] - 1e4).abs() < 1e-6, "{big:?}");
    }

    /// With a known ε, the frequencies of 200 000 draws match the density: each cell's count
    /// is within 5 standard deviations of its binomial mean, and a zero weight is never drawn.
    #[test]
    fn draws_follow_the_density() {
        let eps = [0.0, 1.0, 2.0, 3.0, 4.0, 10.0];
        let (k, c) = (1.5, 0.2);
        let w = density(&eps, k, c);
        let total: f64 = w.iter().sum();
        let mut rng = TrainRng::from_seed(11);
        let n = 200_000;
        let mut counts = [0usize; 6];
        for i in draw_indices(&w, n, &mut || rng.uniform()) {
            counts[i] += 1;
        }
        for (j, &count) in counts.iter().enumerate() {
            let p = w[j] / total;
            let (mean, sd) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
            assert!(
                (count as f64 - mean).abs() <= 5.0 * sd,
                "cell {j}: {count} drawn, {mean:.0} ± {sd:.0} expected"
            );
        }
        let zero = draw_indices(&[0.0, 1.0, 0.0], 1000, &mut || rng.uniform());
        assert!(zero.iter().all(|&i| i == 1));
    }
}
