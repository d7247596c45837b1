//! Two runs of the same problem side by side on one grid (typically a PINN against the
//! finite-volume reference): L1 distance of h and u at each time, and the edge errors of the
//! first against the edges of the second, treated as truth.
//!
//! The velocity of a depth-averaged model is only meaningful where there is material: the
//! reference sets it to 0 in dry cells while a network's u is unconstrained there. So besides
//! ∫|u_a − u_b| dx over the whole grid, `l1_u_wet` integrates only where the reference is wet.

use serde::Serialize;

use super::edges::{Edges, edges_from_samples};
use super::error::{AnalysisError, check_grid, check_len, check_threshold};
use super::format::sig4;
use super::metrics::{EdgeSummary, Scored, edge_problems, summarise};
use super::quadrature::trapezoid_unchecked;

/// Depth and velocity profiles at one time, sampled on the caller's grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FieldSnapshot {
    /// Time.
    pub t: f64,
    /// Depth at each grid point.
    pub h: Vec<f64>,
    /// Velocity at each grid point.
    pub u: Vec<f64>,
}

/// The two runs at one time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparisonRow {
    /// Time.
    pub t: f64,
    /// ∫ |h_model − h_ref| dx.
    pub l1_h: f64,
    /// ∫ |u_model − u_ref| dx over the whole grid.
    pub l1_u: f64,
    /// ∫ |u_model − u_ref| dx over the reference's wet set (integrand 0 where h_ref ≤ threshold).
    pub l1_u_wet: f64,
    /// Edges of the model.
    pub model: Edges,
    /// Edges of the reference.
    pub reference: Edges,
    /// model − reference front, when both have edges.
    pub d_front: Option<f64>,
    /// model − reference rear, when both have edges.
    pub d_rear: Option<f64>,
}

/// Headline numbers of a comparison.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ComparisonSummary {
    /// Edge errors of the model against the reference's edges over all times.
    pub edges: EdgeSummary,
    /// max over times of `l1_h`.
    pub max_l1_h: f64,
    /// max over times of `l1_u`.
    pub max_l1_u: f64,
    /// max over times of `l1_u_wet`.
    pub max_l1_u_wet: f64,
}

/// A model compared with a reference at a list of times.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// One row per time.
    pub rows: Vec<ComparisonRow>,
    /// The summary, or why there is none (either field dry or not finite at some time).
    pub summary: Scored<ComparisonSummary>,
    /// Split profiles of either field.
    pub warnings: Vec<String>,
}

/// Compares `model[i]` with `reference[i]` on grid `xs`; both lists must hold the same times.
pub fn compare_fields(
    xs: &[f64],
    threshold: f64,
    model: &[FieldSnapshot],
    reference: &[FieldSnapshot],
) -> Result<Comparison, AnalysisError> {
    check_grid(xs)?;
    check_threshold(threshold)?;
    if model.is_empty() {
        return Err(AnalysisError::Empty("model snapshots"));
    }
    check_len("reference snapshots", model.len(), reference.len())?;

    let mut rows = Vec::with_capacity(model.len());
    for (i, (a, b)) in model.iter().zip(reference).enumerate() {
        if (a.t - b.t).abs() > 1e-9 * a.t.abs().max(1.0) {
            return Err(AnalysisError::TimeMismatch {
                index: i,
                a: a.t,
                b: b.t,
            });
        }
        for (what, v) in [
            ("model h", &a.h),
            ("model u", &a.u),
            ("reference h", &b.h),
            ("reference u", &b.u),
        ] {
            check_len(what, xs.len(), v.len())?;
        }
        let dh: Vec<f64> = a.h.iter().zip(&b.h).map(|(p, q)| (p - q).abs()).collect();
        let du: Vec<f64> = a.u.iter().zip(&b.u).map(|(p, q)| (p - q).abs()).collect();
        let du_wet: Vec<f64> = du
            .iter()
            .zip(&b.h)
            .map(|(d, h)| if *h > threshold { *d } else { 0.0 })
            .collect();
        let model_edges = edges_from_samples(xs, &a.h, threshold)?;
        let reference_edges = edges_from_samples(xs, &b.h, threshold)?;
        let d = match (model_edges.outermost(), reference_edges.outermost()) {
            (Some((ra, fa)), Some((rb, fb))) => Some((fa - fb, ra - rb)),
            _ => None,
        };
        rows.push(ComparisonRow {
            t: a.t,
            l1_h: trapezoid_unchecked(xs, &dh),
            l1_u: trapezoid_unchecked(xs, &du),
            l1_u_wet: trapezoid_unchecked(xs, &du_wet),
            model: model_edges,
            reference: reference_edges,
            d_front: d.map(|d| d.0),
            d_rear: d.map(|d| d.1),
        });
    }

    let of = |pick: fn(&ComparisonRow) -> &Edges| -> Vec<(f64, &Edges)> {
        rows.iter().map(|r| (r.t, pick(r))).collect()
    };
    let (model_failure, mut warnings) = edge_problems(&of(|r| &r.model), "model ");
    let (reference_failure, reference_warnings) =
        edge_problems(&of(|r| &r.reference), "reference ");
    warnings.extend(reference_warnings);
    let mut failure: Vec<String> = model_failure.into_iter().chain(reference_failure).collect();
    // Edges only look at h; a non-finite u would vanish from the maxima (f64::max skips NaN).
    for (who, fields) in [("model", model), ("reference", reference)] {
        let bad: Vec<String> = fields
            .iter()
            .filter(|f| f.u.iter().any(|v| !v.is_finite()))
            .map(|f| sig4(f.t))
            .collect();
        if !bad.is_empty() {
            failure.push(format!("{who} non-finite u at t = {}", bad.join(", ")));
        }
    }

    let summary = if !failure.is_empty() {
        Scored::Failed {
            reason: failure.join("; "),
        }
    } else {
        let max = |pick: fn(&ComparisonRow) -> f64| {
            rows.iter().map(pick).fold(f64::NEG_INFINITY, f64::max)
        };
        Scored::Ok(ComparisonSummary {
            edges: summarise(rows.iter().filter_map(|r| Some((r.d_front?, r.d_rear?)))),
            max_l1_h: max(|r| r.l1_h),
            max_l1_u: max(|r| r.l1_u),
            max_l1_u_wet: max(|r| r.l1_u_wet),
        })
    };
    Ok(Comparison {
        rows,
        summary,
        warnings,
    })
}
