//! Optimisers of a phase: `adam(steps = ..., lr = ..., clip = ...)` and `lbfgs(max_iter = ...,
//! ...)`, with the learning-rate schedule (`lr = 1e-3` or `lr = cosine(1e-3, 0)`).
//!
//! Both report a value without a key and every unknown key before reading any value, and a
//! missing `steps` or `max_iter` is not reported again when a misspelt key was already
//! suggested to be it.

use std::ops::ControlFlow;

use super::Checker;
use super::settings::{Block, Entry, Key, Kind, Positional};
use crate::lang::ast::{Expr, ExprKind, Object, SValue};
use crate::lang::diag::{Diagnostic, suggest};
use crate::lang::model::{LrSchedule, Optimiser};

const ADAM: Block = Block::new(
    "adam",
    &[
        Key::new("steps", Kind::Count("Adam steps")),
        Key::new("lr", Kind::Custom),
        Key::new("clip", Kind::Custom),
    ],
    Positional::Error("expected `name = value`", "adam settings are named"),
)
.keys_first();

/// A wrong value ends the block, except a wrong `max_iter` (reported, then the block reads on).
const LBFGS: Block = Block::new(
    "lbfgs",
    &[
        Key::new("max_iter", Kind::Count("L-BFGS iterations")),
        Key::new("history", Kind::Count("the L-BFGS history")).stop(),
        Key::new("line_search", Kind::Word(&["strong_wolfe", "none"])).stop(),
        Key::new("tolerance_grad", Kind::Number("a tolerance")).stop(),
        Key::new("tolerance_change", Kind::Number("a tolerance")).stop(),
        Key::new("lr", Kind::Number("a step length")).stop(),
    ],
    Positional::Error("expected `name = value`", "lbfgs settings are named"),
)
.keys_first();

impl Checker<'_> {
    /// A phase's optimiser object.
    pub(super) fn optimiser(&mut self, o: &Object) -> Option<Optimiser> {
        match o.name.text.as_str() {
            "adam" => self.adam(o),
            "lbfgs" => self.lbfgs(o),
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

    /// `adam(...)`: a wrong `lr` or `clip` ends the block.
    fn adam(&mut self, o: &Object) -> Option<Optimiser> {
        let mut lr = LrSchedule::Constant(1e-3);
        let mut clip = None;
        let s = self.settings_with(&ADAM, &o.args, |this, entry| {
            let Entry::Key(k, v) = entry else {
                unreachable!("adam's keyless values are reported by the decoder")
            };
            let read = if k.text == "lr" {
                this.lr(v).map(|l| lr = l)
            } else {
                this.clip(v).map(|c| clip = Some(c))
            };
            match read {
                Some(()) => ControlFlow::Continue(()),
                None => ControlFlow::Break(()),
            }
        });
        if s.stopped() {
            return None;
        }
        let Some(steps) = s.count("steps") else {
            if !s.given("steps") && !s.suggested("steps") {
                self.err(
                    Diagnostic::error(o.span, "adam(...) needs `steps`").label("how many steps?"),
                );
            }
            return None;
        };
        Some(Optimiser::Adam { steps, lr, clip })
    }

    /// Adam's gradient clipping norm, a positive number.
    fn clip(&mut self, v: &SValue) -> Option<f64> {
        let c = self.svalue_number(v, "the clipping norm")?;
        if !(c > 0.0 && c.is_finite()) {
            self.err(
                Diagnostic::error(v.span(), "the clipping norm must be a positive number")
                    .label("not a positive norm"),
            );
            return None;
        }
        Some(c)
    }

    fn lbfgs(&mut self, o: &Object) -> Option<Optimiser> {
        let s = self.settings(&LBFGS, &o.args);
        if s.stopped() {
            return None;
        }
        let Some(max_iter) = s.count("max_iter") else {
            if !s.given("max_iter") && !s.suggested("max_iter") {
                self.err(
                    Diagnostic::error(o.span, "lbfgs(...) needs `max_iter`")
                        .label("how many iterations?"),
                );
            }
            return None;
        };
        Some(Optimiser::Lbfgs {
            max_iter,
            history: s.count("history").map_or(50, |h| h as usize),
            strong_wolfe: s.word("line_search").is_none_or(|w| w == "strong_wolfe"),
            tolerance_grad: s.number("tolerance_grad").unwrap_or(1e-7),
            tolerance_change: s.number("tolerance_change").unwrap_or(1e-9),
            lr: s.number("lr").unwrap_or(1.0),
        })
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
                if !(from > 0.0 && from.is_finite() && to >= 0.0 && to.is_finite()) {
                    self.err(
                        Diagnostic::error(
                            v.span(),
                            "cosine(...) anneals from a positive learning rate to one >= 0",
                        )
                        .label(format!("cosine({from}, {to})")),
                    );
                    return None;
                }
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
}
