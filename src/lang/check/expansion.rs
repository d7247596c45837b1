//! How large each user function becomes when it is inlined, counted on its syntax before a
//! single node is made. Calls are inlined, and memoised by their arguments, but a chain such
//! as `q1(a) = q0(q0(a))`, `q2(a) = q1(q1(a))`, … really is 2^n distinct nodes: building it
//! to find out would take minutes (or forever), so a function whose expansion is over
//! [`MAX_EXPANDED_NODES`] is refused at its definition instead, and calls to it are poisoned.

use std::collections::{HashMap, HashSet};

use super::Checker;
use super::definitions::FunctionDef;
use crate::lang::ast::{Expr, ExprKind, Name};
use crate::lang::diag::Diagnostic;

/// The most expression nodes one function may expand to: the reference spec's whole graph is
/// 206 nodes, and the functions below the limit are still expanded once each (to check their
/// bodies), which at this size takes a tenth of a second.
pub(super) const MAX_EXPANDED_NODES: f64 = 1e5;

impl<'a> Checker<'a> {
    /// Sizes every function in dependency order (callees first; functions in a cycle, which
    /// `function_cycles` reports, count as one node) and refuses the smallest ones over the
    /// limit; the functions that call them fail with them, silently.
    pub(super) fn function_sizes(&mut self, defs: &[FunctionDef<'a>]) {
        let index: HashMap<&str, usize> = defs
            .iter()
            .enumerate()
            .map(|(i, f)| (f.name.text.as_str(), i))
            .collect();
        // Kahn's order: a function is sized once every function it calls is.
        let callees: Vec<Vec<usize>> = defs
            .iter()
            .map(|f| {
                let mut calls: Vec<usize> = (f.calls.iter())
                    .filter_map(|c| index.get(c.text.as_str()).copied())
                    .collect();
                calls.sort_unstable();
                calls.dedup();
                calls
            })
            .collect();
        let mut waiting: Vec<usize> = callees.iter().map(Vec::len).collect();
        let mut callers: Vec<Vec<usize>> = vec![vec![]; defs.len()];
        for (f, cs) in callees.iter().enumerate() {
            for &c in cs {
                callers[c].push(f);
            }
        }
        let mut ready: Vec<usize> = (0..defs.len()).filter(|&f| waiting[f] == 0).collect();
        let mut sizes: HashMap<&str, f64> = HashMap::new();
        while let Some(f) = ready.pop() {
            let d = &defs[f];
            let size = expanded_size(d.body, d.params, &sizes, &mut vec![]);
            sizes.insert(d.name.text.as_str(), size);
            for &g in &callers[f] {
                waiting[g] -= 1;
                if waiting[g] == 0 {
                    ready.push(g);
                }
            }
        }
        let mut oversized = HashSet::new();
        for (f, d) in defs.iter().enumerate() {
            let name = d.name;
            let Some(&size) = sizes.get(name.text.as_str()) else {
                continue;
            };
            if size <= MAX_EXPANDED_NODES {
                continue;
            }
            oversized.insert(name.text.clone());
            let largest = callees[f]
                .iter()
                .map(|&c| defs[c].name)
                .max_by(|a, b| sizes[a.text.as_str()].total_cmp(&sizes[b.text.as_str()]));
            if largest.is_some_and(|c| sizes[c.text.as_str()] > MAX_EXPANDED_NODES) {
                continue;
            }
            self.err(too_large(name, size, largest));
        }
        self.oversized = oversized;
    }
}

fn too_large(name: &Name, size: f64, largest: Option<&Name>) -> Diagnostic {
    let mut d = Diagnostic::error(
        name.span,
        format!(
            "function `{}` would expand to about {size:.2e} expression nodes where it is called, over the limit of {MAX_EXPANDED_NODES:.0e}",
            name.text
        ),
    )
    .label("too large to inline");
    if let Some(c) = largest {
        d = d.help(format!(
            "functions are expanded at every call, and each call of `{}` on a different argument is expanded again: calling it twice per level doubles the size with every level",
            c.text
        ));
    }
    d
}

/// Nodes `e` expands to, with the functions it calls at `sizes` (a function not there yet is
/// in a cycle and counts as one). A call written twice alike is inlined once (the checker
/// memoises calls by their arguments), so it counts once; as an estimate it errs high only
/// where hash-consing finds sharing that the syntax does not show. f64: a chain of 64 levels
/// overflows any integer.
fn expanded_size<'e>(
    e: &'e Expr,
    params: &[Name],
    sizes: &HashMap<&str, f64>,
    seen: &mut Vec<&'e Expr>,
) -> f64 {
    match &e.kind {
        ExprKind::Num(_) | ExprKind::Name(_) => 1.0,
        ExprKind::Unit(a, ..) | ExprKind::Neg(a) | ExprKind::Not(a) | ExprKind::Indicator(a) => {
            1.0 + expanded_size(a, params, sizes, seen)
        }
        ExprKind::Bin(_, a, b) => {
            1.0 + expanded_size(a, params, sizes, seen) + expanded_size(b, params, sizes, seen)
        }
        ExprKind::Call(f, args) => {
            if seen.iter().any(|s| same_shape(s, e)) {
                return 0.0;
            }
            seen.push(e);
            let args: f64 = args
                .iter()
                .map(|a| expanded_size(a, params, sizes, seen))
                .sum();
            let shadowed = params.iter().any(|p| p.text == f.text);
            match sizes.get(f.text.as_str()) {
                Some(&body) if !shadowed => args + body,
                _ => args + 1.0,
            }
        }
    }
}

/// Whether two expressions are written alike, spans aside.
fn same_shape(a: &Expr, b: &Expr) -> bool {
    match (&a.kind, &b.kind) {
        (ExprKind::Num(x), ExprKind::Num(y)) => x.to_bits() == y.to_bits(),
        (ExprKind::Name(x), ExprKind::Name(y)) => x.text == y.text,
        (ExprKind::Unit(x, u, _), ExprKind::Unit(y, v, _)) => u == v && same_shape(x, y),
        (ExprKind::Neg(x), ExprKind::Neg(y))
        | (ExprKind::Not(x), ExprKind::Not(y))
        | (ExprKind::Indicator(x), ExprKind::Indicator(y)) => same_shape(x, y),
        (ExprKind::Bin(o, x1, x2), ExprKind::Bin(p, y1, y2)) => {
            o == p && same_shape(x1, y1) && same_shape(x2, y2)
        }
        (ExprKind::Call(f, xs), ExprKind::Call(g, ys)) => {
            f.text == g.text
                && xs.len() == ys.len()
                && xs.iter().zip(ys).all(|(x, y)| same_shape(x, y))
        }
        _ => false,
    }
}
