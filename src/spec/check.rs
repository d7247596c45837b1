//! Name resolution and validation: [`SpecFile`] → [`Model`].
//!
//! Checking and lowering are one pass: each expression is resolved in a context that says
//! which names it may use (a constant may not use coordinates, a residual may not use
//! `window`, ...) and lowered straight into the shared graph. Problems become diagnostics
//! and lowering continues with a placeholder, so one run reports every error in the file.
//! Definitions may appear in any order; they are resolved on first use, and a definition met
//! again while it is being resolved is a cycle.
//!
//! Size: one file of ~3,100 lines, kept whole for now because splitting it into rooms (names,
//! expressions, loss terms, schedule, evaluation, with one decoder for keyword settings) is
//! item 2 of the structure issue (13), still open; the built-in table it reads names from is
//! `expr::builtins` (`BUILTINS`, `FORMS`). The first rooms are
//! `check/guard.rs` (monitors and the guard) and `check/options.rs` (causal weights, balance).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::ast::{self, BinOp, Expr, ExprKind, Item, Name, Object, Points, SValue, Span, SpecFile};
use super::data::Table;
use super::diag::{Diagnostic, Source, suggest};
use super::model::*;
use crate::expr::builtins::{BUILTINS, FORMS};
use crate::expr::diff::derivative;
use crate::expr::{CmpOp, Deriv, Fun, Graph, Id, MAX_COORDS, MAX_OUTPUTS, MAX_SITES, Node};

mod guard;
mod options;

/// Parses and checks a spec text. `base_dir` is where relative data paths start (the spec
/// file's directory). Returns the model when there are no errors, and every diagnostic
/// (warnings included) either way.
pub fn check_source(src: &Source, base_dir: &Path) -> (Option<Model>, Vec<Diagnostic>) {
    let file = match super::parse::parse(&src.text) {
        Ok(f) => f,
        Err(d) => return (None, vec![d]),
    };
    check_file(&file, base_dir)
}

/// Reads, parses and checks a spec file.
pub fn load(path: &Path) -> Result<(Model, Source, Vec<Diagnostic>), LoadError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| LoadError::Io(format!("cannot read {}: {e}", path.display())))?;
    let src = Source::new(path.display().to_string(), text);
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let (model, diags) = check_source(&src, &base);
    match model {
        Some(m) => Ok((m, src, diags)),
        None => Err(LoadError::Invalid(src, diags)),
    }
}

/// Why a spec could not be loaded.
#[derive(Debug)]
pub enum LoadError {
    /// The file could not be read.
    Io(String),
    /// The spec has errors (all diagnostics, warnings included).
    Invalid(Source, Vec<Diagnostic>),
}

impl LoadError {
    /// The message a user sees.
    pub fn render(&self) -> String {
        match self {
            LoadError::Io(m) => format!("error: {m}\n"),
            LoadError::Invalid(src, diags) => super::diag::render_all(diags, src),
        }
    }
}

/// Checks a parsed file.
pub fn check_file(file: &SpecFile, base_dir: &Path) -> (Option<Model>, Vec<Diagnostic>) {
    let mut c = Checker::new(file, base_dir);
    let model = c.run();
    let has_error = c.diags.iter().any(Diagnostic::is_error);
    (if has_error { None } else { model }, c.diags)
}

#[derive(Clone, Copy)]
enum Symbol<'a> {
    Coord(usize),
    Const(&'a Expr),
    Function(&'a [Name], &'a Expr),
    Field(&'a Expr),
    Output(usize),
    Equation(&'a Expr, &'a Expr),
}

impl Symbol<'_> {
    fn kind(&self) -> &'static str {
        match self {
            Symbol::Coord(_) => "a coordinate",
            Symbol::Const(_) => "a constant",
            Symbol::Function(..) => "a function",
            Symbol::Field(_) => "a field",
            Symbol::Output(_) => "a network output",
            Symbol::Equation(..) => "an equation",
        }
    }
}

/// What an expression is, which decides the names it may use.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum What {
    Const,
    Function,
    Field,
    Equation,
    Body,
    Weight,
    Gate,
    Setting,
    Monitor,
}

impl What {
    fn describe(self) -> &'static str {
        match self {
            What::Const => "a constant",
            What::Function => "a function body",
            What::Field => "a field definition",
            What::Equation => "an equation",
            What::Body => "a loss body",
            What::Weight => "a loss weight",
            What::Gate => "a `where` condition",
            What::Setting => "a setting",
            What::Monitor => "a monitor",
        }
    }
}

#[derive(Clone)]
struct Cx<'c> {
    what: What,
    locals: &'c [(String, Id)],
    /// Dataset whose columns are in scope (a rows term).
    columns: Option<usize>,
    /// Whether the term has points of its own besides its rows (`rows(...) x grid(m)`):
    /// coordinates then mean the point's, and a bare field is evaluated there.
    own_points: bool,
    /// Whether a comparison is expected here (inside `[ ]` or a gate).
    truth: bool,
    /// The coordinate `integral(e, x)` may integrate over (a times x grid term).
    integral: Option<usize>,
}

impl Cx<'_> {
    /// A context of kind `what` with nothing else in scope.
    fn new(what: What) -> Cx<'static> {
        Cx {
            what,
            locals: &[],
            columns: None,
            own_points: false,
            truth: false,
            integral: None,
        }
    }

    fn coords_ok(&self) -> bool {
        matches!(
            self.what,
            What::Field | What::Equation | What::Body | What::Weight | What::Gate | What::Monitor
        ) && (self.columns.is_none() || self.own_points)
    }
    fn network_ok(&self) -> bool {
        matches!(
            self.what,
            What::Field | What::Equation | What::Body | What::Monitor
        )
    }
    fn window_ok(&self) -> bool {
        matches!(self.what, What::Body | What::Weight | What::Gate)
    }
    fn units_ok(&self) -> bool {
        self.what != What::Setting
    }
}

enum Slot<T> {
    InProgress,
    Done(T),
}

struct Checker<'a> {
    file: &'a SpecFile,
    base_dir: PathBuf,
    diags: Vec<Diagnostic>,
    g: Graph,
    symbols: HashMap<String, (Symbol<'a>, Span)>,
    coords: Vec<Coord>,
    time: Option<usize>,
    outputs: Vec<String>,
    consts: HashMap<String, Slot<f64>>,
    fields: HashMap<String, Slot<Id>>,
    equations: HashMap<String, Slot<Id>>,
    /// Definitions being expanded, innermost last, for cycle messages.
    stack: Vec<String>,
    datasets: Vec<Dataset>,
    losses_names: Vec<String>,
    /// Set when the spec has no network: names that are not defined are then most likely
    /// its missing outputs, so they are collected for one help line instead of one error each.
    no_network: Option<usize>,
    unresolved: Vec<String>,
    /// Inlined function calls by callee and argument ids: a chain of functions that each
    /// call the next twice would otherwise be expanded exponentially often.
    inlined: HashMap<(String, Vec<Id>), Id>,
    /// Current recursion depth of [`Checker::expr`], and whether exceeding it was reported.
    depth: usize,
    too_deep: bool,
    /// Placeholders handed out so far, see [`Checker::poison`].
    poisons: usize,
    /// Whether the limit of evaluation sites was reported (once is enough).
    sites_exhausted: bool,
}

/// Most nested expression levels, counted through expanded definitions. Each level costs a
/// few recursive calls; this bound keeps them within a 2 MiB thread stack.
const MAX_CHECK_DEPTH: usize = 1024;

/// Highest derivative order written or reached by nesting. The engine's network jets stop at
/// order 2 (checked where a residual or loss uses them); this bound keeps symbolic
/// differentiation of everything else finite.
const MAX_DERIVATIVE_ORDER: u64 = 8;

/// Longest `[value; n]` list: a repeat count is a layer count or a list of stages, and a
/// huge one would only exhaust memory.
const MAX_REPEAT: u64 = 10_000;

impl<'a> Checker<'a> {
    fn new(file: &'a SpecFile, base_dir: &Path) -> Self {
        Checker {
            file,
            base_dir: base_dir.to_path_buf(),
            diags: vec![],
            g: Graph::default(),
            symbols: HashMap::new(),
            coords: vec![],
            time: None,
            outputs: vec![],
            consts: HashMap::new(),
            fields: HashMap::new(),
            equations: HashMap::new(),
            stack: vec![],
            datasets: vec![],
            losses_names: vec![],
            no_network: None,
            unresolved: vec![],
            inlined: HashMap::new(),
            depth: 0,
            too_deep: false,
            poisons: 0,
            sites_exhausted: false,
        }
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// The placeholder for an expression that could not be lowered (the reason was
    /// reported, here or where a definition it uses failed). Counting them lets a value
    /// check tell "not a finite number" from "built on something already reported".
    fn poison(&mut self) -> Id {
        self.poisons += 1;
        self.g.constant(f64::NAN)
    }

    // ---------------------------------------------------------------- declarations ----------

    fn declare(&mut self, name: &'a Name, sym: Symbol<'a>) {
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
            return;
        }
        if let Some(form) = FORMS.iter().find(|f| f.name == name.text) {
            self.err(
                Diagnostic::error(name.span, format!("`{}` is reserved", name.text))
                    .label("reserved name")
                    .help(format!("`{}` is built in: {}", form.usage, form.doc)),
            );
            return;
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
            return;
        }
        if let Some((prev, prev_span)) = self.symbols.get(&name.text) {
            let d = Diagnostic::error(name.span, format!("`{}` is defined twice", name.text))
                .label("second definition")
                .note(*prev_span, format!("first defined here as {}", prev.kind()));
            self.err(d);
            return;
        }
        self.symbols.insert(name.text.clone(), (sym, name.span));
    }

    fn unique_in(&mut self, seen: &mut Vec<(String, Span)>, name: &Name, what: &str) {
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

    fn run(&mut self) -> Option<Model> {
        let file = self.file;
        let mut domain: Option<(&'a [ast::CoordDecl], Span)> = None;
        let mut network: Option<(&'a [Name], &'a [Name], &'a Object, Span)> = None;
        let mut train: Option<(&'a [ast::Phase], &'a [ast::Guard], Span)> = None;
        let mut evaluate: Option<(&'a [ast::Arg], Span)> = None;

        // Pass 1: collect every declaration, so use may precede definition.
        for item in &file.items {
            match item {
                Item::Domain { coords, span } => {
                    if let Some((_, first)) = domain {
                        self.err(once_only("domain", *span, first));
                    } else {
                        domain = Some((coords, *span));
                    }
                }
                Item::Network {
                    inputs,
                    outputs,
                    arch,
                    span,
                } => {
                    if let Some((.., first)) = network {
                        self.err(once_only("network", *span, first));
                    } else {
                        network = Some((inputs, outputs, arch, *span));
                    }
                }
                Item::Train {
                    phases,
                    guards,
                    span,
                } => {
                    if let Some((.., first)) = train {
                        self.err(once_only("train", *span, first));
                    } else {
                        train = Some((phases, guards, *span));
                    }
                }
                Item::Evaluate { settings, span } => {
                    if let Some((_, first)) = evaluate {
                        self.err(once_only("evaluate", *span, first));
                    } else {
                        evaluate = Some((settings, *span));
                    }
                }
                _ => {}
            }
        }

        let Some((coord_decls, domain_span)) = domain else {
            self.err(
                Diagnostic::error(Span::default(), "the spec has no `domain`")
                    .label("no `domain` item in this file")
                    .help("e.g. `domain x in [0, 22], time t in [0, 14]`"),
            );
            return None;
        };
        self.domain(coord_decls, domain_span);

        let n_coords = self.coords.len();
        if let Some((inputs, outputs, _, span)) = network {
            self.network_names(inputs, outputs, span);
        } else {
            self.no_network = Some(self.diags.len());
            self.err(
                Diagnostic::error(domain_span, "the spec has no `network`")
                    .label("a network must map these coordinates to outputs")
                    .help("e.g. `network (x, t) -> (zh, u): mlp(hidden = [128; 6], activation = tanh, init = xavier)`"),
            );
        }
        self.g = Graph::new(
            self.coords.iter().map(|c| c.name.clone()).collect(),
            self.outputs.clone(),
        );
        debug_assert_eq!(self.g.sites[0].coords.len(), n_coords);

        for item in &file.items {
            match item {
                Item::Const { name, value } => self.declare(name, Symbol::Const(value)),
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
                } => self.declare(name, Symbol::Field(body)),
                Item::Equation { name, lhs, rhs } => self.declare(name, Symbol::Equation(lhs, rhs)),
                _ => {}
            }
        }

        self.function_cycles();
        self.domain_bounds(coord_decls);

        // Pass 2: resolve in source order.
        let mut constants = vec![];
        let mut functions = vec![];
        let mut fields = vec![];
        let mut equations = vec![];
        let mut data_seen = vec![];
        for item in &file.items {
            match item {
                Item::Const { name, .. } => {
                    if let Some(v) = self.const_value(&name.text, name.span) {
                        constants.push((name.text.clone(), v));
                    }
                }
                Item::Def {
                    name,
                    params: Some(ps),
                    body,
                } => {
                    functions.push((
                        name.text.clone(),
                        ps.iter().map(|p| p.text.clone()).collect(),
                    ));
                    self.check_function_body(ps, body);
                }
                Item::Def {
                    name, params: None, ..
                } => {
                    if let Some(id) = self.field_value(&name.text, name.span) {
                        fields.push((name.text.clone(), id));
                    }
                }
                Item::Equation { name, .. } => {
                    if let Some(id) = self.equation_value(&name.text, name.span) {
                        self.check_jet_order(id, name.span);
                        equations.push(Equation {
                            name: name.text.clone(),
                            residual: id,
                            span: name.span,
                        });
                    }
                }
                Item::Data { name, source } => {
                    self.unique_in(&mut data_seen, name, "data set");
                    self.dataset(name, source);
                }
                _ => {}
            }
        }

        let net = network.and_then(|(inputs, _, arch, _)| self.network_arch(inputs, arch));

        let mut losses = vec![];
        let mut loss_seen = vec![];
        for item in &file.items {
            if let Item::Loss {
                name,
                points,
                gate,
                weight,
                options,
                body,
                span,
            } = item
            {
                self.unique_in(&mut loss_seen, name, "loss term");
                self.losses_names.push(name.text.clone());
                if let Some(mut t) =
                    self.loss(name, points, gate.as_ref(), weight.as_ref(), body, *span)
                {
                    self.term_options(&mut t, options);
                    losses.push(t);
                }
            }
        }
        if self.losses_names.is_empty() {
            self.err(
                Diagnostic::error(domain_span, "the spec has no loss terms")
                    .label("nothing to train against")
                    .help("add e.g. `loss pde on interior(1000): eq^2` for an `equation eq: ...`"),
            );
        }

        let monitors = self.monitors();
        let phases = match train {
            Some((ps, _, span)) => self.phases(ps, span),
            None => vec![],
        };
        let guard = match train {
            Some((_, gs, _)) => self.guard(gs, &monitors, &phases),
            None => None,
        };
        let evaluation = self.evaluation(evaluate.map(|(s, _)| s).unwrap_or(&[]));

        if let Some(i) = self.no_network
            && !self.unresolved.is_empty()
        {
            let names: Vec<String> = self.unresolved.iter().map(|n| format!("`{n}`")).collect();
            let help = format!(
                "{} {} used but not defined: declare {} as {}",
                names.join(", "),
                if names.len() == 1 { "is" } else { "are" },
                if names.len() == 1 { "it" } else { "them" },
                if names.len() == 1 {
                    "a network output"
                } else {
                    "network outputs"
                },
            );
            self.diags[i].help.push(help);
        }
        let network = net?;
        Some(Model {
            graph: std::mem::take(&mut self.g),
            coords: self.coords.clone(),
            time: self.time,
            constants,
            functions,
            network,
            fields,
            equations,
            datasets: std::mem::take(&mut self.datasets),
            losses,
            phases,
            monitors,
            guard,
            evaluation,
        })
    }

    fn domain(&mut self, decls: &'a [ast::CoordDecl], span: Span) {
        let mut seen = vec![];
        if decls.len() > MAX_COORDS {
            let extra = &decls[MAX_COORDS..];
            let names: Vec<&str> = extra.iter().map(|d| d.name.text.as_str()).collect();
            self.err(
                Diagnostic::error(
                    extra[0].name.span,
                    format!("at most {MAX_COORDS} coordinates are supported"),
                )
                .label(format!("{} more", names.len()))
                .note(span, "in this domain")
                .help(format!(
                    "the engine takes the first {MAX_COORDS}; remove {}",
                    names.join(", ")
                )),
            );
        }
        for (i, d) in decls.iter().take(MAX_COORDS).enumerate() {
            self.unique_in(&mut seen, &d.name, "coordinate");
            if d.is_time {
                if let Some(prev) = self.time {
                    self.err(
                        Diagnostic::error(d.name.span, "two coordinates are marked `time`")
                            .note(decls[prev].name.span, "the first one"),
                    );
                } else {
                    self.time = Some(i);
                }
            }
            // The bounds may use constants, which are declared later: see `domain_bounds`.
            self.coords.push(Coord {
                name: d.name.text.clone(),
                lo: 0.0,
                hi: 1.0,
            });
            self.declare(&d.name, Symbol::Coord(i));
        }
        if self.time.is_none() {
            self.time = self.coords.iter().position(|c| c.name == "t");
        }
    }

    fn domain_bounds(&mut self, decls: &'a [ast::CoordDecl]) {
        // The bounds are plain numbers: lower them on a scratch graph, so the problem's graph
        // holds only what its terms use (and ids from the scratch graph cannot leak through
        // the inlining memo).
        let graph = std::mem::take(&mut self.g);
        self.domain_bounds_on_scratch(decls);
        self.g = graph;
        self.inlined.clear();
    }

    fn domain_bounds_on_scratch(&mut self, decls: &'a [ast::CoordDecl]) {
        for (i, d) in decls.iter().take(MAX_COORDS).enumerate() {
            let lo = self.setting_number(&d.lo, "a domain bound");
            let hi = self.setting_number(&d.hi, "a domain bound");
            let (Some(lo), Some(hi)) = (lo, hi) else {
                continue;
            };
            if !(lo < hi) {
                self.err(
                    Diagnostic::error(
                        d.lo.span.to(d.hi.span),
                        format!("empty interval for `{}`", d.name.text),
                    )
                    .label(format!("lower bound {lo} is not below upper bound {hi}")),
                );
                continue;
            }
            self.coords[i].lo = lo;
            self.coords[i].hi = hi;
        }
    }

    fn network_names(&mut self, inputs: &'a [Name], outputs: &'a [Name], span: Span) {
        let coord_names: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
        let input_names: Vec<&str> = inputs.iter().map(|n| n.text.as_str()).collect();
        if input_names != coord_names {
            let sp = inputs[0].span.to(inputs[inputs.len() - 1].span);
            self.err(
                Diagnostic::error(
                    sp,
                    "the network's inputs must be the domain's coordinates, in order",
                )
                .label(format!("expected ({})", coord_names.join(", ")))
                .note(span, "in this network"),
            );
        }
        if outputs.len() > MAX_OUTPUTS {
            let extra = &outputs[MAX_OUTPUTS..];
            self.err(
                Diagnostic::error(
                    extra[0].span.to(extra[extra.len() - 1].span),
                    format!("at most {MAX_OUTPUTS} network outputs are supported"),
                )
                .label(format!("{} more", extra.len()))
                .note(span, "in this network"),
            );
            return;
        }
        let mut seen = vec![];
        for (j, o) in outputs.iter().enumerate() {
            self.unique_in(&mut seen, o, "network output");
            self.outputs.push(o.text.clone());
            self.declare(o, Symbol::Output(j));
        }
    }

    fn network_arch(&mut self, inputs: &[Name], arch: &Object) -> Option<NetworkSpec> {
        if arch.name.text != "mlp" {
            self.err(
                Diagnostic::error(
                    arch.name.span,
                    format!("unknown network kind `{}`", arch.name.text),
                )
                .label("expected `mlp(...)`"),
            );
            return None;
        }
        let mut hidden = None;
        // A `hidden` that is given but wrong has been reported already.
        let mut hidden_given = false;
        let mut activation = Activation::Tanh;
        let mut init = Init::Xavier;
        for a in &arch.args {
            let Some(key) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `name = value`")
                        .label("mlp settings are named: hidden, activation, init"),
                );
                continue;
            };
            match key.text.as_str() {
                "hidden" => {
                    hidden_given = true;
                    hidden = self.count_list(&a.value, "a layer width");
                }
                "activation" => match self.word(&a.value, &["tanh", "sin", "softplus"]) {
                    Some("sin") => activation = Activation::Sin,
                    Some("softplus") => activation = Activation::Softplus,
                    Some(_) => activation = Activation::Tanh,
                    None => {}
                },
                "init" => {
                    if self.word(&a.value, &["xavier"]).is_some() {
                        init = Init::Xavier;
                    }
                }
                _ => self.unknown_key(key, "mlp", &["hidden", "activation", "init"]),
            }
        }
        let Some(hidden) = hidden else {
            if hidden_given {
                return None;
            }
            self.err(
                Diagnostic::error(arch.span, "the network has no `hidden` layers")
                    .label("add e.g. hidden = [128; 6]"),
            );
            return None;
        };
        Some(NetworkSpec {
            inputs: (0..inputs.len().min(self.coords.len())).collect(),
            outputs: self.outputs.clone(),
            hidden,
            activation,
            init,
        })
    }

    // ---------------------------------------------------------------- lazy definitions ------

    /// Reports recursion among functions (`f` calling itself, or `f` -> `g` -> `f`), once per
    /// cycle, at the call that closes it. Function calls are inlined, so recursion has no
    /// meaning; calls met again while inlining are then silently poisoned.
    fn function_cycles(&mut self) {
        // Edges: function -> the user functions its body calls (parameters shadow).
        let mut edges: Vec<(&'a str, Vec<&'a Name>)> = vec![];
        for item in &self.file.items {
            if let Item::Def {
                name,
                params: Some(ps),
                body,
            } = item
                && matches!(self.symbols.get(&name.text), Some((Symbol::Function(p, _), _)) if std::ptr::eq(*p, ps.as_slice()))
            {
                let mut calls = vec![];
                calls_in(body, &mut calls);
                calls.retain(|c| {
                    !ps.iter().any(|p| p.text == c.text)
                        && matches!(self.symbols.get(&c.text), Some((Symbol::Function(..), _)))
                });
                edges.push((name.text.as_str(), calls));
            }
        }
        let index: HashMap<&str, usize> = edges
            .iter()
            .enumerate()
            .map(|(i, (n, _))| (*n, i))
            .collect();
        let mut reported: Vec<Vec<usize>> = vec![];
        for start in 0..edges.len() {
            // Depth-first search for a path back to `start`; `path` holds (function, next
            // edge to try).
            let mut seen = vec![false; edges.len()];
            let mut path: Vec<(usize, usize)> = vec![(start, 0)];
            seen[start] = true;
            while let Some(&mut (f, ref mut next)) = path.last_mut() {
                let Some(call) = edges[f].1.get(*next).copied() else {
                    path.pop();
                    continue;
                };
                *next += 1;
                let g = index[call.text.as_str()];
                if g == start {
                    let mut members: Vec<usize> = path.iter().map(|&(f, _)| f).collect();
                    let names: Vec<&str> = members
                        .iter()
                        .map(|&f| edges[f].0)
                        .chain([edges[start].0])
                        .collect();
                    members.sort_unstable();
                    if !reported.contains(&members) {
                        reported.push(members);
                        let def_span = self.symbols[edges[start].0].1;
                        self.err(
                            Diagnostic::error(
                                call.span,
                                format!("function `{}` calls itself", edges[start].0),
                            )
                            .label(format!("cycle: {}", names.join(" -> ")))
                            .note(def_span, format!("`{}` is defined here", edges[start].0))
                            .help("functions are expanded where they are called, so they cannot be recursive"),
                        );
                    }
                } else if !seen[g] {
                    seen[g] = true;
                    path.push((g, 0));
                }
            }
        }
    }

    fn cycle(&mut self, name: &str, span: Span) {
        let start = self.stack.iter().position(|n| n == name).unwrap_or(0);
        let mut path: Vec<&str> = self.stack[start..].iter().map(String::as_str).collect();
        path.push(name);
        let def_span = self.symbols.get(name).map(|s| s.1).unwrap_or(span);
        self.err(
            Diagnostic::error(span, format!("`{name}` is defined in terms of itself"))
                .label(format!("cycle: {}", path.join(" -> ")))
                .note(def_span, format!("`{name}` is defined here")),
        );
    }

    fn const_value(&mut self, name: &str, span: Span) -> Option<f64> {
        match self.consts.get(name) {
            // NaN marks a constant that failed (and was reported).
            Some(Slot::Done(v)) => return Some(*v).filter(|v| !v.is_nan()),
            Some(Slot::InProgress) => {
                self.cycle(name, span);
                return None;
            }
            None => {}
        }
        let Some((Symbol::Const(e), _)) = self.symbols.get(name).copied() else {
            return None;
        };
        self.consts.insert(name.to_string(), Slot::InProgress);
        self.stack.push(name.to_string());
        let cx = Cx::new(What::Const);
        let poisons = self.poisons;
        let id = self.expr(e, &cx);
        self.stack.pop();
        match self.g.as_const(id) {
            Some(v) if v.is_finite() && self.poisons == poisons => {
                self.consts.insert(name.to_string(), Slot::Done(v));
                Some(v)
            }
            v => {
                // Built on something already reported: nothing more to say.
                if self.poisons == poisons {
                    let value =
                        v.map_or("not a number".to_string(), |v| format!("evaluates to {v}"));
                    self.err(
                        Diagnostic::error(e.span, format!("constant `{name}` is not finite"))
                            .label(value),
                    );
                }
                self.consts.insert(name.to_string(), Slot::Done(f64::NAN));
                None
            }
        }
    }

    fn field_value(&mut self, name: &str, span: Span) -> Option<Id> {
        match self.fields.get(name) {
            Some(Slot::Done(v)) => return Some(*v),
            Some(Slot::InProgress) => {
                self.cycle(name, span);
                return None;
            }
            None => {}
        }
        let Some((Symbol::Field(e), _)) = self.symbols.get(name).copied() else {
            return None;
        };
        self.fields.insert(name.to_string(), Slot::InProgress);
        self.stack.push(name.to_string());
        let cx = Cx::new(What::Field);
        let id = self.expr(e, &cx);
        self.stack.pop();
        self.fields.insert(name.to_string(), Slot::Done(id));
        Some(id)
    }

    fn equation_value(&mut self, name: &str, span: Span) -> Option<Id> {
        match self.equations.get(name) {
            Some(Slot::Done(v)) => return Some(*v),
            Some(Slot::InProgress) => {
                self.cycle(name, span);
                return None;
            }
            None => {}
        }
        let Some((Symbol::Equation(l, r), _)) = self.symbols.get(name).copied() else {
            return None;
        };
        self.equations.insert(name.to_string(), Slot::InProgress);
        self.stack.push(name.to_string());
        let cx = Cx::new(What::Equation);
        let lhs = self.expr(l, &cx);
        let rhs = self.expr(r, &cx);
        self.stack.pop();
        let id = self.g.sub(lhs, rhs);
        self.equations.insert(name.to_string(), Slot::Done(id));
        Some(id)
    }

    /// Checks a function body once with placeholder parameters, so errors in functions that
    /// are never called are still reported.
    fn check_function_body(&mut self, params: &[Name], body: &Expr) {
        let locals: Vec<(String, Id)> = params
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    p.text.clone(),
                    self.g.input(&format!("{}#param{i}", p.text)),
                )
            })
            .collect();
        let cx = Cx {
            what: What::Function,
            locals: &locals,
            columns: None,
            own_points: false,
            truth: false,
            integral: None,
        };
        let n_before = self.diags.len();
        self.expr(body, &cx);
        // Keep only the first report of each problem: calls re-check the same body.
        let _ = n_before;
    }

    // ---------------------------------------------------------------- expressions -----------

    /// Lowers an expression. The recursion also runs through the definitions it uses (a
    /// field's body is lowered where the field is first used, a function's where it is
    /// called), so its depth is bounded here, not only per expression by the parser.
    fn expr(&mut self, e: &Expr, cx: &Cx) -> Id {
        if self.depth >= MAX_CHECK_DEPTH {
            if !self.too_deep {
                self.too_deep = true;
                let chain = self.stack.join(" -> ");
                self.err(
                    Diagnostic::error(
                        e.span,
                        format!("definitions nest more than {MAX_CHECK_DEPTH} levels deep"),
                    )
                    .label("too deep once the definitions it uses are expanded")
                    .help(format!("expanding {chain}")),
                );
            }
            return self.poison();
        }
        self.depth += 1;
        let id = self.expr_inner(e, cx);
        self.depth -= 1;
        id
    }

    fn expr_inner(&mut self, e: &Expr, cx: &Cx) -> Id {
        match &e.kind {
            ExprKind::Num(v) => self.g.constant(*v),
            ExprKind::Unit(inner, unit, uspan) => {
                if !cx.units_ok() {
                    self.err(
                        Diagnostic::error(*uspan, "a unit is not allowed here")
                            .label("counts and settings are plain numbers")
                            .help("units (`deg`, `rad`) belong to angles in constants, functions and equations"),
                    );
                    return self.poison();
                }
                let ExprKind::Num(v) = inner.kind else {
                    self.err(
                        Diagnostic::error(*uspan, "a unit must follow a number literal")
                            .label("this unit follows an expression")
                            .help("write `29 deg`, or multiply: `(a + b) * 1 deg`"),
                    );
                    return self.poison();
                };
                let scale = match unit {
                    ast::Unit::Deg => std::f64::consts::PI / 180.0,
                    ast::Unit::Rad => 1.0,
                };
                self.g.constant(v * scale)
            }
            ExprKind::Name(n) => self.name(n, cx),
            ExprKind::Call(f, args) => self.call(f, args, e.span, cx),
            ExprKind::Neg(a) => {
                let x = self.expr(
                    a,
                    &Cx {
                        truth: false,
                        ..cx.clone()
                    },
                );
                self.g.neg(x)
            }
            ExprKind::Not(a) => {
                if !cx.truth {
                    self.not_number(e.span);
                    return self.poison();
                }
                let x = self.condition(a, cx);
                self.g.not(x)
            }
            ExprKind::Indicator(inner) => self.condition(inner, cx),
            ExprKind::Bin(op, a, b) => {
                if op.is_logical() {
                    if !cx.truth {
                        self.not_number(e.span);
                        return self.poison();
                    }
                    return self.logical(*op, a, b, cx);
                }
                let ncx = Cx {
                    truth: false,
                    ..cx.clone()
                };
                let x = self.expr(a, &ncx);
                let y = self.expr(b, &ncx);
                match op {
                    BinOp::Add => self.g.add(x, y),
                    BinOp::Sub => self.g.sub(x, y),
                    BinOp::Mul => self.g.mul(x, y),
                    BinOp::Div => self.g.div(x, y),
                    BinOp::Pow => self.g.pow(x, y),
                    _ => unreachable!("logical handled above"),
                }
            }
        }
    }

    fn not_number(&mut self, span: Span) {
        self.err(
            Diagnostic::error(span, "a comparison is a truth value, not a number")
                .label("used where a number is expected")
                .help("write it as an indicator, `[a > b]`, which is 1 where true and 0 elsewhere"),
        );
    }

    /// A condition: a comparison or a logical combination of comparisons.
    fn condition(&mut self, e: &Expr, cx: &Cx) -> Id {
        let tcx = Cx {
            truth: true,
            ..cx.clone()
        };
        match &e.kind {
            ExprKind::Bin(op, a, b) if op.is_logical() => self.logical(*op, a, b, &tcx),
            ExprKind::Not(a) => {
                let x = self.condition(a, &tcx);
                self.g.not(x)
            }
            ExprKind::Indicator(inner) => self.condition(inner, &tcx),
            _ => {
                self.err(
                    Diagnostic::error(e.span, "expected a condition")
                        .label("this is a number, not a comparison")
                        .help(
                            "conditions compare values, e.g. `[h > 0.01]` or `where t <= window`",
                        ),
                );
                self.poison()
            }
        }
    }

    fn logical(&mut self, op: BinOp, a: &Expr, b: &Expr, cx: &Cx) -> Id {
        match op {
            BinOp::And | BinOp::Or => {
                let x = self.condition(a, cx);
                let y = self.condition(b, cx);
                if op == BinOp::And {
                    self.g.and(x, y)
                } else {
                    self.g.or(x, y)
                }
            }
            _ => {
                let ncx = Cx {
                    truth: false,
                    ..cx.clone()
                };
                let x = self.expr(a, &ncx);
                let y = self.expr(b, &ncx);
                let cop = match op {
                    BinOp::Lt => CmpOp::Lt,
                    BinOp::Le => CmpOp::Le,
                    BinOp::Gt => CmpOp::Gt,
                    BinOp::Ge => CmpOp::Ge,
                    BinOp::Eq => CmpOp::Eq,
                    _ => CmpOp::Ne,
                };
                self.g.cmp(cop, x, y)
            }
        }
    }

    fn candidates(&self, cx: &Cx) -> Vec<String> {
        let mut c: Vec<String> = self.symbols.keys().cloned().collect();
        c.extend(cx.locals.iter().map(|(n, _)| n.clone()));
        if let Some(d) = cx.columns {
            c.extend(self.datasets[d].columns.iter().cloned());
        }
        c.extend(BUILTINS.iter().map(|b| b.name.to_string()));
        c.push("window".into());
        c
    }

    fn undefined(&mut self, n: &Name, cx: &Cx) {
        if self.no_network.is_some() && cx.columns.is_none() {
            if !self.unresolved.contains(&n.text) {
                self.unresolved.push(n.text.clone());
            }
            return;
        }
        let cands = self.candidates(cx);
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
        if let Some(s) = suggest(&n.text, cands.iter().map(String::as_str)) {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
    }

    fn name(&mut self, n: &Name, cx: &Cx) -> Id {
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
                if let Some(d) = cx.columns
                    && !cx.own_points
                {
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
                    return self.g.at_site(id, site);
                }
                id
            }
        }
    }

    /// The index of the evaluation site at `coords`, or a diagnostic at `span` past the
    /// engine's limit of sites.
    fn site(&mut self, coords: Vec<Id>, span: Span) -> Option<usize> {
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

    fn network_not_allowed(&mut self, n: &Name, sym: Symbol, cx: &Cx) {
        let help = match cx.what {
            What::Weight | What::Gate => {
                "weights and conditions must not depend on the network: they are not differentiated"
            }
            What::Function => {
                "a function body may use only its parameters and constants; define a field instead (`name = ...`)"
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

    fn network_symbol(&mut self, n: &Name, sym: Symbol) -> Option<Id> {
        match sym {
            Symbol::Output(j) => Some(self.g.leaf(j, Deriv::VALUE, 0)),
            Symbol::Field(_) => self.field_value(&n.text, n.span),
            Symbol::Equation(..) => self.equation_value(&n.text, n.span),
            _ => None,
        }
    }

    fn arity(&mut self, f: &Name, span: Span, expected: &str, got: usize) {
        self.err(
            Diagnostic::error(
                span,
                format!(
                    "`{}` takes {expected}, but {got} {} given",
                    f.text,
                    if got == 1 { "was" } else { "were" }
                ),
            )
            .label("wrong number of arguments"),
        );
    }

    fn coordinate_arg(&mut self, e: &Expr, what: &str) -> Option<usize> {
        let coords: Vec<String> = self.coords.iter().map(|c| c.name.clone()).collect();
        if let ExprKind::Name(n) = &e.kind
            && let Some(c) = coords.iter().position(|c| *c == n.text)
        {
            return Some(c);
        }
        let msg = match &e.kind {
            ExprKind::Name(n) => format!(
                "{what} with respect to `{}`, which is not a coordinate",
                n.text
            ),
            _ => format!("{what} with respect to an expression"),
        };
        let mut d = Diagnostic::error(e.span, msg)
            .label("expected a coordinate name")
            .help(format!("the coordinates are {}", coords.join(", ")));
        if let ExprKind::Name(n) = &e.kind
            && let Some(s) = suggest(&n.text, coords.iter().map(String::as_str))
        {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        None
    }

    fn call(&mut self, f: &Name, args: &[Expr], span: Span, cx: &Cx) -> Id {
        let ncx = Cx {
            truth: false,
            ..cx.clone()
        };
        let name = f.text.as_str();
        if cx.locals.iter().any(|(p, _)| p == name) {
            self.err(
                Diagnostic::error(f.span, format!("`{name}` is a parameter, not a function"))
                    .label("cannot be called"),
            );
            return self.poison();
        }
        // Derivatives: d(e, x), d(e, x, n), and the shorthand dx(e) for each coordinate.
        let shorthand = name
            .strip_prefix('d')
            .and_then(|c| self.coords.iter().position(|k| k.name == c));
        if name == "d" || shorthand.is_some() {
            let (coord, order) = if let Some(c) = shorthand {
                if args.len() != 1 {
                    self.arity(f, span, "1 argument", args.len());
                    return self.poison();
                }
                (Some(c), 1)
            } else {
                if !(2..=3).contains(&args.len()) {
                    self.arity(
                        f,
                        span,
                        "2 or 3 arguments (`d(e, x)` or `d(e, x, n)`)",
                        args.len(),
                    );
                    return self.poison();
                }
                let c = self.coordinate_arg(&args[1], "derivative");
                let n = match args.get(2) {
                    Some(a) => match self.setting_count(a, "a derivative order", false) {
                        Some(n) if n > MAX_DERIVATIVE_ORDER => {
                            self.err(
                                Diagnostic::error(
                                    a.span,
                                    format!("derivative order {n} is too high"),
                                )
                                .label(format!("at most {MAX_DERIVATIVE_ORDER}"))
                                .help("the engine computes network derivatives up to order 2"),
                            );
                            return self.poison();
                        }
                        Some(n) => n,
                        None => 1,
                    },
                    None => 1,
                };
                (c, n)
            };
            let mut id = self.expr(&args[0], &ncx);
            let Some(c) = coord else {
                return self.poison();
            };
            for _ in 0..order {
                // Nested derivatives add up; bound them before the jet's per-coordinate order
                // (a small integer) could overflow.
                if self
                    .g
                    .leaves(&[id])
                    .iter()
                    .any(|l| l.deriv.order() >= MAX_DERIVATIVE_ORDER as u32)
                {
                    self.err(
                        Diagnostic::error(
                            span,
                            format!("derivatives nested beyond order {MAX_DERIVATIVE_ORDER}"),
                        )
                        .label("too high an order")
                        .help("the engine computes network derivatives up to order 2"),
                    );
                    return self.poison();
                }
                match derivative(&mut self.g, id, c) {
                    Ok(d) => id = d,
                    Err(e) => {
                        self.err(
                            Diagnostic::error(span, "this expression cannot be differentiated")
                                .label(e.to_string())
                                .help("differentiate inside a field definition and evaluate that field at the data coordinates"),
                        );
                        return self.poison();
                    }
                }
            }
            return id;
        }
        // `dy(e)` for a `y` that is not a coordinate, or `dxx(e)` for a second derivative:
        // say what the derivative operators are rather than "undefined name". Longer names
        // starting with `d` (`dist`, `drag`) are more likely undefined functions.
        if let Some(rest) = name.strip_prefix('d')
            && !rest.is_empty()
            && !self.symbols.contains_key(name)
            && Fun::by_name(name).is_none()
        {
            let coords: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
            let ops = coords
                .iter()
                .map(|c| format!("`d{c}(...)`"))
                .collect::<Vec<_>>()
                .join(", ");
            let repeated = rest.chars().count() > 1
                && rest
                    .chars()
                    .all(|c| coords.contains(&c.to_string().as_str()));
            if repeated {
                let first = rest.chars().next().unwrap_or('x');
                let n = rest.chars().count();
                let nested = rest
                    .chars()
                    .fold("e".to_string(), |acc, c| format!("d{c}({acc})"));
                let help = if rest.chars().all(|c| c == first) {
                    format!("write `d(e, {first}, {n})`, or nest: `{nested}`")
                } else {
                    format!("nest the derivatives: `{nested}`")
                };
                self.err(
                    Diagnostic::error(f.span, format!("`{name}` is not a derivative operator"))
                        .label("only first derivatives have a shorthand")
                        .help(help),
                );
                return self.poison();
            }
            if rest.chars().count() <= 2 {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("derivative with respect to `{rest}`, which is not a coordinate"),
                    )
                    .label(format!("`{name}` is not a derivative operator"))
                    .help(format!(
                        "the coordinates are {}: use {ops}, or `d(e, {})`",
                        coords.join(", "),
                        coords.first().copied().unwrap_or("x")
                    )),
                );
                return self.poison();
            }
        }
        if name == "integral" {
            if args.len() != 2 {
                self.arity(f, span, "2 arguments (`integral(e, x)`)", args.len());
                return self.poison();
            }
            let c = self.coordinate_arg(&args[1], "integral");
            let Some(c) = c else {
                return self.poison();
            };
            if cx.integral != Some(c) {
                self.err(
                    Diagnostic::error(span, "`integral` is only available in a `times(n) x grid(m)` term, over its grid coordinate")
                        .label("no grid to integrate over here")
                        .help("integrate on a grid term, e.g. `loss mass on times(16) x grid(256): (integral(h, x) - 1)^2`"),
                );
                return self.poison();
            }
            let icx = Cx {
                integral: None,
                ..ncx.clone()
            };
            let body = self.expr(&args[0], &icx);
            return self.g.integral(body, c);
        }
        if let Some(b) = Fun::by_name(name) {
            if args.len() != b.arity {
                self.arity(
                    f,
                    span,
                    &format!(
                        "{} argument{}",
                        b.arity,
                        if b.arity == 1 { "" } else { "s" }
                    ),
                    args.len(),
                );
                return self.poison();
            }
            let ids: Vec<Id> = args.iter().map(|a| self.expr(a, &ncx)).collect();
            return self.g.call(b.fun, &ids);
        }
        let Some((sym, _)) = self.symbols.get(name).copied() else {
            self.undefined(f, cx);
            return self.poison();
        };
        match sym {
            Symbol::Function(params, body) => {
                if args.len() != params.len() {
                    self.arity(
                        f,
                        span,
                        &format!(
                            "{} argument{}",
                            params.len(),
                            if params.len() == 1 { "" } else { "s" }
                        ),
                        args.len(),
                    );
                    return self.poison();
                }
                if self.stack.iter().any(|s| s == name) {
                    // Recursion; reported once by `function_cycles`.
                    return self.poison();
                }
                let vals: Vec<(String, Id)> = params
                    .iter()
                    .zip(args)
                    .map(|(p, a)| (p.text.clone(), self.expr(a, &ncx)))
                    .collect();
                let key = (name.to_string(), vals.iter().map(|(_, id)| *id).collect());
                if let Some(&id) = self.inlined.get(&key) {
                    return id;
                }
                self.stack.push(name.to_string());
                // The body was checked on its own; errors found again while inlining are
                // duplicates, so they are dropped.
                let n_before = self.diags.len();
                let fcx = Cx {
                    what: What::Function,
                    locals: &vals,
                    columns: None,
                    own_points: false,
                    truth: false,
                    integral: None,
                };
                let id = self.expr(body, &fcx);
                self.diags.truncate(n_before);
                self.stack.pop();
                self.inlined.insert(key, id);
                id
            }
            Symbol::Field(_) | Symbol::Output(_) | Symbol::Equation(..) => {
                if !cx.network_ok() {
                    self.network_not_allowed(f, sym, cx);
                    return self.poison();
                }
                if args.len() != self.coords.len() {
                    let names: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
                    self.arity(
                        f,
                        span,
                        &format!("{} coordinates ({})", names.len(), names.join(", ")),
                        args.len(),
                    );
                    return self.poison();
                }
                let coords: Vec<Id> = args.iter().map(|a| self.expr(a, &ncx)).collect();
                if coords
                    .iter()
                    .any(|&c| self.g.any(c, |n| matches!(n, Node::Leaf(_))))
                {
                    self.err(
                        Diagnostic::error(
                            span,
                            "the coordinates of a field evaluation must not depend on the network",
                        )
                        .label("evaluated at network-dependent coordinates"),
                    );
                    return self.poison();
                }
                let Some(id) = self.network_symbol(f, sym) else {
                    return self.poison();
                };
                let Some(site) = self.site(coords, span) else {
                    return self.poison();
                };
                self.g.at_site(id, site)
            }
            Symbol::Coord(_) | Symbol::Const(_) => {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("`{name}` is {}, not a function", sym.kind()),
                    )
                    .label("cannot be called"),
                );
                self.poison()
            }
        }
    }

    // ---------------------------------------------------------------- settings --------------

    fn setting_number(&mut self, e: &Expr, what: &str) -> Option<f64> {
        let cx = Cx::new(What::Setting);
        let (n_before, poisons) = (self.diags.len(), self.poisons);
        let id = self.expr(e, &cx);
        if self.diags.len() > n_before || self.poisons > poisons {
            return None;
        }
        match self.g.as_const(id) {
            Some(v) if v.is_finite() => Some(v),
            _ => {
                self.err(
                    Diagnostic::error(e.span, format!("expected a number for {what}"))
                        .label("not a finite number"),
                );
                None
            }
        }
    }

    fn setting_count(&mut self, e: &Expr, what: &str, zero_ok: bool) -> Option<u64> {
        let v = self.setting_number(e, what)?;
        if v < 0.0 || v.fract() != 0.0 || v > 1e12 {
            self.err(
                Diagnostic::error(e.span, format!("expected a whole number for {what}"))
                    .label(format!("{v} is not a count")),
            );
            return None;
        }
        if v == 0.0 && !zero_ok {
            self.err(Diagnostic::error(e.span, format!("{what} must be at least 1")).label("zero"));
            return None;
        }
        Some(v as u64)
    }

    fn repeat_count(&mut self, e: &Expr) -> Option<u64> {
        let n = self.setting_count(e, "a repeat count", false)?;
        if n > MAX_REPEAT {
            self.err(
                Diagnostic::error(e.span, format!("repeat count {n} is too large"))
                    .label(format!("at most {MAX_REPEAT}")),
            );
            return None;
        }
        Some(n)
    }

    fn svalue_expr<'v>(&mut self, v: &'v SValue, what: &str) -> Option<&'v Expr> {
        match v {
            SValue::Expr(e) => Some(e),
            other => {
                self.err(
                    Diagnostic::error(other.span(), format!("expected a number for {what}"))
                        .label("not a number"),
                );
                None
            }
        }
    }

    fn svalue_number(&mut self, v: &SValue, what: &str) -> Option<f64> {
        let e = self.svalue_expr(v, what)?;
        self.setting_number(e, what)
    }

    /// A whole number of steps, 0 or more, with the span of its value.
    fn step_count(&mut self, v: &SValue, what: &str) -> Option<(u64, Span)> {
        let n = self.svalue_number(v, what)?;
        if n >= 0.0 && n.fract() == 0.0 && n < 1e15 {
            Some((n as u64, v.span()))
        } else {
            self.err(
                Diagnostic::error(
                    v.span(),
                    format!("{what} is a whole number of steps, 0 or more"),
                )
                .label("not a step count"),
            );
            None
        }
    }

    fn svalue_count(&mut self, v: &SValue, what: &str) -> Option<u64> {
        let e = self.svalue_expr(v, what)?;
        self.setting_count(e, what, false)
    }

    fn number_list(&mut self, v: &SValue, what: &str) -> Option<Vec<f64>> {
        match v {
            SValue::List(items, _) => items.iter().map(|i| self.svalue_number(i, what)).collect(),
            SValue::Repeat(item, n, _) => {
                let x = self.svalue_number(item, what)?;
                let n = self.repeat_count(n)?;
                Some(vec![x; n as usize])
            }
            SValue::Expr(_) => Some(vec![self.svalue_number(v, what)?]),
            other => {
                self.err(
                    Diagnostic::error(other.span(), format!("expected a list of numbers ({what})"))
                        .label("not a list"),
                );
                None
            }
        }
    }

    fn count_list(&mut self, v: &SValue, what: &str) -> Option<Vec<usize>> {
        let items: Vec<&SValue> = match v {
            SValue::List(items, _) => items.iter().collect(),
            SValue::Repeat(item, n, _) => {
                let n = self.repeat_count(n)?;
                vec![item.as_ref(); n as usize]
            }
            SValue::Expr(_) => vec![v],
            other => {
                self.err(
                    Diagnostic::error(other.span(), format!("expected a list of counts ({what})"))
                        .label("not a list"),
                );
                return None;
            }
        };
        items
            .into_iter()
            .map(|i| self.svalue_count(i, what).map(|c| c as usize))
            .collect()
    }

    /// A bare word among `allowed` (e.g. `tanh`, `strong_wolfe`).
    fn word(&mut self, v: &SValue, allowed: &[&'static str]) -> Option<&'static str> {
        if let SValue::Expr(Expr {
            kind: ExprKind::Name(n),
            ..
        }) = v
            && let Some(w) = allowed.iter().find(|w| **w == n.text)
        {
            return Some(w);
        }
        let mut d = Diagnostic::error(v.span(), format!("expected one of: {}", allowed.join(", ")))
            .label("not one of these");
        if let SValue::Expr(Expr {
            kind: ExprKind::Name(n),
            ..
        }) = v
            && let Some(s) = suggest(&n.text, allowed.iter().copied())
        {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        None
    }

    fn unknown_key(&mut self, key: &Name, of: &str, known: &[&str]) {
        self.unknown_key_suggesting(key, of, known);
    }

    /// Reports an unknown key and returns the known key it was suggested to be.
    fn unknown_key_suggesting(&mut self, key: &Name, of: &str, known: &[&str]) -> Option<String> {
        let mut d = Diagnostic::error(key.span, format!("unknown setting `{}` for {of}", key.text))
            .label("not a setting here")
            .help(format!("expected one of: {}", known.join(", ")));
        let s = suggest(&key.text, known.iter().copied()).map(str::to_string);
        if let Some(s) = &s {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        s
    }

    fn name_list(&mut self, v: &SValue, what: &str) -> Option<Vec<Name>> {
        let items: Vec<&SValue> = match v {
            SValue::List(items, _) => items.iter().collect(),
            other => vec![other],
        };
        let mut out = vec![];
        for i in items {
            match i {
                SValue::Expr(Expr {
                    kind: ExprKind::Name(n),
                    ..
                }) => out.push(n.clone()),
                other => {
                    self.err(
                        Diagnostic::error(other.span(), format!("expected the name of {what}"))
                            .label("not a name"),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    // ---------------------------------------------------------------- data ------------------

    fn dataset(&mut self, name: &Name, source: &Object) {
        if source.name.text != "csv" {
            self.err(
                Diagnostic::error(
                    source.name.span,
                    format!("unknown data source `{}`", source.name.text),
                )
                .label("expected `csv(\"path\")`"),
            );
            return;
        }
        let mut path: Option<(String, Span)> = None;
        let mut declared: Option<Vec<Name>> = None;
        for a in &source.args {
            match (&a.key, &a.value) {
                (None, SValue::Str(s, sp)) if path.is_none() => path = Some((s.clone(), *sp)),
                (Some(k), v) if k.text == "columns" => declared = self.name_list(v, "a column"),
                (Some(k), _) => self.unknown_key(k, "csv", &["columns"]),
                (None, v) => {
                    self.err(
                        Diagnostic::error(v.span(), "expected the file path as a quoted string")
                            .label("csv(\"path\", columns = [...])"),
                    );
                }
            }
        }
        let Some((path_text, path_span)) = path else {
            self.err(
                Diagnostic::error(source.span, "csv(...) needs a file path")
                    .label("e.g. csv(\"../data/obs.csv\")"),
            );
            return;
        };
        let resolved = self.base_dir.join(&path_text);
        let mut columns: Vec<String> = declared.iter().flatten().map(|n| n.text.clone()).collect();
        let mut table = None;
        // Messages name the file as written in the spec: the resolved path depends on where
        // the spec was loaded from, and diagnostics must read the same on every machine.
        match std::fs::read_to_string(&resolved) {
            Ok(text) => match Table::parse(&path_text, &text) {
                Ok(t) => {
                    for n in declared.iter().flatten() {
                        if t.column(&n.text).is_none() {
                            let mut d = Diagnostic::error(
                                n.span,
                                format!("data column `{}` is not in {path_text}", n.text),
                            )
                            .label("declared here")
                            .help(format!("the file's columns are: {}", t.columns.join(", ")));
                            if let Some(s) = suggest(&n.text, t.columns.iter().map(String::as_str))
                            {
                                d = d.help(format!("did you mean `{s}`?"));
                            }
                            self.err(d);
                        }
                    }
                    if declared.is_none() {
                        columns = t.columns.clone();
                    }
                    table = Some(t);
                }
                Err(e) => {
                    self.err(
                        Diagnostic::error(path_span, format!("cannot read data: {e}"))
                            .label("this file"),
                    );
                }
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                self.err(
                    Diagnostic::warning(path_span, format!("data file {path_text} does not exist"))
                        .label("referenced here")
                        .help("the path is relative to the spec file's directory")
                        .help("`talus simulate` generates the synthetic twin record; commands that need the data refuse until it exists"),
                );
            }
            Err(e) => {
                self.err(
                    Diagnostic::error(path_span, format!("cannot read data file {path_text}: {e}"))
                        .label("this file"),
                );
            }
        }
        self.datasets.push(Dataset {
            name: name.text.clone(),
            path_text,
            path: resolved,
            columns,
            table,
            span: name.span,
        });
    }

    fn rows(&mut self, o: &Object) -> Option<RowSelect> {
        let mut args = o.args.iter();
        let Some(first) = args.next() else {
            self.err(
                Diagnostic::error(o.span, "rows(...) needs a data set").label("e.g. rows(obs)"),
            );
            return None;
        };
        let ds_name = match (&first.key, &first.value) {
            (
                None,
                SValue::Expr(Expr {
                    kind: ExprKind::Name(n),
                    ..
                }),
            ) => n.clone(),
            _ => {
                self.err(
                    Diagnostic::error(first.value.span(), "expected the name of a data set")
                        .label("e.g. rows(obs)"),
                );
                return None;
            }
        };
        let Some(ds) = self.datasets.iter().position(|d| d.name == ds_name.text) else {
            let cands: Vec<String> = self.datasets.iter().map(|d| d.name.clone()).collect();
            let mut d = Diagnostic::error(
                ds_name.span,
                format!("undefined data set `{}`", ds_name.text),
            )
            .label("not declared with `data`");
            if let Some(s) = suggest(&ds_name.text, cands.iter().map(String::as_str)) {
                d = d.help(format!("did you mean `{s}`?"));
            }
            self.err(d);
            return None;
        };
        let mut by = None;
        for a in args {
            let Some(k) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `column = [values]`")
                        .label("selects rows by a column's values"),
                );
                return None;
            };
            if by.is_some() {
                self.err(
                    Diagnostic::error(k.span, "rows(...) selects by one column")
                        .label("second selection"),
                );
                return None;
            }
            if !self.datasets[ds].columns.contains(&k.text) {
                let cols = self.datasets[ds].columns.join(", ");
                self.err(
                    Diagnostic::error(
                        k.span,
                        format!("`{}` is not a column of `{}`", k.text, ds_name.text),
                    )
                    .label("not in the data")
                    .help(format!("its columns are: {cols}")),
                );
                return None;
            }
            let vals = self.number_list(&a.value, "row selection values")?;
            let mut missing = vec![];
            if let Some(t) = &self.datasets[ds].table
                && let Some(col) = t.column(&k.text)
            {
                let items: Vec<Span> = match &a.value {
                    SValue::List(items, _) => items.iter().map(SValue::span).collect(),
                    v => vec![v.span(); vals.len()],
                };
                for (v, sp) in vals.iter().zip(items) {
                    if t.rows_where(col, *v).is_empty() {
                        let d = Diagnostic::error(
                            sp,
                            format!("no row of `{}` has {} = {v}", ds_name.text, k.text),
                        )
                        .label("selects nothing")
                        .help(column_values(
                            t,
                            col,
                            &k.text,
                            &self.datasets[ds].path_text,
                        ));
                        missing.push(d);
                    }
                }
            }
            for d in missing {
                self.err(d);
            }
            by = Some((k.text.clone(), vals));
        }
        Some(RowSelect {
            dataset: ds,
            by,
            span: o.span,
        })
    }

    // ---------------------------------------------------------------- losses ----------------

    fn no_points(&mut self, span: Span, name: &Name) {
        self.err(
            Diagnostic::error(span, format!("loss term `{}` has no points", name.text))
                .label("zero points")
                .help("a term's value is a mean over its points; give it at least one"),
        );
    }

    fn points(&mut self, name: &Name, p: &Points) -> Option<PointSet> {
        match p {
            Points::Object(o) => match o.name.text.as_str() {
                "interior" => {
                    let [a] = o.args.as_slice() else {
                        self.err(
                            Diagnostic::error(o.span, "interior(...) takes one count")
                                .label("e.g. interior(12000)"),
                        );
                        return None;
                    };
                    let e = self.svalue_expr(&a.value, "a point count")?;
                    let n = self.setting_count(e, "a point count", true)?;
                    if n == 0 {
                        self.no_points(e.span, name);
                        return None;
                    }
                    Some(PointSet::Interior { n: n as usize })
                }
                "rows" => {
                    let sel = self.rows(o)?;
                    if let Some(t) = &self.datasets[sel.dataset].table
                        && sel.by.is_none()
                        && t.rows.is_empty()
                    {
                        self.no_points(o.span, name);
                        return None;
                    }
                    Some(PointSet::Rows(sel))
                }
                other => {
                    self.err(
                        Diagnostic::error(o.name.span, format!("unknown point set `{other}`"))
                            .label("not a point set")
                            .help("expected interior(n), rows(data, ...), `x = value (n)` or `times(n) x grid(m)`"),
                    );
                    None
                }
            },
            Points::Slice {
                coord, at, count, ..
            } => {
                let c = self.coordinate_arg(
                    &Expr {
                        kind: ExprKind::Name(coord.clone()),
                        span: coord.span,
                    },
                    "a slice",
                );
                let v = self.setting_number(at, "the slice position");
                let n = self.setting_count(count, "a point count", true);
                let (c, v, n) = (c?, v?, n?);
                let k = &self.coords[c];
                if v < k.lo || v > k.hi {
                    let msg = format!("{} = {v} is outside the domain", k.name);
                    let lab = format!("{} is in [{}, {}]", k.name, k.lo, k.hi);
                    self.err(Diagnostic::error(at.span, msg).label(lab));
                    return None;
                }
                if n == 0 {
                    self.no_points(count.span, name);
                    return None;
                }
                Some(PointSet::Slice {
                    coord: c,
                    at: v,
                    n: n as usize,
                })
            }
            Points::RowsGrid { rows, grid, span } => self.rows_grid(name, rows, grid, *span),
            Points::Slices {
                times,
                draw,
                grid,
                span,
            } => {
                let stratified = match draw {
                    None => false,
                    Some(d) if d.text == "stratified" => true,
                    Some(d) => {
                        self.err(
                            Diagnostic::error(d.span, format!("unknown way to draw times `{}`", d.text))
                                .label("expected `stratified`")
                                .help("`times(n)` draws n uniform times; `times(n, stratified)` one in each n-th of the window"),
                        );
                        return None;
                    }
                };
                let t = self.setting_count(times, "a number of times", true);
                let m = self.setting_count(grid, "a grid size", true);
                let (t, m) = (t?, m?);
                let Some(time) = self.time else {
                    self.err(
                        Diagnostic::error(*span, "`times(n) x grid(m)` needs a time coordinate")
                            .label("the domain has none"),
                    );
                    return None;
                };
                if self.coords.len() != 2 {
                    self.err(
                        Diagnostic::error(
                            *span,
                            "`times(n) x grid(m)` needs exactly one space coordinate besides time",
                        )
                        .label("ambiguous grid"),
                    );
                    return None;
                }
                if t == 0 || m == 0 {
                    self.no_points(*span, name);
                    return None;
                }
                if m < 2 {
                    self.err(
                        Diagnostic::error(grid.span, "a trapezoid grid needs at least 2 points")
                            .label("too few"),
                    );
                    return None;
                }
                Some(PointSet::Slices {
                    times: t as usize,
                    stratified,
                    grid: m as usize,
                    space: 1 - time,
                    time,
                })
            }
        }
    }

    /// `rows(obs, ...) x grid(m)`.
    fn rows_grid(
        &mut self,
        name: &Name,
        rows: &Object,
        grid: &Expr,
        span: Span,
    ) -> Option<PointSet> {
        if rows.name.text != "rows" {
            self.err(
                Diagnostic::error(rows.name.span, format!("`{} x grid(m)` is not a point set", rows.name.text))
                    .label("expected rows(data, ...)")
                    .help("a grid is laid at data rows (`rows(obs) x grid(m)`) or at sampled times (`times(n) x grid(m)`)"),
            );
            return None;
        }
        let sel = self.rows(rows);
        let m = self.setting_count(grid, "a grid size", true);
        let (sel, m) = (sel?, m?);
        let Some(time) = self.time else {
            self.err(
                Diagnostic::error(span, "`rows(...) x grid(m)` needs a time coordinate")
                    .label("the domain has none"),
            );
            return None;
        };
        if self.coords.len() != 2 {
            self.err(
                Diagnostic::error(
                    span,
                    "`rows(...) x grid(m)` needs exactly one space coordinate besides time",
                )
                .label("ambiguous grid"),
            );
            return None;
        }
        let ds = &self.datasets[sel.dataset];
        let t_name = self.coords[time].name.clone();
        if !ds.columns.contains(&t_name) {
            let msg = format!("`{}` has no column `{t_name}` for the rows' times", ds.name);
            let help = format!("its columns are: {}", ds.columns.join(", "));
            self.err(
                Diagnostic::error(rows.span, msg)
                    .label("each row's grid lies at its time")
                    .help(help),
            );
            return None;
        }
        if m == 0 {
            self.no_points(grid.span, name);
            return None;
        }
        if m < 2 {
            self.err(
                Diagnostic::error(grid.span, "a grid needs at least 2 points").label("too few"),
            );
            return None;
        }
        Some(PointSet::RowsGrid {
            sel,
            grid: m as usize,
            space: 1 - time,
            time,
        })
    }

    fn loss(
        &mut self,
        name: &Name,
        points: &Points,
        gate: Option<&Expr>,
        weight: Option<&Expr>,
        body: &Expr,
        span: Span,
    ) -> Option<LossTerm> {
        let ps = self.points(name, points);
        let (columns, own_points) = match &ps {
            Some(PointSet::Rows(sel)) => (Some(sel.dataset), false),
            Some(PointSet::RowsGrid { sel, .. }) => (Some(sel.dataset), true),
            _ => (None, false),
        };
        let (integral, slices) = match &ps {
            Some(PointSet::Slices { space, .. }) => (Some(*space), true),
            _ => (None, false),
        };
        if matches!(points, Points::Object(o) if o.name.text == "rows") && columns.is_none() {
            // The rows selection failed and was reported; its columns are unknown, so the
            // body cannot be checked meaningfully.
            return None;
        }
        if matches!(points, Points::Slices { .. } | Points::RowsGrid { .. }) && ps.is_none() {
            // So is a grid that failed: without it, every `integral` would be reported too.
            return None;
        }
        let n0 = self.diags.len();
        let bcx = Cx {
            what: What::Body,
            locals: &[],
            columns,
            own_points,
            truth: false,
            integral,
        };
        let b = self.expr(body, &bcx);
        let wcx = Cx {
            what: What::Weight,
            ..bcx.clone()
        };
        let w = match weight {
            Some(e) => self.expr(
                e,
                &Cx {
                    integral: None,
                    ..wcx
                },
            ),
            None => self.g.constant(1.0),
        };
        let gcx = Cx {
            what: What::Gate,
            truth: true,
            integral: None,
            ..bcx.clone()
        };
        let gt = gate.map(|e| self.condition(e, &gcx));
        if self.diags.len() > n0 {
            return None;
        }
        self.check_jet_order(b, body.span);
        if slices {
            let space = integral.expect("slices terms have a grid coordinate");
            if self.depends_outside_integral(b, space) {
                self.err(
                    Diagnostic::error(body.span, format!("outside `integral(..., {})`, this term may not depend on {} or on the network", self.coords[space].name, self.coords[space].name))
                        .label("evaluated once per sampled time")
                        .help("integrate the field over the grid, e.g. `(integral(h, x) - M0)^2`"),
                );
                return None;
            }
            for (e, id) in [(weight, w)].into_iter().chain([(gate, gt.unwrap_or(w))]) {
                if let Some(e) = e
                    && self
                        .g
                        .any(id, |n| matches!(n, Node::Coord(c) if *c as usize == space))
                {
                    self.err(
                        Diagnostic::error(
                            e.span,
                            format!(
                                "this weight/condition may not depend on {}",
                                self.coords[space].name
                            ),
                        )
                        .label("the term is evaluated once per sampled time"),
                    );
                    return None;
                }
            }
        }
        Some(LossTerm {
            name: name.text.clone(),
            points: ps?,
            gate: gt,
            weight: w,
            body: b,
            causal: None,
            span,
        })
    }

    fn depends_outside_integral(&self, root: Id, space: usize) -> bool {
        let mut stack = vec![root];
        let mut seen = std::collections::HashSet::new();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            match self.g.node(id) {
                Node::Integral(..) => {}
                Node::Coord(c) if c as usize == space => return true,
                Node::Leaf(l) if l.site == 0 => return true,
                _ => stack.extend(self.g.children(id)),
            }
        }
        false
    }

    fn check_jet_order(&mut self, id: Id, span: Span) {
        if let Some(l) = self
            .g
            .leaves(&[id])
            .into_iter()
            .find(|l| l.deriv.order() > 2)
        {
            let leaf = crate::expr::print::leaf_name(&self.g, l);
            self.err(
                Diagnostic::error(
                    span,
                    format!("needs the derivative {leaf} of order {}", l.deriv.order()),
                )
                .label("the engine computes network derivatives up to order 2")
                .help("rewrite the equation as a first- or second-order system"),
            );
        }
    }

    // ---------------------------------------------------------------- schedule --------------

    fn phases(&mut self, ps: &[ast::Phase], span: Span) -> Vec<Phase> {
        if ps.is_empty() {
            self.err(
                Diagnostic::error(span, "the train block has no phases")
                    .label("add `phase name: adam(steps = ..., lr = ...)`"),
            );
        }
        let (t_lo, t_hi) = match self.time {
            Some(t) => (self.coords[t].lo, self.coords[t].hi),
            None => (0.0, 0.0),
        };
        let mut seen = vec![];
        let mut out = vec![];
        for p in ps {
            self.unique_in(&mut seen, &p.name, "phase");
            let mut optimizer = None;
            // An optimiser that was given but is wrong has been reported already.
            let mut optimizer_given = false;
            let mut window: Option<(f64, Span)> = None;
            // The windows, the list's span and each window's span.
            let mut windows: Option<(Vec<f64>, Span, Vec<Span>)> = None;
            let mut split: Option<(Vec<u64>, Span)> = None;
            let mut losses: Option<Vec<usize>> = None;
            let mut resample = true;
            let mut warmup: Option<(u64, Span)> = None;
            let mut ramp: Option<(u64, Span)> = None;
            let mut balance: Option<(Balance, Span)> = None;
            for e in &p.entries {
                match (&e.key, &e.value) {
                    (None, SValue::Object(o)) => {
                        if optimizer.is_some() {
                            self.err(
                                Diagnostic::error(o.span, "a phase has one optimiser")
                                    .label("second optimiser"),
                            );
                        } else {
                            optimizer_given = true;
                            optimizer = self.optimizer(o);
                        }
                    }
                    (None, v) => {
                        self.err(Diagnostic::error(v.span(), "expected an optimiser (`adam(...)`, `lbfgs(...)`) or `name = value`").label("not a phase entry"));
                    }
                    (Some(k), v) => match k.text.as_str() {
                        "window" => {
                            if let Some(w) = self.svalue_number(v, "the window") {
                                window = Some((w, v.span()));
                            }
                        }
                        "windows" => {
                            if let Some(ws) = self.number_list(v, "curriculum windows") {
                                let at = item_spans(v, ws.len());
                                windows = Some((ws, v.span(), at));
                            }
                        }
                        "split" => {
                            if let Some(ws) = self.count_list(v, "steps per stage") {
                                split =
                                    Some((ws.into_iter().map(|s| s as u64).collect(), v.span()));
                            }
                        }
                        "losses" => {
                            if let Some(ns) = self.name_list(v, "a loss term") {
                                let mut idx = vec![];
                                for n in ns {
                                    match self.losses_names.iter().position(|l| *l == n.text) {
                                        Some(i) => idx.push(i),
                                        None => {
                                            let mut d = Diagnostic::error(
                                                n.span,
                                                format!("no loss term named `{}`", n.text),
                                            )
                                            .label("not a loss term");
                                            if let Some(s) = suggest(
                                                &n.text,
                                                self.losses_names.iter().map(String::as_str),
                                            ) {
                                                d = d.help(format!("did you mean `{s}`?"));
                                            }
                                            self.err(d);
                                        }
                                    }
                                }
                                losses = Some(idx);
                            }
                        }
                        "batch" => {
                            if let Some(w) = self.word(v, &["resample", "fixed"]) {
                                resample = w == "resample";
                            }
                        }
                        "warmup" => warmup = self.step_count(v, "the warm-up"),
                        "ramp" => ramp = self.step_count(v, "the window ramp"),
                        "balance" => balance = self.balance(v),
                        _ => self.unknown_key(
                            k,
                            "a phase",
                            &[
                                "window", "windows", "split", "losses", "batch", "warmup", "ramp",
                                "balance",
                            ],
                        ),
                    },
                }
            }
            let Some(optimizer) = optimizer else {
                if optimizer_given {
                    continue;
                }
                self.err(
                    Diagnostic::error(
                        p.name.span,
                        format!("phase `{}` has no optimiser", p.name.text),
                    )
                    .label("add adam(steps = ..., lr = ...) or lbfgs(max_iter = ...)"),
                );
                continue;
            };
            let in_range = |w: f64| w >= t_lo && w <= t_hi;
            let windows = match (window, windows) {
                (Some(_), Some((_, sp, _))) => {
                    self.err(
                        Diagnostic::error(sp, "give either `window` or `windows`, not both")
                            .label("second window setting"),
                    );
                    continue;
                }
                (Some((w, sp)), None) => {
                    if !in_range(w) {
                        self.err(
                            Diagnostic::error(
                                sp,
                                format!("window {w} is outside the time domain [{t_lo}, {t_hi}]"),
                            )
                            .label("out of range"),
                        );
                    }
                    Windows::Fixed(w)
                }
                (None, None) => Windows::Fixed(t_hi),
                (None, Some((ws, sp, at))) => {
                    let Optimizer::Adam { steps, .. } = optimizer else {
                        self.err(
                            Diagnostic::error(
                                sp,
                                "L-BFGS runs on one fixed batch: give it one `window`",
                            )
                            .label("a curriculum needs Adam"),
                        );
                        continue;
                    };
                    if ws.is_empty() {
                        self.err(Diagnostic::error(sp, "empty list of windows").label("no stages"));
                        continue;
                    }
                    if let Some(i) = ws.iter().position(|w| !in_range(*w)) {
                        self.err(
                            Diagnostic::error(
                                at[i],
                                format!(
                                    "window {} is outside the time domain [{t_lo}, {t_hi}]",
                                    ws[i]
                                ),
                            )
                            .label("out of range"),
                        );
                    }
                    if let Some(i) = (1..ws.len()).find(|&i| ws[i] <= ws[i - 1]) {
                        self.err(
                            Diagnostic::error(at[i], "curriculum windows must increase")
                                .label(format!("{} is not above the window before it, {}", ws[i], ws[i - 1]))
                                .help("each stage widens the time window: list the windows in increasing order"),
                        );
                    }
                    let per = match split {
                        Some((s, ssp)) => {
                            if s.len() != ws.len() || s.iter().sum::<u64>() != steps {
                                self.err(
                                    Diagnostic::error(ssp, format!("the split must give one step count per window ({}) summing to the phase's {steps} steps", ws.len()))
                                        .label(format!("{} counts summing to {}", s.len(), s.iter().sum::<u64>())),
                                );
                                continue;
                            }
                            s
                        }
                        None => {
                            // Equal split; any remainder goes to the earliest stages.
                            let n = ws.len() as u64;
                            (0..n)
                                .map(|i| steps / n + u64::from(i < steps % n))
                                .collect()
                        }
                    };
                    if per.contains(&0) {
                        self.err(
                            Diagnostic::error(sp, "a curriculum stage would get 0 steps")
                                .label(format!("{steps} steps over {} stages", ws.len())),
                        );
                        continue;
                    }
                    Windows::Stages(ws.into_iter().zip(per).collect())
                }
            };
            if matches!(optimizer, Optimizer::Lbfgs { .. })
                && resample
                && p.entries
                    .iter()
                    .any(|e| e.key.as_ref().is_some_and(|k| k.text == "batch"))
            {
                self.err(
                    Diagnostic::error(p.name.span, "L-BFGS needs one fixed batch")
                        .label("batch = resample is not possible here"),
                );
            }
            if let (Optimizer::Lbfgs { .. }, Some((n, sp))) = (&optimizer, warmup)
                && n > 0
            {
                self.err(
                    Diagnostic::error(sp, "L-BFGS has no learning-rate schedule to warm up")
                        .label("only Adam phases take `warmup`"),
                );
            }
            if let (Optimizer::Lbfgs { .. }, Some((_, sp))) = (&optimizer, balance) {
                self.err(
                    Diagnostic::error(sp, "L-BFGS keeps its term weights fixed")
                        .label("only Adam phases take `balance`")
                        .help(
                            "the weights an Adam phase balanced carry over to the phases after it",
                        ),
                );
            }
            if let (Windows::Fixed(_), Some((n, sp))) = (&windows, ramp)
                && n > 0
            {
                self.err(
                    Diagnostic::error(sp, "a window ramp needs `windows = [...]`")
                        .label("one window: nothing to ramp between")
                        .help(
                            "the ramp widens the window gradually from one stage's to the next's",
                        ),
                );
            }
            let resample = resample && !matches!(optimizer, Optimizer::Lbfgs { .. });
            let losses = losses.unwrap_or_else(|| (0..self.losses_names.len()).collect());
            out.push(Phase {
                name: p.name.text.clone(),
                optimizer,
                windows,
                losses,
                resample,
                warmup: warmup.map_or(0, |w| w.0),
                ramp: ramp.map_or(0, |w| w.0),
                balance: balance.map(|b| b.0),
                span: p.span,
            });
        }
        out
    }

    fn optimizer(&mut self, o: &Object) -> Option<Optimizer> {
        // The known settings given, and the ones a misspelt key was taken for: a missing
        // `steps` is not reported again when `setps` was already suggested to be it.
        let mut suggested: Vec<String> = vec![];
        let mut get = |this: &mut Self, keys: &[&str]| -> Vec<(String, SValue)> {
            let mut out = vec![];
            for a in &o.args {
                match &a.key {
                    Some(k) if keys.contains(&k.text.as_str()) => {
                        out.push((k.text.clone(), a.value.clone()))
                    }
                    Some(k) => suggested.extend(this.unknown_key_suggesting(k, &o.name.text, keys)),
                    None => {
                        this.err(
                            Diagnostic::error(a.value.span(), "expected `name = value`")
                                .label(format!("{} settings are named", o.name.text)),
                        );
                    }
                }
            }
            out
        };
        match o.name.text.as_str() {
            "adam" => {
                let args = get(self, &["steps", "lr", "clip"]);
                let mut steps = None;
                let mut lr = LrSchedule::Constant(1e-3);
                let mut clip = None;
                for (k, v) in &args {
                    match k.as_str() {
                        "steps" => steps = self.svalue_count(v, "Adam steps"),
                        "clip" => {
                            let c = self.svalue_number(v, "the clipping norm")?;
                            if !(c > 0.0 && c.is_finite()) {
                                self.err(
                                    Diagnostic::error(
                                        v.span(),
                                        "the clipping norm must be a positive number",
                                    )
                                    .label("not a positive norm"),
                                );
                                return None;
                            }
                            clip = Some(c);
                        }
                        _ => lr = self.lr(v)?,
                    }
                }
                let Some(steps) = steps else {
                    if !args.iter().any(|(k, _)| k == "steps")
                        && !suggested.iter().any(|k| k == "steps")
                    {
                        self.err(
                            Diagnostic::error(o.span, "adam(...) needs `steps`")
                                .label("how many steps?"),
                        );
                    }
                    return None;
                };
                Some(Optimizer::Adam { steps, lr, clip })
            }
            "lbfgs" => {
                let args = get(
                    self,
                    &[
                        "max_iter",
                        "history",
                        "line_search",
                        "tolerance_grad",
                        "tolerance_change",
                        "lr",
                    ],
                );
                let (mut max_iter, mut history, mut strong_wolfe) = (None, 50usize, true);
                let (mut tolerance_grad, mut tolerance_change, mut lr) = (1e-7, 1e-9, 1.0);
                for (k, v) in &args {
                    match k.as_str() {
                        "max_iter" => max_iter = self.svalue_count(v, "L-BFGS iterations"),
                        "history" => history = self.svalue_count(v, "the L-BFGS history")? as usize,
                        "line_search" => {
                            strong_wolfe =
                                self.word(v, &["strong_wolfe", "none"])? == "strong_wolfe"
                        }
                        "tolerance_grad" => {
                            tolerance_grad = self.svalue_number(v, "a tolerance")?
                        }
                        "tolerance_change" => {
                            tolerance_change = self.svalue_number(v, "a tolerance")?
                        }
                        _ => lr = self.svalue_number(v, "a step length")?,
                    }
                }
                let Some(max_iter) = max_iter else {
                    if !args.iter().any(|(k, _)| k == "max_iter")
                        && !suggested.iter().any(|k| k == "max_iter")
                    {
                        self.err(
                            Diagnostic::error(o.span, "lbfgs(...) needs `max_iter`")
                                .label("how many iterations?"),
                        );
                    }
                    return None;
                };
                Some(Optimizer::Lbfgs {
                    max_iter,
                    history,
                    strong_wolfe,
                    tolerance_grad,
                    tolerance_change,
                    lr,
                })
            }
            other => {
                let mut d = Diagnostic::error(o.name.span, format!("unknown optimiser `{other}`"))
                    .label("expected adam(...) or lbfgs(...)");
                if let Some(s) = suggest(other, ["adam", "lbfgs"]) {
                    d = d.help(format!("did you mean `{s}`?"));
                }
                self.err(d);
                None
            }
        }
    }

    fn lr(&mut self, v: &SValue) -> Option<LrSchedule> {
        let cosine_args: Option<Vec<&Expr>> = match v {
            SValue::Expr(Expr {
                kind: ExprKind::Call(f, args),
                ..
            }) if f.text == "cosine" => Some(args.iter().collect()),
            SValue::Object(o) if o.name.text == "cosine" => o
                .args
                .iter()
                .map(|a| match (&a.key, &a.value) {
                    (_, SValue::Expr(e)) => Some(e),
                    _ => None,
                })
                .collect(),
            _ => None,
        };
        match cosine_args {
            Some(args) if args.len() == 2 => {
                let from = self.setting_number(args[0], "the initial learning rate")?;
                let to = self.setting_number(args[1], "the final learning rate")?;
                Some(LrSchedule::Cosine { from, to })
            }
            Some(_) => {
                self.err(
                    Diagnostic::error(
                        v.span(),
                        "cosine(...) takes the initial and the final learning rate",
                    )
                    .label("e.g. cosine(1e-3, 0)"),
                );
                None
            }
            None => {
                let lr = self.svalue_number(v, "the learning rate")?;
                if lr <= 0.0 {
                    self.err(
                        Diagnostic::error(v.span(), "the learning rate must be positive")
                            .label(format!("{lr}")),
                    );
                    return None;
                }
                Some(LrSchedule::Constant(lr))
            }
        }
    }

    // ---------------------------------------------------------------- evaluation ------------

    /// `reference = savage_hutter(bed_angle = zeta, initial_height = h0, earth_pressure = k_of,
    /// friction_angle = delta, aspect_ratio = eps, friction = coulomb, cells = 2200)`: which
    /// names of the spec play which role in the finite-volume reference solver. Function roles
    /// name one-argument functions; they are lowered with a placeholder argument.
    fn reference(&mut self, o: &Object) -> Option<Reference> {
        if o.name.text != "savage_hutter" {
            self.err(
                Diagnostic::error(
                    o.name.span,
                    format!("unknown reference solver `{}`", o.name.text),
                )
                .label("expected savage_hutter(...)"),
            );
            return None;
        }
        const KEYS: &[&str] = &[
            "bed_angle",
            "initial_height",
            "initial_velocity",
            "earth_pressure",
            "friction_angle",
            "aspect_ratio",
            "friction",
            "cells",
            "cfl",
        ];
        let arg_name = "#reference-argument";
        let arg = self.g.input(arg_name);
        let arg_index = self
            .g
            .input_names
            .iter()
            .position(|n| n == arg_name)
            .expect("just added") as u32;
        let (mut bed, mut h0, mut u0, mut k) = (None, None, None, None);
        let (mut delta, mut eps, mut friction, mut cells, mut cfl) =
            (None, None, ReferenceFriction::Coulomb, 2200usize, None);
        for a in &o.args {
            let Some(key) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `role = name`")
                        .label("reference settings are named"),
                );
                continue;
            };
            match key.text.as_str() {
                "bed_angle" | "initial_height" | "initial_velocity" | "earth_pressure" => {
                    let SValue::Expr(Expr {
                        kind: ExprKind::Name(f),
                        ..
                    }) = &a.value
                    else {
                        self.err(
                            Diagnostic::error(
                                a.value.span(),
                                "expected the name of a one-argument function",
                            )
                            .label("e.g. zeta"),
                        );
                        continue;
                    };
                    match self.symbols.get(&f.text).copied() {
                        Some((Symbol::Function(ps, _), _)) if ps.len() == 1 => {}
                        _ => {
                            self.err(
                                Diagnostic::error(
                                    f.span,
                                    format!("`{}` is not a function of one argument", f.text),
                                )
                                .label(format!("{} needs f(x)", key.text))
                                .help("define it as e.g. `zeta(x) = ...` and name it here"),
                            );
                            continue;
                        }
                    }
                    let placeholder = Expr {
                        kind: ExprKind::Name(Name {
                            text: arg_name.into(),
                            span: f.span,
                        }),
                        span: f.span,
                    };
                    let locals = [(arg_name.to_string(), arg)];
                    let cx = Cx {
                        what: What::Function,
                        locals: &locals,
                        columns: None,
                        own_points: false,
                        truth: false,
                        integral: None,
                    };
                    let id = self.call(f, std::slice::from_ref(&placeholder), f.span, &cx);
                    match key.text.as_str() {
                        "bed_angle" => bed = Some(id),
                        "initial_height" => h0 = Some(id),
                        "initial_velocity" => u0 = Some(id),
                        _ => k = Some(id),
                    }
                }
                "friction_angle" => delta = self.svalue_number(&a.value, "the friction angle"),
                "aspect_ratio" => eps = self.svalue_number(&a.value, "the aspect ratio"),
                "friction" => {
                    if let Some(w) = self.word(&a.value, &["coulomb", "as_printed"]) {
                        friction = if w == "coulomb" {
                            ReferenceFriction::Coulomb
                        } else {
                            ReferenceFriction::AsPrinted
                        };
                    }
                }
                "cells" => {
                    cells = self
                        .svalue_count(&a.value, "the number of cells")
                        .unwrap_or(2200) as usize
                }
                "cfl" => cfl = self.svalue_number(&a.value, "the CFL number"),
                _ => self.unknown_key(key, "savage_hutter", KEYS),
            }
        }
        let missing: Vec<&str> = [
            ("bed_angle", bed.is_some()),
            ("initial_height", h0.is_some()),
            ("earth_pressure", k.is_some()),
            ("friction_angle", delta.is_some()),
            ("aspect_ratio", eps.is_some()),
        ]
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(n, _)| *n)
        .collect();
        if !missing.is_empty() {
            self.err(
                Diagnostic::error(
                    o.span,
                    format!("the reference solver needs {}", missing.join(", ")),
                )
                .label("incomplete"),
            );
            return None;
        }
        Some(Reference {
            bed_angle: bed?,
            initial_height: h0?,
            initial_velocity: u0,
            earth_pressure: k?,
            argument: arg_index,
            friction_angle: delta?,
            aspect_ratio: eps?,
            friction,
            cells,
            cfl,
            span: o.span,
        })
    }

    fn evaluation(&mut self, settings: &[ast::Arg]) -> Evaluation {
        let mut ev = Evaluation {
            edge_field: None,
            edge_field_name: String::new(),
            threshold: 0.0,
            grid: 0,
            holdout: None,
            snapshots: vec![],
            reference: None,
        };
        for a in settings {
            let Some(k) = &a.key else { continue };
            match (k.text.as_str(), &a.value) {
                ("edges", SValue::Object(o)) if o.name.text == "edges" => {
                    for arg in &o.args {
                        match (&arg.key, &arg.value) {
                            (
                                None,
                                SValue::Expr(Expr {
                                    kind: ExprKind::Name(n),
                                    ..
                                }),
                            ) => {
                                let cx = Cx::new(What::Body);
                                let id = self.name(n, &cx);
                                // The evaluation samples the field with the engine, too.
                                self.check_jet_order(id, n.span);
                                ev.edge_field = Some(id);
                                ev.edge_field_name = n.text.clone();
                            }
                            (Some(k), v) if k.text == "threshold" => {
                                ev.threshold =
                                    self.svalue_number(v, "the edge threshold").unwrap_or(0.0)
                            }
                            (Some(k), v) if k.text == "grid" => {
                                ev.grid =
                                    self.svalue_count(v, "the edge grid").unwrap_or(0) as usize
                            }
                            (Some(k), _) => self.unknown_key(k, "edges", &["threshold", "grid"]),
                            (None, v) => {
                                self.err(
                                    Diagnostic::error(v.span(), "expected the name of a field")
                                        .label("e.g. edges(h, threshold = 0.025, grid = 1200)"),
                                );
                            }
                        }
                    }
                }
                ("edges", v) => {
                    self.err(
                        Diagnostic::error(
                            v.span(),
                            "expected edges(field, threshold = ..., grid = ...)",
                        )
                        .label("not an edges setting"),
                    );
                }
                ("holdout", SValue::Object(o)) if o.name.text == "rows" => {
                    ev.holdout = self.rows(o)
                }
                ("holdout", v) => {
                    self.err(
                        Diagnostic::error(v.span(), "expected rows(data, column = [...])")
                            .label("not a row selection"),
                    );
                }
                ("snapshots", v) => {
                    ev.snapshots = self.number_list(v, "snapshot times").unwrap_or_default()
                }
                ("reference", SValue::Object(o)) => ev.reference = self.reference(o),
                ("reference", v) => {
                    self.err(
                        Diagnostic::error(v.span(), "expected savage_hutter(bed_angle = ..., ...)")
                            .label("not a reference solver"),
                    );
                }
                _ => self.unknown_key(
                    k,
                    "evaluate",
                    &["edges", "holdout", "snapshots", "reference"],
                ),
            }
        }
        ev
    }
}

/// "1 argument", "2 arguments".
fn arguments(n: usize) -> String {
    format!("{n} argument{}", if n == 1 { "" } else { "s" })
}

/// The span of each of the `n` values of a list setting (the whole value's span when it is
/// not written as a list).
fn item_spans(v: &SValue, n: usize) -> Vec<Span> {
    match v {
        SValue::List(items, _) if items.len() == n => items.iter().map(SValue::span).collect(),
        v => vec![v.span(); n],
    }
}

/// "the values of t in obs.csv are: 0, 0.5, 1", for a row selection that matched nothing.
fn column_values(t: &Table, col: usize, name: &str, path: &str) -> String {
    const SHOWN: usize = 12;
    let mut distinct: Vec<f64> = vec![];
    for r in &t.rows {
        if !distinct.contains(&r[col]) {
            distinct.push(r[col]);
        }
    }
    if distinct.is_empty() {
        return format!("{path} has no rows");
    }
    let shown: Vec<String> = distinct.iter().take(SHOWN).map(f64::to_string).collect();
    let more = if distinct.len() > SHOWN {
        format!(", ... ({} values in all)", distinct.len())
    } else {
        String::new()
    };
    format!(
        "the values of {name} in {path} are: {}{more}",
        shown.join(", ")
    )
}

/// Every call in an expression, in source order.
fn calls_in<'e>(e: &'e Expr, out: &mut Vec<&'e Name>) {
    match &e.kind {
        ExprKind::Num(_) | ExprKind::Name(_) => {}
        ExprKind::Call(f, args) => {
            out.push(f);
            for a in args {
                calls_in(a, out);
            }
        }
        ExprKind::Unit(a, ..) | ExprKind::Neg(a) | ExprKind::Not(a) | ExprKind::Indicator(a) => {
            calls_in(a, out)
        }
        ExprKind::Bin(_, a, b) => {
            calls_in(a, out);
            calls_in(b, out);
        }
    }
}

fn once_only(what: &str, span: Span, first: Span) -> Diagnostic {
    Diagnostic::error(span, format!("a spec has one `{what}` block"))
        .label("second one")
        .note(first, "the first one")
}

fn names_of(ps: &[Name]) -> String {
    ps.iter()
        .map(|p| p.text.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
