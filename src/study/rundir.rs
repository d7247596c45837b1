//! What a run directory says about its run, read from the files `talus train` and
//! `talus eval` leave there: the one place the sweep decides skip / resume / restart, the
//! same locally and after a cluster ran the jobs.

use std::path::Path;
use std::time::SystemTime;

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

/// The step a run needs next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Train from the start, then evaluate.
    Train,
    /// Resume from the checkpoint, then evaluate.
    Resume,
    /// Evaluate only.
    Evaluate,
    /// Nothing (finished, or failed for good).
    Skip,
}

/// What `dir`'s state asks for.
pub fn action(s: &RunState) -> Action {
    match s {
        RunState::Missing | RunState::Started => Action::Train,
        RunState::Interrupted => Action::Resume,
        RunState::Trained => Action::Evaluate,
        RunState::Evaluated | RunState::Failed(_) | RunState::Foreign(_) => Action::Skip,
    }
}

/// Files `talus train` writes before its first checkpoint; a directory holding only these
/// (and temp files of atomic writes) may be cleared and started afresh.
const OPENING_FILES: &[&str] = &["settings.json", "spec.pinn", "plan.json", "history.csv"];

fn modified(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Reads the state of `dir`.
pub fn state(dir: &Path) -> RunState {
    let has = |f: &str| dir.join(f).is_file();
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
    if !has("settings.json") {
        return RunState::Foreign(format!(
            "{} is not a talus run directory (no settings.json)",
            dir.display()
        ));
    }
    if has("summary.json") {
        let (s, e) = (
            modified(&dir.join("summary.json")),
            modified(&dir.join("eval.json")),
        );
        return match (s, e) {
            (Some(s), Some(e)) if e >= s => RunState::Evaluated,
            _ => RunState::Trained,
        };
    }
    if has("failed.json") {
        let reason = std::fs::read_to_string(dir.join("failed.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("error")?.as_str().map(String::from))
            .unwrap_or_else(|| "training failed (failed.json is unreadable)".into());
        return RunState::Failed(reason);
    }
    if has("checkpoint.json") {
        return RunState::Interrupted;
    }
    let opening = |n: &String| OPENING_FILES.contains(&n.as_str()) || n.starts_with('.');
    if entries.iter().all(opening) {
        RunState::Started
    } else {
        RunState::Foreign(format!(
            "{} holds files of an unfinished run but no checkpoint",
            dir.display()
        ))
    }
}

/// Removes a run directory in state [`RunState::Started`], so training starts afresh.
pub fn clear_started(dir: &Path) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)?.filter_map(Result::ok) {
        let n = e.file_name().to_string_lossy().into_owned();
        if OPENING_FILES.contains(&n.as_str()) || n.starts_with('.') {
            std::fs::remove_file(e.path())?;
        }
    }
    std::fs::remove_dir(dir)
}

/// The marker that opens each process's part of a run's log: `$ talus train ...`.
pub const COMMAND_MARK: &str = "$ ";

/// The `error: ...` line of the last process in a run's log, if it printed one.
pub fn last_error(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines()
        .rev()
        .take_while(|l| !l.starts_with(COMMAND_MARK))
        .find_map(|l| l.strip_prefix("error: ").map(str::to_string))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_says_how_far_its_run_got() {
        let d = std::env::temp_dir().join(format!("talus-rundir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        assert_eq!(state(&d), RunState::Missing);
        std::fs::create_dir_all(&d).unwrap();
        assert_eq!(state(&d), RunState::Missing);
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        assert!(matches!(state(&d), RunState::Foreign(_)));
        std::fs::remove_file(d.join("notes.txt")).unwrap();
        for f in ["settings.json", "spec.pinn", "plan.json"] {
            std::fs::write(d.join(f), "{}").unwrap();
        }
        assert_eq!(state(&d), RunState::Started);
        std::fs::write(d.join("checkpoint.json"), "{}").unwrap();
        assert_eq!(state(&d), RunState::Interrupted);
        std::fs::write(d.join("failed.json"), r#"{"error": "loss went NaN"}"#).unwrap();
        assert_eq!(state(&d), RunState::Failed("loss went NaN".into()));
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        assert_eq!(state(&d), RunState::Trained);
        std::thread::sleep(std::time::Duration::from_millis(20));
        std::fs::write(d.join("eval.json"), "{}").unwrap();
        assert_eq!(state(&d), RunState::Evaluated);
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
        assert_eq!(state(&d), RunState::Started);
        clear_started(&d).unwrap();
        assert!(!d.exists());
    }

    #[test]
    fn the_last_error_is_the_last_process_s() {
        let d = std::env::temp_dir().join(format!("talus-rundir-log-{}.log", std::process::id()));
        std::fs::write(&d, "$ talus train x\nerror: first\n$ talus eval y\nfine\n").unwrap();
        assert_eq!(last_error(&d), None);
        std::fs::write(
            &d,
            "$ talus train x\nerror: first\n$ talus eval y\nerror: second\n",
        )
        .unwrap();
        assert_eq!(last_error(&d), Some("second".into()));
        let _ = std::fs::remove_file(&d);
    }
}

/// A run's `scores.csv` as its header and rows of numbers (NaN where a cell is empty or not
/// a number); none without the file.
pub fn scores_table(scores: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(scores).ok()?;
    let mut lines = text.lines();
    let header = lines.next()?.split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Some((header, rows))
}
