//! A spec as the commands load it: the spec room's own checks, then the checks of the blocks
//! it hands on to other rooms. Today that is the reference solver (`reference = solver(...)`
//! in the evaluate block), whose roles only `fv` knows; decoding them here, on every path
//! that loads a spec (`check`, `train`, a resumed run, `eval`, a study's plan), means a bad
//! role is a located diagnostic before any training, and `lang` names no solver.

use std::path::Path;

use crate::compile::Program;
use crate::lang::overrides::Override;
use crate::lang::{Diagnostic, LoadError, Model, Source};

/// What a successful load gives: the model, its source (with any override lines) and the
/// warnings.
pub type Loaded = (Model, Source, Vec<Diagnostic>);

/// Reads, parses and checks a spec file.
pub fn load(path: &Path) -> Result<Loaded, LoadError> {
    handed_on(crate::lang::load(path)?)
}

/// Reads, parses, overrides and checks a spec file; relative data paths start at `base`.
pub fn load_with_base(
    path: &Path,
    base: &Path,
    overrides: &[Override],
) -> Result<Loaded, LoadError> {
    handed_on(crate::lang::overrides::load_with_base(
        path, base, overrides,
    )?)
}

/// [`load_with_base`] with extra fields ([`crate::lang::overrides::load_with_fields`]).
pub fn load_with_fields(
    path: &Path,
    base: &Path,
    overrides: &[Override],
    fields: &[String],
) -> Result<Loaded, LoadError> {
    handed_on(crate::lang::overrides::load_with_fields(
        path, base, overrides, fields,
    )?)
}

/// [`load_with_base`] from the spec's own directory.
pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Loaded, LoadError> {
    handed_on(crate::lang::overrides::load_with(path, overrides)?)
}

/// Checks spec text; the model only when there is no error.
pub fn check_source(src: &Source, base_dir: &Path) -> (Option<Model>, Vec<Diagnostic>) {
    let (model, mut diags) = crate::lang::check_source(src, base_dir);
    let Some(model) = model else {
        return (None, diags);
    };
    let program = Program::from_model(&model).ok();
    let errors = handed_on_checks(&model, program.as_ref());
    let ok = errors.is_empty();
    diags.extend(errors);
    (ok.then_some(model), diags)
}

/// What a spec with overrides is, as text ([`crate::lang::overrides::identity`]), for a spec
/// that passes every check.
pub fn identity(path: &Path, base: &Path, overrides: &[Override]) -> Result<String, LoadError> {
    load_with_base(path, base, overrides)?;
    crate::lang::overrides::identity(path, base, overrides)
}

/// [`load_with_base`], with the program its memory check compiled (`None` for a spec that
/// does not compile, which training reports where it runs): `talus train` compiles its spec
/// once.
pub fn load_for_run(
    path: &Path,
    base: &Path,
    overrides: &[Override],
) -> Result<(Loaded, Option<Program>), LoadError> {
    let loaded = crate::lang::overrides::load_with_base(path, base, overrides)?;
    let program = Program::from_model(&loaded.0).ok();
    Ok((handed_on_with(loaded, program.as_ref())?, program))
}

fn handed_on(loaded: Loaded) -> Result<Loaded, LoadError> {
    let program = Program::from_model(&loaded.0).ok();
    handed_on_with(loaded, program.as_ref())
}

fn handed_on_with(
    (model, src, mut diags): Loaded,
    program: Option<&Program>,
) -> Result<Loaded, LoadError> {
    let errors = handed_on_checks(&model, program);
    if errors.is_empty() {
        return Ok((model, src, diags));
    }
    diags.extend(errors);
    Err(LoadError::Invalid(src, diags))
}

/// The diagnostics of the blocks the spec hands on, and of the memory its compiled program
/// would take.
fn handed_on_checks(model: &Model, program: Option<&Program>) -> Vec<Diagnostic> {
    let roles = crate::fv::from_spec::check(model);
    if !roles.is_empty() {
        return roles;
    }
    let mut errors = crate::fv::model_check::check(model);
    errors.extend(program.and_then(|p| memory_check(model, p)));
    errors
}

/// A spec whose smallest run (as written, f32, one thread) would not fit the memory
/// limit, refused at its largest term. (`train` checks again at its own points, precision
/// and threads.) A spec that does not compile is reported where it is run.
fn memory_check(model: &Model, program: &Program) -> Option<Diagnostic> {
    use crate::train::memory::{estimate, refusal};
    let est = estimate(model, program, 1.0, 4, 1);
    let message = refusal(&est)?;
    let span = (est.largest_term).map_or(crate::lang::ast::Span { start: 0, end: 0 }, |k| {
        model.losses[k].span
    });
    Some(
        Diagnostic::error(span, message)
            .label("the term that takes the most")
            .help("the estimate counts the network's stored jets and the tape's columns at every point of a step"),
    )
}
