//! Why a command failed, and the exit code that says so: every room's own error passes
//! through unchanged, so its message is the room's.

use std::path::PathBuf;

use crate::atomic::WriteError;
use crate::evaluate::EvalError;
use crate::exec::team::ThreadsError;
use crate::fv::outputs::SimulateError;
use crate::lang::overrides::OverrideSyntaxError;
use crate::predict::PredictError;
use crate::study::error::SweepError;
use crate::train::error::TrainError;
use crate::train::phases::sample::SampleError;
use crate::train::record::resume::ResumeError;

/// A failed command.
#[derive(Debug, thiserror::Error)]
pub(super) enum CliError {
    /// The diagnostics were printed already (a spec or a study file that does not load).
    #[error("")]
    Shown,
    /// A flag outside its range: "`flag` `rule`".
    #[error("{flag} {rule}")]
    Flag {
        /// The flag(s), with dashes.
        flag: &'static str,
        /// What it must be.
        rule: String,
    },
    /// `talus train` with neither a spec nor `--resume`.
    #[error("talus train needs a SPEC (or --resume DIR)")]
    NoSpec,
    /// A file the command reads cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why not.
        source: std::io::Error,
    },
    /// `talus bench --terms` names a term the spec does not have.
    #[error("no loss term named `{0}`")]
    NoTerm(String),
    /// More work at a time than this machine has cores for.
    #[error(
        "{jobs} jobs × {threads} threads exceed this machine's {cores} cores; lower --jobs or --threads, or pass --oversubscribe"
    )]
    Oversubscribed {
        /// `--jobs`.
        jobs: usize,
        /// Threads per run.
        threads: usize,
        /// This machine's cores.
        cores: usize,
    },
    /// The process cannot find its own executable or working directory.
    #[error("cannot find {what}: {source}")]
    Process {
        /// "talus itself" or "the working directory".
        what: &'static str,
        /// Why not.
        source: std::io::Error,
    },
    /// `--threads`.
    #[error(transparent)]
    Threads(#[from] ThreadsError),
    /// `--set`.
    #[error(transparent)]
    Set(#[from] OverrideSyntaxError),
    /// `--resume`.
    #[error(transparent)]
    Resume(#[from] ResumeError),
    /// `--score-every`: the scorer cannot be built.
    #[error("--score-every: {0}")]
    Scorer(EvalError),
    /// Training stopped with an error.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The bench step cannot be sampled.
    #[error(transparent)]
    Bench(#[from] SampleError),
    /// `talus simulate`.
    #[error(transparent)]
    Simulate(#[from] SimulateError),
    /// `talus calibrate`.
    #[error(transparent)]
    Calibrate(#[from] crate::calibrate::CalibrateError),
    /// `talus predict`.
    #[error(transparent)]
    Predict(#[from] PredictError),
    /// `talus sweep`.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// An output file cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl CliError {
    /// A flag outside its range.
    pub(super) fn flag(flag: &'static str, rule: impl Into<String>) -> CliError {
        CliError::Flag {
            flag,
            rule: rule.into(),
        }
    }
}

/// The exit code of a command's result (printing its error, unless already shown).
pub(super) fn exit_code(r: Result<(), CliError>) -> i32 {
    match r {
        Ok(()) => 0,
        Err(CliError::Shown) => 1,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
