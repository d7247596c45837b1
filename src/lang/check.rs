//! Name resolution and validation: [`SpecFile`] → [`Model`].
//!
//! Checking and lowering are one pass: each expression is resolved in a context that says
//! which names it may use (a constant may not use coordinates, a residual may not use
//! `window`, ...) and lowered straight into the shared graph. Problems become diagnostics
//! and lowering continues with a placeholder, so one run reports every error in the file.
//! Definitions may appear in any order; they are resolved on first use, and a definition met
//! again while it is being resolved is a cycle.
//!
//! The checker is one struct, [`Checker`], whose methods live in rooms of one concept each
//! (child modules may add `impl Checker` blocks and see its private fields). This file holds
//! the entry points and the order of the passes; the rooms are:
//!
//! - `scope.rs`: declaring names and resolving a name where it is used;
//! - `definitions.rs`: constants, fields and equations lowered on first use, and cycles;
//! - `params.rs`: trainable constants, their bounds, and where they may stand;
//! - `elaborate.rs`: expressions (literals, units, arithmetic, conditions);
//! - `calls.rs`: derivatives, `integral`, built-ins, user functions, fields at coordinates;
//! - `domain.rs`: coordinates, their bounds, and the network;
//! - `values.rs`: values of settings (numbers, counts, lists, words, names);
//! - `settings.rs`: the one decoder of keyword settings (`key = value` blocks);
//! - `datasets.rs`: CSV data sets and row selections;
//! - `points.rs` and `losses.rs`: the point sets and the loss terms;
//! - `options.rs`: term options (causal weights) and a phase's balance;
//! - `adaptive.rs`: the term option of residual-based sampling (`adaptive(...)`);
//! - `schedule.rs` and `optimisers.rs`: the train block's phases and their optimisers;
//! - `guard.rs`: monitors and the train block's guard;
//! - `evaluate.rs`: the evaluate block.
//!
//! The built-in table names are read from `expr::builtins` (`BUILTINS`, `FORMS`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::ast::{self, Expr, Item, Name, Object, Span, SpecFile};
use super::diag::{Diagnostic, Source};
use super::model::*;
use crate::expr::{Graph, Id};

mod adaptive;
mod calls;
mod datasets;
mod definitions;
mod domain;
mod elaborate;
mod evaluate;
mod expansion;
mod guard;
mod losses;
mod optimisers;
mod options;
mod params;
mod points;
mod schedule;
mod scope;
mod settings;
mod truth_table;
mod values;

/// Parses and checks a spec text. `base_dir` is where relative data paths start (the spec
/// file's directory). Returns the model when there are no errors, and every diagnostic
/// (warnings included) either way.
pub(crate) fn check_source(src: &Source, base_dir: &Path) -> (Option<Model>, Vec<Diagnostic>) {
    let file = match super::parse::parse(&src.text) {
        Ok(f) => f,
        Err(d) => return (None, vec![d]),
    };
    check_file(&file, base_dir)
}

/// Reads, parses and checks a spec file.
pub(crate) fn load(path: &Path) -> Result<(Model, Source, Vec<Diagnostic>), LoadError> {
    let text = super::diag::read_text(path)
        .map_err(|e| LoadError::Io(e.describe(&path.display().to_string())))?;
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
    c.diags.extend(c.too_deep.take());
    let has_error = c.diags.iter().any(Diagnostic::is_error);
    (if has_error { None } else { model }, c.diags)
}

#[derive(Clone, Copy)]
enum Symbol<'a> {
    Coord(usize),
    Const(&'a Expr),
    /// A trainable constant, by graph index.
    Param(usize),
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
            Symbol::Param(_) => "a param",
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
    /// An exact solution in the evaluate block: coordinates, no network.
    Truth,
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
            What::Truth => "an exact solution",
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

    /// The body of a user function (or a role function of the evaluate block): its
    /// parameters are the only names beside the globals.
    fn function(locals: &[(String, Id)]) -> Cx<'_> {
        Cx {
            locals,
            ..Cx::new(What::Function)
        }
    }

    fn coords_ok(&self) -> bool {
        matches!(
            self.what,
            What::Field
                | What::Equation
                | What::Body
                | What::Weight
                | What::Gate
                | What::Monitor
                | What::Truth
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
    /// Equations a loss term, monitor or other definition named (for the unused-equation
    /// warning).
    used_equations: Vec<String>,
    /// Inlined function calls by callee and argument ids: a chain of functions that each
    /// call the next twice would otherwise be expanded exponentially often.
    inlined: HashMap<(String, Vec<Id>), Id>,
    /// Functions too large to inline (see `expansion`): reported once, calls poisoned.
    oversized: std::collections::HashSet<String>,
    /// Derivatives of too high an order already reported (once each: a field's is reported
    /// where it is defined, not again at every use).
    reported_jets: std::collections::HashSet<crate::expr::Leaf>,
    /// Current recursion depth of [`Checker::expr`], and the error for exceeding it. It is
    /// kept apart from `diags` until the end: it is found while a function is inlined, where
    /// the errors found again are dropped as duplicates, and it is not one of them.
    depth: usize,
    too_deep: Option<Diagnostic>,
    /// Placeholders handed out so far, see [`Checker::poison`].
    poisons: usize,
    /// Whether the limit of evaluation sites was reported (once is enough).
    sites_exhausted: bool,
}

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
            used_equations: vec![],
            inlined: HashMap::new(),
            oversized: Default::default(),
            reported_jets: Default::default(),
            depth: 0,
            too_deep: None,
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

    /// The passes, in order: the once-only blocks, the domain and the network's names (which
    /// make the graph's coordinates and outputs), every declaration (so use may precede
    /// definition), the definitions in source order, the network, the loss terms, then the
    /// monitors, the schedule, the guard and the evaluation, which refer to the terms.
    fn run(&mut self) -> Option<Model> {
        let blocks = self.blocks();
        let Some((coord_decls, domain_span)) = blocks.domain else {
            self.err(
                Diagnostic::error(Span::default(), "the spec has no `domain`")
                    .label("no `domain` item in this file")
                    .help("e.g. `domain x in [0, 22], time t in [0, 14]`"),
            );
            return None;
        };
        self.domain(coord_decls, domain_span);

        let n_coords = self.coords.len();
        if let Some((inputs, outputs, _, span)) = blocks.network {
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

        self.declarations();
        let params = self.params();
        let functions = self.function_defs();
        self.function_cycles(&functions);
        self.function_sizes(&functions);
        self.domain_bounds(coord_decls);
        let defs = self.definitions();
        let net = blocks
            .network
            .and_then(|(inputs, _, arch, _)| self.network_arch(inputs, arch));
        let losses = self.loss_terms(domain_span);

        let monitors = self.monitors();
        let phases = match blocks.train {
            Some((ps, _, span)) => self.phases(ps, span),
            None => vec![],
        };
        let guard = match blocks.train {
            Some((_, gs, _)) => self.guard(gs, &monitors, &phases),
            None => None,
        };
        let evaluation = self.evaluation(blocks.evaluate.map(|(s, _)| s).unwrap_or(&[]));
        self.missing_outputs_help();
        self.unused_equations(&defs.equations);
        self.untrained_terms(&losses, &phases);
        self.unused_outputs(&losses);

        let network = net?;
        Some(Model {
            graph: std::mem::take(&mut self.g),
            coords: self.coords.clone(),
            time: self.time,
            constants: defs.constants,
            params,
            functions: defs.functions,
            network,
            fields: defs.fields,
            equations: defs.equations,
            datasets: std::mem::take(&mut self.datasets),
            losses,
            phases,
            monitors,
            guard,
            evaluation,
        })
    }

    /// A warning for each equation nothing names: it is checked, but never trained.
    fn unused_equations(&mut self, equations: &[crate::lang::model::Equation]) {
        for e in equations {
            if !self.used_equations.contains(&e.name) {
                self.diags.push(
                    Diagnostic::warning(e.span, format!("no loss term uses equation `{}`", e.name))
                        .label("never trained")
                        .help(format!(
                            "a loss term names it to train it, e.g. `loss pde on interior(1000): {}^2`",
                            e.name
                        )),
                );
            }
        }
    }

    /// A warning for each loss term no phase trains (its value would be printed, but it never
    /// moves the network).
    fn untrained_terms(&mut self, losses: &[crate::lang::model::LossTerm], phases: &[Phase]) {
        // Past an error a phase's list may be partial (a misspelt name): only judge a spec
        // that checks.
        if phases.is_empty() || self.diags.iter().any(Diagnostic::is_error) {
            return;
        }
        for (k, term) in losses.iter().enumerate() {
            if phases.iter().any(|p| p.losses.contains(&k)) {
                continue;
            }
            let span = (self.file.items.iter())
                .find_map(|it| match it {
                    Item::Loss { name, .. } if name.text == term.name => Some(name.span),
                    _ => None,
                })
                .unwrap_or(term.span);
            let listed: Vec<&str> = phases.iter().map(|p| p.name.as_str()).collect();
            self.diags.push(
                Diagnostic::warning(span, format!("no phase trains loss term `{}`", term.name))
                    .label("never trained")
                    .help(format!(
                        "add `{}` to a phase's `losses = [...]` (phases: {}); a phase without `losses` trains every term",
                        term.name,
                        listed.join(", ")
                    )),
            );
        }
    }

    /// A warning for each network output no loss term reaches (through fields and
    /// equations): nothing trains it, so whatever it predicts is the initial network's.
    fn unused_outputs(&mut self, losses: &[crate::lang::model::LossTerm]) {
        let Some(outputs) = self.file.items.iter().find_map(|it| match it {
            Item::Network { outputs, .. } => Some(outputs),
            _ => None,
        }) else {
            return;
        };
        // Past an error the terms may be partial: only a spec that checks is judged.
        if self.diags.iter().any(Diagnostic::is_error) {
            return;
        }
        let roots: Vec<Id> = (losses.iter())
            .flat_map(|t| [t.body, t.weight].into_iter().chain(t.gate))
            .collect();
        let used: std::collections::HashSet<usize> = self
            .g
            .leaves(&roots)
            .iter()
            .map(|l| l.output as usize)
            .collect();
        for (k, name) in outputs.iter().enumerate() {
            if !used.contains(&k) && !losses.is_empty() {
                self.diags.push(
                    Diagnostic::warning(name.span, format!("no loss term uses network output `{}`", name.text))
                        .label("never trained")
                        .help("use it in a loss term (directly, or through a field or equation), or drop it from the network's outputs"),
                );
            }
        }
    }

    /// The blocks a spec has at most one of; a second one is reported.
    fn blocks(&mut self) -> Blocks<'a> {
        let mut b = Blocks::default();
        for item in &self.file.items {
            match item {
                Item::Domain { coords, span } => match b.domain {
                    Some((_, first)) => self.err(once_only("domain", *span, first)),
                    None => b.domain = Some((coords, *span)),
                },
                Item::Network {
                    inputs,
                    outputs,
                    arch,
                    span,
                } => match b.network {
                    Some((.., first)) => self.err(once_only("network", *span, first)),
                    None => b.network = Some((inputs, outputs, arch, *span)),
                },
                Item::Train {
                    phases,
                    guards,
                    span,
                } => match b.train {
                    Some((.., first)) => self.err(once_only("train", *span, first)),
                    None => b.train = Some((phases, guards, *span)),
                },
                Item::Evaluate { settings, span } => match b.evaluate {
                    Some((_, first)) => self.err(once_only("evaluate", *span, first)),
                    None => b.evaluate = Some((settings, *span)),
                },
                _ => {}
            }
        }
        b
    }
}

/// The blocks of a spec that it has at most one of, with their spans.
#[derive(Default)]
struct Blocks<'a> {
    domain: Option<(&'a [ast::CoordDecl], Span)>,
    network: Option<(&'a [Name], &'a [Name], &'a Object, Span)>,
    train: Option<(&'a [ast::Phase], &'a [ast::Guard], Span)>,
    evaluate: Option<(&'a [ast::Arg], Span)>,
}

fn once_only(what: &str, span: Span, first: Span) -> Diagnostic {
    Diagnostic::error(span, format!("a spec has one `{what}` block"))
        .label("second one")
        .note(first, "the first one")
}
