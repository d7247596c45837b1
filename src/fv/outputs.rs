//! What `talus simulate` writes: the spec's reference problem solved to its snapshot times
//! (or the times asked for) with `snapshots.csv`, `edges.csv` and `mass.csv` in a directory,
//! or the synthetic twin edge record in one file. Each file is written atomically.

use std::path::{Path, PathBuf};

use super::config::{MAX_CELLS, MIN_CELLS};
use super::csv::{write_edges_csv, write_mass_csv, write_snapshots_csv};
use super::edges::EdgeSampling;
use super::error::FvError;
use super::from_spec::{SpecProblemError, problem};
use super::twin::{EdgeNoise, TwinError, twin_record_with_noise};
use crate::atomic::{WriteError, write_atomic};
use crate::lang::Model;

/// Why `talus simulate` wrote nothing (or, past the first file, not everything).
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// `--cells` outside the solver's range.
    #[error("--cells must be at least {MIN_CELLS} and at most {MAX_CELLS}, got {0}")]
    Cells(usize),
    /// `--twin` without observation times.
    #[error("--twin needs the observation --times")]
    TwinTimes,
    /// `--noise` that is not a standard deviation.
    #[error("--noise must be a finite number >= 0, got {0}")]
    Noise(f64),
    /// `--twin` would replace a record that may be a real one.
    #[error(
        "{} exists: --twin does not overwrite an observation record (it may be a real one); pass --force to replace it",
        .0.display()
    )]
    TwinExists(PathBuf),
    /// No twin record could be made.
    #[error(transparent)]
    Twin(#[from] TwinError),
    /// The spec gives no reference problem.
    #[error(transparent)]
    Problem(#[from] SpecProblemError),
    /// The solver refused the problem or failed.
    #[error(transparent)]
    Solver(#[from] FvError),
    /// The output directory cannot be made.
    #[error("cannot create {}: {source}", path.display())]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// Why not.
        source: std::io::Error,
    },
    /// An output file cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// What a simulation wrote.
#[derive(Clone, Debug)]
pub struct Simulated {
    /// The final time reached.
    pub t_final: f64,
    /// Cells of the grid.
    pub cells: usize,
    /// Snapshots written.
    pub snapshots: usize,
    /// The largest relative mass budget error over the run.
    pub mass_budget_error: f64,
    /// The fraction of the initial mass that left through the open end.
    pub outflow: f64,
}

/// `--cells` checked against the solver's range.
pub fn check_cells(cells: Option<usize>) -> Result<(), SimulateError> {
    match cells {
        Some(c) if !(MIN_CELLS..=MAX_CELLS).contains(&c) => Err(SimulateError::Cells(c)),
        _ => Ok(()),
    }
}

/// Solves `m`'s reference problem and writes its snapshots, edges and mass budget into `out`.
/// `times` empty: the spec's snapshot times; given: these times only, stopping at the last.
pub fn simulate_into(
    m: &Model,
    cells: Option<usize>,
    times: &[f64],
    out: &Path,
) -> Result<Simulated, SimulateError> {
    check_cells(cells)?;
    let (problem, mut config) = problem(m)?;
    if let Some(c) = cells {
        config.cells = c;
    }
    let times = if times.is_empty() {
        m.evaluation.snapshots.clone()
    } else {
        // Asked for these times only: stop at the last (the end of the domain otherwise
        // adds a snapshot nobody asked for).
        let last = times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        config.t_final = config.t_final.min(last);
        times.to_vec()
    };
    let config = config.with_output_times(&times);
    let solution = super::simulate(&problem, &config)?;
    std::fs::create_dir_all(out).map_err(|source| SimulateError::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    let sampling = EdgeSampling {
        n_points: m.evaluation.grid.max(2),
        threshold: m.evaluation.threshold,
    };
    let rows = solution.edge_rows(&sampling)?;
    // Each file whole or not at all; writing CSV into memory cannot fail.
    let csv = |name: &str, fill: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
        let mut buf = vec![];
        fill(&mut buf).expect("write to memory");
        write_atomic(&out.join(name), &buf)
    };
    csv("snapshots.csv", &|b| {
        write_snapshots_csv(b, &solution.snapshots)
    })?;
    csv("edges.csv", &|b| write_edges_csv(b, &rows))?;
    csv("mass.csv", &|b| write_mass_csv(b, &solution.mass))?;
    Ok(Simulated {
        t_final: config.t_final,
        cells: config.cells,
        snapshots: solution.snapshots.len(),
        mass_budget_error: solution.max_mass_budget_error(),
        outflow: solution.outflow_fraction(),
    })
}

/// The twin record asked for: where it goes, at which times, with which noise.
#[derive(Clone, Debug)]
pub struct TwinRequest<'a> {
    /// The file.
    pub path: &'a Path,
    /// The observation times.
    pub times: &'a [f64],
    /// Grid cells (the spec's when `None`).
    pub cells: Option<usize>,
    /// Noise on the edges, if any.
    pub noise: Option<EdgeNoise>,
    /// Replace an existing file.
    pub force: bool,
    /// The command line, recorded in the file.
    pub command: &'a str,
}

/// Writes the synthetic twin edge record of `m` (never over an existing file unless
/// `force`); returns the solver's warnings.
pub fn write_twin(m: &Model, r: &TwinRequest<'_>) -> Result<Vec<String>, SimulateError> {
    let TwinRequest {
        path,
        times,
        cells,
        noise,
        force,
        command,
    } = *r;
    check_cells(cells)?;
    if times.is_empty() {
        return Err(SimulateError::TwinTimes);
    }
    if let Some(n) = noise
        && !(n.sigma >= 0.0 && n.sigma.is_finite())
    {
        return Err(SimulateError::Noise(n.sigma));
    }
    if path.exists() && !force {
        return Err(SimulateError::TwinExists(path.to_path_buf()));
    }
    let (text, warnings) = twin_record_with_noise(m, times, cells, command, noise)?;
    write_atomic(path, text.as_bytes())?;
    Ok(warnings)
}
