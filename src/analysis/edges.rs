//! Flow edges from a sampled depth profile, as the paper measures them: sample h on a uniform
//! grid and take the outermost grid points whose depth exceeds a threshold as rear and front.
//!
//! Positions are grid points, not interpolated crossings, so that numbers match the paper's
//! procedure; the grid spacing is the resolution. Profiles that the single-number edge hides
//! are reported as such: no wet point at all (`Dry`, e.g. a network that collapsed to h ≈ 0),
//! several separate wet stretches (`Split`), or samples that are not numbers (`NonFinite`).

use serde::Serialize;

use super::error::{AnalysisError, check_grid, check_len, check_threshold};

/// The wet extent of one depth profile.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Edges {
    /// No grid point has h above the threshold.
    Dry,
    /// One contiguous wet stretch from `rear` to `front` (grid points, rear ≤ front).
    Single {
        /// Upslope edge: smallest x with h > threshold.
        rear: f64,
        /// Downslope edge: largest x with h > threshold.
        front: f64,
    },
    /// Several separate wet stretches; `rear`/`front` are still the outermost wet points.
    Split {
        /// Smallest x with h > threshold.
        rear: f64,
        /// Largest x with h > threshold.
        front: f64,
        /// Each wet stretch as (first, last) wet grid point, in increasing x.
        segments: Vec<(f64, f64)>,
    },
    /// Some samples are NaN or infinite, so no edge can be trusted.
    NonFinite {
        /// How many samples are not finite.
        count: usize,
        /// The grid coordinate of the first of them.
        first_x: f64,
    },
}

impl Edges {
    /// Number of wet stretches (0 when dry or not finite).
    pub fn segment_count(&self) -> usize {
        match self {
            Edges::Dry | Edges::NonFinite { .. } => 0,
            Edges::Single { .. } => 1,
            Edges::Split { segments, .. } => segments.len(),
        }
    }

    /// The outermost wet points as `(rear, front)`, if the profile has any that count.
    pub fn outermost(&self) -> Option<(f64, f64)> {
        match *self {
            Edges::Single { rear, front } | Edges::Split { rear, front, .. } => Some((rear, front)),
            Edges::Dry | Edges::NonFinite { .. } => None,
        }
    }
}

/// `n` equally spaced points from `x_min` to `x_max`, both included (the paper: 1,200 on
/// [0, 22]). The last point is exactly `x_max`; `n = 1` gives `[x_min]`, `n = 0` nothing.
pub fn uniform_grid(x_min: f64, x_max: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![x_min],
        _ => {
            let last = (n - 1) as f64;
            // Interpolate from both ends rather than accumulate a step, so the end points
            // are exact and no rounding drifts along the grid.
            (0..n)
                .map(|i| {
                    let s = i as f64 / last;
                    x_min * (1.0 - s) + x_max * s
                })
                .collect()
        }
    }
}

/// Edges of the profile `hs` sampled at `xs`: wet means `h > threshold` (strictly).
///
/// `xs` must be finite and strictly increasing and as long as `hs`; the threshold finite and
/// non-negative. Non-finite depths give `Edges::NonFinite`, not an error: they are a
/// property of the run being evaluated, not of the call.
pub fn edges_from_samples(xs: &[f64], hs: &[f64], threshold: f64) -> Result<Edges, AnalysisError> {
    check_grid(xs)?;
    check_len("depth samples", xs.len(), hs.len())?;
    check_threshold(threshold)?;

    let bad: Vec<usize> = (0..hs.len()).filter(|&i| !hs[i].is_finite()).collect();
    if let Some(&first) = bad.first() {
        return Ok(Edges::NonFinite {
            count: bad.len(),
            first_x: xs[first],
        });
    }

    let mut segments: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<usize> = None;
    for i in 0..hs.len() {
        let wet = hs[i] > threshold;
        match (wet, open) {
            (true, None) => open = Some(i),
            (false, Some(start)) => {
                segments.push((xs[start], xs[i - 1]));
                open = None;
            }
            _ => {}
        }
    }
    if let Some(start) = open {
        segments.push((xs[start], xs[xs.len() - 1]));
    }

    Ok(match segments.len() {
        0 => Edges::Dry,
        1 => Edges::Single {
            rear: segments[0].0,
            front: segments[0].1,
        },
        _ => Edges::Split {
            rear: segments[0].0,
            front: segments[segments.len() - 1].1,
            segments,
        },
    })
}
