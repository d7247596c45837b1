//! The scores of a trained run: edges at the held-out rows, the mass error, and the
//! comparison with the reference solver's fields.

use super::{EvalError, EvalGrid};
use crate::analysis::{
    Comparison, EdgeMetrics, Edges, FieldSnapshot, MassMetrics, Observation, Snapshot,
    compare_fields, edge_metrics, mass_metrics, trapezoid,
};
use crate::fv::Solution;
use crate::spec::Model;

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
            Some(id) if id.index() < m.graph.len() => grid
                .run
                .field_on_grid("u", id, &grid.xs, t)
                .map_err(EvalError::Field)?,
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
