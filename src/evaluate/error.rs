//! Why a run cannot be evaluated.

use crate::analysis::AnalysisError;
use crate::atomic::WriteError;
use crate::exec::NetError;
use crate::fv::FvError;
use crate::fv::from_spec::SpecProblemError;
use crate::lang::model::DomainShapeError;
use crate::train::phases::sample::SampleError;
use crate::trained::{FieldError, RunLoadError};

/// Why `talus eval` could not score a run. (A run that collapsed is not an error: it is
/// scored, with a FAILED status.)
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The run directory cannot be read back.
    #[error(transparent)]
    Run(#[from] RunLoadError),
    /// Training stopped on a non-finite loss (`failed.json`): its last checkpoint is not
    /// the run's result, and scoring it would look like one.
    #[error("the run failed, so there is nothing to score: {0}")]
    RunFailed(String),
    /// The evaluate block names no field to take edges of.
    #[error("the spec's evaluate block names no edge field: edges(h, ...)")]
    NoEdgeField,
    /// The evaluate block names nothing to score.
    #[error(
        "nothing to score: the spec's evaluate block names no edge field (edges(h, ...)) and no exact solution (truth = exact(u = ...)); `talus predict` still gives the fields"
    )]
    NothingToScore,
    /// Edges need a grid of at least two points.
    #[error("the evaluate block needs edges(field, threshold = ..., grid = n) with n >= 2")]
    EdgeGrid,
    /// The domain is not one space coordinate and time.
    #[error("cannot evaluate: {0}")]
    Domain(#[from] DomainShapeError),
    /// The held-out or training rows cannot be read.
    #[error("{0}")]
    Rows(#[from] SampleError),
    /// An edge record without one of the columns the evaluation reads.
    #[error("{file} has no column `{column}`")]
    Column {
        /// The data file as the spec names it.
        file: String,
        /// The missing column.
        column: &'static str,
    },
    /// A field could not be sampled with the trained network.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The scorer's network could not be built.
    #[error("cannot build the network to score: {0}")]
    Net(#[from] NetError),
    /// An exact solution reads the network (it must be a function of the coordinates).
    #[error("an exact solution uses the network")]
    ExactUsesNetwork,
    /// The bed angle is not a pointwise function.
    #[error("the reference solver's bed angle is not a pointwise function")]
    BedAngle,
    /// Scoring or plotting failed.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The reference problem cannot be built from the spec.
    #[error(transparent)]
    Reference(#[from] SpecProblemError),
    /// The reference solver failed.
    #[error("the reference solver failed: {0}")]
    Solver(#[from] FvError),
    /// The run's history cannot be read.
    #[error("cannot read history.csv: {0}")]
    History(std::io::Error),
    /// The report cannot be serialised.
    #[error("cannot write the report: {0}")]
    Json(#[from] serde_json::Error),
    /// The report cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}
