//! The scores of a trained run: edges at the held-out rows, the mass error, the comparison
//! with the reference solver's fields, and fields against their exact solutions.

use super::{EvalError, EvalGrid};
use crate::analysis::{
    Comparison, EdgeMetrics, Edges, FieldSnapshot, MassMetrics, Observation, Snapshot,
    TruthMetrics, TruthSample, compare_fields, edge_metrics, mass_metrics, trapezoid,
    truth_metrics,
};
use crate::expr::eval::{Point, PointEval};
use crate::fv::Solution;
use crate::lang::Model;
use crate::lang::model::TruthTable;
use crate::trained::{FieldError, TrainedRun};

/// Edge metrics at the held-out rows (none without rows).
pub(super) fn held_out(
    grid: &EvalGrid,
    holdout: &[Observation],
) -> Result<Option<EdgeMetrics>, EvalError> {
    if holdout.is_empty() {
        return Ok(None);
    }
    let pred: Vec<Edges> = holdout
        .iter()
        .map(|o| grid.edges(o.t))
        .collect::<Result<_, _>>()?;
    let mut edges = edge_metrics(holdout, &pred)?;
    edges.warn_fronts_at_end(grid.xs[grid.xs.len() - 1]);
    Ok(Some(edges))
}

/// The reference solution at `times`, if the spec names a reference solver.
pub(super) fn reference_solution(m: &Model, times: &[f64]) -> Result<Option<Solution>, EvalError> {
    if m.evaluation.reference.is_none() {
        return Ok(None);
    }
    let (problem, config) = crate::fv::from_spec::problem(m)?;
    Ok(Some(crate::fv::simulate(
        &problem,
        &config.with_output_times(times),
    )?))
}

/// The mass error at `times` against M0, the reference's initial mass on the grid (the
/// network's own at t = 0 without a reference).
pub(super) fn mass(
    grid: &EvalGrid,
    times: &[f64],
    reference: Option<&Solution>,
) -> Result<MassMetrics, EvalError> {
    let h0 = match reference.and_then(|sol| sol.snapshot_at(0.0)) {
        Some(snap) => grid.xs.iter().map(|&x| snap.depth_at(x)).collect(),
        None => grid.h(0.0)?,
    };
    let m0 = trapezoid(&grid.xs, &h0)?;
    let snaps: Vec<Snapshot> = times
        .iter()
        .map(|&t| Ok(Snapshot { t, h: grid.h(t)? }))
        .collect::<Result<_, EvalError>>()?;
    Ok(mass_metrics(&grid.xs, &snaps, m0, grid.threshold)?)
}

/// The network's h and u against the reference's at each of `times` the solution has.
pub(super) fn comparison(
    grid: &EvalGrid,
    sol: &Solution,
    times: &[f64],
) -> Result<Comparison, EvalError> {
    let m = grid.model();
    // The velocity: a field named `u`, else a network output of that name.
    let u_field = m.field("u").or_else(|| {
        let mut g = m.graph.clone();
        m.network
            .outputs
            .iter()
            .position(|o| o == "u")
            .map(|j| g.leaf(j, crate::expr::Deriv::VALUE, 0))
    });
    let mut model_snaps = vec![];
    let mut ref_snaps = vec![];
    for &t in times {
        let Some(snap) = sol.snapshot_at(t) else {
            continue;
        };
        let u = match u_field {
            Some(id) if id.index() < m.graph.len() => {
                grid.run.field_on_grid("u", id, &grid.xs, t)?
            }
            _ => vec![0.0; grid.xs.len()],
        };
        model_snaps.push(FieldSnapshot {
            t,
            h: grid.h(t)?,
            u,
        });
        ref_snaps.push(FieldSnapshot {
            t,
            h: grid.xs.iter().map(|&x| snap.depth_at(x)).collect(),
            u: grid.xs.iter().map(|&x| snap.velocity_at(x)).collect(),
        });
    }
    Ok(compare_fields(
        &grid.xs,
        grid.threshold,
        &model_snaps,
        &ref_snaps,
    )?)
}

/// Evaluation times of a time-dependent truth when the spec lists no snapshots.
const TRUTH_TIMES: usize = 6;

/// Every field of the evaluate block's `truth` against its exact solution: on a tensor grid
/// of `samples` points per space coordinate, at each snapshot time (or six times over the
/// time domain; once for a steady problem).
/// A truth table's values are the ones `table`, computed once for the scores and the
/// figures ([`table_values`]).
pub(super) fn truth(
    run: &TrainedRun,
    table: Option<&TruthValues>,
) -> Result<TruthMetrics, EvalError> {
    let sampled;
    let values = match table {
        Some(v) => v,
        None => {
            sampled = truth_values(run, run.model.evaluation.samples)?;
            &sampled
        }
    };
    let samples: Vec<TruthSample> = values
        .iter()
        .map(|(field, t, predicted, exact)| TruthSample {
            field,
            t: *t,
            predicted,
            exact,
        })
        .collect();
    let mut metrics = truth_metrics(&samples)?;
    metrics.source = (run.model.evaluation.truth_table.as_ref()).map(|t| t.path_text.clone());
    Ok(metrics)
}

/// Each truth field's network and exact values, by time (see [`truth`]): (field, time,
/// predicted, exact), on a tensor grid of `samples` points per space coordinate.
pub(super) type TruthValues<'m> = Vec<(&'m str, Option<f64>, Vec<f64>, Vec<f64>)>;

pub(super) fn truth_values(run: &TrainedRun, samples: usize) -> Result<TruthValues<'_>, EvalError> {
    truth_values_at(run, samples, &truth_times(&run.model))
}

/// The times a truth is scored at: the snapshot times, else six over the time domain, or
/// once (`None`) for a steady problem.
pub(super) fn truth_times(m: &Model) -> Vec<Option<f64>> {
    let ev = &m.evaluation;
    match m.time {
        None => vec![None],
        Some(_) if !ev.snapshots.is_empty() => ev.snapshots.iter().map(|&t| Some(t)).collect(),
        Some(tc) => {
            let (lo, hi) = (m.coords[tc].lo, m.coords[tc].hi);
            let last = (TRUTH_TIMES - 1) as f64;
            (0..TRUTH_TIMES)
                .map(|i| Some(lo + (hi - lo) * i as f64 / last))
                .collect()
        }
    }
}

/// [`truth_values`] at the given times.
pub(super) fn truth_values_at<'r>(
    run: &'r TrainedRun,
    samples: usize,
    times: &[Option<f64>],
) -> Result<TruthValues<'r>, EvalError> {
    let m = &run.model;
    let ev = &m.evaluation;
    let space: Vec<usize> = (0..m.coords.len()).filter(|&c| Some(c) != m.time).collect();
    let axes: Vec<Vec<f64>> = (space.iter())
        .map(|&c| crate::analysis::uniform_grid(m.coords[c].lo, m.coords[c].hi, samples))
        .collect();
    let mut values = vec![];
    for &t in times {
        let coords = tensor_points(m.coords.len(), &space, &axes, m.time.zip(t));
        for truth in &ev.truth {
            let predicted =
                (run.field_at(&truth.field, truth.model, &coords)).map_err(FieldError::from)?;
            let exact = pointwise(m, truth.exact, &coords)?;
            values.push((truth.field.as_str(), t, predicted, exact));
        }
    }
    Ok(values)
}

/// A truth table's fields against the network at the table's rows, by time (ascending; one
/// group for a steady problem), each time's rows in the order of their space coordinates.
pub(super) fn table_values<'r>(
    run: &'r TrainedRun,
    t: &'r TruthTable,
) -> Result<TruthValues<'r>, EvalError> {
    let m = &run.model;
    let rows = &t.table.rows;
    let space: Vec<usize> = (0..m.coords.len()).filter(|&c| Some(c) != m.time).collect();
    let mut order: Vec<usize> = (0..rows.len()).collect();
    let key = |r: usize| {
        let time = m.time.map(|tc| rows[r][t.coord_columns[tc]]);
        let place: Vec<f64> = space.iter().map(|&c| rows[r][t.coord_columns[c]]).collect();
        (time, place)
    };
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        let by_time = ka.0.unwrap_or(0.0).total_cmp(&kb.0.unwrap_or(0.0));
        let by_place = (ka.1.iter().zip(&kb.1)).map(|(x, y)| x.total_cmp(y));
        by_place.fold(by_time, std::cmp::Ordering::then)
    });
    let mut values = vec![];
    for group in order.chunk_by(|&a, &b| key(a).0 == key(b).0) {
        let coords: Vec<Vec<f64>> = (t.coord_columns.iter())
            .map(|&c| group.iter().map(|&r| rows[r][c]).collect())
            .collect();
        for f in &t.fields {
            let predicted = (run.field_at(&f.field, f.model, &coords)).map_err(FieldError::from)?;
            let exact = group.iter().map(|&r| rows[r][f.column]).collect();
            values.push((f.field.as_str(), key(group[0]).0, predicted, exact));
        }
    }
    Ok(values)
}

/// The points of a tensor grid (`axes[k]` along coordinate `space[k]`, the last fastest),
/// one column per coordinate, with the time coordinate fixed if given.
fn tensor_points(
    n_coords: usize,
    space: &[usize],
    axes: &[Vec<f64>],
    time: Option<(usize, f64)>,
) -> Vec<Vec<f64>> {
    let grid = crate::analysis::tensor_grid(axes);
    let n: usize = axes.iter().map(Vec::len).product();
    let mut cols = vec![vec![]; n_coords];
    for (&c, col) in space.iter().zip(grid) {
        cols[c] = col;
    }
    if let Some((tc, t)) = time {
        cols[tc] = vec![t; n];
    }
    cols
}

/// An expression without network leaves at every point of `coords`.
fn pointwise(
    m: &crate::lang::Model,
    id: crate::expr::Id,
    coords: &[Vec<f64>],
) -> Result<Vec<f64>, EvalError> {
    let mut eval = PointEval::new(&m.graph, &[id]).map_err(|_| EvalError::ExactUsesNetwork)?;
    let n = coords.first().map_or(0, Vec::len);
    let inputs = vec![0.0; m.graph.input_names.len()];
    let mut at = vec![0.0; coords.len()];
    let params = m.param_values();
    Ok((0..n)
        .map(|i| {
            for (a, c) in at.iter_mut().zip(coords) {
                *a = c[i];
            }
            eval.eval1(Point {
                coords: &at,
                window: 0.0,
                inputs: &inputs,
                params: &params,
            })
        })
        .collect())
}
