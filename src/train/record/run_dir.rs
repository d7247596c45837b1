//! A run's directory and the files in it: where each lives (the one place their names are
//! spelled), how a fresh run claims the directory, the markers of a run that stopped
//! (`failed.json`) or kept its checkpoints, and how far a run got ([`RunState`], what a
//! sweep and `--resume` decide from). What the files hold is written by their owners
//! (history, checkpoint, export, the run, `talus eval`).

use std::fs::{File, TryLockError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use crate::atomic::{is_temp_name, write_atomic};
use crate::train::error::TrainError;

/// The lock file of a run directory: the process that trains there holds an exclusive
/// lock on it, which the system releases however the process ends.
const LOCK: &str = ".lock";

/// The directory of one run.
#[derive(Clone, Debug)]
pub struct RunDir {
    root: PathBuf,
    /// The run's lock, while this process trains in the directory.
    lock: Option<Arc<File>>,
}

impl RunDir {
    /// A directory that already holds a run, to read.
    pub fn existing(root: &Path) -> RunDir {
        RunDir {
            root: root.to_path_buf(),
            lock: None,
        }
    }

    /// A directory that holds a run, to continue it: refused while another process trains
    /// there, since two writers would interleave its checkpoints and history.
    pub fn resumed(root: &Path) -> Result<RunDir, TrainError> {
        let mut dir = RunDir::existing(root);
        dir.lock = Some(lock(root)?);
        Ok(dir)
    }

    /// Claims `root` for a fresh run: refused if it holds anything but the remains of a
    /// claim that was killed half-way, then created with the run's identity (`spec.pinn`,
    /// `plan.json`, and last `settings.json`, whose presence marks a whole claim).
    pub fn create(
        root: &Path,
        spec_text: &str,
        settings_json: &str,
        plan_json: &str,
    ) -> Result<RunDir, TrainError> {
        if !is_unclaimed(root) {
            return Err(TrainError::OutputNotEmpty(root.to_path_buf()));
        }
        std::fs::create_dir_all(root).map_err(|source| TrainError::Io {
            action: "create",
            path: root.to_path_buf(),
            source,
        })?;
        let dir = RunDir::resumed(root)?;
        // Another process may have claimed the directory between the look and the lock.
        if !is_unclaimed(root) {
            return Err(TrainError::OutputNotEmpty(root.to_path_buf()));
        }
        write_atomic(&dir.spec(), spec_text.as_bytes())?;
        write_atomic(&dir.plan(), plan_json.as_bytes())?;
        write_atomic(&dir.settings(), settings_json.as_bytes())?;
        Ok(dir)
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `spec.pinn`: the spec text as run.
    pub fn spec(&self) -> PathBuf {
        self.root.join("spec.pinn")
    }

    /// `settings.json`: the run's identity.
    pub fn settings(&self) -> PathBuf {
        self.root.join("settings.json")
    }

    /// `plan.json`: phases, stages and point counts as they run.
    pub fn plan(&self) -> PathBuf {
        self.root.join("plan.json")
    }

    /// `checkpoint.json`: the latest checkpoint.
    pub fn checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint.json")
    }

    /// `history.csv`.
    pub fn history(&self) -> PathBuf {
        self.root.join("history.csv")
    }

    /// `diagnostics.csv` (`--diagnostics N`).
    pub fn diagnostics(&self) -> PathBuf {
        self.root.join("diagnostics.csv")
    }

    /// `balance.csv` (phases that balance their terms).
    pub fn balance(&self) -> PathBuf {
        self.root.join("balance.csv")
    }

    /// `scores.csv` (`--score-every N`).
    pub fn scores(&self) -> PathBuf {
        self.root.join("scores.csv")
    }

    /// `weights.safetensors`.
    pub fn weights(&self) -> PathBuf {
        self.root.join("weights.safetensors")
    }

    /// `summary.json`: present only once the run finished.
    pub fn summary(&self) -> PathBuf {
        self.root.join("summary.json")
    }

    /// `failed.json`: present only after the run diverged.
    pub fn failed(&self) -> PathBuf {
        self.root.join("failed.json")
    }

    /// `eval.json`: `talus eval`'s scores of the run.
    pub fn eval(&self) -> PathBuf {
        self.root.join("eval.json")
    }

    /// How far the run got, from the files it has.
    pub fn state(&self) -> RunState {
        let dir = &self.root;
        let entries: Vec<String> = match std::fs::read_dir(dir) {
            Ok(d) => d
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect(),
            Err(_) if !dir.exists() => return RunState::Missing,
            Err(e) => return RunState::Foreign(format!("cannot read {}: {e}", dir.display())),
        };
        if entries.is_empty() {
            return RunState::Missing;
        }
        if !self.settings().is_file() {
            return RunState::Foreign(format!(
                "{} is not a talus run directory (no settings.json)",
                dir.display()
            ));
        }
        if self.summary().is_file() {
            return match (modified(&self.summary()), modified(&self.eval())) {
                (Some(s), Some(e)) if e >= s => RunState::Evaluated,
                _ => RunState::Trained,
            };
        }
        if self.failed().is_file() {
            let reason = std::fs::read_to_string(self.failed())
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .and_then(|v| v.get("error")?.as_str().map(String::from))
                .unwrap_or_else(|| "training failed (failed.json is unreadable)".into());
            return RunState::Failed(reason);
        }
        if self.checkpoint().is_file() {
            return RunState::Interrupted;
        }
        if entries.iter().all(|n| Self::is_opening_file(n)) {
            RunState::Started
        } else {
            RunState::Foreign(format!(
                "{} holds files of an unfinished run but no checkpoint",
                dir.display()
            ))
        }
    }

    /// Whether `name` is one of the files `talus train` writes before its first checkpoint
    /// (`settings.json`, `spec.pinn`, `plan.json`, `history.csv`), or a hidden one (the lock,
    /// temp files of atomic writes): a directory of only these may be started afresh.
    fn is_opening_file(name: &str) -> bool {
        ["settings.json", "spec.pinn", "plan.json", "history.csv"].contains(&name)
            || name.starts_with('.')
    }

    /// Removes a run directory in state [`RunState::Started`], so training starts afresh.
    pub fn clear_started(&self) -> std::io::Result<()> {
        for e in std::fs::read_dir(&self.root)?.filter_map(Result::ok) {
            let n = e.file_name().to_string_lossy().into_owned();
            if Self::is_opening_file(&n) {
                std::fs::remove_file(e.path())?;
            }
        }
        std::fs::remove_dir(&self.root)
    }

    /// Copies the latest checkpoint to `checkpoints/<global>.json` (`--keep-checkpoints`),
    /// atomically like every other file of the run.
    pub fn keep_checkpoint(&self, global: u64) -> Result<(), TrainError> {
        let dir = self.root.join("checkpoints");
        let kept = dir.join(format!("{global}.json"));
        let bytes = std::fs::create_dir_all(&dir)
            .and_then(|_| std::fs::read(self.checkpoint()))
            .map_err(|source| TrainError::Io {
                action: "keep the checkpoint as",
                path: kept.clone(),
                source,
            })?;
        Ok(write_atomic(&kept, &bytes)?)
    }

    /// Removes the temp files of writes a killed process left (`.<name>.tmp-<pid>-<n>`, see
    /// [`write_atomic`]); the files they were to replace are whole. Called when a run is
    /// resumed, the only process then writing the directory.
    pub fn remove_stale_temp_files(&self) {
        for dir in [self.root.clone(), self.root.join("checkpoints")] {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let name = e.file_name();
                let name = name.to_string_lossy();
                if is_temp_name(&name) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }

    /// Records why the run diverged (the message, and for a non-finite stop the term, phase,
    /// steps, window and checkpoint as fields); best effort, since the run is already failing.
    pub fn mark_failed(&self, err: &crate::train::error::TrainError) {
        let mut json = serde_json::json!({ "error": err.to_string() });
        if let crate::train::error::TrainError::NonFinite {
            term,
            phase,
            step,
            global,
            window,
            checkpoint,
        } = err
        {
            json["term"] = serde_json::json!(term);
            json["phase"] = serde_json::json!(phase);
            json["step"] = serde_json::json!(step);
            json["global_step"] = serde_json::json!(global);
            json["window"] = serde_json::json!(window);
            json["checkpoint"] = serde_json::json!(checkpoint);
        }
        let _ = write_atomic(&self.failed(), json.to_string().as_bytes());
    }

    /// Removes the mark of an earlier divergence (a resumed run starts clean).
    pub fn clear_failed(&self) {
        let _ = std::fs::remove_file(self.failed());
    }
}

/// How far a run directory got.
#[derive(Clone, Debug, PartialEq)]
pub enum RunState {
    /// Nothing there yet.
    Missing,
    /// Training started but stopped before its first checkpoint: only its opening files.
    Started,
    /// Training stopped after a checkpoint: `talus train --resume` continues it.
    Interrupted,
    /// Training stopped on a non-finite loss (`failed.json`); the reason.
    Failed(String),
    /// Training finished; no evaluation of the finished weights yet.
    Trained,
    /// Trained and evaluated.
    Evaluated,
    /// The directory holds something else: the sweep leaves it alone.
    Foreign(String),
}

fn modified(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Whether a fresh run may claim `root`: it is absent or empty, or holds only what a claim
/// killed before its `settings.json` leaves (`spec.pinn`, `plan.json`, temp files).
fn is_unclaimed(root: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(root) else {
        return true;
    };
    entries.flatten().all(|e| {
        let name = e.file_name();
        let name = name.to_string_lossy();
        name == "spec.pinn" || name == "plan.json" || name == LOCK || is_temp_name(&name)
    })
}

/// Takes the exclusive lock of the run in `root` (creating its lock file), without waiting.
fn lock(root: &Path) -> Result<Arc<File>, TrainError> {
    let path = root.join(LOCK);
    let io = |source| TrainError::Io {
        action: "lock",
        path: path.clone(),
        source,
    };
    let file = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io)?;
    match file.try_lock() {
        Ok(()) => Ok(Arc::new(file)),
        Err(TryLockError::WouldBlock) => Err(TrainError::InUse(root.to_path_buf())),
        Err(TryLockError::Error(e)) => Err(io(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_says_how_far_its_run_got() {
        let d = std::env::temp_dir().join(format!("talus-rundir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        assert_eq!(RunDir::existing(&d).state(), RunState::Missing);
        std::fs::create_dir_all(&d).unwrap();
        assert_eq!(RunDir::existing(&d).state(), RunState::Missing);
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        assert!(matches!(RunDir::existing(&d).state(), RunState::Foreign(_)));
        std::fs::remove_file(d.join("notes.txt")).unwrap();
        for f in ["settings.json", "spec.pinn", "plan.json"] {
            std::fs::write(d.join(f), "{}").unwrap();
        }
        assert_eq!(RunDir::existing(&d).state(), RunState::Started);
        std::fs::write(d.join("checkpoint.json"), "{}").unwrap();
        assert_eq!(RunDir::existing(&d).state(), RunState::Interrupted);
        std::fs::write(d.join("failed.json"), r#"{"error": "loss went NaN"}"#).unwrap();
        assert_eq!(
            RunDir::existing(&d).state(),
            RunState::Failed("loss went NaN".into())
        );
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        assert_eq!(RunDir::existing(&d).state(), RunState::Trained);
        std::thread::sleep(std::time::Duration::from_millis(20));
        std::fs::write(d.join("eval.json"), "{}").unwrap();
        assert_eq!(RunDir::existing(&d).state(), RunState::Evaluated);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_run_killed_before_its_first_checkpoint_is_cleared_and_nothing_else() {
        let d = std::env::temp_dir().join(format!("talus-rundir-clear-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        for f in ["settings.json", "spec.pinn", ".plan.json.tmp-1-0"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        assert_eq!(RunDir::existing(&d).state(), RunState::Started);
        RunDir::existing(&d).clear_started().unwrap();
        assert!(!d.exists());
    }
}
