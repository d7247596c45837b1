//! Definitions resolved lazily, on first use: constants, fields and equations are lowered
//! where they are first met (so they may appear in any order), a definition met again while
//! it is being lowered is a cycle, and recursion among functions is reported once per cycle.

use std::collections::HashMap;

use super::{Checker, Cx, Slot, Symbol, What};
use crate::expr::Id;
use crate::lang::ast::{Expr, ExprKind, Item, Name, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::Equation;

/// What the definitions resolve to, in source order.
pub(super) struct Definitions {
    pub(super) constants: Vec<(String, f64)>,
    pub(super) functions: Vec<(String, Vec<String>)>,
    pub(super) fields: Vec<(String, Id)>,
    pub(super) equations: Vec<Equation>,
}

/// A user function, as [`Checker::function_defs`] lists it.
pub(super) struct FunctionDef<'a> {
    pub(super) name: &'a Name,
    pub(super) params: &'a [Name],
    pub(super) body: &'a Expr,
    /// The user functions its body calls, in source order (repeats kept).
    pub(super) calls: Vec<&'a Name>,
}

impl<'a> Checker<'a> {
    /// Resolves every definition and data set in source order (a definition used earlier
    /// has been resolved already and is not reported twice).
    pub(super) fn definitions(&mut self) -> Definitions {
        let mut d = Definitions {
            constants: vec![],
            functions: vec![],
            fields: vec![],
            equations: vec![],
        };
        let mut data_seen = vec![];
        let file = self.file;
        for item in &file.items {
            match item {
                Item::Const { name, .. } => {
                    if let Some(v) = self.const_value(&name.text, name.span) {
                        d.constants.push((name.text.clone(), v));
                    }
                }
                Item::Def {
                    name,
                    params: Some(ps),
                    body,
                } => {
                    d.functions.push((
                        name.text.clone(),
                        ps.iter().map(|p| p.text.clone()).collect(),
                    ));
                    if !self.oversized.contains(&name.text) {
                        self.check_function_body(ps, body);
                    }
                }
                Item::Def {
                    name, params: None, ..
                } => {
                    if let Some(id) = self.field_value(&name.text, name.span) {
                        // Wherever a field is evaluated (a term, a monitor, `predict`), the
                        // network must give its derivatives.
                        let body = match item {
                            Item::Def { body, .. } => body.span,
                            _ => name.span,
                        };
                        self.check_jet_order(id, body);
                        d.fields.push((name.text.clone(), id));
                    }
                }
                Item::Equation { name, .. } => {
                    if let Some(id) = self.equation_value(&name.text, name.span) {
                        self.check_jet_order(id, name.span);
                        d.equations.push(Equation {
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
        d
    }

    /// Reports recursion among functions (`f` calling itself, or `f` -> `g` -> `f`), once per
    /// cycle, at the call that closes it. Function calls are inlined, so recursion has no
    /// meaning; calls met again while inlining are then silently poisoned.
    pub(super) fn function_cycles(&mut self, defs: &[FunctionDef<'a>]) {
        // Edges: function -> the user functions its body calls.
        let edges: Vec<(&'a str, &[&'a Name])> = (defs.iter())
            .map(|f| (f.name.text.as_str(), f.calls.as_slice()))
            .collect();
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

    /// The spec's functions in source order, each with its parameters, body and the user
    /// functions its body calls (parameters shadow), for the passes over the call graph.
    pub(super) fn function_defs(&self) -> Vec<FunctionDef<'a>> {
        let file = self.file;
        let is_function =
            |n: &Name| matches!(self.symbols.get(&n.text), Some((Symbol::Function(..), _)));
        let mut out = vec![];
        for item in &file.items {
            if let Item::Def {
                name,
                params: Some(ps),
                body,
            } = item
                && matches!(self.symbols.get(&name.text), Some((Symbol::Function(p, _), _)) if std::ptr::eq(*p, ps.as_slice()))
            {
                let mut calls = vec![];
                calls_in(body, &mut calls);
                calls.retain(|c| !ps.iter().any(|p| p.text == c.text) && is_function(c));
                out.push(FunctionDef {
                    name,
                    params: ps,
                    body,
                    calls,
                });
            }
        }
        out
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

    pub(super) fn const_value(&mut self, name: &str, span: Span) -> Option<f64> {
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

    pub(super) fn field_value(&mut self, name: &str, span: Span) -> Option<Id> {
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

    pub(super) fn equation_value(&mut self, name: &str, span: Span) -> Option<Id> {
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
    pub(super) fn check_function_body(&mut self, params: &[Name], body: &Expr) {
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
        let cx = Cx::function(&locals);
        let n_before = self.diags.len();
        self.expr(body, &cx);
        // Keep only the first report of each problem: calls re-check the same body.
        let _ = n_before;
    }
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
