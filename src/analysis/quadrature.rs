//! Integrals of sampled profiles.

use super::error::{AnalysisError, check_grid, check_len};

/// ∫ y dx over the grid `xs` by the trapezoid rule (the grid need not be uniform).
pub fn trapezoid(xs: &[f64], ys: &[f64]) -> Result<f64, AnalysisError> {
    check_grid(xs)?;
    check_len("integrand samples", xs.len(), ys.len())?;
    Ok(trapezoid_unchecked(xs, ys))
}

pub(crate) fn trapezoid_unchecked(xs: &[f64], ys: &[f64]) -> f64 {
    xs.windows(2)
        .zip(ys.windows(2))
        .map(|(x, y)| 0.5 * (x[1] - x[0]) * (y[0] + y[1]))
        .sum()
}
