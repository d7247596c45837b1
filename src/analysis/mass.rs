//! Mass conservation of a run: M(t) = ∫ h dx by the trapezoid rule on the sampling grid, and
//! its largest relative departure from the initial mass M0 over the evaluation times.
//!
//! The caller chooses M0 (the exact mass of the initial condition, or the trapezoid of the
//! initial profile on the same grid) and passes it in, so the number's meaning is explicit.

use serde::Serialize;

use super::edges::{Edges, edges_from_samples};
use super::error::{AnalysisError, check_grid, check_len, check_threshold};
use super::metrics::{Scored, edge_problems};
use super::quadrature::trapezoid_unchecked;

/// A depth profile h(x) at one time, sampled on the caller's grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Snapshot {
    /// Time of the profile.
    pub t: f64,
    /// Depth at each grid point.
    pub h: Vec<f64>,
}

/// Mass at one evaluation time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MassRow {
    /// Time.
    pub t: f64,
    /// M(t) = ∫ h dx (trapezoid).
    pub mass: f64,
    /// 100 · |M(t) − M0| / M0.
    pub rel_err_pct: f64,
    /// The profile's edges, so a dry time is visible next to its mass.
    pub edges: Edges,
}

/// The headline mass number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MassSummary {
    /// max over evaluation times of 100 · |M(t) − M0| / M0.
    pub max_rel_err_pct: f64,
    /// The time at which the maximum occurs (the first, on ties).
    pub t_at_max: f64,
}

/// Mass of a run at each evaluation time and the largest relative error.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MassMetrics {
    /// The reference mass.
    pub m0: f64,
    /// One row per evaluation time, in the order given.
    pub rows: Vec<MassRow>,
    /// The summary, or why there is none: any dry or non-finite profile fails the run, since
    /// a collapsed field is a failure of the method however its mass happens to come out.
    pub summary: Scored<MassSummary>,
    /// Split profiles (still scored).
    pub warnings: Vec<String>,
}

/// Mass error of `snapshots` on grid `xs` relative to `m0`; `threshold` classifies dry times.
pub fn mass_metrics(
    xs: &[f64],
    snapshots: &[Snapshot],
    m0: f64,
    threshold: f64,
) -> Result<MassMetrics, AnalysisError> {
    check_grid(xs)?;
    check_threshold(threshold)?;
    if !(m0.is_finite() && m0 > 0.0) {
        return Err(AnalysisError::BadMass(m0));
    }
    if snapshots.is_empty() {
        return Err(AnalysisError::Empty("mass snapshots"));
    }
    let mut rows = Vec::with_capacity(snapshots.len());
    for s in snapshots {
        check_len("snapshot depth samples", xs.len(), s.h.len())?;
        let mass = trapezoid_unchecked(xs, &s.h);
        rows.push(MassRow {
            t: s.t,
            mass,
            rel_err_pct: 100.0 * (mass - m0).abs() / m0,
            edges: edges_from_samples(xs, &s.h, threshold)?,
        });
    }
    let labelled: Vec<(f64, &Edges)> = rows.iter().map(|r| (r.t, &r.edges)).collect();
    let (failure, warnings) = edge_problems(&labelled, "");
    let summary = match failure {
        Some(reason) => Scored::Failed { reason },
        None => {
            let mut worst = &rows[0];
            for r in &rows[1..] {
                if r.rel_err_pct > worst.rel_err_pct {
                    worst = r;
                }
            }
            Scored::Ok(MassSummary {
                max_rel_err_pct: worst.rel_err_pct,
                t_at_max: worst.t,
            })
        }
    };
    Ok(MassMetrics {
        m0,
        rows,
        summary,
        warnings,
    })
}
