//! Expressions: literals, units, arithmetic, and conditions (comparisons joined by `and`,
//! `or`, `not`), lowered into the shared graph. Names are resolved in `scope.rs`, calls in
//! `calls.rs`.

use super::{Checker, Cx};
use crate::expr::{CmpOp, Id};
use crate::lang::ast::{self, BinOp, Expr, ExprKind, Span};
use crate::lang::diag::Diagnostic;

/// Most nested expression levels, counted through expanded definitions. Each level costs a
/// few recursive calls; this bound keeps them within a 2 MiB thread stack.
const MAX_CHECK_DEPTH: usize = 1024;

impl<'a> Checker<'a> {
    /// Lowers an expression. The recursion also runs through the definitions it uses (a
    /// field's body is lowered where the field is first used, a function's where it is
    /// called), so its depth is bounded here, not only per expression by the parser.
    pub(super) fn expr(&mut self, e: &Expr, cx: &Cx) -> Id {
        if self.depth >= MAX_CHECK_DEPTH {
            if self.too_deep.is_none() {
                let chain = elide_middle(&self.stack, 4);
                self.too_deep = Some(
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
                            .help("a unit (`deg`, `rad`) scales a number of the model — in constants, functions, fields, equations, loss bodies, weights, conditions and monitors — never a setting"),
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
    pub(super) fn condition(&mut self, e: &Expr, cx: &Cx) -> Id {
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
}

/// `a -> b -> c`, or past `2 * keep` names the first and last `keep` of them around a count
/// of the rest (a chain 500 deep would otherwise be a line of 500 names).
fn elide_middle(names: &[String], keep: usize) -> String {
    if names.len() <= 2 * keep + 1 {
        return names.join(" -> ");
    }
    let rest = names.len() - 2 * keep;
    format!(
        "{} -> ... {rest} more ... -> {}",
        names[..keep].join(" -> "),
        names[names.len() - keep..].join(" -> ")
    )
}
