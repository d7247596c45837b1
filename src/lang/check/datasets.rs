//! Data sets (`data obs = csv("obs.csv", columns = [...])`) and row selections
//! (`rows(obs, t = [0, 0.5])`): the file is read when the spec is checked, so a missing
//! column or a selection that matches no row is reported at the spec's line.

use std::ops::ControlFlow;

use super::Checker;
use super::settings::{Block, Entry, Key, Kind, Positional};
use crate::expr::print::fmt_num;
use crate::expr::{Id, Node};
use crate::lang::ast::{Expr, ExprKind, Name, Object, SValue, Span};
use crate::lang::data::Table;
use crate::lang::diag::{Diagnostic, ReadError, suggest};
use crate::lang::model::Coord;
use crate::lang::model::{Dataset, RowSelect};

/// `csv("path", columns = [...])`: the path is the one value without a key.
const CSV: Block = Block::new(
    "csv",
    &[
        Key::new("columns", Kind::Names("a column")),
        Key::new("key", Kind::Names("a column")),
    ],
    Positional::Custom,
);

impl<'a> Checker<'a> {
    pub(super) fn dataset(&mut self, name: &Name, source: &Object) {
        if source.name.text != "csv" {
            self.err(
                Diagnostic::error(
                    source.name.span,
                    format!("unknown data source `{}`", source.name.text),
                )
                .label("expected `csv(\"path\")`"),
            );
            return;
        }
        let mut path: Option<(String, Span)> = None;
        let s = self.settings_with(&CSV, &source.args, |this, entry| {
            match entry {
                Entry::Positional(SValue::Str(s, sp)) if path.is_none() => {
                    path = Some((s.clone(), *sp))
                }
                Entry::Positional(v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected the file path as a quoted string")
                            .label("csv(\"path\", columns = [...])"),
                    );
                }
                Entry::Key(..) => unreachable!("csv has no custom keys"),
            }
            ControlFlow::Continue(())
        });
        let declared = s.names("columns");
        let key = s.names("key").unwrap_or_default();
        let Some((path_text, path_span)) = path else {
            self.err(
                Diagnostic::error(source.span, "csv(...) needs a file path")
                    .label("e.g. csv(\"../data/obs.csv\")"),
            );
            return;
        };
        let resolved = self.base_dir.join(&path_text);
        let mut columns: Vec<String> = declared.iter().flatten().map(|n| n.text.clone()).collect();
        let mut table = None;
        // Messages name the file as written in the spec: the resolved path depends on where
        // the spec was loaded from, and diagnostics must read the same on every machine.
        match crate::lang::diag::read_text(&resolved) {
            Ok(text) => match Table::parse(&path_text, &text) {
                Ok(t) => {
                    for n in declared.iter().flatten() {
                        if t.column(&n.text).is_none() {
                            let mut d = Diagnostic::error(
                                n.span,
                                format!("data column `{}` is not in {path_text}", n.text),
                            )
                            .label("declared here")
                            .help(format!("the file's columns are: {}", t.columns.join(", ")));
                            if let Some(s) = suggest(&n.text, t.columns.iter().map(String::as_str))
                            {
                                d = d.help(format!("did you mean `{s}`?"));
                            }
                            self.err(d);
                        }
                    }
                    if declared.is_none() {
                        columns = t.columns.clone();
                    }
                    self.rows_unique(&t, &path_text, &key, source.span);
                    table = Some(t);
                }
                Err(e) => {
                    self.err(
                        Diagnostic::error(path_span, format!("cannot read data: {e}"))
                            .label("this file"),
                    );
                }
            },
            Err(ReadError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
                self.err(
                    Diagnostic::warning(path_span, crate::lang::data::missing_file_message(&path_text))
                        .label("referenced here")
                        .help("the path is relative to the spec file's directory")
                        .help("`talus simulate` generates the synthetic twin record; commands that need the data refuse until it exists"),
                );
            }
            Err(e) => {
                self.err(
                    // A located reason reads as the CSV parser's do; the others say the
                    // file could not be read at all.
                    Diagnostic::error(
                        path_span,
                        match e {
                            ReadError::NotUtf8 { .. } => {
                                format!("cannot read data: {}", e.describe(&path_text))
                            }
                            _ => e.describe(&path_text),
                        },
                    )
                    .label("this file"),
                );
            }
        }
        self.datasets.push(Dataset {
            name: name.text.clone(),
            path_text,
            path: resolved,
            columns,
            table,
            span: name.span,
        });
    }

    /// A row that repeats another is counted twice by every term that reads it (a warning);
    /// with `key = [t]` the file holds one row per value of the key columns, and two rows
    /// with the same key that differ elsewhere are refused, with both lines.
    fn rows_unique(&mut self, t: &Table, path: &str, key: &[Name], source: Span) {
        let mut cols = vec![];
        for n in key {
            match t.column(&n.text) {
                Some(c) => cols.push(c),
                None => {
                    self.err(
                        Diagnostic::error(
                            n.span,
                            format!("key column `{}` is not in {path}", n.text),
                        )
                        .label("named as the key here")
                        .help(format!("the file's columns are: {}", t.columns.join(", "))),
                    );
                    return;
                }
            }
        }
        let rank = |r: usize| {
            cols.iter()
                .map(move |&c| t.rows[r][c])
                .chain(t.rows[r].iter().copied())
        };
        let mut order: Vec<usize> = (0..t.rows.len()).collect();
        order.sort_by(|&a, &b| {
            rank(a)
                .partial_cmp(rank(b))
                .expect("table values are finite")
        });
        let span = key.first().map_or(source, |n| n.span);
        let mut repeats: Vec<(usize, usize)> = vec![];
        for pair in order.windows(2) {
            let (a, b) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
            let same_key = cols.iter().all(|&c| t.rows[a][c] == t.rows[b][c]);
            if t.rows[a] == t.rows[b] {
                repeats.push((a, b));
            } else if !cols.is_empty() && same_key {
                let c = (0..t.columns.len())
                    .find(|&c| t.rows[a][c] != t.rows[b][c])
                    .expect("the rows differ");
                let at = t.values_at(a, &cols);
                self.err(
                    Diagnostic::error(
                        span,
                        format!(
                            "{path}:{} and {path}:{} both have {} but give {} = {} and {}",
                            t.lines[a], t.lines[b], at, t.columns[c], t.rows[a][c], t.rows[b][c]
                        ),
                    )
                    .label("the key names one row per value")
                    .help("keep one of the rows"),
                );
                return;
            }
        }
        if let Some(&(a, b)) = repeats.first() {
            let more = match repeats.len() {
                1 => String::new(),
                n => format!(" ({n} repeated rows in all)"),
            };
            self.err(
                Diagnostic::warning(
                    source,
                    format!("{path}:{} repeats {path}:{}{more}", t.lines[b], t.lines[a]),
                )
                .label("in this data set")
                .help("a term that reads both rows counts the value twice"),
            );
        }
    }

    /// `rows(obs)` or `rows(obs, column = [values])`. Its key is a column of the data, not one
    /// of a fixed set, so it is read here rather than by a `settings::Block`.
    pub(super) fn rows(&mut self, o: &Object) -> Option<RowSelect> {
        let mut args = o.args.iter();
        let Some(first) = args.next() else {
            self.err(
                Diagnostic::error(o.span, "rows(...) needs a data set").label("e.g. rows(obs)"),
            );
            return None;
        };
        let ds_name = match (&first.key, &first.value) {
            (
                None,
                SValue::Expr(Expr {
                    kind: ExprKind::Name(n),
                    ..
                }),
            ) => n.clone(),
            _ => {
                self.err(
                    Diagnostic::error(first.value.span(), "expected the name of a data set")
                        .label("e.g. rows(obs)"),
                );
                return None;
            }
        };
        let Some(ds) = self.datasets.iter().position(|d| d.name == ds_name.text) else {
            let cands: Vec<String> = self.datasets.iter().map(|d| d.name.clone()).collect();
            let mut d = Diagnostic::error(
                ds_name.span,
                format!("undefined data set `{}`", ds_name.text),
            )
            .label("not declared with `data`");
            if let Some(s) = suggest(&ds_name.text, cands.iter().map(String::as_str)) {
                d = d.help(format!("did you mean `{s}`?"));
            }
            self.err(d);
            return None;
        };
        let mut by = None;
        for a in args {
            let Some(k) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `column = [values]`")
                        .label("selects rows by a column's values"),
                );
                return None;
            };
            if by.is_some() {
                self.err(
                    Diagnostic::error(k.span, "rows(...) selects by one column")
                        .label("second selection"),
                );
                return None;
            }
            if !self.datasets[ds].columns.contains(&k.text) {
                let cols = self.datasets[ds].columns.join(", ");
                self.err(
                    Diagnostic::error(
                        k.span,
                        format!("`{}` is not a column of `{}`", k.text, ds_name.text),
                    )
                    .label("not in the data")
                    .help(format!("its columns are: {cols}")),
                );
                return None;
            }
            let vals = self.number_list(&a.value, "row selection values")?;
            let mut missing = vec![];
            if let Some(t) = &self.datasets[ds].table
                && let Some(col) = t.column(&k.text)
            {
                let items: Vec<Span> = match &a.value {
                    SValue::List(items, _) => items.iter().map(SValue::span).collect(),
                    v => vec![v.span(); vals.len()],
                };
                for (v, sp) in vals.iter().zip(items) {
                    if t.rows_where(col, *v).is_empty() {
                        let d = Diagnostic::error(
                            sp,
                            format!("no row of `{}` has {} = {v}", ds_name.text, k.text),
                        )
                        .label("selects nothing")
                        .help(column_values(
                            t,
                            col,
                            &k.text,
                            &self.datasets[ds].path_text,
                        ));
                        missing.push(d);
                    }
                }
            }
            for d in missing {
                self.err(d);
            }
            by = Some((k.text.clone(), vals));
        }
        Some(RowSelect {
            dataset: ds,
            by,
            span: o.span,
        })
    }
}

/// "the values of t in obs.csv are: 0, 0.5, 1", for a row selection that matched nothing.
fn column_values(t: &Table, col: usize, name: &str, path: &str) -> String {
    const SHOWN: usize = 12;
    let mut distinct: Vec<f64> = vec![];
    for r in &t.rows {
        if !distinct.contains(&r[col]) {
            distinct.push(r[col]);
        }
    }
    if distinct.is_empty() {
        return format!("{path} has no rows");
    }
    let shown: Vec<String> = distinct.iter().take(SHOWN).map(f64::to_string).collect();
    let more = if distinct.len() > SHOWN {
        format!(", ... ({} values in all)", distinct.len())
    } else {
        String::new()
    };
    format!(
        "the values of {name} in {path} are: {}{more}",
        shown.join(", ")
    )
}

impl Checker<'_> {
    /// Every selected row where `body` evaluates the network lies in the domain: a site
    /// coordinate that is a column of the data (`u(x_obs, t)` on rows) takes each row's
    /// value there, and a value outside the domain would train the network where the spec
    /// does not define it. The first such value is reported, with its place in the file.
    pub(super) fn rows_in_domain(
        &mut self,
        sel: &RowSelect,
        body: Id,
        span: Span,
        row_time: Option<usize>,
    ) {
        let Some((ds, table, rows)) = self.selected_rows(sel) else {
            return;
        };
        let mut sites: Vec<u8> = self.g.leaves(&[body]).iter().map(|l| l.site).collect();
        sites.sort();
        sites.dedup();
        for site in sites {
            let coords = &self.g.sites[site as usize].coords;
            for (c, &id) in coords.iter().enumerate() {
                let Some(col) = self.row_column(table, id, row_time) else {
                    continue;
                };
                let name = &table.columns[col];
                let Coord {
                    name: coord,
                    lo,
                    hi,
                } = &self.coords[c];
                let outside = rows.iter().find(|&&r| {
                    let v = table.rows[r][col];
                    !(v >= *lo && v <= *hi)
                });
                if let Some(&r) = outside {
                    let d = Diagnostic::error(
                        span,
                        format!(
                            "{}:{}: `{name}` = {} lies outside the domain of {coord}, [{}, {}]",
                            ds.path_text,
                            table.lines[r],
                            table.rows[r][col],
                            fmt_num(*lo),
                            fmt_num(*hi)
                        ),
                    )
                    .label(format!("the network is evaluated at {name} here"))
                    .help("every row a term uses must lie in the domain: correct the row, or leave it out of the selection");
                    self.err(d);
                    return;
                }
            }
        }
    }

    /// The data set of `sel`, its table and the rows `sel` selects, if the file was read.
    fn selected_rows(&self, sel: &RowSelect) -> Option<(&Dataset, &Table, Vec<usize>)> {
        let ds = &self.datasets[sel.dataset];
        let table = ds.table.as_ref()?;
        let rows = table.select(sel.by.as_ref())?;
        Some((ds, table, rows))
    }

    /// The column of the data a node of a rows term takes each row's value from: a column
    /// named in the body (`x_obs`), or the rows' times (`row_time`) of `rows(...) x grid(m)`.
    fn row_column(&self, table: &Table, id: Id, row_time: Option<usize>) -> Option<usize> {
        match self.g.node(id) {
            Node::Input(k) => table.column(&self.g.input_names[k as usize]),
            Node::Coord(c) if Some(c as usize) == row_time => {
                table.column(&self.coords[c as usize].name)
            }
            _ => None,
        }
    }

    /// No two selected rows ask the network for different values at the same points: the
    /// columns at which `body` evaluates it (`x_obs`, `t` in `u(x_obs, t)`) place a row, and
    /// the other columns it reads (`u_obs`) are what the row asks for there. Two rows that
    /// agree on the first and differ in the second pull the fit towards a compromise neither
    /// row records, so the first such pair is refused with both lines.
    pub(super) fn rows_agree(
        &mut self,
        sel: &RowSelect,
        body: Id,
        span: Span,
        row_time: Option<usize>,
    ) {
        let Some((ds, table, rows)) = self.selected_rows(sel) else {
            return;
        };
        let column_of = |id: Id| self.row_column(table, id, row_time);
        let mut place: Vec<usize> = self
            .g
            .leaves(&[body])
            .iter()
            .flat_map(|l| self.g.sites[l.site as usize].coords.iter().copied())
            .filter_map(column_of)
            .collect();
        place.sort();
        place.dedup();
        let mut wanted: Vec<usize> = self
            .g
            .reachable(&[body])
            .into_iter()
            .filter_map(column_of)
            .filter(|c| !place.contains(c))
            .collect();
        wanted.sort();
        wanted.dedup();
        if wanted.is_empty() {
            return;
        }
        let at = |r: usize| place.iter().map(move |&c| table.rows[r][c]);
        let mut order = rows.clone();
        order.sort_by(|&a, &b| at(a).partial_cmp(at(b)).expect("table values are finite"));
        for pair in order.windows(2) {
            let (a, b) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
            if !at(a).eq(at(b)) {
                continue;
            }
            let Some(&c) = wanted
                .iter()
                .find(|&&c| table.rows[a][c] != table.rows[b][c])
            else {
                continue;
            };
            let where_ = table.values_at(a, &place);
            let d = Diagnostic::error(
                span,
                format!(
                    "{path}:{} and {path}:{} conflict: both put the network at {} but give {} = {} and {}",
                    table.lines[a],
                    table.lines[b],
                    where_,
                    table.columns[c],
                    table.rows[a][c],
                    table.rows[b][c],
                    path = ds.path_text,
                ),
            )
            .label("this term reads both rows")
            .help("keep one of the rows, or leave one out of the selection");
            self.err(d);
            return;
        }
    }
}
