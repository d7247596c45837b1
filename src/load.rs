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

/// [`load_with_base`] for a command that runs the reference solver only (`simulate`, which
/// may be writing the very record the spec reads): a data file that does not exist yet is a
/// warning, not an error.
pub fn load_for_solver(
    path: &Path,
    base: &Path,
    overrides: &[Override],
) -> Result<Loaded, LoadError> {
    let loaded = crate::lang::overrides::load_with_base(path, base, overrides)?;
    let program = Program::from_model(&loaded.0).ok();
    checked(loaded, program.as_ref(), Data::MayBeMissing)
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
    let mut errors = handed_on_checks(&model, program.as_ref());
    errors.extend(missing_data(&model, &mut diags));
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

/// Whether the command needs the spec's data files to exist.
#[derive(Clone, Copy, PartialEq)]
enum Data {
    /// Training, scoring, calibrating: a term that reads a missing file is an error.
    Required,
    /// The solver alone: the file may be the one being written.
    MayBeMissing,
}

fn handed_on(loaded: Loaded) -> Result<Loaded, LoadError> {
    let program = Program::from_model(&loaded.0).ok();
    handed_on_with(loaded, program.as_ref())
}

fn handed_on_with(loaded: Loaded, program: Option<&Program>) -> Result<Loaded, LoadError> {
    checked(loaded, program, Data::Required)
}

fn checked(
    (model, src, mut diags): Loaded,
    program: Option<&Program>,
    data: Data,
) -> Result<Loaded, LoadError> {
    let mut errors = handed_on_checks(&model, program);
    if data == Data::Required {
        errors.extend(missing_data(&model, &mut diags));
    }
    if errors.is_empty() {
        return Ok((model, src, diags));
    }
    diags.extend(errors);
    Err(LoadError::Invalid(src, diags))
}

/// An error for each data set whose file does not exist but that a loss term or the
/// held-out selection reads (`check` would say `ok` and `train` fail at its first step), at
/// the first selection that reads it; it replaces the checker's warning of the file.
fn missing_data(model: &Model, diags: &mut Vec<Diagnostic>) -> Vec<Diagnostic> {
    use crate::lang::model::PointSet;
    let terms = model.losses.iter().filter_map(|t| match &t.points {
        PointSet::Rows(sel) | PointSet::RowsGrid { sel, .. } => {
            Some((format!("loss term `{}`", t.name), sel))
        }
        _ => None,
    });
    let holdout =
        (model.evaluation.holdout.iter()).map(|sel| ("the held-out rows".to_string(), sel));
    let readers: Vec<(String, &crate::lang::model::RowSelect)> = terms.chain(holdout).collect();
    let mut out = vec![];
    for (k, ds) in model.datasets.iter().enumerate() {
        let reading: Vec<_> = readers.iter().filter(|(_, sel)| sel.dataset == k).collect();
        let Some((_, first)) = reading.first() else {
            continue;
        };
        if ds.table.is_some() || ds.path.exists() {
            continue; // read but unparsable: the checker's error says why
        }
        let warned = crate::lang::data::missing_file_message(&ds.path_text);
        diags.retain(|d| d.is_error() || d.message != warned);
        let names: Vec<&str> = reading.iter().map(|(n, _)| n.as_str()).collect();
        out.push(
            Diagnostic::error(
                first.span,
                format!("data file {} of `{}` does not exist", ds.path_text, ds.name),
            )
            .label(format!("read by {}", names.join(", ")))
            .note(ds.span, "declared here")
            .help("the path is relative to the spec file's directory")
            .help("`talus simulate --twin FILE` writes a synthetic twin record"),
        );
    }
    out
}

/// The diagnostics of the blocks the spec hands on, and of the memory its compiled program
/// would take.
fn handed_on_checks(model: &Model, program: Option<&Program>) -> Vec<Diagnostic> {
    let roles = crate::fv::from_spec::check(model);
    if !roles.is_empty() {
        return roles;
    }
    let ranges = crate::fv::role_ranges::check(model);
    if !ranges.is_empty() {
        return ranges;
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
