//! Errors a caller can cause when handing data to `analysis`: grids and samples that do not
//! fit together, thresholds or masses that make no sense, figures that cannot be written.
//!
//! A run that *failed* (a dry or non-finite field) is not an error here: it is a scored
//! outcome (`Scored::Failed`) so that a report can say so next to the runs that worked.

/// Why `analysis` refused its input or could not write a figure.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Two sequences that must pair up element by element have different lengths.
    #[error("{what}: expected {expected} values, found {found}")]
    LengthMismatch {
        /// Which sequence is the wrong length.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// A sampling grid needs at least two points to define edges and integrals.
    #[error("a grid needs at least 2 points, found {0}")]
    GridTooShort(usize),
    /// Grid coordinates must be finite and strictly increasing.
    #[error("grid point {index} ({value}) is not finite or not greater than the one before")]
    GridNotIncreasing {
        /// Index of the offending point.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The wet/dry threshold must be a finite, non-negative depth.
    #[error("threshold must be finite and >= 0, found {0}")]
    BadThreshold(f64),
    /// The reference mass must be finite and positive (relative errors divide by it).
    #[error("reference mass M0 must be finite and > 0, found {0}")]
    BadMass(f64),
    /// A list that must not be empty is empty.
    #[error("{0}: no entries")]
    Empty(&'static str),
    /// Values that must be finite (an exact solution) are not.
    #[error("{0} is not finite at some sample point")]
    NonFinite(&'static str),
    /// Two fields being compared are not at the same time.
    #[error("snapshot {index}: times differ ({a} vs {b})")]
    TimeMismatch {
        /// Index of the snapshot pair.
        index: usize,
        /// Time of the first field.
        a: f64,
        /// Time of the second field.
        b: f64,
    },
    /// Figure input that cannot be drawn (for instance no finite value to set an axis by).
    #[error("figure {figure}: {message}")]
    PlotInput {
        /// Which figure.
        figure: &'static str,
        /// What is wrong with its input.
        message: String,
    },
    /// The drawing backend failed (typically the file could not be written).
    #[error("figure {path}: {message}")]
    PlotBackend {
        /// The file being written.
        path: String,
        /// The backend's message.
        message: String,
    },
}

/// Checks that `xs` is a usable grid: at least two points, finite, strictly increasing.
pub(crate) fn check_grid(xs: &[f64]) -> Result<(), AnalysisError> {
    if xs.len() < 2 {
        return Err(AnalysisError::GridTooShort(xs.len()));
    }
    for (i, &x) in xs.iter().enumerate() {
        if !x.is_finite() || (i > 0 && x <= xs[i - 1]) {
            return Err(AnalysisError::GridNotIncreasing { index: i, value: x });
        }
    }
    Ok(())
}

/// Checks that a sample sequence pairs up with its grid.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    found: usize,
) -> Result<(), AnalysisError> {
    if expected == found {
        Ok(())
    } else {
        Err(AnalysisError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

/// Checks the wet/dry threshold.
pub(crate) fn check_threshold(threshold: f64) -> Result<(), AnalysisError> {
    if threshold.is_finite() && threshold >= 0.0 {
        Ok(())
    } else {
        Err(AnalysisError::BadThreshold(threshold))
    }
}
