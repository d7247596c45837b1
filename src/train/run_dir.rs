//! A run's directory and the files in it: where each lives, how a fresh run claims the
//! directory, and the markers of a run that stopped (`failed.json`) or kept its checkpoints.
//! What the files hold is written by their owners (history, checkpoint, export, the run).

use std::fs::{File, TryLockError};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::atomic::{is_temp_name, write_atomic};
use super::error::TrainError;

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
    pub fn mark_failed(&self, err: &super::error::TrainError) {
        let mut json = serde_json::json!({ "error": err.to_string() });
        if let super::error::TrainError::NonFinite {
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
