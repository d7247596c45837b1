//! The outputs of a sweep under `runs/<study>/`: tables.md, summary.csv, runs.csv,
//! tables.json and the strip plot, each written atomically, from the run directories as they
//! are now.

use std::path::PathBuf;

use super::collect::collect;
use super::error::SweepError;
use super::metric::Metric;
use super::plan::Plan;
use super::tables::{Tables, build};
use crate::atomic::write_atomic;

/// Collects the plan's runs and writes every report file; returns the tables and the files.
pub fn write(plan: &Plan) -> Result<(Tables, Vec<PathBuf>), SweepError> {
    let records = collect(plan);
    let tables = build(plan, &records);
    std::fs::create_dir_all(&plan.root).map_err(SweepError::io("create", &plan.root))?;
    let mut files = vec![];
    let json = serde_json::to_string_pretty(&tables)?;
    for (name, text) in [
        ("tables.md", tables.markdown()),
        ("summary.csv", tables.summary_csv()),
        ("runs.csv", tables.runs_csv()),
        ("tables.json", json),
    ] {
        let p = plan.root.join(name);
        write_atomic(&p, text.as_bytes())?;
        files.push(p);
    }
    // The first tabulated edge metric, with its success bound if the criterion has one. (Not
    // a param: the figure's axis is logarithmic, for errors over decades; a param's spread
    // is a few percent of its value, which the tables give.)
    let drawable = |m: &&Metric| !matches!(m, Metric::Param(_));
    let metrics = &plan.study.metrics;
    let metric = (metrics.iter().filter(drawable))
        .find(|m| **m != Metric::Wall)
        .or_else(|| metrics.iter().find(drawable))
        .cloned()
        .unwrap_or(Metric::TrackErr);
    let bound = plan
        .study
        .success
        .bounds
        .iter()
        .find(|b| b.metric == metric)
        .map(|b| b.value);
    let f = super::figure::plot(
        &plan.root.join(metric.name().as_ref()),
        &tables,
        metric,
        bound,
    )?;
    files.extend([f.png, f.svg]);
    if plan.study.score_every.is_some() {
        let bound = (plan.study.success.bounds.iter())
            .find(|b| b.metric == Metric::TrackErr)
            .map(|b| b.value);
        if let Some(f) = super::tta::plot(&plan.root.join("tta_track_err"), &tables, bound)? {
            files.extend([f.png, f.svg]);
        }
    }
    Ok((tables, files))
}
