//! The outcome of every planned run, read from whatever run directories exist: the same code
//! after a local sweep and after a cluster's job array (`talus sweep --collect`).

use serde::Serialize;
use serde_json::Value;

use super::action::last_error;
use super::file::Study;
use super::metric::Metric;
use super::plan::{Plan, Run, VariantPlan};
use crate::train::record::run_dir::{RunDir, RunState};

/// How a run ended, as tables count it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Evaluated, and the success criterion holds.
    Success,
    /// Evaluated cleanly, but the criterion does not hold (the reason names the bound).
    Missed,
    /// The evaluation FAILED: the run collapsed (dry at a held-out time) or is not finite;
    /// or its guard ended it (`exhausted = stop`).
    Collapsed,
    /// Training or evaluation stopped with an error, or the variant does not load.
    Failed,
    /// The directory is not this plan's run: made with other settings (budget, points,
    /// overrides, an edited spec) or not a talus run directory. The sweep leaves it alone and
    /// its numbers are not the plan's, so it counts as neither a fit nor a failure.
    Foreign,
    /// Not run (or not finished) yet.
    Pending,
}

impl Outcome {
    /// The word in tables.
    pub fn word(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Missed => "missed",
            Outcome::Collapsed => "collapsed",
            Outcome::Failed => "failed",
            Outcome::Foreign => "foreign",
            Outcome::Pending => "pending",
        }
    }
}

/// One run's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Record {
    /// The variant whose directory holds the run.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Run directory (none for a variant that does not load).
    pub dir: Option<String>,
    /// How it ended.
    pub outcome: Outcome,
    /// Why, in words (the failed bound, the collapse, the error); empty on success.
    pub reason: String,
    /// Every metric measured, by name (absent when not measured).
    pub values: std::collections::BTreeMap<String, f64>,
    /// What the evaluation said of its observations ("... is SYNTHETIC ..."), if anything.
    pub data_note: Option<String>,
}

impl Record {
    /// The value of a metric, if measured.
    pub fn value(&self, m: &Metric) -> Option<f64> {
        self.values.get(m.name().as_ref()).copied()
    }
}

fn read_json(path: &std::path::Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// The record of one planned run.
pub fn record(plan: &Plan, run: &Run) -> Record {
    let study = &plan.study;
    let mut r = Record {
        variant: study.variants[run.variant].name.clone(),
        seed: run.seed,
        dir: Some(run.dir.display().to_string()),
        outcome: Outcome::Pending,
        reason: String::new(),
        values: Default::default(),
        data_note: None,
    };
    let log_error = || last_error(&plan.log_path(run));
    match plan.run_state(run) {
        RunState::Evaluated => {}
        RunState::Failed(reason) => {
            r.outcome = Outcome::Failed;
            r.reason = reason;
            return r;
        }
        RunState::Foreign(reason) => {
            r.outcome = Outcome::Foreign;
            r.reason = reason;
            return r;
        }
        RunState::Trained => {
            match log_error() {
                Some(e) => {
                    r.outcome = Outcome::Failed;
                    r.reason = format!("evaluation failed: {e}");
                }
                None => r.reason = "trained, not evaluated yet".into(),
            }
            return r;
        }
        RunState::Missing | RunState::Started | RunState::Interrupted => {
            if let Some(e) = log_error() {
                r.outcome = Outcome::Failed;
                r.reason = e;
            } else {
                r.reason = "not finished".into();
            }
            return r;
        }
    }
    let (Some(eval), summary) = (
        read_json(&RunDir::existing(&run.dir).eval()),
        read_json(&RunDir::existing(&run.dir).summary()),
    ) else {
        r.outcome = Outcome::Failed;
        r.reason = "eval.json is unreadable".into();
        return r;
    };
    let params = eval
        .get("params")
        .and_then(Value::as_object)
        .into_iter()
        .flatten();
    let param_metrics = params.map(|(name, _)| Metric::Param(name.clone()));
    let truth_rows = (eval.pointer("/truth/rows").and_then(Value::as_array))
        .into_iter()
        .flatten();
    let mut truth_fields: Vec<&str> = truth_rows
        .filter_map(|r| r.get("field")?.as_str())
        .collect();
    truth_fields.sort_unstable();
    truth_fields.dedup();
    let field_metrics = truth_fields
        .into_iter()
        .map(|f| Metric::FieldRelL2(f.to_string()));
    let every = super::metric::ALL
        .into_iter()
        .chain(param_metrics)
        .chain(field_metrics);
    for m in every {
        if let Some(v) = m.read(&eval, summary.as_ref()) {
            r.values.insert(m.name().into(), v);
        }
    }
    r.data_note = eval
        .get("notes")
        .and_then(Value::as_array)
        .and_then(|a| {
            a.iter()
                .filter_map(Value::as_str)
                .find(|n| n.starts_with("observations:"))
        })
        .map(String::from);
    judge(study, &eval, &mut r);
    if r.outcome == Outcome::Success
        && let Some(t) = time_to_success(study, &RunDir::existing(&run.dir).scores(), &r)
    {
        r.values.insert(Metric::TimeToSuccess.name().into(), t);
    }
    // A run its guard ended saw a collapse it could not roll back, whatever its last good
    // state scores.
    let stopped = summary
        .as_ref()
        .and_then(|s| s.get("stopped_by_guard")?.as_u64());
    if let Some(step) = stopped {
        r.outcome = Outcome::Collapsed;
        r.reason =
            format!("its guard ran out of retries and ended the run in the state of step {step}");
    }
    r
}

/// The training seconds of the first row of `scores` (a run's `scores.csv`) that meets the
/// success criterion: each bound on a column of the table is judged on the row, the others
/// on the finished run's values (`r`, which met them all). None without the table.
fn time_to_success(study: &Study, scores: &std::path::Path, r: &Record) -> Option<f64> {
    let (header, rows) = crate::train::phases::score::scores_table(scores)?;
    let seconds = header.iter().position(|h| h == "train_seconds")?;
    for row in rows {
        let met = study.success.bounds.iter().all(|b| {
            let v = match header.iter().position(|h| *h == b.metric.name()) {
                Some(c) => row.get(c).copied().unwrap_or(f64::NAN),
                None => r.value(&b.metric).unwrap_or(f64::NAN),
            };
            b.holds(v)
        });
        if met {
            return row.get(seconds).copied();
        }
    }
    None
}

/// Sets the outcome of an evaluated run from its status and the success criterion.
fn judge(study: &Study, eval: &Value, r: &mut Record) {
    let status = eval.get("status").and_then(Value::as_str);
    // Measured, but probably not a fit (see evaluate::suspect): missed, with the reason.
    if status == Some("suspect") {
        let first = (eval.get("suspicions").and_then(Value::as_array))
            .and_then(|a| a.first()?.as_str())
            .unwrap_or("the evaluation is suspect");
        r.outcome = Outcome::Missed;
        r.reason = format!("suspect: {first}");
        return;
    }
    if status != Some("ok") {
        let failures: Vec<&str> = eval
            .get("failures")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        r.outcome = Outcome::Collapsed;
        // The first failure in full; the parts that also failed by name (eval.json has them
        // all).
        r.reason = failures.first().unwrap_or(&"evaluation FAILED").to_string();
        let also: Vec<&str> = failures[1.min(failures.len())..]
            .iter()
            .filter_map(|f| f.split(':').next())
            .collect();
        if !also.is_empty() {
            r.reason
                .push_str(&format!("; {} failed too", also.join(", ")));
        }
        return;
    }
    let mut misses = vec![];
    for b in &study.success.bounds {
        match r.value(&b.metric) {
            Some(v) if b.holds(v) => {}
            Some(v) => misses.push(format!(
                "{} = {} (needs {} {})",
                b.metric.name(),
                crate::analysis::format::sig4(v),
                b.cmp,
                b.value
            )),
            None => misses.push(format!("{} not measured", b.metric.name())),
        }
    }
    if misses.is_empty() {
        r.outcome = Outcome::Success;
    } else {
        r.outcome = Outcome::Missed;
        r.reason = misses.join(", ");
    }
}

/// The records of a study: one per planned run, and one per seed of each selected variant
/// that does not load.
pub fn collect(plan: &Plan) -> Vec<Record> {
    let mut out: Vec<Record> = plan.runs.iter().map(|run| record(plan, run)).collect();
    for (i, v) in plan.variants.iter().enumerate() {
        if let (VariantPlan::Invalid { reason, .. }, true) = (v, plan.selected[i]) {
            for &seed in &plan.study.seeds {
                out.push(Record {
                    variant: plan.study.variants[i].name.clone(),
                    seed,
                    dir: None,
                    outcome: Outcome::Failed,
                    reason: format!("bad override: {reason}"),
                    values: Default::default(),
                    data_note: None,
                });
            }
        }
    }
    out
}
