//! The classical baseline of an inverse problem: the spec's params fitted with the reference
//! solver in place of a network, as an experimentalist would calibrate a solver by hand.
//!
//! The misfit is the one the spec's data speak of: at every observation row its loss terms
//! train on, the solver's front and rear (read by the evaluate block's edge rule) against the
//! observed ones, `(1/N) Σ (Δfront² + Δrear²)` — the held-out track_err's formula on the
//! training rows. The search is a bounded grid over the params' intervals, refined around
//! its best point: `grid` points a param per round, each round's box the best cell of the
//! last and its neighbours. It assumes nothing of the misfit's shape, which an edge misfit
//! (piecewise constant at the sampling resolution) needs; each evaluation is one solve.

use std::fmt::Write as _;

use crate::analysis::Observation;
use crate::analysis::plot::HeatMap;
use crate::fv::{EdgeSampling, edge_trajectory};
use crate::lang::Model;

/// Most params a calibration searches (the grid grows as its power).
pub const MAX_PARAMS: usize = 2;

/// What a calibration is asked to do.
#[derive(Clone, Copy, Debug)]
pub struct CalibrationRequest {
    /// Points per param in every round (at least 3).
    pub grid: usize,
    /// Rounds after the first (each narrows the box to the best cell and its neighbours).
    pub rounds: usize,
    /// The solver's cells (the spec's when `None`).
    pub cells: Option<usize>,
}

/// One solve of the search.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The params' values, in their spec's units.
    pub shown: Vec<f64>,
    /// The edge misfit there (infinite where the solver failed or an edge was dry).
    pub misfit: f64,
}

/// The search's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The params' names, in graph order.
    pub names: Vec<String>,
    /// Their units' suffixes (`" deg"` or empty).
    pub units: Vec<&'static str>,
    /// Every solve, in the order run.
    pub evaluations: Vec<Evaluation>,
    /// The solve of least misfit.
    pub best: Evaluation,
    /// The observation rows fitted.
    pub rows: usize,
    /// Points per param of each round.
    pub grid: usize,
}

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The spec has no params.
    #[error("the spec has no `param` to calibrate")]
    NoParams,
    /// More params than the grid search takes.
    #[error("the spec has {0} params; a calibration searches at most {MAX_PARAMS}")]
    TooManyParams(usize),
    /// No reference solver, or no edge rule.
    #[error("a calibration needs the evaluate block's `reference` solver and `edges`")]
    NoSolver,
    /// The loss terms train on no observation rows.
    #[error("the spec's loss terms train on no observation rows: nothing to calibrate against")]
    NoRows,
    /// Too coarse a grid.
    #[error("--grid must be at least 3 (got {0})")]
    Grid(usize),
    /// The observations could not be read.
    #[error(transparent)]
    Observations(#[from] crate::evaluate::EvalError),
    /// The misfit surface could not be drawn.
    #[error("the misfit figure: {0}")]
    Figure(#[from] crate::analysis::AnalysisError),
}

/// Fits `m`'s params with the reference solver (see the module docs).
pub fn calibrate(
    m: &Model,
    req: &CalibrationRequest,
    mut progress: impl FnMut(&Evaluation),
) -> Result<Calibration, CalibrateError> {
    let k = m.params.len();
    if k == 0 {
        return Err(CalibrateError::NoParams);
    }
    if k > MAX_PARAMS {
        return Err(CalibrateError::TooManyParams(k));
    }
    if req.grid < 3 {
        return Err(CalibrateError::Grid(req.grid));
    }
    if m.evaluation.reference.is_none() || m.evaluation.edge_field.is_none() {
        return Err(CalibrateError::NoSolver);
    }
    let rows = crate::evaluate::training_observations(m)?;
    if rows.is_empty() {
        return Err(CalibrateError::NoRows);
    }
    let mut model = m.clone();
    let mut boxes: Vec<(f64, f64)> = m.params.iter().map(|p| (p.lo, p.hi)).collect();
    let mut evaluations = vec![];
    let mut best: Option<(Vec<f64>, f64)> = None;
    for _ in 0..=req.rounds {
        let axes: Vec<Vec<f64>> = (boxes.iter())
            .map(|&(lo, hi)| cell_centres(lo, hi, req.grid))
            .collect();
        for point in grid_points(&axes) {
            let misfit = misfit(&mut model, &point, &rows, req.cells);
            let e = Evaluation {
                shown: (m.params.iter().zip(&point))
                    .map(|(p, &v)| p.unit.show(v))
                    .collect(),
                misfit,
            };
            progress(&e);
            evaluations.push(e);
            if best.as_ref().is_none_or(|b| misfit < b.1) {
                best = Some((point, misfit));
            }
        }
        // The next box: the best point's cell and its neighbours, inside the bounds.
        let (at, _) = best.as_ref().expect("a grid has points");
        for ((b, &v), p) in boxes.iter_mut().zip(at).zip(&m.params) {
            let cell = (b.1 - b.0) / req.grid as f64;
            *b = ((v - 1.5 * cell).max(p.lo), (v + 1.5 * cell).min(p.hi));
        }
    }
    let (at, misfit) = best.expect("a grid has points");
    let best = Evaluation {
        shown: (m.params.iter().zip(&at))
            .map(|(p, &v)| p.unit.show(v))
            .collect(),
        misfit,
    };
    Ok(Calibration {
        names: m.params.iter().map(|p| p.name.clone()).collect(),
        units: m.params.iter().map(|p| p.unit.suffix()).collect(),
        evaluations,
        best,
        rows: rows.len(),
        grid: req.grid,
    })
}

/// `n` points of `[lo, hi]` at the centres of its `n` equal cells (never on a bound).
fn cell_centres(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * (i as f64 + 0.5) / n as f64)
        .collect()
}

/// Every combination of one value per axis, the last axis fastest.
fn grid_points(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut out = vec![vec![]];
    for axis in axes {
        out = (out.iter())
            .flat_map(|p| {
                axis.iter().map(move |&v| {
                    let mut q = p.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    out
}

/// The edge misfit of the solver with the params at `values` (infinite where it cannot be
/// read: the solver failed, or a row's profile is dry).
fn misfit(m: &mut Model, values: &[f64], rows: &[Observation], cells: Option<usize>) -> f64 {
    m.set_param_values(values);
    let Ok((problem, mut config)) = crate::fv::from_spec::problem(m) else {
        return f64::INFINITY;
    };
    if let Some(c) = cells {
        config.cells = c;
    }
    let ev = &m.evaluation;
    let sampling = EdgeSampling {
        n_points: ev.grid,
        threshold: ev.threshold,
    };
    let times: Vec<f64> = rows.iter().map(|r| r.t).collect();
    let Ok((edges, _)) = edge_trajectory(&problem, &config, &times, &sampling) else {
        return f64::INFINITY;
    };
    let mut sum = 0.0;
    for (row, e) in rows.iter().zip(&edges) {
        let Some((rear, front)) = e.edges.outermost() else {
            return f64::INFINITY;
        };
        sum += (front - row.front).powi(2) + (rear - row.rear).powi(2);
    }
    sum / rows.len() as f64
}

impl Calibration {
    /// Every evaluation as CSV: the params' values (in their spec's units), then the misfit.
    pub fn csv(&self) -> String {
        let mut out = String::new();
        for n in &self.names {
            let _ = write!(out, "{n},");
        }
        out.push_str("misfit\n");
        for e in &self.evaluations {
            for v in &e.shown {
                let _ = write!(out, "{v},");
            }
            let _ = writeln!(out, "{}", e.misfit);
        }
        out
    }

    /// Of a search over two params, the first round's grid (the whole box) as a map of
    /// log10 misfit: the second param across, the first upwards; infinite misfits are holes.
    /// A valley rather than a pit says the record identifies only a combination of the two.
    pub fn surface(&self) -> Option<HeatMap> {
        let n = self.grid;
        if self.names.len() != 2 || self.evaluations.len() < n * n {
            return None;
        }
        let first = &self.evaluations[..n * n];
        let label = |k: usize| match self.units[k].trim() {
            "" => self.names[k].clone(),
            unit => format!("{} ({unit})", self.names[k]),
        };
        Some(HeatMap {
            x_name: label(1),
            x: first[..n].iter().map(|e| e.shown[1]).collect(),
            t_name: label(0),
            t: first.iter().step_by(n).map(|e| e.shown[0]).collect(),
            values: (first.chunks(n))
                .map(|row| row.iter().map(|e| e.misfit.max(1e-12).log10()).collect())
                .collect(),
        })
    }

    /// The best point in words: `delta = 29.03 deg (misfit 1.2e-4 over 8 rows, 45 solves)`.
    pub fn describe(&self) -> String {
        let values: Vec<String> = (self.names.iter().zip(&self.best.shown).zip(&self.units))
            .map(|((n, v), u)| format!("{n} = {v:.4}{u}"))
            .collect();
        format!(
            "{} (edge misfit {:.3e} over {} rows, {} solves)",
            values.join(", "),
            self.best.misfit,
            self.rows,
            self.evaluations.len()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_cover_every_combination_inside_the_bounds() {
        let axes = vec![cell_centres(0.0, 1.0, 3), cell_centres(10.0, 20.0, 2)];
        let pts = grid_points(&axes);
        assert_eq!(pts.len(), 6);
        assert_eq!(pts[0], vec![1.0 / 6.0, 12.5]);
        assert_eq!(pts[5], vec![5.0 / 6.0, 17.5]);
        assert!(pts.iter().all(|p| p[0] > 0.0 && p[0] < 1.0));
    }

    #[test]
    fn the_surface_is_the_first_rounds_grid_first_param_upwards() {
        let e = |a: f64, b: f64, misfit: f64| Evaluation {
            shown: vec![a, b],
            misfit,
        };
        let c = Calibration {
            names: vec!["delta".into(), "phi".into()],
            units: vec![" deg", ""],
            // The first round (2 x 2, the last param fastest), then a refined one.
            evaluations: vec![
                e(1.0, 10.0, 100.0),
                e(1.0, 20.0, f64::INFINITY),
                e(2.0, 10.0, 1.0),
                e(2.0, 20.0, 0.0),
                e(1.5, 15.0, 0.01),
            ],
            best: e(2.0, 20.0, 0.0),
            rows: 3,
            grid: 2,
        };
        let map = c.surface().unwrap();
        assert_eq!(
            (map.t_name.as_str(), map.x_name.as_str()),
            ("delta (deg)", "phi")
        );
        assert_eq!((map.t, map.x), (vec![1.0, 2.0], vec![10.0, 20.0]));
        assert_eq!(map.values[0][0], 2.0);
        assert!(map.values[0][1].is_infinite());
        assert_eq!(map.values[1], vec![0.0, -12.0]);
        let one = Calibration {
            names: vec!["delta".into()],
            units: vec![""],
            grid: 1,
            ..c
        };
        assert!(one.surface().is_none());
    }
}
