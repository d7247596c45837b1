//! How terms are weighted beyond their `weight` expression: options of a loss term written
//! after its weight (`, causal(slabs = 16, eps = 1)`) and a phase's adaptive balance
//! (`balance = grad_norm(every = 100, alpha = 0.9)`).

use super::Checker;
use crate::spec::ast::{Expr, Name, Object, SValue, Span};
use crate::spec::diag::Diagnostic;
use crate::spec::model::{Balance, Causal, LossTerm, PointSet};

const BALANCE_KEYS: &[&str] = &["every", "alpha"];

const CAUSAL_KEYS: &[&str] = &["slabs", "eps"];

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
                other => {
                    self.err(
                        Diagnostic::error(o.name.span, format!("unknown term option `{other}`"))
                            .label("not an option of a loss term")
                            .help("a term takes `causal(slabs = n, eps = e)` after its weight"),
                    );
                }
            }
        }
    }

    fn causal(&mut self, term: &LossTerm, o: &Object) -> Option<Causal> {
        let (mut slabs, mut eps) = (None, None);
        for (k, e) in self.named_numbers(o, "causal(slabs = 16, eps = 1)")? {
            match k.text.as_str() {
                "slabs" => {
                    slabs = Some((self.setting_count(e, "a number of slabs", false)?, e.span))
                }
                "eps" => eps = Some((self.setting_number(e, "`eps`")?, e.span)),
                _ => {
                    self.unknown_key(k, "causal(...)", CAUSAL_KEYS);
                    return None;
                }
            }
        }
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
    /// The `key = number` arguments of `o`; a positional or non-number argument is reported
    /// (`example` shows the right form).
    fn named_numbers<'o>(
        &mut self,
        o: &'o Object,
        example: &str,
    ) -> Option<Vec<(&'o Name, &'o Expr)>> {
        let mut out = vec![];
        for a in &o.args {
            let Some(k) = &a.key else {
                let msg = format!("{}(...) takes named settings", o.name.text);
                self.err(Diagnostic::error(a.value.span(), msg).label(format!("e.g. {example}")));
                return None;
            };
            out.push((k, self.svalue_expr(&a.value, &format!("`{}`", k.text))?));
        }
        Some(out)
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
        let (mut every, mut alpha) = (None, None);
        for (k, e) in self.named_numbers(o, "grad_norm(every = 100, alpha = 0.9)")? {
            match k.text.as_str() {
                "every" => {
                    every = Some(self.setting_count(e, "the steps between updates", false)?)
                }
                "alpha" => alpha = Some((self.setting_number(e, "`alpha`")?, e.span)),
                _ => {
                    self.unknown_key(k, "grad_norm(...)", BALANCE_KEYS);
                    return None;
                }
            }
        }
        let (Some(every), Some((alpha, alpha_span))) = (every, alpha) else {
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
}
