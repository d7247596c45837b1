//! `--set name=value`: overriding a named setting of a spec before it is checked.
//!
//! An override replaces a piece of the syntax tree, so the result is checked exactly like a
//! spec that had been written that way. Its text is appended to the source as a comment line
//! (`# --set name = value`) and its spans point there, so a bad value is reported with the
//! same rustc-style diagnostics, showing the override as written.
//!
//! Names: a constant or field (`delta`, `h`), a function with its parameters (`h0(x)`); a
//! param's start or bound (`delta.init`, `.lo`, `.hi`), or a param fixed to a value (`delta`,
//! then a constant); a data source (`obs=csv("other.csv", ...)`); `LOSS.weight`, `LOSS.count` (points of
//! `interior(n)` / `x = a (n)`), `LOSS.COLUMN` (the row selection of a rows term);
//! `network.KEY`; `PHASE.KEY` (optimiser settings such as `steps`, `lr`, `max_iter`, and phase
//! settings such as `window`, `windows`, `split`, `losses`, `batch`); `evaluate.KEY`.

use super::ast::*;
use super::diag::{Diagnostic, suggest};
use super::parse::parse_svalue;

/// One `--set` as given on the command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Override {
    /// The setting's name.
    pub key: String,
    /// The new value, in spec syntax.
    pub value: String,
}

/// A `--set` that is not `name=value`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("--set expects name=value, got `{0}`")]
pub struct OverrideSyntaxError(pub String);

impl Override {
    /// Splits `name=value`.
    pub fn parse(s: &str) -> Result<Override, OverrideSyntaxError> {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| OverrideSyntaxError(s.to_string()))?;
        let (k, v) = (k.trim(), v.trim());
        if k.is_empty() || v.is_empty() {
            return Err(OverrideSyntaxError(s.to_string()));
        }
        Ok(Override {
            key: k.to_string(),
            value: v.to_string(),
        })
    }
}

/// The options a loss term can carry after its weight (checked in `lang::check`).
pub const TERM_OPTIONS: &[&str] = &["causal", "adaptive"];

fn shift_span(s: &mut Span, by: usize) {
    s.start += by;
    s.end += by;
}

/// Sets `key = value` in an argument list (replacing an existing entry or adding one).
fn set_arg(args: &mut Vec<Arg>, key: &str, value: SValue, span: Span) {
    if let Some(a) = args
        .iter_mut()
        .find(|a| a.key.as_ref().is_some_and(|k| k.text == key))
    {
        a.value = value;
    } else {
        args.push(Arg {
            key: Some(Name {
                text: key.to_string(),
                span,
            }),
            value,
        });
    }
}

fn as_expr(v: SValue, what: &str, span: Span) -> Result<Expr, Diagnostic> {
    // `f(a, b)` on its own parses as a settings object; for a value it is a call.
    let call = match &v {
        SValue::Object(o) => o.as_call(),
        _ => None,
    };
    match v {
        SValue::Expr(e) => Ok(e),
        _ if call.is_some() => Ok(call.expect("just checked")),
        other => Err(
            Diagnostic::error(other.span(), format!("expected an expression for {what}"))
                .label("not an expression")
                .note(span, "in this override"),
        ),
    }
}

const OPTIMISER_KEYS: &[&str] = &[
    "steps",
    "lr",
    "clip",
    "max_iter",
    "history",
    "line_search",
    "tolerance_grad",
    "tolerance_change",
];

/// Applies overrides to a parsed file. `text` is the spec source; each override is appended
/// to it as a comment line so diagnostics can show it. Returns every problem found.
pub fn apply(
    file: &mut SpecFile,
    text: &mut String,
    overrides: &[Override],
) -> Result<(), Vec<Diagnostic>> {
    let mut errors = vec![];
    if !overrides.is_empty() {
        text.push_str(super::diag::OVERRIDES_MARKER);
    }
    for o in overrides {
        let line_start = text.len();
        let head = format!("# --set {} = ", o.key);
        text.push_str(&head);
        text.push_str(&o.value);
        text.push('\n');
        let key_span = Span {
            start: line_start + 8,
            end: line_start + 8 + o.key.len(),
        };
        let offset = line_start + head.len();
        let mut value = match parse_svalue(&o.value) {
            Ok(v) => v,
            Err(mut d) => {
                shift_span(&mut d.span, offset);
                errors.push(d);
                continue;
            }
        };
        super::spans::svalue(&mut value, &mut |s| shift_span(s, offset));
        if let Err(d) = apply_one(file, &o.key, value, key_span) {
            errors.push(d);
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors)
    }
}

/// `--set f=body` on a field, or `--set 'f(a, b)=body'` on a function of as many parameters
/// (the body uses the names given). `--set f=1` on a function is refused: it would silently
/// make it a constant of its arguments, and the parameters it may use would be invisible.
fn replace_definition(
    params: &mut Option<Vec<Name>>,
    new_params: Option<Vec<&str>>,
    body: &mut Expr,
    value: SValue,
    key_span: Span,
    name: &str,
) -> Result<(), Diagnostic> {
    match (params.as_mut(), new_params) {
        (None, None) => {}
        (Some(old), Some(new)) if old.len() == new.len() => {
            for (o, n) in old.iter_mut().zip(new) {
                *o = Name {
                    text: n.to_string(),
                    span: key_span,
                };
            }
        }
        (Some(old), new) => {
            let list: Vec<&str> = old.iter().map(|p| p.text.as_str()).collect();
            let what = match new {
                None => format!("`{name}` is a function of ({})", list.join(", ")),
                Some(n) => format!(
                    "`{name}` takes {} parameter(s), not {}",
                    list.len(),
                    n.len()
                ),
            };
            return Err(Diagnostic::error(key_span, what)
                .label("a function's new body needs its parameters named")
                .help(format!("write --set '{name}({})=...'", list.join(", "))));
        }
        (None, Some(_)) => {
            return Err(
                Diagnostic::error(key_span, format!("`{name}` is not a function"))
                    .label("it has no parameters")
                    .help(format!("write --set {name}=...")),
            );
        }
    }
    *body = as_expr(value, "a definition", key_span)?;
    Ok(())
}

/// Applies one `--set key=value` to the parsed file: a constant or function (`key`), a
/// block setting (`network.`, `guard.`, `evaluate.`), a loss term's or a phase's.
fn apply_one(
    file: &mut SpecFile,
    key: &str,
    value: SValue,
    key_span: Span,
) -> Result<(), Diagnostic> {
    let Some((head, field)) = key.split_once('.') else {
        return set_definition(file, key, value, key_span);
    };
    match head {
        "network" | "evaluate" => {
            if let Some(args) = block_settings(file, head) {
                set_arg(args, field, value, key_span);
                return Ok(());
            }
        }
        "guard" => return set_guard(file, field, value, key_span),
        _ => {}
    }
    if let Some(bound) = param_field(file, head, field) {
        *bound = as_expr(value, "a param's value", key_span)?;
        return Ok(());
    }
    let loss_hit = file
        .items
        .iter()
        .any(|it| matches!(it, Item::Loss { name, .. } if name.text == head));
    let phase_hit = file.items.iter().any(
        |it| matches!(it, Item::Train { phases, .. } if phases.iter().any(|p| p.name.text == head)),
    );
    match (loss_hit, phase_hit) {
        (true, true) => Err(Diagnostic::error(
            key_span,
            format!("`{head}` names both a loss term and a phase"),
        )
        .label("ambiguous")),
        (true, false) => set_loss_field(file, head, field, value, key_span),
        (false, true) => set_phase_field(file, head, field, value, key_span),
        (false, false) => Err(unknown_setting(file, key, key_span)),
    }
}

/// "unknown setting", with the nearest setting this spec has as a hint.
fn unknown_setting(file: &SpecFile, key: &str, key_span: Span) -> Diagnostic {
    let mut names = vec![];
    for it in &file.items {
        match it {
            Item::Const { name, .. } | Item::Def { name, .. } => names.push(name.text.clone()),
            Item::Param { name, .. } => {
                names.push(name.text.clone());
                names.push(format!("{}.init", name.text));
            }
            Item::Loss { name, .. } => names.push(format!("{}.weight", name.text)),
            Item::Train { phases, .. } => {
                names.extend(phases.iter().map(|p| format!("{}.steps", p.name.text)))
            }
            _ => {}
        }
    }
    let mut d = Diagnostic::error(key_span, format!("unknown setting `{key}`"))
        .label("not a setting of this spec");
    if let Some(s) = suggest(key, names.iter().map(String::as_str)) {
        d = d.help(format!("did you mean `{s}`?"));
    }
    d
}

/// `--set c=...` (a constant) or `--set f(a, b)=...` (a function and the parameters its new
/// body uses).
fn set_definition(
    file: &mut SpecFile,
    key: &str,
    value: SValue,
    key_span: Span,
) -> Result<(), Diagnostic> {
    let (base, new_params) = match key.split_once('(') {
        Some((n, rest)) if rest.ends_with(')') => {
            let ps: Vec<&str> = rest[..rest.len() - 1].split(',').map(str::trim).collect();
            (n.trim(), Some(ps))
        }
        _ => (key, None),
    };
    for it in &mut file.items {
        match it {
            Item::Const { name, value: v } if name.text == key => {
                *v = as_expr(value, "a constant", key_span)?;
                return Ok(());
            }
            // A param given a value is no longer trained: it becomes the constant a
            // forward run with that value would write.
            Item::Param { name, .. } if name.text == key => {
                let name = name.clone();
                let value = as_expr(value, "a constant", key_span)?;
                *it = Item::Const { name, value };
                return Ok(());
            }
            // A data source replaced whole (a path relative to the spec's folder, as in it).
            Item::Data { name, source } if name.text == key => {
                *source = match value {
                    SValue::Object(o) => o,
                    other => {
                        return Err(Diagnostic::error(
                            other.span(),
                            format!("expected a data source for `{key}`"),
                        )
                        .label("not a source")
                        .help(format!(
                            "write --set '{key}=csv(\"file.csv\", columns = [...])'"
                        )));
                    }
                };
                return Ok(());
            }
            Item::Def { name, params, body } if name.text == base => {
                return replace_definition(params, new_params, body, value, key_span, base);
            }
            _ => {}
        }
    }
    Err(unknown_setting(file, key, key_span))
}

/// `--set p.init=...`, `p.lo=...`, `p.hi=...`: the start or a bound of param `p`.
fn param_field<'f>(file: &'f mut SpecFile, head: &str, field: &str) -> Option<&'f mut Expr> {
    file.items.iter_mut().find_map(|it| match it {
        Item::Param {
            name, init, lo, hi, ..
        } if name.text == head => match field {
            "init" => Some(init),
            "lo" => Some(lo),
            "hi" => Some(hi),
            _ => None,
        },
        _ => None,
    })
}

/// The settings of the spec's `network` architecture or `evaluate` block, if it has one.
fn block_settings<'f>(file: &'f mut SpecFile, head: &str) -> Option<&'f mut Vec<Arg>> {
    file.items.iter_mut().find_map(|it| match it {
        Item::Network { arch, .. } if head == "network" => Some(&mut arch.args),
        Item::Evaluate { settings, .. } if head == "evaluate" => Some(settings),
        _ => None,
    })
}

/// `--set guard.X=...`: the train block's (first) guard.
fn set_guard(
    file: &mut SpecFile,
    field: &str,
    value: SValue,
    key_span: Span,
) -> Result<(), Diagnostic> {
    for it in &mut file.items {
        if let Item::Train { guards, .. } = it
            && let Some(g) = guards.first_mut()
        {
            set_arg(&mut g.settings, field, value, key_span);
            return Ok(());
        }
    }
    Err(Diagnostic::error(key_span, "the spec has no `guard` to set this on")
        .label("no guard in the train block")
        .help("write the guard in the spec, e.g. `guard wet >= 0.05, retries = 0`, and switch it on with `--set guard.retries=4`"))
}

/// `--set term.X=...`: a loss term's weight, option, point count, times, grid or row column.
fn set_loss_field(
    file: &mut SpecFile,
    head: &str,
    field: &str,
    value: SValue,
    key_span: Span,
) -> Result<(), Diagnostic> {
    let Some((points, weight, options)) = file.items.iter_mut().find_map(|it| match it {
        Item::Loss {
            name,
            points,
            weight,
            options,
            ..
        } if name.text == head => Some((points, weight, options)),
        _ => None,
    }) else {
        return Err(unknown_setting(file, &format!("{head}.{field}"), key_span));
    };
    match (field, points) {
        ("weight", _) => *weight = Some(as_expr(value, "a weight", key_span)?),
        // A term option is replaced whole: `pde.causal = causal(slabs = 16, eps = 1)`.
        (opt, _) if TERM_OPTIONS.contains(&opt) => {
            let SValue::Object(o) = value else {
                return Err(Diagnostic::error(
                    value.span(),
                    format!("`{head}.{opt}` takes `{opt}(...)`"),
                )
                .label("not an option object")
                .help(format!(
                    "e.g. `{head}.causal = causal(slabs = 16, eps = 1)`"
                )));
            };
            options.retain(|x| x.name.text != opt);
            options.push(o);
        }
        ("count", Points::Object(o)) if o.name.text == "interior" => {
            o.args = vec![Arg { key: None, value }];
        }
        ("count", Points::Slice { count, .. }) => {
            *count = as_expr(value, "a point count", key_span)?;
        }
        ("times", Points::Slices { times, .. }) => {
            *times = as_expr(value, "a number of times", key_span)?;
        }
        ("grid", Points::Slices { grid, .. } | Points::RowsGrid { grid, .. }) => {
            *grid = as_expr(value, "a number of grid points", key_span)?;
        }
        (col, Points::Object(o)) if o.name.text == "rows" && col != "count" => {
            let first = o.args.first().cloned();
            o.args = first.into_iter().collect();
            o.args.push(Arg {
                key: Some(Name {
                    text: col.to_string(),
                    span: key_span,
                }),
                value,
            });
        }
        _ => {
            return Err(Diagnostic::error(key_span, format!("loss term `{head}` has no setting `{field}`"))
                .label("not a setting of this term")
                .help("loss terms have `weight`, `causal`, `adaptive`, `count` (interior and slice terms), `times` and `grid` (`times(n) x grid(m)` terms), `grid` (`rows(...) x grid(m)` terms) and a row column (rows terms)"));
        }
    }
    Ok(())
}

/// `--set phase.X=...`: an optimiser setting (`steps`, `lr`, ...) or a phase entry.
fn set_phase_field(
    file: &mut SpecFile,
    head: &str,
    field: &str,
    value: SValue,
    key_span: Span,
) -> Result<(), Diagnostic> {
    let Some(p) = file.items.iter_mut().find_map(|it| match it {
        Item::Train { phases, .. } => phases.iter_mut().find(|p| p.name.text == head),
        _ => None,
    }) else {
        return Err(unknown_setting(file, &format!("{head}.{field}"), key_span));
    };
    if !OPTIMISER_KEYS.contains(&field) {
        set_arg(&mut p.entries, field, value, key_span);
        return Ok(());
    }
    let opt = p
        .entries
        .iter_mut()
        .find_map(|e| match (&e.key, &mut e.value) {
            (None, SValue::Object(o)) => Some(o),
            _ => None,
        });
    let Some(opt) = opt else {
        return Err(Diagnostic::error(
            key_span,
            format!("phase `{head}` has no optimiser to set `{field}` on"),
        )
        .label("no optimiser"));
    };
    set_arg(&mut opt.args, field, value, key_span);
    Ok(())
}

/// Reads, parses, overrides and checks a spec file. The returned source includes the
/// override lines, so every diagnostic can be rendered against it.
pub(crate) fn load_with(
    path: &std::path::Path,
    overrides: &[Override],
) -> Result<(super::Model, super::Source, Vec<Diagnostic>), super::LoadError> {
    let base = path
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default();
    load_with_base(path, &base, overrides)
}

/// [`load_with`], with relative data paths starting at `base` instead of the spec's
/// directory (a resumed run reads its own copy of the spec).
pub(crate) fn load_with_base(
    path: &std::path::Path,
    base: &std::path::Path,
    overrides: &[Override],
) -> Result<(super::Model, super::Source, Vec<Diagnostic>), super::LoadError> {
    load_with_fields(path, base, overrides, &[])
}

/// [`load_with_base`], with one more field per entry of `fields`: the expression as written
/// (`h`, `dx(u)`, `mass`, `h * u`), checked as a definition of the spec would be, and named
/// [`extra_field_name`]`(i)` in the model. It is how `talus predict` evaluates what a user
/// asks for with the language's own rules.
pub(crate) fn load_with_fields(
    path: &std::path::Path,
    base: &std::path::Path,
    overrides: &[Override],
    fields: &[String],
) -> Result<(super::Model, super::Source, Vec<Diagnostic>), super::LoadError> {
    use super::LoadError;
    let (mut file, src) = parse_with(path, overrides)?;
    let mut text = src.text;
    let added = add_fields(&mut file, &mut text, fields);
    let src = super::Source::new(src.path, text);
    if let Err(ds) = added {
        return Err(LoadError::Invalid(src, ds));
    }
    let (model, diags) = super::check::check_file(&file, base);
    match model {
        Some(m) => Ok((m, src, diags)),
        None => Err(LoadError::Invalid(src, diags)),
    }
}

/// The model's name of the `i`-th extra field of [`load_with_fields`] (no spec can declare
/// it: `#` starts a comment).
pub fn extra_field_name(i: usize) -> String {
    format!("#field{i}")
}

/// Appends each expression of `fields` to `text` as a comment line (so diagnostics can show
/// it) and to `file` as a definition.
fn add_fields(
    file: &mut SpecFile,
    text: &mut String,
    fields: &[String],
) -> Result<(), Vec<Diagnostic>> {
    use crate::lang::ast::{Item, Name};
    let mut errors = vec![];
    if !fields.is_empty() {
        text.push_str("\n# ---- fields asked for on the command line ----\n");
    }
    for (i, f) in fields.iter().enumerate() {
        let head = "# --field ";
        let line_start = text.len();
        text.push_str(head);
        text.push_str(f);
        text.push('\n');
        let offset = line_start + head.len();
        let span = Span {
            start: offset,
            end: offset + f.len(),
        };
        match super::parse::parse_expr(f) {
            Ok(mut body) => {
                super::spans::expr(&mut body, &mut |s| shift_span(s, offset));
                file.items.push(Item::Def {
                    name: Name {
                        text: extra_field_name(i),
                        span,
                    },
                    params: None,
                    body,
                });
            }
            Err(mut d) => {
                shift_span(&mut d.span, offset);
                errors.push(d);
            }
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors)
    }
}

/// Reads and parses a spec file and applies overrides, without checking it.
fn parse_with(
    path: &std::path::Path,
    overrides: &[Override],
) -> Result<(SpecFile, super::Source), super::LoadError> {
    use super::{LoadError, Source};
    let mut text = super::diag::read_text(path)
        .map_err(|e| LoadError::Io(e.describe(&path.display().to_string())))?;
    let shown = path.display().to_string();
    let mut file = match super::parse::parse(&text) {
        Ok(f) => f,
        Err(d) => return Err(LoadError::Invalid(Source::new(shown, text), vec![d])),
    };
    match apply(&mut file, &mut text, overrides) {
        Ok(()) => Ok((file, Source::new(shown, text))),
        Err(ds) => Err(LoadError::Invalid(Source::new(shown, text), ds)),
    }
}

/// What a spec with overrides *is*, as text: two (spec, overrides) pairs with the same
/// identity describe the same problem, whatever the order, spelling or position of their
/// overrides (`pde.weight=1` twice, or a setting restated at the value it already had).
/// The spec is checked too, so an identity belongs to a spec that would run.
pub(crate) fn identity(
    path: &std::path::Path,
    base: &std::path::Path,
    overrides: &[Override],
) -> Result<String, super::LoadError> {
    use super::LoadError;
    let (file, src) = parse_with(path, overrides)?;
    let (model, diags) = super::check::check_file(&file, base);
    if model.is_none() {
        return Err(LoadError::Invalid(src, diags));
    }
    Ok(format!("{:?}", super::spans::erase_positions(&file)))
}
