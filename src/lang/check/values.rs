//! Values of settings: numbers, counts, step counts, lists of them, bare words and names. A
//! setting is an expression that must reduce to a number before training (no coordinates, no
//! network, no units); each reader reports what it expected, in the words of `what`.

use super::{Checker, Cx, What};
use crate::lang::ast::{Expr, ExprKind, Name, SValue, Span};
use crate::lang::diag::{Diagnostic, suggest};

/// Longest `[value; n]` list: a repeat count is a layer count or a list of stages, and a
/// huge one would only exhaust memory.
const MAX_REPEAT: u64 = 10_000;

impl<'a> Checker<'a> {
    pub(super) fn setting_number(&mut self, e: &Expr, what: &str) -> Option<f64> {
        self.finite_number(e, What::Setting, || format!("expected a number for {what}"))
    }

    /// `e` lowered in context `kind` as one finite constant; none, with an error saying
    /// `message`, if it is not one (or with the errors lowering it gave).
    pub(super) fn finite_number(
        &mut self,
        e: &Expr,
        kind: What,
        message: impl FnOnce() -> String,
    ) -> Option<f64> {
        let cx = Cx::new(kind);
        let (n_before, poisons) = (self.diags.len(), self.poisons);
        let id = self.expr(e, &cx);
        if self.diags.len() > n_before || self.poisons > poisons {
            return None;
        }
        match self.g.as_const(id) {
            Some(v) if v.is_finite() => Some(v),
            _ => {
                self.err(Diagnostic::error(e.span, message()).label("not a finite number"));
                None
            }
        }
    }

    pub(super) fn setting_count(&mut self, e: &Expr, what: &str, zero_ok: bool) -> Option<u64> {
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

    pub(super) fn svalue_expr<'v>(&mut self, v: &'v SValue, what: &str) -> Option<&'v Expr> {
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

    pub(super) fn svalue_number(&mut self, v: &SValue, what: &str) -> Option<f64> {
        let e = self.svalue_expr(v, what)?;
        self.setting_number(e, what)
    }

    /// A whole number of steps, 0 or more, with the span of its value.
    pub(super) fn step_count(&mut self, v: &SValue, what: &str) -> Option<(u64, Span)> {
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

    pub(super) fn svalue_count(&mut self, v: &SValue, what: &str) -> Option<u64> {
        let e = self.svalue_expr(v, what)?;
        self.setting_count(e, what, false)
    }

    pub(super) fn number_list(&mut self, v: &SValue, what: &str) -> Option<Vec<f64>> {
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

    pub(super) fn count_list(&mut self, v: &SValue, what: &str) -> Option<Vec<usize>> {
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
    pub(super) fn word(&mut self, v: &SValue, allowed: &[&'static str]) -> Option<&'static str> {
        if let SValue::Expr(Expr {
            kind: ExprKind::Name(n),
            ..
        }) = v
            && let Some(w) = allowed.iter().find(|w| **w == n.text)
        {
            return Some(w);
        }
        let mut d = match allowed {
            [one] => Diagnostic::error(v.span(), format!("expected `{one}`"))
                .label("not a value this setting takes"),
            _ => Diagnostic::error(v.span(), format!("expected one of: {}", allowed.join(", ")))
                .label("not one of these"),
        };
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

    pub(super) fn name_list(&mut self, v: &SValue, what: &str) -> Option<Vec<Name>> {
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
}

/// The span of each of the `n` values of a list setting (the whole value's span when it is
/// not written as a list).
pub(super) fn item_spans(v: &SValue, n: usize) -> Vec<Span> {
    match v {
        SValue::List(items, _) if items.len() == n => items.iter().map(SValue::span).collect(),
        v => vec![v.span(); n],
    }
}
