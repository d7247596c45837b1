//! The synthetic twin observation record: front and rear edges from the reference solver at
//! given observation times, written in the same CSV format a real record uses, and labelled
//! SYNTHETIC in its header.

use std::fmt::Write as _;

use super::edges::{EdgeSampling, Edges, edge_trajectory};
use super::error::FvError;
use super::from_spec::{SpecProblemError, problem};
use crate::lang::Model;

/// Why no twin record could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwinError {
    /// The spec gives no reference problem.
    #[error(transparent)]
    Problem(#[from] SpecProblemError),
    /// The evaluate block reads no edges.
    #[error("the evaluate block needs edges(field, threshold = ..., grid = ...) to read edges")]
    NoEdges,
    /// The solver refused the problem or failed.
    #[error(transparent)]
    Solver(#[from] FvError),
    /// The solution is not finite at an observation time.
    #[error("the reference solution is not finite at t = {0}")]
    NotFinite(f64),
    /// The solution is dry at an observation time: nothing to record.
    #[error("the reference solution is dry at t = {0}: no edges to record")]
    Dry(f64),
}

/// The record as CSV text, with header comments saying how it was made. `command` is the
/// command line that produced it; `cells` overrides the spec's cell count when given.
pub fn twin_record(
    m: &Model,
    times: &[f64],
    cells: Option<usize>,
    command: &str,
) -> Result<(String, Vec<String>), TwinError> {
    let (problem, mut config) = problem(m)?;
    if let Some(c) = cells {
        config.cells = c;
    }
    let ev = &m.evaluation;
    if ev.grid < 2 {
        return Err(TwinError::NoEdges);
    }
    let sampling = EdgeSampling {
        n_points: ev.grid,
        threshold: ev.threshold,
    };
    let (rows, solution) = edge_trajectory(&problem, &config, times, &sampling)?;
    let r = super::from_spec::reference(m)?;
    let mut warnings = vec![];
    let mut out = String::new();
    let _ = writeln!(out, "# SYNTHETIC twin of an edge record: NOT measurements.");
    // What this record stands in for is the spec's business (the reference spec says so
    // of Experiment 73 in its own comments); the record says only what it is.
    let _ = writeln!(
        out,
        "# It comes from talus's finite-volume reference solver of the spec's own model; a"
    );
    let _ = writeln!(
        out,
        "# measured record drops in with the same columns (t, x_front, x_rear)."
    );
    let _ = writeln!(out, "# made by: {command}");
    let _ = writeln!(
        out,
        "# solver: MUSCL-HLL finite volumes, {} cells, CFL {}, {}; edges: {}-point grid, h > {}",
        config.cells,
        config.cfl,
        r.describe(),
        ev.grid,
        ev.threshold
    );
    let _ = writeln!(
        out,
        "# mass budget error of the run: {:.1e}",
        solution.max_mass_budget_error()
    );
    let _ = writeln!(out, "t,x_front,x_rear");
    for row in &rows {
        match &row.edges {
            Edges::NonFinite { .. } => return Err(TwinError::NotFinite(row.t)),
            Edges::Dry => return Err(TwinError::Dry(row.t)),
            Edges::Single { rear, front } => {
                let _ = writeln!(out, "{},{front:.4},{rear:.4}", row.t);
            }
            e @ Edges::Split { .. } => {
                let (rear, front) = e.outermost().expect("wet");
                warnings.push(format!(
                    "t = {}: the flow is split into {} wet segments; recording the outermost edges",
                    row.t,
                    e.segment_count()
                ));
                let _ = writeln!(out, "{},{front:.4},{rear:.4}", row.t);
            }
        }
    }
    Ok((out, warnings))
}
