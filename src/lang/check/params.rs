//! Trainable constants: `param name = initial in [low, high]`. A param stands wherever a
//! constant's value may change with training (definitions, equations, loss bodies, weights,
//! conditions, monitors, exact solutions, the reference solver's numbers); its three numbers
//! are constants, its initial value strictly inside its bounds (the trainer's map onto the
//! open interval never reaches them).

use super::{Checker, Cx, What};
use crate::expr::Node;
use crate::lang::ast::{self, Expr, ExprKind, Item, Name, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::{Param, ParamUnit};

impl Checker<'_> {
    /// Every param of the file with its checked numbers, in the order of its graph index
    /// (declaration order; a param whose numbers failed is left out, with its errors).
    pub(super) fn params(&mut self) -> Vec<Param> {
        let file = self.file;
        let mut out = vec![];
        for item in &file.items {
            let Item::Param {
                name,
                init,
                lo,
                hi,
                span,
            } = item
            else {
                continue;
            };
            // A second declaration of the name was reported and has no index.
            if !self.g.param_names.contains(&name.text) {
                continue;
            }
            if let Some(p) = self.param(name, [init, lo, hi], *span) {
                out.push(p);
            }
        }
        // Graph order: a failed param leaves a hole, which the errors already explain.
        out.sort_by_key(|p| self.g.param_names.iter().position(|n| *n == p.name));
        out
    }

    fn param(&mut self, name: &Name, exprs: [&Expr; 3], span: Span) -> Option<Param> {
        let [init_e, lo_e, hi_e] = exprs;
        let what = ["its initial value", "its lower bound", "its upper bound"];
        let mut v = [0.0; 3];
        for ((slot, e), what) in v.iter_mut().zip(exprs).zip(what) {
            *slot = self.param_number(e, &name.text, what)?;
        }
        let [init, lo, hi] = v;
        if lo >= hi {
            self.err(
                Diagnostic::error(
                    lo_e.span.to(hi_e.span),
                    format!("param `{}` has an empty interval", name.text),
                )
                .label(format!("{lo} is not below {hi}"))
                .help("write the bounds low first: `param k = 1 in [0.1, 10]`"),
            );
            return None;
        }
        if init <= lo || init >= hi {
            let unit = unit_of(init_e);
            self.err(
                Diagnostic::error(init_e.span, format!("the initial value of param `{}` is outside its bounds", name.text))
                    .label(format!(
                        "{}{} is not strictly between {}{u} and {}{u}",
                        unit.show(init),
                        unit.suffix(),
                        unit.show(lo),
                        unit.show(hi),
                        u = unit.suffix()
                    ))
                    .help("a param stays strictly inside its interval (it is a smooth map of an unbounded number), so it cannot start on or past a bound"),
            );
            return None;
        }
        Some(Param {
            name: name.text.clone(),
            init,
            lo,
            hi,
            unit: unit_of(init_e),
            value: init,
            span,
        })
    }

    /// One of a param's numbers: a finite constant expression (units allowed).
    fn param_number(&mut self, e: &Expr, name: &str, what: &str) -> Option<f64> {
        self.finite_number(e, What::Const, || {
            format!("{what} of param `{name}` is not a finite number")
        })
    }

    /// Whether `cx` may use a param: anywhere a value may change between steps, never where
    /// a number must be fixed before training.
    pub(super) fn param_use(&mut self, n: &Name, k: usize, cx: &Cx) -> crate::expr::Id {
        let help = match cx.what {
            What::Const => Some(
                "a constant is one number fixed before training and a param is trained; use the param itself where the constant is used, or define a function of it",
            ),
            What::Setting => Some(
                "settings (point counts, windows, steps, sizes, thresholds) are numbers known before training; only the model's values can be trained",
            ),
            _ => None,
        };
        if let Some(help) = help {
            self.err(
                Diagnostic::error(
                    n.span,
                    format!("param `{}` cannot appear in {}", n.text, cx.what.describe()),
                )
                .label("a trained value")
                .help(help),
            );
            return self.poison();
        }
        let id = self.g.param(&n.text);
        debug_assert_eq!(self.g.node(id), Node::Param(k as u16));
        id
    }
}

/// How a param's initial value was written: `24 deg` is reported in degrees.
fn unit_of(e: &Expr) -> ParamUnit {
    match &e.kind {
        ExprKind::Unit(_, ast::Unit::Deg, _) => ParamUnit::Deg,
        ExprKind::Neg(inner) => unit_of(inner),
        _ => ParamUnit::Plain,
    }
}
