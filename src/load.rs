//! A spec as the commands load it: the spec room's own checks, then the checks of the blocks
//! it hands on to other rooms. Today that is the reference solver (`reference = solver(...)`
//! in the evaluate block), whose roles only `fv` knows; decoding them here, on every path
//! that loads a spec (`check`, `train`, a resumed run, `eval`, a study's plan), means a bad
//! role is a located diagnostic before any training, and `spec` names no solver.

use std::path::Path;

use crate::spec::overrides::Override;
use crate::spec::{Diagnostic, LoadError, Model, Source};

/// What a successful load gives: the model, its source (with any override lines) and the
/// warnings.
pub type Loaded = (Model, Source, Vec<Diagnostic>);

/// Reads, parses and checks a spec file.
pub fn load(path: &Path) -> Result<Loaded, LoadError> {
    handed_on(crate::spec::load(path)?)
}

/// Reads, parses, overrides and checks a spec file; relative data paths start at `base`.
pub fn load_with_base(
    path: &Path,
    base: &Path,
    overrides: &[Override],
) -> Result<Loaded, LoadError> {
    handed_on(crate::spec::overrides::load_with_base(
        path, base, overrides,
    )?)
}

/// [`load_with_base`] with extra fields ([`crate::spec::overrides::load_with_fields`]).
pub fn load_with_fields(
    path: &Path,
    base: &Path,
    overrides: &[Override],
    fields: &[String],
) -> Result<Loaded, LoadError> {
    handed_on(crate::spec::overrides::load_with_fields(
        path, base, overrides, fields,
    )?)
}

/// [`load_with_base`] from the spec's own directory.
pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Loaded, LoadError> {
    handed_on(crate::spec::overrides::load_with(path, overrides)?)
}

/// Checks spec text; the model only when there is no error.
pub fn check_source(src: &Source, base_dir: &Path) -> (Option<Model>, Vec<Diagnostic>) {
    let (model, mut diags) = crate::spec::check_source(src, base_dir);
    let Some(model) = model else {
        return (None, diags);
    };
    let errors = handed_on_checks(&model);
    let ok = errors.is_empty();
    diags.extend(errors);
    (ok.then_some(model), diags)
}

/// What a spec with overrides is, as text ([`crate::spec::overrides::identity`]), for a spec
/// that passes every check.
pub fn identity(path: &Path, base: &Path, overrides: &[Override]) -> Result<String, LoadError> {
    load_with_base(path, base, overrides)?;
    crate::spec::overrides::identity(path, base, overrides)
}

fn handed_on((model, src, mut diags): Loaded) -> Result<Loaded, LoadError> {
    let errors = handed_on_checks(&model);
    if errors.is_empty() {
        return Ok((model, src, diags));
    }
    diags.extend(errors);
    Err(LoadError::Invalid(src, diags))
}

/// The diagnostics of the blocks the spec hands on.
fn handed_on_checks(model: &Model) -> Vec<Diagnostic> {
    let roles = crate::fv::from_spec::check(model);
    if !roles.is_empty() {
        return roles;
    }
    let mut errors = crate::fv::model_check::check(model);
    errors.extend(memory_check(model));
    errors
}

/// A spec whose smallest run (as written, f32, one thread) would not fit the memory
/// limit, refused at its largest term. (`train` checks again at its own points, precision
/// and threads.) A spec that does not compile is reported where it is run.
fn memory_check(model: &Model) -> Option<Diagnostic> {
    use crate::train::memory::{estimate, refusal};
    let program = crate::compile::Program::from_model(model).ok()?;
    let est = estimate(model, &program, 1.0, 4, 1);
    let message = refusal(&est)?;
    let span = (est.largest_term).map_or(crate::spec::ast::Span { start: 0, end: 0 }, |k| {
        model.losses[k].span
    });
    Some(
        Diagnostic::error(span, message)
            .label("the term that takes the most")
            .help("the estimate counts the network's stored jets and the tape's columns at every point of a step"),
    )
}
