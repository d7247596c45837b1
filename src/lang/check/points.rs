//! Point sets of loss terms and monitors: `interior(n)`, `rows(data, ...)`, slices
//! (`x = 0 (n)`), `times(n) x grid(m)` and `rows(...) x grid(m)`.

use super::Checker;
use crate::lang::ast::{Expr, ExprKind, Name, Object, Points, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::PointSet;

impl<'a> Checker<'a> {
    fn no_points(&mut self, span: Span, name: &Name) {
        self.err(
            Diagnostic::error(span, format!("loss term `{}` has no points", name.text))
                .label("zero points")
                .help("a term's value is a mean over its points; give it at least one"),
        );
    }

    pub(super) fn points(&mut self, name: &Name, p: &Points) -> Option<PointSet> {
        match p {
            Points::Object(o) => match o.name.text.as_str() {
                "interior" => {
                    let [a] = o.args.as_slice() else {
                        self.err(
                            Diagnostic::error(o.span, "interior(...) takes one count")
                                .label("e.g. interior(12000)"),
                        );
                        return None;
                    };
                    let e = self.svalue_expr(&a.value, "a point count")?;
                    let n = self.setting_count(e, "a point count", true)?;
                    if n == 0 {
                        self.no_points(e.span, name);
                        return None;
                    }
                    Some(PointSet::Interior { n: n as usize })
                }
                "rows" => {
                    let sel = self.rows(o)?;
                    if let Some(t) = &self.datasets[sel.dataset].table
                        && sel.by.is_none()
                        && t.rows.is_empty()
                    {
                        self.no_points(o.span, name);
                        return None;
                    }
                    Some(PointSet::Rows(sel))
                }
                other => {
                    self.err(
                        Diagnostic::error(o.name.span, format!("unknown point set `{other}`"))
                            .label("not a point set")
                            .help("expected interior(n), rows(data, ...), `x = value (n)` or `times(n) x grid(m)`"),
                    );
                    None
                }
            },
            Points::Slice {
                coord, at, count, ..
            } => {
                let c = self.coordinate_arg(
                    &Expr {
                        kind: ExprKind::Name(coord.clone()),
                        span: coord.span,
                    },
                    "a slice",
                );
                let v = self.setting_number(at, "the slice position");
                let n = self.setting_count(count, "a point count", true);
                let (c, v, n) = (c?, v?, n?);
                let k = &self.coords[c];
                if v < k.lo || v > k.hi {
                    let msg = format!("{} = {v} is outside the domain", k.name);
                    let lab = format!("{} is in [{}, {}]", k.name, k.lo, k.hi);
                    self.err(Diagnostic::error(at.span, msg).label(lab));
                    return None;
                }
                if n == 0 {
                    self.no_points(count.span, name);
                    return None;
                }
                Some(PointSet::Slice {
                    coord: c,
                    at: v,
                    n: n as usize,
                })
            }
            Points::RowsGrid { rows, grid, span } => self.rows_grid(name, rows, grid, *span),
            Points::Slices {
                times,
                draw,
                grid,
                span,
            } => self.time_slices(name, times, draw.as_ref(), grid, *span),
        }
    }

    /// `times(n) x grid(m)` or `times(n, stratified) x grid(m)`.
    fn time_slices(
        &mut self,
        name: &Name,
        times: &Expr,
        draw: Option<&Name>,
        grid: &Expr,
        span: Span,
    ) -> Option<PointSet> {
        let stratified = match draw {
            None => false,
            Some(d) if d.text == "stratified" => true,
            Some(d) => {
                self.err(
                    Diagnostic::error(d.span, format!("unknown way to draw times `{}`", d.text))
                        .label("expected `stratified`")
                        .help("`times(n)` draws n uniform times; `times(n, stratified)` one in each n-th of the window"),
                );
                return None;
            }
        };
        let t = self.setting_count(times, "a number of times", true);
        let m = self.setting_count(grid, "a grid size", true);
        let (t, m) = (t?, m?);
        let time = self.grid_time(span, "times(n) x grid(m)")?;
        if t == 0 || m == 0 {
            self.no_points(span, name);
            return None;
        }
        if m < 2 {
            self.err(
                Diagnostic::error(grid.span, "a trapezoid grid needs at least 2 points")
                    .label("too few"),
            );
            return None;
        }
        Some(PointSet::Slices {
            times: t as usize,
            stratified,
            grid: m as usize,
            space: 1 - time,
            time,
        })
    }

    /// `rows(obs, ...) x grid(m)`.
    fn rows_grid(
        &mut self,
        name: &Name,
        rows: &Object,
        grid: &Expr,
        span: Span,
    ) -> Option<PointSet> {
        if rows.name.text != "rows" {
            self.err(
                Diagnostic::error(rows.name.span, format!("`{} x grid(m)` is not a point set", rows.name.text))
                    .label("expected rows(data, ...)")
                    .help("a grid is laid at data rows (`rows(obs) x grid(m)`) or at sampled times (`times(n) x grid(m)`)"),
            );
            return None;
        }
        let sel = self.rows(rows);
        let m = self.setting_count(grid, "a grid size", true);
        let (sel, m) = (sel?, m?);
        let time = self.grid_time(span, "rows(...) x grid(m)")?;
        let ds = &self.datasets[sel.dataset];
        let t_name = self.coords[time].name.clone();
        if !ds.columns.contains(&t_name) {
            let msg = format!("`{}` has no column `{t_name}` for the rows' times", ds.name);
            let help = format!("its columns are: {}", ds.columns.join(", "));
            self.err(
                Diagnostic::error(rows.span, msg)
                    .label("each row's grid lies at its time")
                    .help(help),
            );
            return None;
        }
        if m == 0 {
            self.no_points(grid.span, name);
            return None;
        }
        if m < 2 {
            self.err(
                Diagnostic::error(grid.span, "a grid needs at least 2 points").label("too few"),
            );
            return None;
        }
        Some(PointSet::RowsGrid {
            sel,
            grid: m as usize,
            space: 1 - time,
            time,
        })
    }

    /// The time coordinate of a `… x grid(m)` point set, which needs a domain of time and
    /// exactly one space coordinate (the grid's); `None` with a diagnostic otherwise.
    fn grid_time(&mut self, span: Span, form: &str) -> Option<usize> {
        let Some(time) = self.time else {
            self.err(
                Diagnostic::error(span, format!("`{form}` needs a time coordinate"))
                    .label("the domain has none"),
            );
            return None;
        };
        if self.coords.len() != 2 {
            self.err(
                Diagnostic::error(
                    span,
                    format!("`{form}` needs exactly one space coordinate besides time"),
                )
                .label("ambiguous grid"),
            );
            return None;
        }
        Some(time)
    }
}
