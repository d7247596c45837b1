//! The compiled text of a spec for a user's own snapshot tests: exactly what `talus compile`
//! prints for the same spec, overrides and format, as a library call an `insta` test can
//! assert on (the recipe is `docs/snapshots.md`).

use std::path::Path;

use crate::compile::report::{Format, compile_report};
use crate::lang::overrides::{Override, OverrideSyntaxError};

/// Why a spec's compiled text could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// A `--set` is not `name=value`.
    #[error(transparent)]
    Set(#[from] OverrideSyntaxError),
    /// The spec does not load: every diagnostic, rendered against its text.
    #[error("{0}")]
    Spec(String),
}

/// `talus compile SPEC --format FORMAT --set s ...` as text, or every diagnostic rendered.
/// Warnings are not part of the text (the CLI prints them on stderr).
pub fn compiled(spec: &Path, sets: &[&str], format: Format) -> Result<String, SnapshotError> {
    let overrides = sets
        .iter()
        .map(|s| Override::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let (model, _, _) =
        crate::load::load_with(spec, &overrides).map_err(|e| SnapshotError::Spec(e.render()))?;
    Ok(compile_report(&model, format))
}
