//! The record of one evaluation: the edge, mass and comparison results of a run gathered under
//! a title, as JSON for machines and as a fixed-format text table for people and snapshots.
//!
//! The table is meant to be diffed: every number has 4 significant digits (`sig4`), columns
//! are right-aligned at fixed widths, one line per metric, and a failed score prints FAILED
//! in place of every number it would have had, with the reason on its own line.

use std::fmt::Write;

use serde::Serialize;

use super::compare::Comparison;
use super::edges::Edges;
use super::format::sig4;
use super::mass::MassMetrics;
use super::metrics::{EdgeMetrics, Scored};
use super::truth::TruthMetrics;

/// Everything measured about one run.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Report {
    /// What was evaluated, e.g. "reference config vs SYNTHETIC twin data".
    pub title: String,
    /// Free lines printed under the title (grid, threshold, data provenance).
    pub notes: Vec<String>,
    /// Edge errors against observed rows, if computed.
    pub edges: Option<EdgeMetrics>,
    /// Mass conservation, if computed.
    pub mass: Option<MassMetrics>,
    /// Comparison with a reference run, if computed.
    pub comparison: Option<Comparison>,
    /// Fields against their exact solutions, if the spec gives any.
    pub truth: Option<TruthMetrics>,
    /// The trained params, in their spec's units.
    pub params: Vec<ParamValue>,
    /// Why the scores, though measured, probably do not describe a fit (a split or
    /// boundary-filling profile, a loss that ran away): the status is then `suspect`.
    pub suspicions: Vec<String>,
}

/// A trained param as a report shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamValue {
    /// Name.
    pub name: String,
    /// The value reached, in the spec's unit.
    pub value: f64,
    /// The value training started from.
    pub init: f64,
    /// The unit's suffix (`" deg"` or empty).
    pub unit: &'static str,
}

/// The JSON form: the report plus its overall status, so a reader need not re-derive it.
#[derive(Serialize)]
struct ReportJson<'a> {
    title: &'a str,
    status: &'static str,
    failures: Vec<String>,
    #[serde(skip_serializing_if = "<[String]>::is_empty")]
    suspicions: &'a [String],
    warnings: Vec<String>,
    notes: &'a [String],
    edges: &'a Option<EdgeMetrics>,
    mass: &'a Option<MassMetrics>,
    comparison: &'a Option<Comparison>,
    truth: &'a Option<TruthMetrics>,
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    params: std::collections::BTreeMap<&'a str, f64>,
}

impl Serialize for Report {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        ReportJson {
            title: &self.title,
            status: self.status(),
            failures: self.failures(),
            suspicions: &self.suspicions,
            warnings: self.warnings(),
            notes: &self.notes,
            edges: &self.edges,
            mass: &self.mass,
            comparison: &self.comparison,
            truth: &self.truth,
            params: (self.params.iter())
                .map(|p| (p.name.as_str(), p.value))
                .collect(),
        }
        .serialize(s)
    }
}

impl Report {
    /// An empty report with a title; fill the parts that were measured.
    pub fn new(title: impl Into<String>) -> Self {
        Report {
            title: title.into(),
            ..Report::default()
        }
    }

    /// Every failure, prefixed by the part it comes from ("edges: dry … at t = 5.100").
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut add = |part: &str, reason: Option<&str>| {
            if let Some(r) = reason {
                out.push(format!("{part}: {r}"));
            }
        };
        add(
            "edges",
            self.edges.as_ref().and_then(|e| e.summary.failure()),
        );
        add("mass", self.mass.as_ref().and_then(|m| m.summary.failure()));
        add(
            "comparison",
            self.comparison.as_ref().and_then(|c| c.summary.failure()),
        );
        add(
            "truth",
            self.truth.as_ref().and_then(|t| t.summary.failure()),
        );
        out
    }

    /// `failed` if any part failed, else `suspect` if anything is, else `ok`.
    pub fn status(&self) -> &'static str {
        if self.is_failed() {
            "failed"
        } else if !self.suspicions.is_empty() {
            "suspect"
        } else {
            "ok"
        }
    }

    /// True if any part failed.
    pub fn is_failed(&self) -> bool {
        !self.failures().is_empty()
    }

    /// Every warning, prefixed by its part.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let parts = [
            ("edges", self.edges.as_ref().map(|e| &e.warnings)),
            ("mass", self.mass.as_ref().map(|m| &m.warnings)),
            ("comparison", self.comparison.as_ref().map(|c| &c.warnings)),
        ];
        for (part, ws) in parts {
            for w in ws.into_iter().flatten() {
                out.push(format!("{part}: {w}"));
            }
        }
        out
    }

    /// Pretty-printed JSON (non-finite numbers become `null`, as JSON has no NaN).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    /// The fixed-format text table (see the module docs).
    pub fn render_table(&self) -> String {
        let mut out = String::new();
        let o = &mut out;
        line(o, format!("evaluation: {}", self.title));
        for n in &self.notes {
            line(o, format!("  {n}"));
        }
        let status = match self.status() {
            "ok" => "ok".to_string(),
            other => other.to_uppercase(),
        };
        line(o, format!("status: {status}"));
        for f in self.failures() {
            line(o, format!("  failure: {f}"));
        }
        for s in &self.suspicions {
            line(o, format!("  suspect: {s}"));
        }
        for w in self.warnings() {
            line(o, format!("  warning: {w}"));
        }
        if !self.params.is_empty() {
            line(o, String::new());
            line(o, "params (trained)".into());
            for p in &self.params {
                line(
                    o,
                    format!(
                        "  {:<18} {}{u}  (from {}{u})",
                        p.name,
                        sig4(p.value),
                        sig4(p.init),
                        u = p.unit
                    ),
                );
            }
        }
        if let Some(e) = &self.edges {
            render_edges(o, e);
        }
        if let Some(m) = &self.mass {
            render_mass(o, m);
        }
        if let Some(c) = &self.comparison {
            render_comparison(o, c);
        }
        if let Some(t) = &self.truth {
            render_truth(o, t);
        }
        out
    }
}

/// Width of the metric-name column and of every value column.
const NAME_W: usize = 18;
const COL_W: usize = 10;

fn line(out: &mut String, s: String) {
    // Trailing spaces would make snapshot diffs noisy.
    let _ = writeln!(out, "{}", s.trim_end());
}

/// One "name   value" line; a failed score prints FAILED instead of the number.
fn metric<T>(out: &mut String, name: &str, score: &Scored<T>, pick: impl Fn(&T) -> String) {
    let value = match score {
        Scored::Ok(v) => pick(v),
        Scored::Failed { .. } => "FAILED".to_string(),
    };
    line(out, format!("  {name:<NAME_W$}{value:>COL_W$}"));
}

/// A row of right-aligned cells after the time column.
fn cells(out: &mut String, cells: &[String]) {
    let mut s = String::from(" ");
    for c in cells {
        let _ = write!(s, " {c:>COL_W$}");
    }
    line(out, s);
}

/// "1 row", "4 rows".
fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(sig4).unwrap_or_else(|| "-".to_string())
}

/// Short description of a profile for the last column of per-time tables.
fn profile(e: &Edges) -> String {
    match e {
        Edges::Dry => "DRY".to_string(),
        Edges::Single { .. } => "single".to_string(),
        Edges::Split { segments, .. } => format!("split({})", segments.len()),
        Edges::NonFinite { count, .. } => format!("NON-FINITE({count})"),
    }
}

fn heads(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

fn render_edges(o: &mut String, e: &EdgeMetrics) {
    line(o, String::new());
    line(
        o,
        format!("edges vs observations ({})", count(e.rows.len(), "row")),
    );
    metric(o, "track_err", &e.summary, |s| sig4(s.track_err));
    metric(o, "rmse_front", &e.summary, |s| sig4(s.rmse_front));
    metric(o, "rmse_rear", &e.summary, |s| sig4(s.rmse_rear));
    metric(o, "max_abs_edge_err", &e.summary, |s| sig4(s.max_abs_err));
    cells(
        o,
        &heads(&[
            "t",
            "front_obs",
            "front_pred",
            "d_front",
            "rear_obs",
            "rear_pred",
            "d_rear",
            "profile",
        ]),
    );
    for r in &e.rows {
        let pred = r.predicted.outermost();
        cells(
            o,
            &[
                sig4(r.observed.t),
                sig4(r.observed.front),
                opt(pred.map(|p| p.1)),
                opt(r.d_front),
                sig4(r.observed.rear),
                opt(pred.map(|p| p.0)),
                opt(r.d_rear),
                profile(&r.predicted),
            ],
        );
    }
}

fn render_mass(o: &mut String, m: &MassMetrics) {
    line(o, String::new());
    line(
        o,
        format!(
            "mass conservation (M0 = {}, {})",
            sig4(m.m0),
            count(m.rows.len(), "time")
        ),
    );
    metric(o, "mass_err_max_pct", &m.summary, |s| {
        sig4(s.max_rel_err_pct)
    });
    metric(o, "t_at_max", &m.summary, |s| sig4(s.t_at_max));
    cells(o, &heads(&["t", "mass", "err_pct", "profile"]));
    for r in &m.rows {
        cells(
            o,
            &[
                sig4(r.t),
                sig4(r.mass),
                sig4(r.rel_err_pct),
                profile(&r.edges),
            ],
        );
    }
}

fn render_truth(o: &mut String, t: &TruthMetrics) {
    line(o, String::new());
    // The sample points of one field (every field is scored at the same ones), not the score
    // rows: `check` counts a truth file's rows, and the two must agree.
    let first = t.rows.first().map(|r| r.field.as_str());
    let points: usize = (t.rows.iter().filter(|r| Some(r.field.as_str()) == first))
        .map(|r| r.n)
        .sum();
    line(
        o,
        match &t.source {
            Some(file) => format!(
                "against the true values of {file} ({})",
                count(points, "row")
            ),
            None => format!("against the exact solution ({})", count(points, "point")),
        },
    );
    let or_dash = |v: Option<f64>| v.map_or("-".to_string(), sig4);
    metric(o, "worst_rel_l2", &t.summary, |s| or_dash(s.worst_rel_l2));
    metric(o, "worst_max_abs_err", &t.summary, |s| {
        sig4(s.worst_max_abs_err)
    });
    cells(o, &heads(&["field", "t", "points", "rel_l2", "max_abs"]));
    for r in &t.rows {
        cells(
            o,
            &[
                r.field.clone(),
                or_dash(r.t),
                r.n.to_string(),
                or_dash(r.rel_l2),
                sig4(r.max_abs_err),
            ],
        );
    }
}

fn render_comparison(o: &mut String, c: &Comparison) {
    line(o, String::new());
    line(
        o,
        format!(
            "comparison with reference ({})",
            count(c.rows.len(), "time")
        ),
    );
    metric(o, "track_err", &c.summary, |s| sig4(s.edges.track_err));
    metric(o, "rmse_front", &c.summary, |s| sig4(s.edges.rmse_front));
    metric(o, "rmse_rear", &c.summary, |s| sig4(s.edges.rmse_rear));
    metric(o, "max_abs_edge_err", &c.summary, |s| {
        sig4(s.edges.max_abs_err)
    });
    metric(o, "max_l1_h", &c.summary, |s| sig4(s.max_l1_h));
    metric(o, "max_l1_u", &c.summary, |s| sig4(s.max_l1_u));
    metric(o, "max_l1_u_wet", &c.summary, |s| sig4(s.max_l1_u_wet));
    cells(
        o,
        &heads(&[
            "t",
            "l1_h",
            "l1_u",
            "l1_u_wet",
            "d_front",
            "d_rear",
            "model",
            "reference",
        ]),
    );
    for r in &c.rows {
        cells(
            o,
            &[
                sig4(r.t),
                sig4(r.l1_h),
                sig4(r.l1_u),
                sig4(r.l1_u_wet),
                opt(r.d_front),
                opt(r.d_rear),
                profile(&r.model),
                profile(&r.reference),
            ],
        );
    }
}
