//! Checkpoint records that resume a run bit for bit.
//!
//! A checkpoint is written with [`crate::atomic::write_atomic`], so a crash leaves the old one or the new
//! one, never a torn one. It is a JSON document:
//!
//! ```text
//! { "format": "talus-checkpoint", "version": 1, "dtype": "f32",
//!   "checkpoint": { "position": {"phase": 2, "step": 1200}, "params": "<floats>",
//!                   "optimiser": {"Adam": {"m": "<floats>", "v": "<floats>", "step": 1200}},
//!                   "rng": {"words": [u64, u64, u64, u64]}, "labels": {"key": "value"} } }
//! ```
//!
//! `<floats>` is one string of space-separated numbers, each the shortest decimal that
//! parses back to the same value in the stored dtype (see [`crate::exec::exact`]): JSON numbers would
//! go through serde_json's f64 parser, which is not guaranteed to round-trip every value,
//! and cannot hold NaN or infinities.

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::atomic::{WriteError, write_atomic_with};
use crate::exec::Float;
use crate::exec::exact;
use crate::train::optim::adam::AdamState;
use crate::train::optim::lbfgs::LbfgsState;
use crate::train::record::rng::{RngState, TrainRng};

/// The `format` field of every checkpoint file.
pub const FORMAT_NAME: &str = "talus-checkpoint";
/// The checkpoint layout this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Where in the run a checkpoint was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Position {
    /// Index of the current phase in the run's list of phases.
    pub phase: usize,
    /// Optimiser steps completed within that phase.
    pub step: u64,
}

/// The optimiser's memory at the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "F: Float")]
pub enum OptimiserState<F> {
    /// None to carry over: the checkpoint sits at a phase boundary.
    Fresh,
    /// Adam's moments and step count.
    Adam(AdamState<F>),
    /// L-BFGS's history and counters.
    Lbfgs(LbfgsState),
}

/// Everything needed to continue a run exactly where it stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "F: Float")]
pub struct Checkpoint<F> {
    /// Phase and step reached.
    pub position: Position,
    /// The flat parameter vector.
    #[serde(with = "exact::vec")]
    pub params: Vec<F>,
    /// The current optimiser's state.
    pub optimiser: OptimiserState<F>,
    /// The sampling generator's state.
    pub rng: RngState,
    /// Free-form strings the trainer wants back on resume (e.g. a hash of the spec).
    pub labels: BTreeMap<String, String>,
}

/// A checkpoint that could not be saved or loaded; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Writing failed.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The file does not exist.
    #[error("checkpoint {} does not exist", path.display())]
    Missing {
        /// The file asked for.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("cannot read checkpoint {}: {source}", path.display())]
    Read {
        /// The file asked for.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: io::Error,
    },
    /// The file is not a well-formed checkpoint (truncated, edited, or something else).
    #[error("checkpoint {} is corrupt: {detail}", path.display())]
    Corrupt {
        /// The file read.
        path: PathBuf,
        /// What was wrong.
        detail: String,
    },
    /// The file was written in a layout this build does not read.
    #[error(
        "checkpoint {} has format version {found}; this build reads version {FORMAT_VERSION}",
        path.display()
    )]
    Version {
        /// The file read.
        path: PathBuf,
        /// The version it declares.
        found: u32,
    },
    /// The file is well formed but does not fit the run resuming from it.
    #[error("checkpoint {} does not fit this run: {detail}", path.display())]
    Mismatch {
        /// The file read.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
}

#[derive(Serialize)]
#[serde(bound = "F: Float")]
struct FileOut<'a, F> {
    format: &'static str,
    version: u32,
    dtype: &'static str,
    checkpoint: &'a Checkpoint<F>,
}

/// The fields read before the body, so a future layout gets a version error, not a parse
/// error. Unknown fields (the body) are skipped.
#[derive(Deserialize)]
struct Header {
    format: String,
    version: u32,
    dtype: Option<String>,
}

#[derive(Deserialize)]
#[serde(bound = "F: Float")]
struct FileIn<F> {
    checkpoint: Checkpoint<F>,
}

/// Saves a checkpoint atomically to `path`.
pub fn save<F: Float>(path: &Path, checkpoint: &Checkpoint<F>) -> Result<(), CheckpointError> {
    let record = FileOut {
        format: FORMAT_NAME,
        version: FORMAT_VERSION,
        dtype: F::NAME,
        checkpoint,
    };
    write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &record).map_err(io::Error::other)?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Loads the checkpoint at `path` for a run of `n_params` parameters of type `F`, checking
/// its format, version, dtype and every vector length before handing it out.
pub fn load<F: Float>(path: &Path, n_params: usize) -> Result<Checkpoint<F>, CheckpointError> {
    let bytes = fs::read(path).map_err(|source| match source.kind() {
        io::ErrorKind::NotFound => CheckpointError::Missing {
            path: path.to_path_buf(),
        },
        _ => CheckpointError::Read {
            path: path.to_path_buf(),
            source,
        },
    })?;
    let corrupt = |detail: String| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let mismatch = |detail: String| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        detail,
    };
    let header: Header = serde_json::from_slice(&bytes).map_err(|e| corrupt(e.to_string()))?;
    if header.format != FORMAT_NAME {
        return Err(corrupt(format!(
            "format is {:?}, not {FORMAT_NAME:?}",
            header.format
        )));
    }
    if header.version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: path.to_path_buf(),
            found: header.version,
        });
    }
    match header.dtype.as_deref() {
        None => return Err(corrupt("no dtype".into())),
        Some(d) if d != F::NAME => {
            return Err(mismatch(format!(
                "it holds {d} parameters and this run computes in {}",
                F::NAME
            )));
        }
        Some(_) => {}
    }
    let FileIn { checkpoint } =
        serde_json::from_slice::<FileIn<F>>(&bytes).map_err(|e| corrupt(e.to_string()))?;
    if checkpoint.params.len() != n_params {
        return Err(mismatch(format!(
            "it holds {} parameters and this run has {n_params}",
            checkpoint.params.len()
        )));
    }
    match &checkpoint.optimiser {
        OptimiserState::Fresh => {}
        OptimiserState::Adam(s) => {
            if s.m.len() != n_params || s.v.len() != n_params {
                return Err(corrupt(format!(
                    "Adam moments of lengths {} and {} for {n_params} parameters",
                    s.m.len(),
                    s.v.len()
                )));
            }
        }
        OptimiserState::Lbfgs(s) if !s.fits(n_params) => {
            return Err(corrupt(format!(
                "L-BFGS state does not describe {n_params} parameters with consistent history"
            )));
        }
        OptimiserState::Lbfgs(_) => {}
    }
    TrainRng::from_state(&checkpoint.rng).map_err(|e| corrupt(e.to_string()))?;
    Ok(checkpoint)
}
