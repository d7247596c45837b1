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

/// Seeded Gaussian noise added to a record's edges, as a measured record would carry it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeNoise {
    /// The standard deviation, in the spec's length unit.
    pub sigma: f64,
    /// The seed of the noise's random stream.
    pub seed: u64,
}

impl EdgeNoise {
    /// `n` independent N(0, σ²) draws (Box–Muller on xoshiro256++ seeded from `seed`).
    pub fn draws(&self, n: usize) -> Vec<f64> {
        use rand_core::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(self.seed);
        // A uniform in (0, 1]: 53 random bits, never 0 (its logarithm is taken).
        let mut unit = || 1.0 - (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            let (r, a) = ((-2.0 * unit().ln()).sqrt(), std::f64::consts::TAU * unit());
            out.push(self.sigma * r * a.cos());
            out.push(self.sigma * r * a.sin());
        }
        out.truncate(n);
        out
    }
}

/// The record as CSV text, with header comments saying how it was made. `command` is the
/// command line that produced it; `cells` overrides the spec's cell count when given.
pub fn twin_record(
    m: &Model,
    times: &[f64],
    cells: Option<usize>,
    command: &str,
) -> Result<(String, Vec<String>), TwinError> {
    twin_record_with_noise(m, times, cells, command, None)
}

/// [`twin_record`], with `noise` added to every front and rear (rows in time order, each
/// row's front then rear drawn in turn) and said so in the header.
pub fn twin_record_with_noise(
    m: &Model,
    times: &[f64],
    cells: Option<usize>,
    command: &str,
    noise: Option<EdgeNoise>,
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
    if let Some(n) = noise {
        let _ = writeln!(
            out,
            "# NOISY: seeded Gaussian noise (sigma = {}, seed = {}) added to every x_front and x_rear",
            n.sigma, n.seed
        );
    }
    let _ = writeln!(out, "t,x_front,x_rear");
    let noise = noise.map_or_else(|| vec![0.0; 2 * rows.len()], |n| n.draws(2 * rows.len()));
    for (i, row) in rows.iter().enumerate() {
        let (rear, front) = match &row.edges {
            Edges::NonFinite { .. } => return Err(TwinError::NotFinite(row.t)),
            Edges::Dry => return Err(TwinError::Dry(row.t)),
            Edges::Single { rear, front } => (*rear, *front),
            e @ Edges::Split { .. } => {
                warnings.push(format!(
                    "t = {}: the flow is split into {} wet segments; recording the outermost edges",
                    row.t,
                    e.segment_count()
                ));
                e.outermost().expect("wet")
            }
        };
        let (front, rear) = (front + noise[2 * i], rear + noise[2 * i + 1]);
        if front < rear {
            warnings.push(format!(
                "t = {}: with the noise the front ({front:.4}) is behind the rear ({rear:.4})",
                row.t
            ));
        }
        let _ = writeln!(out, "{},{front:.4},{rear:.4}", row.t);
    }
    Ok((out, warnings))
}
