//! Loss terms: the body, weight and `where` condition of a term, each checked in the context
//! its points give it (columns in scope on rows, an integration coordinate on a grid), and
//! the engine's limit of network derivatives of order 2.

use super::{Checker, Cx, What};
use crate::expr::{Id, Node};
use crate::lang::ast::{Expr, Item, Name, Points, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::{LossTerm, PointSet};

impl<'a> Checker<'a> {
    /// Every `loss` item of the file, in source order; a spec without one is reported at its
    /// domain.
    pub(super) fn loss_terms(&mut self, domain_span: Span) -> Vec<LossTerm> {
        let mut losses = vec![];
        let mut loss_seen = vec![];
        let file = self.file;
        for item in &file.items {
            if let Item::Loss {
                name,
                points,
                gate,
                weight,
                options,
                body,
                span,
            } = item
            {
                self.unique_in(&mut loss_seen, name, "loss term");
                self.losses_names.push(name.text.clone());
                if let Some(mut t) =
                    self.loss(name, points, gate.as_ref(), weight.as_ref(), body, *span)
                {
                    self.term_options(&mut t, options);
                    losses.push(t);
                }
            }
        }
        if self.losses_names.is_empty() {
            self.err(
                Diagnostic::error(domain_span, "the spec has no loss terms")
                    .label("nothing to train against")
                    .help("add e.g. `loss pde on interior(1000): eq^2` for an `equation eq: ...`"),
            );
        }
        losses
    }

    pub(super) fn loss(
        &mut self,
        name: &Name,
        points: &Points,
        gate: Option<&Expr>,
        weight: Option<&Expr>,
        body: &Expr,
        span: Span,
    ) -> Option<LossTerm> {
        let ps = self.points(name, points);
        let (columns, own_points) = match &ps {
            Some(PointSet::Rows(sel)) => (Some(sel.dataset), false),
            Some(PointSet::RowsGrid { sel, .. }) => (Some(sel.dataset), true),
            _ => (None, false),
        };
        let (integral, slices) = match &ps {
            Some(PointSet::Slices { space, .. }) => (Some(*space), true),
            _ => (None, false),
        };
        if matches!(points, Points::Object(o) if o.name.text == "rows") && columns.is_none() {
            // The rows selection failed and was reported; its columns are unknown, so the
            // body cannot be checked meaningfully.
            return None;
        }
        if matches!(points, Points::Slices { .. } | Points::RowsGrid { .. }) && ps.is_none() {
            // So is a grid that failed: without it, every `integral` would be reported too.
            return None;
        }
        let n0 = self.diags.len();
        let bcx = Cx {
            what: What::Body,
            locals: &[],
            columns,
            own_points,
            truth: false,
            integral,
        };
        let b = self.expr(body, &bcx);
        let wcx = Cx {
            what: What::Weight,
            ..bcx.clone()
        };
        let w = match weight {
            Some(e) => self.expr(
                e,
                &Cx {
                    integral: None,
                    ..wcx
                },
            ),
            None => self.g.constant(1.0),
        };
        let gcx = Cx {
            what: What::Gate,
            truth: true,
            integral: None,
            ..bcx.clone()
        };
        let gt = gate.map(|e| self.condition(e, &gcx));
        if self.diags.len() > n0 {
            return None;
        }
        self.check_jet_order(b, body.span);
        if let Some(PointSet::Rows(sel) | PointSet::RowsGrid { sel, .. }) = &ps {
            let row_time = match &ps {
                Some(PointSet::RowsGrid { time, .. }) => Some(*time),
                _ => None,
            };
            self.rows_in_domain(sel, b, body.span, row_time);
            self.rows_agree(sel, b, body.span, row_time);
        }
        if slices {
            let space = integral.expect("slices terms have a grid coordinate");
            if self.depends_outside_integral(b, space) {
                self.err(
                    Diagnostic::error(body.span, format!("outside `integral(..., {})`, this term may not depend on {} or on the network", self.coords[space].name, self.coords[space].name))
                        .label("evaluated once per sampled time")
                        .help("integrate the field over the grid, e.g. `(integral(h, x) - M0)^2`"),
                );
                return None;
            }
            for (e, id) in [(weight, w)].into_iter().chain([(gate, gt.unwrap_or(w))]) {
                if let Some(e) = e
                    && self
                        .g
                        .any(id, |n| matches!(n, Node::Coord(c) if *c as usize == space))
                {
                    self.err(
                        Diagnostic::error(
                            e.span,
                            format!(
                                "this weight/condition may not depend on {}",
                                self.coords[space].name
                            ),
                        )
                        .label("the term is evaluated once per sampled time"),
                    );
                    return None;
                }
            }
        }
        Some(LossTerm {
            name: name.text.clone(),
            points: ps?,
            gate: gt,
            weight: w,
            body: b,
            causal: None,
            adaptive: None,
            span,
        })
    }

    fn depends_outside_integral(&self, root: Id, space: usize) -> bool {
        let mut stack = vec![root];
        let mut seen = std::collections::HashSet::new();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            match self.g.node(id) {
                Node::Integral(..) => {}
                Node::Coord(c) if c as usize == space => return true,
                Node::Leaf(l) if l.site == 0 => return true,
                _ => stack.extend(self.g.children(id)),
            }
        }
        false
    }

    pub(super) fn check_jet_order(&mut self, id: Id, span: Span) {
        if let Some(l) = self
            .g
            .leaves(&[id])
            .into_iter()
            .find(|l| l.deriv.order() > 2)
            && self.reported_jets.insert(l)
        {
            let leaf = crate::expr::print::leaf_name(&self.g, l);
            self.err(
                Diagnostic::error(
                    span,
                    format!("needs the derivative {leaf} of order {}", l.deriv.order()),
                )
                .label("the engine computes network derivatives up to order 2")
                .help("rewrite the equation as a first- or second-order system"),
            );
        }
    }
}
