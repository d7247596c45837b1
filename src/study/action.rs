//! What a sweep does next with each run, decided from its directory's state (the one place
//! it decides skip / resume / restart, the same locally and after a cluster ran the jobs),
//! and what the log of a run's processes says.

use std::path::Path;

use crate::train::record::run_dir::RunState;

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
