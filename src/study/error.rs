//! Why a sweep could not be planned, run or reported. (A study file that does not load is a
//! [`StudyError`](super::file::StudyError), rendered against its text; a run that fails is a
//! result, tabulated as failed, not an error of the sweep.)

use std::path::PathBuf;

use crate::analysis::AnalysisError;
use crate::atomic::WriteError;
use crate::exec::team::ThreadsError;

/// Why `talus sweep` stopped.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A command-line setting outside its range.
    #[error("--{flag} must be {expected}")]
    Flag {
        /// The flag, without its dashes.
        flag: &'static str,
        /// What it must be, in words.
        expected: String,
    },
    /// `--threads` out of range.
    #[error(transparent)]
    Threads(#[from] ThreadsError),
    /// `--only` names a variant the study does not have.
    #[error("--only: the study has no variant `{name}` (it has {known})")]
    NoVariant {
        /// The name given.
        name: String,
        /// The study's variants, comma-separated.
        known: String,
    },
    /// A file or directory could not be made, opened or started.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was tried: "create", "open", "write", "start".
        action: &'static str,
        /// On what.
        path: PathBuf,
        /// Why not.
        source: std::io::Error,
    },
    /// A run's process could not be waited for.
    #[error("cannot wait for a run's process: {0}")]
    Wait(std::io::Error),
    /// Another sweep holds the study's lock.
    #[error("another sweep (pid {pid}) is running this study; its lock is {}", lock.display())]
    Locked {
        /// The other sweep's process id, as its lock file says.
        pid: String,
        /// The lock file.
        lock: PathBuf,
    },
    /// The lock could neither be taken nor found stale.
    #[error("cannot take the lock {}", .0.display())]
    Lock(PathBuf),
    /// A Slurm array of no tasks.
    #[error("the study has no runs to submit")]
    NoRuns,
    /// An output file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] AnalysisError),
    /// The tables could not be serialised.
    #[error("cannot serialise the tables: {0}")]
    Json(#[from] serde_json::Error),
}

impl SweepError {
    /// An I/O failure on `path` while trying to `action` it.
    pub fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| SweepError::Io {
            action,
            path,
            source,
        }
    }
}
