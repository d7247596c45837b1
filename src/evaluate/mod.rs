//! `talus eval RUN_DIR`: a trained run scored the paper's way, and against the reference solver.
//!
//! - edges of the spec's edge field on its grid (1,200 points, h > 0.025 in the reference
//!   spec) at the held-out rows → track_err, RMSE front/rear, max abs error;
//! - mass error: max over evaluation times of |M(t) − M0| / M0, with M0 the trapezoid of the
//!   reference solver's initial height on the same grid (the network's own h at t = 0 when
//!   the spec names no reference);
//! - with a reference solver: the same edge metrics at every evaluation time and the L1 error
//!   of h and u at the snapshot times — what the paper could not check;
//! - figures: edge trajectories, h(x, t) over the curved bed, loss terms against step.
//!
//! A run that collapsed to h ≈ 0 gets a FAILED status with the dry times named, never a
//! number that looks like a result.
//!
//! [`evaluate`] reads the pipeline: load the run, score it ([`scores`]), draw it
//! ([`figures`]), write `eval.json`. [`LiveScorer`] gives `talus train --score-every` the
//! same scores of the network while it trains.

mod error;
mod figures;
mod live;
mod scores;
mod suspect;

use std::path::Path;

pub use error::EvalError;
pub use live::LiveScorer;

use crate::analysis::{Edges, Observation, Report, edges_from_samples, uniform_grid};
use crate::expr::Id;
use crate::lang::Model;
use crate::lang::model::{PointSet, RowSelect};
use crate::train::phases::sample::selected_rows;
use crate::trained::TrainedRun;

/// Everything `talus eval` produces.
pub struct Evaluation {
    /// The report (table and JSON).
    pub report: Report,
    /// Files written.
    pub files: Vec<std::path::PathBuf>,
}

/// Evaluates the run in `dir`, writing `eval.json` and the figures into `dir`: the edges,
/// mass and reference comparison if the evaluate block names an edge field, the fields
/// against their exact solutions if it gives any, and the loss history always.
pub fn evaluate(dir: &Path) -> Result<Evaluation, EvalError> {
    let failed = crate::train::record::run_dir::RunDir::existing(dir).failed();
    if let Ok(text) = std::fs::read_to_string(&failed) {
        let why = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v["error"].as_str().map(str::to_string))
            .unwrap_or_else(|| format!("see {}", failed.display()));
        return Err(EvalError::RunFailed(why));
    }
    let run = TrainedRun::load(dir)?;
    let m = &run.model;
    if m.evaluation.edge_field.is_none() && !m.evaluation.has_truth() {
        return Err(EvalError::NothingToScore);
    }
    let synthetic = synthetic_data(m);
    let mut report = Report::new(format!("talus eval {}", dir.display()));
    report.notes = notes(&run, synthetic);
    report.params = (m.params.iter())
        .map(|p| crate::analysis::report::ParamValue {
            name: p.name.clone(),
            value: p.shown(),
            init: p.unit.show(p.init),
            unit: p.unit.suffix(),
        })
        .collect();
    let mut files = vec![];
    if m.evaluation.edge_field.is_some() {
        files = edges_and_mass(dir, &run, synthetic, &mut report)?;
    }
    if m.evaluation.has_truth() {
        // A table's rows are evaluated once, for the scores and the figure.
        let table = (m.evaluation.truth_table.as_ref())
            .map(|t| scores::table_values(&run, t))
            .transpose()?;
        report.truth = Some(scores::truth(&run, table.as_ref())?);
        files.extend(figures::truth(dir, &run, table.as_ref())?);
    }
    files.extend(figures::losses(dir, m)?);
    let history =
        std::fs::read_to_string(crate::train::record::run_dir::RunDir::existing(dir).history())
            .map_err(EvalError::History)?;
    let x_end = (m.evaluation.edge_field.is_some())
        .then(|| {
            m.coords
                .iter()
                .enumerate()
                .find(|(i, _)| Some(*i) != m.time)
        })
        .flatten()
        .map(|(_, c)| c.hi);
    report.suspicions = suspect::suspicions(&report, x_end, &history);

    let json = report.to_json()?;
    let path = crate::train::record::run_dir::RunDir::existing(dir).eval();
    crate::atomic::write_atomic(&path, json.as_bytes())?;
    files.push(path);
    Ok(Evaluation { report, files })
}

/// The edge field's scores (held-out rows, mass, the reference solver) and figures.
fn edges_and_mass(
    dir: &Path,
    run: &TrainedRun,
    synthetic: bool,
    report: &mut Report,
) -> Result<Vec<std::path::PathBuf>, EvalError> {
    let m = &run.model;
    let grid = EvalGrid::new(run)?;
    let Rows {
        training,
        holdout,
        times,
    } = Rows::of(m)?;

    report.edges = scores::held_out(&grid, &holdout)?;
    let reference = scores::reference_solution(m, &times)?;
    report.mass = Some(scores::mass(&grid, &times, reference.as_ref())?);
    if let Some(sol) = &reference {
        report.comparison = Some(scores::comparison(&grid, sol, &times)?);
    }

    let label = if synthetic {
        "SYNTHETIC twin data (reference solver), not measurements"
    } else if m.datasets.is_empty() {
        "no observations"
    } else {
        "observations"
    };
    let mut files = figures::edges(dir, &grid, label, training, holdout)?;
    if m.evaluation.reference.is_some() {
        files.extend(figures::heights(dir, &grid, label, reference.as_ref())?);
    }
    Ok(files)
}

/// The observation rows the spec's loss terms train on (every rows term's selection, in
/// term order): what a calibration fits.
pub fn training_observations(m: &Model) -> Result<Vec<Observation>, EvalError> {
    Ok(Rows::of(m)?.training)
}

/// The observations an edge field is scored at, and the evaluation times.
struct Rows {
    /// The rows of the loss terms.
    training: Vec<Observation>,
    /// The held-out rows.
    holdout: Vec<Observation>,
    /// Every observation and snapshot time, sorted, each once.
    times: Vec<f64>,
}

impl Rows {
    fn of(m: &Model) -> Result<Rows, EvalError> {
        let holdout = match &m.evaluation.holdout {
            Some(sel) => observations(m, sel)?,
            None => vec![],
        };
        let mut training = vec![];
        for t in &m.losses {
            if let PointSet::Rows(sel) = &t.points {
                training.extend(observations(m, sel)?);
            }
        }
        let times = evaluation_times(&training, &holdout, &m.evaluation.snapshots);
        Ok(Rows {
            training,
            holdout,
            times,
        })
    }
}

/// A trained run with the grid its edge field is sampled on.
struct EvalGrid<'r> {
    run: &'r TrainedRun,
    /// The edge field.
    field: Id,
    /// The evaluation grid over the space coordinate.
    xs: Vec<f64>,
    /// The edge threshold.
    threshold: f64,
    /// The time coordinate's bounds.
    t_range: (f64, f64),
    /// The edge field at each time asked for so far: edges, mass and the comparison all
    /// sample it at the same times.
    sampled: std::cell::RefCell<Vec<(f64, Vec<f64>)>>,
}

impl<'r> EvalGrid<'r> {
    fn new(run: &'r TrainedRun) -> Result<Self, EvalError> {
        let m = &run.model;
        let ev = &m.evaluation;
        let field = ev.edge_field.ok_or(EvalError::NoEdgeField)?;
        let (space, time) = m.space_time()?;
        if ev.grid < 2 {
            return Err(EvalError::EdgeGrid);
        }
        Ok(EvalGrid {
            run,
            field,
            xs: uniform_grid(m.coords[space].lo, m.coords[space].hi, ev.grid),
            threshold: ev.threshold,
            t_range: (m.coords[time].lo, m.coords[time].hi),
            sampled: Default::default(),
        })
    }

    fn model(&self) -> &'r Model {
        &self.run.model
    }

    /// The edge field on the grid at time `t`.
    fn h(&self, t: f64) -> Result<Vec<f64>, EvalError> {
        if let Some((_, h)) = self.sampled.borrow().iter().find(|(at, _)| *at == t) {
            return Ok(h.clone());
        }
        let h = (self.run).field_on_grid("the edge field", self.field, &self.xs, t)?;
        self.sampled.borrow_mut().push((t, h.clone()));
        Ok(h)
    }

    /// The edges of samples on the grid.
    fn edges_of(&self, h: &[f64]) -> Result<Edges, EvalError> {
        Ok(edges_from_samples(&self.xs, h, self.threshold)?)
    }

    /// The network's edges at time `t`.
    fn edges(&self, t: f64) -> Result<Edges, EvalError> {
        self.edges_of(&self.h(t)?)
    }
}

/// The report's notes: what was evaluated, and whether its data are synthetic.
fn notes(run: &TrainedRun, synthetic: bool) -> Vec<String> {
    let mut notes = vec![];
    if !run.finished {
        notes.push("the run did not finish: this evaluates its last checkpoint".into());
    }
    let s = &run.settings;
    notes.push(format!(
        "seed {}, budget {}, points {}, {}",
        s.seed, s.budget, s.points, s.precision
    ));
    if synthetic {
        let data_path = run
            .model
            .datasets
            .first()
            .map(|d| d.path_text.clone())
            .unwrap_or_default();
        notes.push(format!(
            "observations: {data_path} is SYNTHETIC (reference-solver twin, not measurements)"
        ));
    }
    notes
}

/// Whether any data file of the spec says it is a synthetic twin.
fn synthetic_data(m: &Model) -> bool {
    m.datasets.iter().any(|d| {
        std::fs::read_to_string(&d.path)
            .map(|s| s.starts_with("# SYNTHETIC"))
            .unwrap_or(false)
    })
}

/// Every observation time and every snapshot time, sorted, each once.
fn evaluation_times(
    training: &[Observation],
    holdout: &[Observation],
    snapshots: &[f64],
) -> Vec<f64> {
    let mut times: Vec<f64> = training
        .iter()
        .chain(holdout)
        .map(|o| o.t)
        .chain(snapshots.iter().copied())
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
}

/// The selected rows of an edge record as observations.
fn observations(m: &Model, sel: &RowSelect) -> Result<Vec<Observation>, EvalError> {
    let rows = selected_rows(m, sel)?;
    let ds = &m.datasets[sel.dataset];
    let t = ds.table.as_ref().expect("selected_rows checked");
    let col = |column: &'static str| {
        t.column(column).ok_or_else(|| EvalError::Column {
            file: ds.path_text.clone(),
            column,
        })
    };
    let (ct, cf, cr) = (col("t")?, col("x_front")?, col("x_rear")?);
    Ok(rows
        .iter()
        .map(|&r| Observation {
            t: t.rows[r][ct],
            front: t.rows[r][cf],
            rear: t.rows[r][cr],
        })
        .collect())
}
