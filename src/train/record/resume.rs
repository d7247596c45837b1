//! What `talus train --resume DIR` continues: the run's own settings, read from its
//! directory. A flag that would change what the run computes is refused unless it repeats the
//! run's value; the flags of how the run records itself may change.

use std::path::{Path, PathBuf};

use crate::train::record::run_dir::RunDir;
use crate::train::record::settings::{Precision, Settings};

/// The flags given with `--resume` (each `None` or empty when left out).
#[derive(Clone, Debug, Default)]
pub struct ResumeFlags<'a> {
    /// A spec file (it must be the run's own copy, byte for byte).
    pub spec: Option<&'a Path>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--threads`.
    pub threads: Option<usize>,
    /// `--precision`.
    pub precision: Option<Precision>,
    /// `--budget`.
    pub budget: Option<f64>,
    /// `--points`.
    pub points: Option<f64>,
    /// `--set`s, as given.
    pub sets: &'a [String],
    /// `--checkpoint-every` (may change).
    pub checkpoint_every: Option<u64>,
    /// `--keep-checkpoints` (may be switched on).
    pub keep_checkpoints: bool,
    /// `--diagnostics` (may change).
    pub diagnostics: Option<u64>,
    /// `--score-every` (may change).
    pub score_every: Option<u64>,
}

/// Why a run directory cannot be resumed.
#[derive(Debug, thiserror::Error)]
#[error("cannot resume {}: {why}", dir.display())]
pub struct ResumeError {
    /// The directory.
    pub dir: PathBuf,
    /// Why not.
    pub why: Refusal,
}

/// The reasons of a [`ResumeError`].
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    /// The run has its summary: nothing is left to train.
    #[error("the run is finished (it has a summary.json); evaluate it with `talus eval {}`", .0.display())]
    Finished(PathBuf),
    /// A claim killed before its settings were written.
    #[error(
        "it was never fully created (no settings.json): start it again with `talus train SPEC --out DIR`"
    )]
    HalfCreated,
    /// Nothing of a run.
    #[error("{} holds no run (no settings.json); start one with `talus train SPEC --out {}`", .0.display(), .0.display())]
    NoRun(PathBuf),
    /// `settings.json` cannot be read.
    #[error("{}: {source}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why not.
        source: std::io::Error,
    },
    /// `settings.json` is not a run's settings.
    #[error("settings.json is not valid: {0}")]
    BadSettings(serde_json::Error),
    /// Flags that would change the run, each with the run's own value.
    #[error(
        "a resumed run keeps the settings it started with, and these differ: {}. Leave them out, or start a new run with --out",
        .0.join("; ")
    )]
    Conflicts(Vec<String>),
}

impl RunDir {
    /// The settings to continue this run with: its own, with the recording flags of `flags`
    /// applied; refused for a finished run, a directory that holds none, or a flag that
    /// differs from the run's value.
    pub fn settings_to_resume(&self, flags: &ResumeFlags<'_>) -> Result<Settings, ResumeError> {
        let refuse = |why| ResumeError {
            dir: self.root().to_path_buf(),
            why,
        };
        // A finished run has nothing left to train; resuming it would rewrite its summary.
        if self.summary().exists() {
            return Err(refuse(Refusal::Finished(self.root().to_path_buf())));
        }
        let path = self.settings();
        if !path.exists() {
            return Err(refuse(if self.spec().exists() {
                Refusal::HalfCreated
            } else {
                Refusal::NoRun(self.root().to_path_buf())
            }));
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|source| refuse(Refusal::Unreadable { path, source }))?;
        let mut s: Settings =
            serde_json::from_str(&text).map_err(|e| refuse(Refusal::BadSettings(e)))?;
        let conflicts = self.conflicts(&s, flags);
        if !conflicts.is_empty() {
            return Err(refuse(Refusal::Conflicts(conflicts)));
        }
        // How the run records itself may change on resume.
        if let Some(n) = flags.checkpoint_every {
            s.checkpoint_every = n;
        }
        s.keep_checkpoints |= flags.keep_checkpoints;
        if flags.diagnostics.is_some() {
            s.diagnostics_every = flags.diagnostics;
        }
        if flags.score_every.is_some() {
            s.score_every = flags.score_every;
        }
        Ok(s)
    }

    /// Each flag of `flags` that differs from the run's settings `s`, with the run's value.
    fn conflicts(&self, s: &Settings, flags: &ResumeFlags<'_>) -> Vec<String> {
        let mut conflicts = Vec::new();
        let mut differs = |flag: &str, given: Option<String>, run: String| {
            if let Some(given) = given
                && given != run
            {
                conflicts.push(format!("{flag} {given} (the run's: {run})"));
            }
        };
        differs(
            "--seed",
            flags.seed.map(|v| v.to_string()),
            s.seed.to_string(),
        );
        differs(
            "--threads",
            flags.threads.map(|v| v.to_string()),
            s.threads.to_string(),
        );
        differs(
            "--precision",
            flags.precision.map(|v| v.to_string()),
            s.precision.to_string(),
        );
        differs(
            "--budget",
            flags.budget.map(|v| v.to_string()),
            s.budget.to_string(),
        );
        differs(
            "--points",
            flags.points.map(|v| v.to_string()),
            s.points.to_string(),
        );
        let sets: Vec<String> = (s.overrides.iter())
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        if !flags.sets.is_empty() && flags.sets != sets {
            let run = if sets.is_empty() {
                "none".into()
            } else {
                sets.join(" ")
            };
            conflicts.push(format!("--set {} (the run's: {run})", flags.sets.join(" ")));
        }
        if let Some(spec) = flags.spec {
            let same = std::fs::read(spec).ok() == std::fs::read(self.spec()).ok();
            if !same {
                conflicts.push(format!(
                    "{} (the run's spec is its own copy, {})",
                    spec.display(),
                    self.spec().display()
                ));
            }
        }
        conflicts
    }
}
