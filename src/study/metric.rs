//! The numbers a study tabulates and judges runs by, and where each is read from in a run
//! directory (`eval.json` of `talus eval`, `summary.json` of `talus train`).
//!
//! The sweep reads run outputs only; it never recomputes a metric, so its tables say exactly
//! what `talus eval` printed for the same directory.

use std::borrow::Cow;

use serde_json::Value;

/// The prefix of a param's metric name: `param_delta` is the learned value of `delta`, as
/// `history.csv` names its column.
pub const PARAM_PREFIX: &str = "param_";

/// A number of one run.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Metric {
    /// Held-out track_err: (1/N) Σ (Δfront² + Δrear²) over the held-out rows.
    TrackErr,
    /// Held-out RMSE of the front.
    RmseFront,
    /// Held-out RMSE of the rear.
    RmseRear,
    /// Largest held-out edge error.
    MaxErr,
    /// Mass error: max over evaluation times of |M(t) − M0| / M0, in %.
    MassErr,
    /// track_err against the reference solver at every evaluation time.
    RefTrackErr,
    /// Largest L1 error of h against the reference solver at the evaluation times.
    RefL1H,
    /// Wall time of the training, over all its resumptions (seconds).
    Wall,
    /// Rollbacks of the spec's guard (failed checks it went back from).
    Rollbacks,
    /// Training seconds to the first row of the run's `scores.csv` (`score_every`) that met
    /// the study's success criterion, of a run that succeeded (none otherwise).
    TimeToSuccess,
    /// The learned value of a spec's param (`param NAME = ...`), in the spec's units as
    /// written (`eval.json`'s `params`).
    Param(String),
    /// The largest relative L2 error against the spec's truth over fields and times.
    WorstRelL2,
    /// The largest absolute error against the spec's truth over fields, times and points.
    WorstMaxAbsErr,
    /// One field's largest relative L2 error against its truth over the times
    /// (`rel_l2_FIELD`).
    FieldRelL2(String),
}

/// Every fixed metric (a param's is named by the study), in the order tables list them.
pub const ALL: [Metric; 12] = [
    Metric::TrackErr,
    Metric::RmseFront,
    Metric::RmseRear,
    Metric::MaxErr,
    Metric::MassErr,
    Metric::RefTrackErr,
    Metric::RefL1H,
    Metric::Wall,
    Metric::Rollbacks,
    Metric::TimeToSuccess,
    Metric::WorstRelL2,
    Metric::WorstMaxAbsErr,
];

/// How a field's relative L2 metric is named: `rel_l2_u`.
pub const FIELD_REL_L2_PREFIX: &str = "rel_l2_";

impl Metric {
    /// The name in study files, tables and JSON.
    pub fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed(match self {
            Metric::TrackErr => "track_err",
            Metric::RmseFront => "rmse_front",
            Metric::RmseRear => "rmse_rear",
            Metric::MaxErr => "max_err",
            Metric::MassErr => "mass_err",
            Metric::RefTrackErr => "ref_track_err",
            Metric::RefL1H => "ref_l1_h",
            Metric::Wall => "wall",
            Metric::Rollbacks => "rollbacks",
            Metric::TimeToSuccess => "time_to_success",
            Metric::Param(p) => return Cow::Owned(format!("{PARAM_PREFIX}{p}")),
            Metric::WorstRelL2 => "worst_rel_l2",
            Metric::WorstMaxAbsErr => "worst_max_abs_err",
            Metric::FieldRelL2(f) => return Cow::Owned(format!("{FIELD_REL_L2_PREFIX}{f}")),
        })
    }

    /// The column heading of tables (with the unit where there is one).
    pub fn heading(&self) -> Cow<'static, str> {
        Cow::Borrowed(match self {
            Metric::TrackErr => "track_err",
            Metric::RmseFront => "RMSE front",
            Metric::RmseRear => "RMSE rear",
            Metric::MaxErr => "max edge err",
            Metric::MassErr => "mass err %",
            Metric::RefTrackErr => "track_err vs solver",
            Metric::RefL1H => "L1(h) vs solver",
            Metric::Wall => "wall s",
            Metric::Rollbacks => "rollbacks",
            Metric::TimeToSuccess => "s to success",
            Metric::Param(p) => return Cow::Owned(p.clone()),
            Metric::WorstRelL2 => "worst rel L2",
            Metric::WorstMaxAbsErr => "worst max err",
            Metric::FieldRelL2(f) => return Cow::Owned(format!("rel L2 {f}")),
        })
    }

    /// The metric of a study-file name (`param_NAME` for any param name).
    pub fn from_name(name: &str) -> Option<Metric> {
        if let Some(p) = name.strip_prefix(PARAM_PREFIX).filter(|p| !p.is_empty()) {
            return Some(Metric::Param(p.to_string()));
        }
        if let Some(f) = (name.strip_prefix(FIELD_REL_L2_PREFIX)).filter(|f| !f.is_empty()) {
            return Some(Metric::FieldRelL2(f.to_string()));
        }
        ALL.into_iter().find(|m| m.name() == name)
    }

    /// The value in a run's `eval.json` (or `summary.json` for wall time and rollbacks), if it
    /// was measured.
    pub fn read(&self, eval: &Value, summary: Option<&Value>) -> Option<f64> {
        let path: &[&str] = match self {
            Metric::TrackErr => &["edges", "summary", "track_err"],
            Metric::RmseFront => &["edges", "summary", "rmse_front"],
            Metric::RmseRear => &["edges", "summary", "rmse_rear"],
            Metric::MaxErr => &["edges", "summary", "max_abs_err"],
            Metric::MassErr => &["mass", "summary", "max_rel_err_pct"],
            Metric::RefTrackErr => &["comparison", "summary", "edges", "track_err"],
            Metric::RefL1H => &["comparison", "summary", "max_l1_h"],
            Metric::Wall => {
                let s = summary?;
                // Summaries written before resumptions were counted have only this process's
                // part.
                return s
                    .get("total_wall_seconds")
                    .or_else(|| s.get("wall_seconds"))
                    .and_then(Value::as_f64);
            }
            // From `scores.csv` and the criterion: see `collect::time_to_success`.
            Metric::TimeToSuccess => return None,
            Metric::Param(p) => return eval.get("params")?.get(p)?.as_f64(),
            Metric::WorstRelL2 => &["truth", "summary", "worst_rel_l2"],
            Metric::WorstMaxAbsErr => &["truth", "summary", "worst_max_abs_err"],
            Metric::FieldRelL2(f) => {
                let rows = eval.get("truth")?.get("rows")?.as_array()?;
                let of_field = rows
                    .iter()
                    .filter(|r| r.get("field").and_then(Value::as_str) == Some(f));
                return of_field
                    .filter_map(|r| r.get("rel_l2")?.as_f64())
                    .reduce(f64::max);
            }
            Metric::Rollbacks => {
                let events = summary?.get("guard_events");
                // Summaries from before the guard have no events: no rollbacks.
                let n = events.and_then(Value::as_array).map_or(0, |ev| {
                    ev.iter()
                        .filter(|e| e.get("to_step").is_some_and(|t| !t.is_null()))
                        .count()
                });
                return Some(n as f64);
            }
        };
        path.iter()
            .try_fold(eval, |v, k| v.get(k))
            .and_then(Value::as_f64)
    }
}
