//! How terms are weighted beyond their `weight` expression: options of a loss term written
//! after its weight (`, causal(slabs = 16, eps = 1)`; `adaptive(...)` is read in `adaptive.rs`)
//! and a phase's adaptive balance
//! (`balance = grad_norm(every = 100, alpha = 0.9)`).

use super::Checker;
use super::settings::{Block, Key, Kind, Positional};
use crate::lang::ast::{Expr, ExprKind, Object, SValue, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::{Balance, Causal, LossTerm, Plateau, PointSet};

/// `grad_norm(every = 100, alpha = 0.9)`, all numbers (checked first, see `named_numbers`):
/// the first mistake ends it.
const GRAD_NORM: Block = Block::new(
    "grad_norm(...)",
    &[
        Key::new("every", Kind::Count("the steps between updates")).stop(),
        Key::new("alpha", Kind::Number("`alpha`")).stop(),
    ],
    // `named_numbers` has reported a keyless value before the decoder runs.
    Positional::Ignored,
)
.unknown_stops();

/// `plateau(every = 200, drop = 0.05)`, read like [`GRAD_NORM`].
const PLATEAU: Block = Block::new(
    "plateau(...)",
    &[
        Key::new("every", Kind::Count("the steps per mean")).stop(),
        Key::new("drop", Kind::Number("`drop`")).stop(),
    ],
    Positional::Ignored,
)
.unknown_stops();

/// `causal(slabs = 16, eps = 1)`, read like [`GRAD_NORM`].
const CAUSAL: Block = Block::new(
    "causal(...)",
    &[
        Key::new("slabs", Kind::Count("a number of slabs")).stop(),
        Key::new("eps", Kind::Number("`eps`")).stop(),
    ],
    Positional::Ignored,
)
.unknown_stops();

/// More slabs than this would leave most slabs empty at any batch size worth training.
const MAX_SLABS: u64 = 4096;

impl Checker<'_> {
    /// Applies the options of `term` (checked against its point set and body).
    pub(super) fn term_options(&mut self, term: &mut LossTerm, options: &[Object]) {
        let mut seen = vec![];
        for o in options {
            self.unique_in(&mut seen, &o.name, "term option");
            match o.name.text.as_str() {
                "causal" => term.causal = self.causal(term, o),
                "adaptive" => term.adaptive = self.adaptive(term, o),
                "rard" => {
                    self.err(
                        Diagnostic::error(o.name.span, "unknown term option `rard`")
                            .label("did you mean `adaptive(...)`?")
                            .help("`adaptive(...)` replaces the term's points by a residual-weighted draw (Wu et al.'s RAD); with `add = m` it adds m such points at each redraw (RAR-D)"),
                    );
                }
                other => {
                    self.err(
                        Diagnostic::error(o.name.span, format!("unknown term option `{other}`"))
                            .label("not an option of a loss term")
                            .help("a term takes `causal(slabs = n, eps = e)` and `adaptive(every = n, pool = m, k = k, c = c)` after its weight"),
                    );
                }
            }
        }
    }

    fn causal(&mut self, term: &LossTerm, o: &Object) -> Option<Causal> {
        self.named_numbers(o, "causal(slabs = 16, eps = 1)")?;
        let s = self.settings(&CAUSAL, &o.args);
        if s.stopped() {
            return None;
        }
        let slabs = s.count("slabs").zip(s.span("slabs"));
        let eps = s.number("eps").zip(s.span("eps"));
        let (Some((slabs, slabs_span)), Some((eps, eps_span))) = (slabs, eps) else {
            self.err(
                Diagnostic::error(o.span, "causal(...) needs `slabs` and `eps`")
                    .label("e.g. causal(slabs = 16, eps = 1)"),
            );
            return None;
        };
        if slabs > MAX_SLABS {
            self.err(
                Diagnostic::error(slabs_span, format!("{slabs} slabs"))
                    .label(format!("expected 1 to {MAX_SLABS}")),
            );
            return None;
        }
        if !(eps >= 0.0) || !eps.is_finite() {
            self.err(
                Diagnostic::error(eps_span, format!("eps = {eps}"))
                    .label("expected a finite number >= 0")
                    .help("eps = 0 weights every slab 1 (the term without causal weights)"),
            );
            return None;
        }
        let Some(time) = self.time else {
            self.err(
                Diagnostic::error(o.span, "causal weights need a time coordinate")
                    .label("the domain has none"),
            );
            return None;
        };
        let timed = match term.points {
            PointSet::Interior { .. } => true,
            PointSet::Slice { coord, .. } => coord != time,
            PointSet::Rows(_) | PointSet::RowsGrid { .. } | PointSet::Slices { .. } => false,
        };
        if !timed {
            self.err(
                Diagnostic::error(o.span, "causal weights need points drawn over the window")
                    .label(format!("`{}` has no points spread in time", term.name))
                    .help("use them on `interior(n)` or on a boundary such as `x = 0 (n)`"),
            );
            return None;
        }
        // The slabs run as separate batches of the fused pass, which reads the network at
        // the term's own points only.
        if self.g.leaves(&[term.body]).iter().any(|l| l.site != 0) {
            self.err(
                Diagnostic::error(
                    o.span,
                    "causal weights need a body evaluated at the term's own points",
                )
                .label("the body reads the network at other coordinates")
                .help("move the terms at explicit coordinates into a separate loss term"),
            );
            return None;
        }
        Some(Causal {
            slabs: slabs as usize,
            eps,
        })
    }
}

impl Checker<'_> {
    /// Whether every argument of `o` is `key = number`: the first keyless or non-number
    /// argument is reported (`example` shows the right form), before any key is looked at.
    pub(super) fn named_numbers(&mut self, o: &Object, example: &str) -> Option<()> {
        for a in &o.args {
            let Some(k) = &a.key else {
                let msg = format!("{}(...) takes named settings", o.name.text);
                self.err(Diagnostic::error(a.value.span(), msg).label(format!("e.g. {example}")));
                return None;
            };
            self.svalue_expr(&a.value, &format!("`{}`", k.text))?;
        }
        Some(())
    }

    /// A phase's `balance = grad_norm(every = n, alpha = a)`.
    pub(super) fn balance(&mut self, v: &SValue) -> Option<(Balance, Span)> {
        let o = match v {
            SValue::Object(o) if o.name.text == "grad_norm" => o,
            other => {
                self.err(
                    Diagnostic::error(other.span(), "unknown balance")
                        .label("expected grad_norm(every = n, alpha = a)")
                        .help("grad_norm sets each term's weight from the ratio of the mean gradient norm to its own"),
                );
                return None;
            }
        };
        self.named_numbers(o, "grad_norm(every = 100, alpha = 0.9)")?;
        let s = self.settings(&GRAD_NORM, &o.args);
        if s.stopped() {
            return None;
        }
        let alpha = s.number("alpha").zip(s.span("alpha"));
        let (Some(every), Some((alpha, alpha_span))) = (s.count("every"), alpha) else {
            self.err(
                Diagnostic::error(o.span, "grad_norm(...) needs `every` and `alpha`")
                    .label("e.g. grad_norm(every = 100, alpha = 0.9)"),
            );
            return None;
        };
        if !(0.0..1.0).contains(&alpha) {
            self.err(
                Diagnostic::error(alpha_span, format!("alpha = {alpha}"))
                    .label("expected a number in [0, 1)")
                    .help("alpha is how much of the old weight each update keeps"),
            );
            return None;
        }
        Some((Balance { every, alpha }, o.span))
    }

    /// A phase's `until = plateau(every = n, drop = r)`, or `until = end` (every stage
    /// runs all its steps, as without the setting: how `--set` takes a spec's rule away).
    pub(super) fn plateau(&mut self, v: &SValue) -> Option<(Plateau, Span)> {
        let o = match v {
            SValue::Expr(Expr {
                kind: ExprKind::Name(n),
                ..
            }) if n.text == "end" => return None,
            SValue::Object(o) if o.name.text == "plateau" => o,
            other => {
                self.err(
                    Diagnostic::error(other.span(), "unknown stopping rule")
                        .label("expected plateau(every = n, drop = r) or end")
                        .help("plateau ends a stage once its mean loss over `every` steps falls by less than the fraction `drop`"),
                );
                return None;
            }
        };
        self.named_numbers(o, "plateau(every = 200, drop = 0.05)")?;
        let s = self.settings(&PLATEAU, &o.args);
        if s.stopped() {
            return None;
        }
        let drop = s.number("drop").zip(s.span("drop"));
        let (Some(every), Some((drop, drop_span))) = (s.count("every"), drop) else {
            self.err(
                Diagnostic::error(o.span, "plateau(...) needs `every` and `drop`")
                    .label("e.g. plateau(every = 200, drop = 0.05)"),
            );
            return None;
        };
        if every == 0 {
            self.err(
                Diagnostic::error(o.span, "plateau(every = 0)")
                    .label("a mean needs at least one step"),
            );
            return None;
        }
        if !(drop > 0.0 && drop < 1.0) {
            self.err(
                Diagnostic::error(drop_span, format!("drop = {drop}"))
                    .label("expected a number in (0, 1)")
                    .help("drop is the fraction the mean loss must fall by per `every` steps for the stage to go on"),
            );
            return None;
        }
        Some((Plateau { every, drop }, o.span))
    }
}
