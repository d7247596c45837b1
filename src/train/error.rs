//! Why a run stopped before its summary. Typed, so callers (the command line, sweeps,
//! tests) tell bad input from a diverged run from a requested stop without reading words.

use std::path::PathBuf;

use crate::atomic::WriteError;
use crate::compile::CompileError;
use crate::exec::NetError;
use crate::train::optim::adam::AdamConfigError;
use crate::train::optim::lbfgs::LbfgsConfigError;
use crate::train::phases::sample::SampleError;
use crate::train::record::checkpoint::CheckpointError;
use crate::train::record::export::ExportError;
use crate::train::record::rng::InvalidRngState;

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The run would need more memory than the limit (the estimate and limit in words).
    #[error("{0}")]
    TooBig(String),
    /// `--budget` makes a phase longer than any run could be.
    #[error(
        "--budget {} makes phase `{phase}` {} steps long, more than the limit of {} steps a phase",
        crate::expr::print::fmt_num(*budget),
        crate::expr::print::fmt_num(*steps as f64),
        crate::expr::print::fmt_num(crate::train::phases::plan::MAX_PHASE_STEPS as f64)
    )]
    TooLong {
        /// The phase.
        phase: String,
        /// Its steps after the budget.
        steps: u64,
        /// The budget.
        budget: f64,
    },
    /// The spec has no phases to run.
    #[error("the spec has no train block: nothing to run")]
    NoTrainBlock,
    /// A fresh run was pointed at a directory that holds something.
    #[error(
        "output directory {} already exists and is not empty: choose another --out, or continue it with --resume",
        .0.display()
    )]
    OutputNotEmpty(PathBuf),
    /// Another process trains in the directory (it holds the run's lock).
    #[error(
        "{} is in use: another talus process is training there; wait for it to finish or stop it first",
        .0.display()
    )]
    InUse(PathBuf),
    /// The model does not compile to a program the engine runs.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// The network cannot be built, or saved parameters do not fit it.
    #[error(transparent)]
    Net(#[from] NetError),
    /// A term's points cannot be drawn (e.g. its data rows are missing).
    #[error(transparent)]
    Sample(#[from] SampleError),
    /// An Adam setting is outside its domain.
    #[error(transparent)]
    Adam(#[from] AdamConfigError),
    /// An L-BFGS setting is outside its domain.
    #[error(transparent)]
    Lbfgs(#[from] LbfgsConfigError),
    /// The checkpoint cannot be read or written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint holds a random-generator state no generator reaches.
    #[error("checkpoint has an invalid RNG state: {0}")]
    Rng(#[from] InvalidRngState),
    /// The checkpoint holds a guard or balance state that does not fit the run.
    #[error("checkpoint has an invalid {what} state{detail}")]
    SavedState {
        /// `guard` or `balance`.
        what: &'static str,
        /// Why, with a leading `: `, or empty.
        detail: String,
    },
    /// The checkpoint belongs to another run (another spec, seed, precision, budget,
    /// points or overrides than the directory's settings).
    #[error(
        "checkpoint {} is not of this run: it was written under other settings or another spec than the directory's settings.json and spec.pinn",
        path.display()
    )]
    NotThisRun {
        /// The checkpoint.
        path: PathBuf,
    },
    /// The history beside the checkpoint has fewer rows than the checkpoint recorded.
    #[error(
        "{} has {found} rows before step {step}, but the checkpoint there was written after {expected}: the history was lost or edited, so the run cannot continue it",
        path.display()
    )]
    HistoryLost {
        /// The history file.
        path: PathBuf,
        /// Rows found before the checkpoint's step.
        found: usize,
        /// Rows the checkpoint recorded.
        expected: usize,
        /// The checkpoint's global step.
        step: u64,
    },
    /// The weights could not be exported.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The checkpoint's position is not in this run's plan (another spec or budget).
    #[error(
        "the checkpoint is at step {step} of phase {phase}, which this run's plan ({phases} phases) does not have: was the spec or --budget changed?"
    )]
    PastThePlan {
        /// The checkpoint's phase index.
        phase: usize,
        /// Its step within that phase.
        step: u64,
        /// Phases in the plan.
        phases: usize,
    },
    /// An output file could not be written (nothing is left half-written).
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A file or directory of the run could not be read or made.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done (`read`, `create`, `keep the checkpoint as`).
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// A loss term or the gradient became non-finite; the last good checkpoint is kept.
    #[error(
        "{} became non-finite at step {step} of phase `{phase}` (global step {global}, window {window}); {}",
        term.as_ref().map_or("the gradient".to_string(), |t| format!("loss term `{t}`")),
        match checkpoint {
            Some(c) => format!("the last good checkpoint is {}", c.display()),
            None => "no checkpoint was written before it".to_string(),
        }
    )]
    NonFinite {
        /// The loss term that became non-finite (none: only the gradient did).
        term: Option<String>,
        /// The phase.
        phase: String,
        /// Step within the phase.
        step: u64,
        /// Global step.
        global: u64,
        /// The curriculum window there.
        window: f64,
        /// The checkpoint kept, if one was written.
        checkpoint: Option<PathBuf>,
    },
    /// An L-BFGS phase stopped on a non-finite value.
    #[error("L-BFGS phase `{phase}` stopped: {reason}")]
    LbfgsStopped {
        /// The phase.
        phase: String,
        /// The optimiser's reason, in words.
        reason: String,
    },
    /// The run stopped where it was asked to (a checkpoint was written there).
    #[error("stopped after global step {0}")]
    Stopped(u64),
    /// SIGINT or SIGTERM asked the run to stop; it did at a step, with a checkpoint.
    #[error(
        "interrupted by {signal}: {}; continue with `talus train --resume {}`",
        match resume_from {
            Some(g) => format!("the run resumes from its checkpoint at global step {g}"),
            None => "no checkpoint was reached: the run restarts from its first step".to_string(),
        },
        dir.display()
    )]
    Interrupted {
        /// The signal.
        signal: crate::interrupt::Signal,
        /// The global step of the checkpoint the run resumes from (none yet: from step 0).
        resume_from: Option<u64>,
        /// The run's directory.
        dir: PathBuf,
    },
}

impl TrainError {
    /// Whether the run diverged (rather than being refused, failing on I/O, or stopping
    /// where asked): then `failed.json` names the cause.
    pub fn diverged(&self) -> bool {
        matches!(
            self,
            TrainError::NonFinite { .. } | TrainError::LbfgsStopped { .. }
        )
    }
}
