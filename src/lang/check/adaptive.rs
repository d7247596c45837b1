//! Residual-based adaptive sampling of a term's points: the term option
//! `adaptive(every = 500, pool = 20000, k = 1, c = 1)` (RAD), or with `add = m` (RAR-D; see
//! [`Rad`]), checked against the term's point set.

use super::Checker;
use super::settings::{Block, Key, Kind, Positional};
use crate::lang::ast::Object;
use crate::lang::diag::Diagnostic;
use crate::lang::model::{LossTerm, PointSet, Rad};

/// `adaptive(every = 500, pool = 20000, k = 1, c = 1)`, all numbers: the first mistake ends it.
const RAD: Block = Block::new(
    "adaptive(...)",
    &[
        Key::new("every", Kind::Count("the steps between redraws")).stop(),
        Key::new("pool", Kind::Count("a pool of candidates")).stop(),
        Key::new("k", Kind::Number("`k`")).stop(),
        Key::new("c", Kind::Number("`c`")).stop(),
        Key::new("add", Kind::Count("the points added per redraw")).stop(),
    ],
    Positional::Ignored,
)
.unknown_stops();

/// The example every message shows.
const EXAMPLE: &str = "adaptive(every = 500, pool = 20000, k = 1, c = 1)";

impl Checker<'_> {
    /// The term option `adaptive(...)` of `term`, if its values and point set admit it.
    pub(super) fn adaptive(&mut self, term: &LossTerm, o: &Object) -> Option<Rad> {
        self.named_numbers(o, EXAMPLE)?;
        let s = self.settings(&RAD, &o.args);
        if s.stopped() {
            return None;
        }
        let (every, pool) = (s.count("every"), s.count("pool").zip(s.span("pool")));
        let (k, c) = (
            s.number("k").zip(s.span("k")),
            s.number("c").zip(s.span("c")),
        );
        let (Some(every), Some((pool, pool_span)), Some((k, k_span)), Some((c, c_span))) =
            (every, pool, k, c)
        else {
            self.err(
                Diagnostic::error(o.span, "adaptive(...) needs `every`, `pool`, `k` and `c`")
                    .label(format!("e.g. {EXAMPLE}")),
            );
            return None;
        };
        let PointSet::Interior { n } = term.points else {
            self.err(
                Diagnostic::error(o.span, "residual-based sampling redraws interior points")
                    .label(format!("`{}` does not draw `interior(n)`", term.name))
                    .help("use it on a term `on interior(n)`, such as the PDE residual's"),
            );
            return None;
        };
        if (pool as usize) < n {
            self.err(
                Diagnostic::error(pool_span, format!("a pool of {pool} for {n} points"))
                    .label(format!("expected at least the term's {n} points"))
                    .help("the term's points are drawn from the pool; a pool several times larger lets the residual choose"),
            );
            return None;
        }
        if !k.is_finite() || k <= 0.0 {
            self.err(
                Diagnostic::error(k_span, format!("k = {k}"))
                    .label("expected a finite number > 0")
                    .help("k sharpens the density toward large residuals; k = 1 draws in proportion to them"),
            );
            return None;
        }
        if !c.is_finite() || c < 0.0 {
            self.err(
                Diagnostic::error(c_span, format!("c = {c}"))
                    .label("expected a finite number >= 0")
                    .help(
                        "c is the uniform share of the density: c = 0 follows the residual alone",
                    ),
            );
            return None;
        }
        let add = s.count("add").map(|a| a as usize);
        if let Some(a) = add.filter(|&a| a > pool as usize) {
            let at = s.span("add").unwrap_or(o.span);
            self.err(
                Diagnostic::error(at, format!("adding {a} points from a pool of {pool}"))
                    .label("expected at most the pool's candidates")
                    .help("each redraw adds `add` of the pool's points; a pool several times larger lets the residual choose"),
            );
            return None;
        }
        Some(Rad {
            every,
            pool: pool as usize,
            k,
            c,
            add,
        })
    }
}
