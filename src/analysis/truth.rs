//! A field against its exact solution: at each evaluation time, the relative L2 error
//! ‖f − f*‖ / ‖f*‖ and the largest |f − f*| over the sample points; the summary is the worst
//! time. A non-finite prediction fails the score (a number computed around it would flatter
//! the run); an exact solution that is zero everywhere has no relative error, so only its
//! absolute error is reported.

use serde::Serialize;

use super::error::{AnalysisError, check_len};
use super::metrics::Scored;

/// One field at one time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthRow {
    /// The field.
    pub field: String,
    /// The time (none for a steady problem).
    pub t: Option<f64>,
    /// Sample points.
    pub n: usize,
    /// ‖f − f*‖₂ / ‖f*‖₂ (none when f* = 0 at every point).
    pub rel_l2: Option<f64>,
    /// max |f − f*|.
    pub max_abs_err: f64,
}

/// The worst row of each kind.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthSummary {
    /// The largest relative L2 error over fields and times (none if no row has one).
    pub worst_rel_l2: Option<f64>,
    /// The largest absolute error over fields, times and points.
    pub worst_max_abs_err: f64,
}

/// Every field against its truth at every evaluation time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthMetrics {
    /// One row per field and time.
    pub rows: Vec<TruthRow>,
    /// The worst, or why there is none.
    pub summary: Scored<TruthSummary>,
    /// The file of true values, when they come from a table (else exact solutions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// One field's predicted and exact values at one time's sample points.
pub struct TruthSample<'a> {
    /// The field.
    pub field: &'a str,
    /// The time (none for a steady problem).
    pub t: Option<f64>,
    /// The network's values.
    pub predicted: &'a [f64],
    /// The exact solution's values at the same points.
    pub exact: &'a [f64],
}

/// Scores every sample; fails if a prediction is not finite.
pub fn truth_metrics(samples: &[TruthSample]) -> Result<TruthMetrics, AnalysisError> {
    if samples.is_empty() {
        return Err(AnalysisError::Empty("truth samples"));
    }
    let mut rows = vec![];
    let mut bad = vec![];
    for s in samples {
        check_len("exact values", s.predicted.len(), s.exact.len())?;
        if s.predicted.is_empty() {
            return Err(AnalysisError::Empty("truth sample points"));
        }
        if s.exact.iter().any(|v| !v.is_finite()) {
            return Err(AnalysisError::NonFinite("the exact solution"));
        }
        if s.predicted.iter().any(|v| !v.is_finite()) {
            bad.push(match s.t {
                Some(t) => format!("{} at t = {t}", s.field),
                None => s.field.to_string(),
            });
        }
        let (mut diff2, mut exact2, mut max) = (0.0f64, 0.0f64, 0.0f64);
        for (&p, &e) in s.predicted.iter().zip(s.exact) {
            diff2 += (p - e) * (p - e);
            exact2 += e * e;
            max = max.max((p - e).abs());
        }
        rows.push(TruthRow {
            field: s.field.to_string(),
            t: s.t,
            n: s.predicted.len(),
            rel_l2: (exact2 > 0.0).then(|| (diff2 / exact2).sqrt()),
            max_abs_err: max,
        });
    }
    let summary = if bad.is_empty() {
        Scored::Ok(TruthSummary {
            worst_rel_l2: rows.iter().filter_map(|r| r.rel_l2).reduce(f64::max),
            worst_max_abs_err: rows.iter().map(|r| r.max_abs_err).fold(0.0, f64::max),
        })
    } else {
        Scored::Failed {
            reason: format!("not finite: {}", bad.join(", ")),
        }
    };
    Ok(TruthMetrics {
        rows,
        summary,
        source: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_and_absolute_errors_by_hand() {
        // f* = (3, 4), f = (3, 4.5): ‖f − f*‖ = 0.5, ‖f*‖ = 5.
        let s = [TruthSample {
            field: "u",
            t: Some(1.0),
            predicted: &[3.0, 4.5],
            exact: &[3.0, 4.0],
        }];
        let m = truth_metrics(&s).unwrap();
        assert_eq!(m.rows[0].rel_l2, Some(0.1));
        assert_eq!(m.rows[0].max_abs_err, 0.5);
        let zero = [TruthSample {
            field: "u",
            t: None,
            predicted: &[0.25],
            exact: &[0.0],
        }];
        let m = truth_metrics(&zero).unwrap();
        assert_eq!(m.rows[0].rel_l2, None);
        assert_eq!(m.summary.ok().unwrap().worst_max_abs_err, 0.25);
        let nan = [TruthSample {
            field: "u",
            t: Some(2.0),
            predicted: &[f64::NAN],
            exact: &[1.0],
        }];
        assert!(
            truth_metrics(&nan)
                .unwrap()
                .summary
                .failure()
                .unwrap()
                .contains("u at t = 2")
        );
    }
}
