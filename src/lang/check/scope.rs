//! Names: declaring them (built-ins, reserved words and the derivative shorthands cannot be
//! redeclared, nothing can be declared twice) and resolving a name where an expression uses
//! it, in the context that says which kinds of name that expression may use.

use super::{Checker, Cx, Symbol, What};
use crate::expr::builtins::{BUILTINS, FORMS};
use crate::expr::{Deriv, Fun, Id, MAX_PARAMS, MAX_SITES};
use crate::lang::ast::{Item, Name, Span};
use crate::lang::diag::MAX_SHOWN_ERRORS;
use crate::lang::diag::{Diagnostic, suggest_fitting};

impl<'a> Checker<'a> {
    /// Declares every constant, function, field and equation of the file, so a use may
    /// precede its definition.
    pub(super) fn declarations(&mut self) {
        let file = self.file;
        for item in &file.items {
            match item {
                Item::Const { name, value } => {
                    self.declare(name, Symbol::Const(value));
                }
                Item::Param { name, .. } => {
                    let k = self.g.param_names.len();
                    if k >= MAX_PARAMS {
                        self.err(
                            Diagnostic::error(
                                name.span,
                                format!("at most {MAX_PARAMS} params are supported"),
                            )
                            .label("one param too many"),
                        );
                    } else if self.declare(name, Symbol::Param(k)) {
                        self.g.param(&name.text);
                    }
                }
                Item::Def {
                    name,
                    params: Some(ps),
                    body,
                } => {
                    let mut seen = vec![];
                    for p in ps {
                        self.unique_in(&mut seen, p, "parameter");
                    }
                    self.declare(name, Symbol::Function(ps, body));
                }
                Item::Def {
                    name,
                    params: None,
                    body,
                } => {
                    self.declare(name, Symbol::Field(body));
                }
                Item::Equation { name, lhs, rhs } => {
                    self.declare(name, Symbol::Equation(lhs, rhs));
                }
                _ => {}
            }
        }
    }

    /// Declares `name` as `sym`; false (with the error reported) if it cannot be.
    pub(super) fn declare(&mut self, name: &'a Name, sym: Symbol<'a>) -> bool {
        if let Some(b) = Fun::by_name(&name.text) {
            self.err(
                Diagnostic::error(name.span, format!("`{}` is a built-in function", name.text))
                    .label("cannot be redefined")
                    .help(format!(
                        "built-in `{}` takes {}; pick another name",
                        b.name,
                        arguments(b.arity)
                    )),
            );
            return false;
        }
        if let Some(form) = FORMS.iter().find(|f| f.name == name.text) {
            self.err(
                Diagnostic::error(name.span, format!("`{}` is reserved", name.text))
                    .label("reserved name")
                    .help(format!("`{}` is built in: {}", form.usage, form.doc)),
            );
            return false;
        }
        // `dx`, `dt`, ...: the derivative shorthand of each coordinate.
        if let Some(c) =
            (name.text.strip_prefix('d')).and_then(|c| self.coords.iter().find(|k| k.name == c))
        {
            self.err(
                Diagnostic::error(name.span, format!("`{}` is reserved", name.text))
                    .label("reserved name")
                    .help(format!(
                        "`{}(f)` is the derivative d(f, {}) along the coordinate `{}`",
                        name.text, c.name, c.name
                    )),
            );
            return false;
        }
        if let Some((prev, prev_span)) = self.symbols.get(&name.text) {
            let d = Diagnostic::error(name.span, format!("`{}` is defined twice", name.text))
                .label("second definition")
                .note(*prev_span, format!("first defined here as {}", prev.kind()));
            self.err(d);
            return false;
        }
        self.symbols.insert(name.text.clone(), (sym, name.span));
        true
    }

    pub(super) fn unique_in(&mut self, seen: &mut Vec<(String, Span)>, name: &Name, what: &str) {
        if let Some((_, s)) = seen.iter().find(|(n, _)| *n == name.text) {
            let d = Diagnostic::error(
                name.span,
                format!("{what} `{}` is defined twice", name.text),
            )
            .label("second definition")
            .note(*s, "first defined here");
            self.err(d);
        } else {
            seen.push((name.text.clone(), name.span));
        }
    }

    /// Every name `cx` could mean, each with whether it fits a use with `call_args`
    /// arguments (`None`: a bare name, which a function does not fit).
    fn candidates(&self, cx: &Cx, call_args: Option<usize>) -> Vec<(String, bool)> {
        let n_coords = self.coords.len();
        let fits_call = |arity: usize| call_args == Some(arity);
        let mut c: Vec<(String, bool)> = (self.symbols.iter())
            .map(|(name, (sym, _))| {
                let fits = match sym {
                    Symbol::Function(ps, _) => fits_call(ps.len()),
                    Symbol::Field(_) | Symbol::Output(_) | Symbol::Equation(..) => {
                        call_args.is_none() || fits_call(n_coords)
                    }
                    Symbol::Coord(_) | Symbol::Const(_) | Symbol::Param(_) => call_args.is_none(),
                };
                (name.clone(), fits)
            })
            .collect();
        let value = call_args.is_none();
        c.extend(cx.locals.iter().map(|(n, _)| (n.clone(), value)));
        if let Some(d) = cx.columns {
            c.extend(self.datasets[d].columns.iter().map(|n| (n.clone(), value)));
        }
        c.extend(
            BUILTINS
                .iter()
                .map(|b| (b.name.to_string(), fits_call(b.arity))),
        );
        c.push(("window".into(), value));
        // The map's order is arbitrary; ties are broken by name, so sort for stable output.
        c.sort();
        c
    }

    pub(super) fn undefined(&mut self, n: &Name, cx: &Cx) {
        self.undefined_use(n, cx, None);
    }

    /// [`Checker::undefined`] for a call with `args` arguments: suggestions prefer names that
    /// take that many.
    pub(super) fn undefined_call(&mut self, n: &Name, cx: &Cx, args: usize) {
        self.undefined_use(n, cx, Some(args));
    }

    fn undefined_use(&mut self, n: &Name, cx: &Cx, call_args: Option<usize>) {
        if self.no_network.is_some() && cx.columns.is_none() {
            if !self.unresolved.contains(&n.text) {
                self.unresolved.push(n.text.clone());
            }
            return;
        }
        // Suggestions weigh every name the spec declares; past the errors anyone reads,
        // ten thousand of them would make checking quadratic.
        let cands = if self.diags.len() < MAX_SHOWN_ERRORS {
            self.candidates(cx, call_args)
        } else {
            vec![]
        };
        let mut d = if let Some(ds) = cx.columns {
            let ds = &self.datasets[ds];
            Diagnostic::error(
                n.span,
                format!("`{}` is not a column of `{}`", n.text, ds.name),
            )
            .label("not in the data")
            .help(format!(
                "the columns of {} are: {}",
                ds.path_text,
                ds.columns.join(", ")
            ))
        } else {
            Diagnostic::error(n.span, format!("undefined name `{}`", n.text)).label("not defined")
        };
        if let Some(s) = suggest_fitting(&n.text, cands.iter().map(|(c, f)| (c.as_str(), *f))) {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
    }

    /// Whether `text` means something in an expression: a name the spec declares, a built-in,
    /// a reserved form, `window` or `pi`. (A setting that takes bare words reads the others.)
    pub(super) fn is_known_name(&self, text: &str) -> bool {
        self.symbols.contains_key(text)
            || Fun::by_name(text).is_some()
            || FORMS.iter().any(|f| f.name == text)
            || matches!(text, "window" | "pi")
    }

    pub(super) fn name(&mut self, n: &Name, cx: &Cx) -> Id {
        if let Some((_, id)) = cx.locals.iter().find(|(p, _)| *p == n.text) {
            return *id;
        }
        // On a grid at data rows a coordinate is the point's, also where a column has its
        // name (the time column is the row's time, which is the point's time).
        let point_coord = cx.own_points && self.coords.iter().any(|c| c.name == n.text);
        if let Some(d) = cx.columns
            && self.datasets[d].columns.contains(&n.text)
            && !point_coord
        {
            return self.g.input(&n.text);
        }
        if n.text == "window" {
            if !cx.window_ok() {
                self.err(
                    Diagnostic::error(n.span, format!("`window` cannot appear in {}", cx.what.describe()))
                        .label("the curriculum window")
                        .help("`window` may appear in loss bodies, weights and `where` conditions; residuals and definitions must not change with the curriculum"),
                );
                return self.poison();
            }
            // A steady problem has no curriculum: its window is 0 at every step, so a term
            // weighted by it would silently never train.
            if self.time.is_none() {
                self.err(
                    Diagnostic::error(n.span, "`window` needs a time coordinate")
                        .label("the domain has none: the window is 0 at every step")
                        .help("declare time in the domain (`domain x in [0, 1], time t in [0, 1]`), or drop `window` here"),
                );
                return self.poison();
            }
            return self.g.window();
        }
        if n.text == "pi" {
            return self.g.constant(std::f64::consts::PI);
        }
        let Some((sym, _)) = self.symbols.get(&n.text).copied() else {
            if let Some(b) = Fun::by_name(&n.text) {
                self.err(
                    Diagnostic::error(n.span, format!("`{}` is a built-in function", n.text))
                        .label(format!("call it with {}", arguments(b.arity))),
                );
            } else {
                self.undefined(n, cx);
            }
            return self.poison();
        };
        match sym {
            Symbol::Coord(c) => {
                if cx.columns.is_some() && !cx.own_points {
                    self.undefined(n, cx);
                    return self.poison();
                }
                if !cx.coords_ok() {
                    let help = if cx.what == What::Function {
                        "a function body may use only its parameters and constants: add the coordinate as a parameter"
                    } else if cx.what == What::Const {
                        "a constant is one number; for a quantity that varies in space or time define a field (`name = ...`) or a function (`name(x) = ...`)"
                    } else {
                        "settings must be numbers known before training"
                    };
                    self.err(
                        Diagnostic::error(
                            n.span,
                            format!(
                                "coordinate `{}` cannot appear in {}",
                                n.text,
                                cx.what.describe()
                            ),
                        )
                        .label("a coordinate")
                        .help(help),
                    );
                    return self.poison();
                }
                self.g.coord(c)
            }
            Symbol::Const(_) => match self.const_value(&n.text, n.span) {
                Some(v) => self.g.constant(v),
                None => self.poison(),
            },
            Symbol::Param(k) => self.param_use(n, k, cx),
            Symbol::Function(ps, _) => {
                self.err(
                    Diagnostic::error(
                        n.span,
                        format!("`{}` is a function of {}", n.text, arguments(ps.len())),
                    )
                    .label("used without arguments")
                    .help(format!(
                        "call it, e.g. `{}({})`",
                        n.text,
                        names_of(ps)
                    )),
                );
                self.poison()
            }
            Symbol::Field(_) | Symbol::Output(_) | Symbol::Equation(..) => {
                if !cx.network_ok() {
                    self.network_not_allowed(n, sym, cx);
                    return self.poison();
                }
                let Some(id) = self.network_symbol(n, sym) else {
                    return self.poison();
                };
                match cx.columns {
                    Some(d) if !cx.own_points => self.at_row(n, id, d),
                    _ => id,
                }
            }
        }
    }

    /// A bare field in a rows term (no points of its own): the field at the row's
    /// coordinates, which needs a column of data set `d` for every coordinate.
    fn at_row(&mut self, n: &Name, id: Id, d: usize) -> Id {
        // In a rows term a bare field means "at the row's coordinates", which
        // needs a column for every coordinate.
        let cols = &self.datasets[d].columns;
        let missing: Vec<&str> = self
            .coords
            .iter()
            .map(|c| c.name.as_str())
            .filter(|c| !cols.iter().any(|k| k == c))
            .collect();
        if !missing.is_empty() {
            let eg: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
            self.err(
                Diagnostic::error(
                    n.span,
                    format!("`{}` needs coordinates in a rows term", n.text),
                )
                .label(format!("the data has no column {}", missing.join(", ")))
                .help(format!(
                    "evaluate it at data columns, e.g. `{}({})`",
                    n.text,
                    eg.join(", ")
                )),
            );
            return self.poison();
        }
        let coords: Vec<Id> = self
            .coords
            .clone()
            .iter()
            .map(|c| self.g.input(&c.name))
            .collect();
        let Some(site) = self.site(coords, n.span) else {
            return self.poison();
        };
        self.g.at_site(id, site)
    }

    /// The index of the evaluation site at `coords`, or a diagnostic at `span` past the
    /// engine's limit of sites.
    pub(super) fn site(&mut self, coords: Vec<Id>, span: Span) -> Option<usize> {
        let site = self.g.site(coords);
        if site < MAX_SITES {
            return Some(site);
        }
        self.g.sites.pop();
        if std::mem::replace(&mut self.sites_exhausted, true) {
            return None;
        }
        self.err(
            Diagnostic::error(span, format!("at most {MAX_SITES} evaluation sites are supported"))
                .label("one site too many")
                .help("each distinct set of coordinates a field is evaluated at is a site (the term's own points are one)"),
        );
        None
    }

    pub(super) fn network_not_allowed(&mut self, n: &Name, sym: Symbol, cx: &Cx) {
        let help = match cx.what {
            What::Weight | What::Gate => {
                "weights and conditions must not depend on the network: they are not differentiated"
            }
            What::Function => {
                "a function body may use only its parameters and constants; define a field instead (`name = ...`)"
            }
            What::Truth => {
                "an exact solution is an expression of the coordinates, not of the network it checks"
            }
            _ => "only fields, equations and loss bodies may use the network",
        };
        self.err(
            Diagnostic::error(
                n.span,
                format!(
                    "{} `{}` cannot appear in {}",
                    sym.kind(),
                    n.text,
                    cx.what.describe()
                ),
            )
            .label("depends on the network")
            .help(help),
        );
    }

    pub(super) fn network_symbol(&mut self, n: &Name, sym: Symbol) -> Option<Id> {
        match sym {
            Symbol::Output(j) => Some(self.g.leaf(j, Deriv::VALUE, 0)),
            Symbol::Field(_) => self.field_value(&n.text, n.span),
            Symbol::Equation(..) => {
                if !self.used_equations.contains(&n.text) {
                    self.used_equations.push(n.text.clone());
                }
                self.equation_value(&n.text, n.span)
            }
            _ => None,
        }
    }

    /// Without a network, the names used but not defined are most likely its outputs: one
    /// help line on the "no `network`" error lists them (see `no_network`).
    pub(super) fn missing_outputs_help(&mut self) {
        let Some(i) = self.no_network else { return };
        if self.unresolved.is_empty() {
            return;
        }
        let names: Vec<String> = self.unresolved.iter().map(|n| format!("`{n}`")).collect();
        let one = names.len() == 1;
        let help = format!(
            "{} {} used but not defined: declare {} as {}",
            names.join(", "),
            if one { "is" } else { "are" },
            if one { "it" } else { "them" },
            if one {
                "a network output"
            } else {
                "network outputs"
            },
        );
        self.diags[i].help.push(help);
    }
}

/// "1 argument", "2 arguments".
fn arguments(n: usize) -> String {
    format!("{n} argument{}", if n == 1 { "" } else { "s" })
}

fn names_of(ps: &[Name]) -> String {
    ps.iter()
        .map(|p| p.text.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
