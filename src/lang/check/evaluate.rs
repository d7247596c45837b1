//! The evaluate block: the field whose edges are tracked, held-out rows, snapshot times, and
//! the reference solver the spec names.
//!
//! A reference solver is decoded only as far as the spec's own names go ([`SolverCall`]):
//! which roles a solver has and what they mean is the solver's room's business
//! (`fv::from_spec`), so `spec` names no PDE. The loader that the commands use (`crate::load`)
//! runs that room's decoder after these checks, so a bad role is still a located diagnostic
//! on every path that loads a spec.

use std::ops::ControlFlow;

use super::settings::{Block, Entry, Key, Kind, Positional};
use super::{Checker, Cx, Symbol, What};
use crate::expr::Id;
use crate::expr::print::fmt_num;
use crate::lang::ast::{self, Expr, ExprKind, Name, Object, SValue, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::{Evaluation, SolverArg, SolverCall, SolverValue, Truth};

/// The evaluate block; its settings always have a key (the grammar says so).
const EVALUATE: Block = Block::new(
    "evaluate",
    &[
        Key::new("edges", Kind::Custom),
        Key::new("holdout", Kind::Custom),
        Key::new("snapshots", Kind::Numbers("snapshot times")),
        Key::new("reference", Kind::Custom),
        Key::new("truth", Kind::Custom),
        Key::new("samples", Kind::Count("the points per coordinate")),
    ],
    Positional::Ignored,
);

/// Points per space coordinate where fields meet their truth, unless `samples` says.
pub(crate) const DEFAULT_SAMPLES: usize = 101;

/// Most comparison points per time (`samples` to the power of the space coordinates).
const MAX_TRUTH_POINTS: u64 = 1_000_000;

/// Most points of the edge grid (each evaluated at every time the evaluation asks).
const MAX_EDGE_GRID: usize = 10_000_000;

/// `edges(field, threshold = ..., grid = ...)`: the field is the one value without a key.
const EDGES: Block = Block::new(
    "edges",
    &[
        Key::new("threshold", Kind::Number("the edge threshold")),
        Key::new("grid", Kind::Count("the edge grid")),
    ],
    Positional::Custom,
);

/// The name of the placeholder argument the reference's function roles are lowered with.
const REFERENCE_ARGUMENT: &str = "#reference-argument";

impl Checker<'_> {
    pub(super) fn evaluation(&mut self, settings: &[ast::Arg]) -> Evaluation {
        let mut ev = Evaluation {
            edge_field: None,
            edge_field_name: String::new(),
            threshold: 0.0,
            grid: 0,
            holdout: None,
            snapshots: vec![],
            truth: vec![],
            truth_table: None,
            samples: DEFAULT_SAMPLES,
            reference: None,
        };
        let s = self.settings_with(&EVALUATE, settings, |this, entry| {
            let Entry::Key(k, v) = entry else {
                unreachable!("evaluate's keyless values are ignored by the decoder")
            };
            match (k.text.as_str(), v) {
                ("edges", SValue::Object(o)) if o.name.text == "edges" => this.edges(o, &mut ev),
                ("edges", v) => {
                    this.err(
                        Diagnostic::error(
                            v.span(),
                            "expected edges(field, threshold = ..., grid = ...)",
                        )
                        .label("not an edges setting"),
                    );
                }
                ("holdout", SValue::Object(o)) if o.name.text == "rows" => {
                    ev.holdout = this.rows(o)
                }
                ("holdout", v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected rows(data, column = [...])")
                            .label("not a row selection"),
                    );
                }
                ("reference", SValue::Object(o)) => ev.reference = this.reference(o),
                ("truth", SValue::Object(o)) if o.name.text == "exact" => {
                    ev.truth = this.truth(o);
                    ev.truth_table = None;
                }
                ("truth", SValue::Object(o)) if o.name.text == "csv" => {
                    ev.truth_table = this.truth_table(o);
                    ev.truth = vec![];
                }
                ("truth", v) => {
                    this.err(
                        Diagnostic::error(
                            v.span(),
                            "expected exact(field = expression, ...) or csv(\"file\")",
                        )
                        .label("not an exact solution")
                        .help("e.g. truth = exact(u = sin(pi * x) * exp(-pi^2 * t))")
                        .help("or a table of true values: truth = csv(\"../data/reference.csv\")"),
                    );
                }
                (_, v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected solver(role = value, ...)")
                            .label("not a reference solver"),
                    );
                }
            }
            ControlFlow::Continue(())
        });
        if s.given("snapshots") {
            ev.snapshots = s.numbers("snapshots").unwrap_or_default();
            if let (Some(t), Some(at)) = (self.time, s.span("snapshots")) {
                let (lo, hi) = (self.coords[t].lo, self.coords[t].hi);
                if let Some(&bad) = ev.snapshots.iter().find(|&&v| !(v >= lo && v <= hi)) {
                    self.err(
                        Diagnostic::error(
                            at,
                            format!(
                                "snapshot time {} is outside the time domain [{}, {}]",
                                fmt_num(bad),
                                fmt_num(lo),
                                fmt_num(hi)
                            ),
                        )
                        .label("the network is only trained within the domain"),
                    );
                }
            }
        }
        if let Some(n) = s.count("samples") {
            ev.samples = n as usize;
        }
        let space = self.coords.len() - usize::from(self.time.is_some());
        if !ev.truth.is_empty()
            && (ev.samples as u64)
                .checked_pow(space as u32)
                .is_none_or(|n| n > MAX_TRUTH_POINTS)
        {
            let at = s.span("samples").unwrap_or(Span { start: 0, end: 0 });
            self.err(
                Diagnostic::error(
                    at,
                    format!("{} samples per coordinate is too many", ev.samples),
                )
                .label(format!("{}^{space} points at each time", ev.samples))
                .help(format!("at most {MAX_TRUTH_POINTS} points per time")),
            );
        }
        ev
    }

    /// `exact(u = sin(pi * x) * exp(-pi^2 * t), ...)`: for each field or network output
    /// named, its exact solution, an expression of the coordinates (no network, no window).
    fn truth(&mut self, o: &Object) -> Vec<Truth> {
        let mut out = vec![];
        for a in &o.args {
            let Some(key) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `field = expression`")
                        .label("name the field this is the solution of"),
                );
                continue;
            };
            let model = self.name(key, &Cx::new(What::Body));
            // The evaluation samples the field with the engine.
            self.check_jet_order(model, key.span);
            // `u = f(x, t)` parses as an object; it is a call of the spec's function `f`.
            let call = match &a.value {
                SValue::Object(o) => o.as_call(),
                _ => None,
            };
            let e = match (&a.value, &call) {
                (SValue::Expr(e), _) | (_, Some(e)) => e,
                _ => {
                    self.err(
                        Diagnostic::error(
                            a.value.span(),
                            "expected an expression of the coordinates",
                        )
                        .label("not an expression"),
                    );
                    continue;
                }
            };
            let exact = self.expr(e, &Cx::new(What::Truth));
            out.push(Truth {
                field: key.text.clone(),
                model,
                exact,
            });
        }
        out
    }

    /// `edges(h, threshold = 0.025, grid = 1200)` into `ev`: the settings it names replace
    /// those of an earlier `edges`.
    fn edges(&mut self, o: &Object, ev: &mut Evaluation) {
        let s = self.settings_with(&EDGES, &o.args, |this, entry| {
            match entry {
                Entry::Positional(SValue::Expr(Expr {
                    kind: ExprKind::Name(n),
                    ..
                })) => {
                    let cx = Cx::new(What::Body);
                    let id = this.name(n, &cx);
                    // The evaluation samples the field with the engine, too.
                    this.check_jet_order(id, n.span);
                    ev.edge_field = Some(id);
                    ev.edge_field_name = n.text.clone();
                }
                Entry::Positional(v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected the name of a field")
                            .label("e.g. edges(h, threshold = 0.025, grid = 1200)"),
                    );
                }
                Entry::Key(..) => unreachable!("edges has no custom keys"),
            }
            ControlFlow::Continue(())
        });
        if s.given("threshold") {
            ev.threshold = s.number("threshold").unwrap_or(0.0);
            if !(ev.threshold > 0.0)
                && let Some(at) = s.span("threshold")
            {
                self.err(
                    Diagnostic::error(at, "the edge threshold must be positive")
                        .label("an edge is where the field first exceeds it")
                        .help("e.g. threshold = 0.025: the edges are the outermost points where the field exceeds 0.025"),
                );
            }
        }
        if s.given("grid") {
            ev.grid = s.count("grid").unwrap_or(0) as usize;
            if !(2..=MAX_EDGE_GRID).contains(&ev.grid)
                && let Some(at) = s.span("grid")
            {
                self.err(
                    Diagnostic::error(
                        at,
                        format!("the edge grid needs 2 to {MAX_EDGE_GRID} points"),
                    )
                    .label(format!("grid = {}", ev.grid))
                    .help("the edges are located to one grid spacing, e.g. grid = 1200"),
                );
            }
        }
    }

    /// `reference = savage_hutter(bed_angle = zeta, initial_height = h0, friction = coulomb,
    /// cells = 2200, ...)`: a solver and its roles, decoded as far as the spec's own names go.
    /// A role's value is a number, a bare word naming nothing, or a function of one argument
    /// (lowered at a placeholder argument); which roles a solver has is its own room's
    /// business (`fv::from_spec`).
    fn reference(&mut self, o: &Object) -> Option<SolverCall> {
        let arg = self.g.input(REFERENCE_ARGUMENT);
        let argument = self
            .g
            .input_names
            .iter()
            .position(|n| n == REFERENCE_ARGUMENT)
            .expect("just added") as u32;
        let mut args = vec![];
        let mut ok = true;
        for a in &o.args {
            let Some(key) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `role = name`")
                        .label("reference settings are named"),
                );
                ok = false;
                continue;
            };
            match self.solver_value(&a.value, arg) {
                Some(value) => args.push(SolverArg {
                    key: key.text.clone(),
                    key_span: key.span,
                    value,
                    value_span: a.value.span(),
                    written_name: match &a.value {
                        SValue::Expr(Expr {
                            kind: ExprKind::Name(n),
                            ..
                        }) => Some(n.text.clone()),
                        _ => None,
                    },
                }),
                None => ok = false,
            }
        }
        let mut functions: Vec<String> = (self.symbols.iter())
            .filter(|(_, (sym, _))| matches!(sym, Symbol::Function(ps, _) if ps.len() == 1))
            .map(|(n, _)| n.clone())
            .collect();
        functions.sort();
        ok.then(|| SolverCall {
            solver: o.name.text.clone(),
            solver_span: o.name.span,
            args,
            functions,
            argument,
            span: o.span,
        })
    }

    /// The value of a solver role: a bare name of a one-argument function is that function
    /// at the placeholder `arg`, a bare name the spec does not define is a word, anything
    /// else must be a constant number.
    fn solver_value(&mut self, v: &SValue, arg: Id) -> Option<SolverValue> {
        let e = match v {
            SValue::Expr(e) => e,
            other => {
                self.err(
                    Diagnostic::error(
                        other.span(),
                        "expected a number, a word or the name of a function",
                    )
                    .label("not a solver setting"),
                );
                return None;
            }
        };
        let ExprKind::Name(f) = &e.kind else {
            return self
                .setting_number(e, "a solver setting")
                .map(SolverValue::Number);
        };
        match self.symbols.get(&f.text).copied() {
            None if !self.is_known_name(&f.text) => Some(SolverValue::Word(f.text.clone())),
            Some((Symbol::Function(ps, _), _)) if ps.len() == 1 => {
                Some(SolverValue::Function(self.lower_at_placeholder(f, arg)))
            }
            Some((Symbol::Param(k), _)) => Some(SolverValue::Param(k)),
            Some((Symbol::Function(..), _)) => {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("`{}` is not a function of one argument", f.text),
                    )
                    .label("a solver's functions take one argument")
                    .help("define it as e.g. `zeta(x) = ...` and name it here"),
                );
                None
            }
            _ => self
                .setting_number(e, "a solver setting")
                .map(SolverValue::Number),
        }
    }

    /// The one-argument function `f` applied to the placeholder input `arg`.
    fn lower_at_placeholder(&mut self, f: &Name, arg: Id) -> Id {
        let placeholder = Expr {
            kind: ExprKind::Name(Name {
                text: REFERENCE_ARGUMENT.into(),
                span: f.span,
            }),
            span: f.span,
        };
        let locals = [(REFERENCE_ARGUMENT.to_string(), arg)];
        let cx = Cx::function(&locals);
        self.call(f, std::slice::from_ref(&placeholder), f.span, &cx)
    }
}
