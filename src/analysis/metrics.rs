//! Edge errors of a run against observed (front, rear) rows: the paper's track_err, the RMSE
//! of each edge and the largest edge error.
//!
//! A row whose predicted profile is dry (or not finite) has no edge to compare, and dropping
//! it would flatter the run, so any such row turns the whole score into `Scored::Failed`
//! with the times named. Split profiles are still scored on their outermost wet points, with a
//! warning, because that is what the paper's definition measures.

use serde::Serialize;

use super::edges::Edges;
use super::error::{AnalysisError, check_len};
use super::format::sig4;

/// One observed row: the measured front and rear position at time `t`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Observation {
    /// Time of the observation.
    pub t: f64,
    /// Observed front (downslope edge) position.
    pub front: f64,
    /// Observed rear (upslope edge) position.
    pub rear: f64,
}

/// A score that is either a set of numbers or a failure that says why there are none.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Scored<T> {
    /// Every row could be scored.
    Ok(T),
    /// Some rows could not be scored; no numbers are given.
    Failed {
        /// Which rows failed and how, e.g. "dry at t = 5.100, 8.500".
        reason: String,
    },
}

impl<T> Scored<T> {
    /// The numbers, if the score did not fail.
    pub fn ok(&self) -> Option<&T> {
        match self {
            Scored::Ok(v) => Some(v),
            Scored::Failed { .. } => None,
        }
    }

    /// The failure message, if it failed.
    pub fn failure(&self) -> Option<&str> {
        match self {
            Scored::Ok(_) => None,
            Scored::Failed { reason } => Some(reason),
        }
    }
}

/// Edge error summary over N scored rows (Δ = predicted − observed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EdgeSummary {
    /// Number of rows N.
    pub n: usize,
    /// (1/N) Σ (Δfront² + Δrear²).
    pub track_err: f64,
    /// sqrt((1/N) Σ Δfront²).
    pub rmse_front: f64,
    /// sqrt((1/N) Σ Δrear²).
    pub rmse_rear: f64,
    /// max over rows and both edges of |Δ|.
    pub max_abs_err: f64,
}

/// One observed row next to the predicted edges at its time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EdgeRow {
    /// The observation.
    pub observed: Observation,
    /// The predicted edges at `observed.t`.
    pub predicted: Edges,
    /// predicted − observed front, when the prediction has edges.
    pub d_front: Option<f64>,
    /// predicted − observed rear, when the prediction has edges.
    pub d_rear: Option<f64>,
}

/// Edge errors of a run against observations, row by row and summarised.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EdgeMetrics {
    /// Every row, in the order given.
    pub rows: Vec<EdgeRow>,
    /// The summary, or why there is none.
    pub summary: Scored<EdgeSummary>,
    /// Things that were scored but deserve a look (split profiles).
    pub warnings: Vec<String>,
}

impl EdgeMetrics {
    /// Warns about the rows whose predicted front is the last grid point `x_end`: the wet
    /// region reaches the domain's downslope end there (a film over the whole bed, or flow
    /// leaving the domain), so that front is the domain's, not the flow's, and its error says
    /// little. A run like that is usually a failed fit even when no profile is dry.
    pub fn warn_fronts_at_end(&mut self, x_end: f64) {
        let times: Vec<String> = (self.rows.iter())
            .filter(|r| r.predicted.outermost().is_some_and(|(_, f)| f >= x_end))
            .map(|r| sig4(r.observed.t))
            .collect();
        if !times.is_empty() {
            self.warnings.push(format!(
                "front at the domain's end (x = {}) at t = {}: the wet region reaches the \
                 boundary, so those fronts are the domain's, not the flow's",
                sig4(x_end),
                times.join(", ")
            ));
        }
    }
}

/// Scores `predicted[i]` against `observed[i]` (the caller passes the rows to score, e.g. the
/// held-out ones; the paper's track_err uses its N = 4 held-out rows).
pub fn edge_metrics(
    observed: &[Observation],
    predicted: &[Edges],
) -> Result<EdgeMetrics, AnalysisError> {
    if observed.is_empty() {
        return Err(AnalysisError::Empty("observed rows"));
    }
    check_len("predicted edges", observed.len(), predicted.len())?;

    let rows: Vec<EdgeRow> = observed
        .iter()
        .zip(predicted)
        .map(|(obs, pred)| {
            let d = pred
                .outermost()
                .map(|(rear, front)| (front - obs.front, rear - obs.rear));
            EdgeRow {
                observed: *obs,
                predicted: pred.clone(),
                d_front: d.map(|d| d.0),
                d_rear: d.map(|d| d.1),
            }
        })
        .collect();

    let labelled: Vec<(f64, &Edges)> = rows.iter().map(|r| (r.observed.t, &r.predicted)).collect();
    let (failure, warnings) = edge_problems(&labelled, "");
    let summary = match failure {
        Some(reason) => Scored::Failed { reason },
        // No failure means every row has both differences.
        None => Scored::Ok(summarise(
            rows.iter().filter_map(|r| Some((r.d_front?, r.d_rear?))),
        )),
    };
    Ok(EdgeMetrics {
        rows,
        summary,
        warnings,
    })
}

/// The summary of edge differences (Δfront, Δrear); the caller guarantees at least one.
pub(crate) fn summarise(diffs: impl Iterator<Item = (f64, f64)>) -> EdgeSummary {
    let (mut n, mut sf, mut sr, mut max) = (0usize, 0.0, 0.0, 0.0f64);
    for (df, dr) in diffs {
        n += 1;
        sf += df * df;
        sr += dr * dr;
        max = max.max(df.abs()).max(dr.abs());
    }
    let nf = n as f64;
    EdgeSummary {
        n,
        track_err: (sf + sr) / nf,
        rmse_front: (sf / nf).sqrt(),
        rmse_rear: (sr / nf).sqrt(),
        max_abs_err: max,
    }
}

/// The failure message (dry or non-finite times) and the warnings (split times) for a list of
/// (time, edges). `who` prefixes the messages when several fields are involved ("model ").
pub(crate) fn edge_problems(rows: &[(f64, &Edges)], who: &str) -> (Option<String>, Vec<String>) {
    let times = |pick: fn(&Edges) -> bool| -> Vec<String> {
        rows.iter()
            .filter(|(_, e)| pick(e))
            .map(|(t, _)| sig4(*t))
            .collect()
    };
    let dry = times(|e| matches!(e, Edges::Dry));
    let non_finite = times(|e| matches!(e, Edges::NonFinite { .. }));

    let mut parts = Vec::new();
    if !dry.is_empty() {
        parts.push(format!(
            "{who}dry (no point above threshold) at t = {}",
            dry.join(", ")
        ));
    }
    if !non_finite.is_empty() {
        parts.push(format!(
            "{who}non-finite h at t = {}",
            non_finite.join(", ")
        ));
    }
    let failure = (!parts.is_empty()).then(|| parts.join("; "));

    let warnings = rows
        .iter()
        .filter_map(|(t, e)| match e {
            Edges::Split { segments, .. } => {
                let list: Vec<String> = segments
                    .iter()
                    .map(|(a, b)| format!("[{}, {}]", sig4(*a), sig4(*b)))
                    .collect();
                Some(format!(
                    "{who}split at t = {}: {} wet stretches {}; outermost edges used",
                    sig4(*t),
                    segments.len(),
                    list.join(" ")
                ))
            }
            _ => None,
        })
        .collect();
    (failure, warnings)
}
