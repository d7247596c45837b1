//! `truth = csv("ref.csv")` in the evaluate block: true values from a file, for solutions
//! with no closed form. The file has a column per coordinate of the domain and one per
//! field compared (a field or a network output of the spec); `talus eval` evaluates the
//! network at every row and scores each field per time as `exact(...)` does. The file is
//! read when the spec is checked, so a missing column, a column that names nothing, or a
//! row outside the domain is reported at the spec's line (and the file's).

use std::ops::ControlFlow;

use super::settings::{Block, Entry, Positional};
use super::{Checker, Cx, Symbol, What};
use crate::expr::print::fmt_num;
use crate::lang::ast::{Name, Object, SValue, Span};
use crate::lang::data::Table;
use crate::lang::diag::{Diagnostic, ReadError, suggest};
use crate::lang::model::{TruthColumn, TruthTable};

/// `csv("path")`: the path is its one value.
const CSV: Block = Block::new("csv", &[], Positional::Custom);

/// Most rows a truth table may have (each is one network evaluation per field).
const MAX_TRUTH_ROWS: usize = 10_000_000;

impl Checker<'_> {
    /// `csv("ref.csv")` as a truth table, or `None` (with the errors reported).
    pub(super) fn truth_table(&mut self, o: &Object) -> Option<TruthTable> {
        let mut path: Option<(String, Span)> = None;
        self.settings_with(&CSV, &o.args, |this, entry| {
            match entry {
                Entry::Positional(SValue::Str(s, sp)) if path.is_none() => {
                    path = Some((s.clone(), *sp))
                }
                Entry::Positional(v) => this.err(
                    Diagnostic::error(v.span(), "expected the file path as a quoted string")
                        .label("truth = csv(\"path\")"),
                ),
                Entry::Key(..) => unreachable!("csv has no keys"),
            }
            ControlFlow::Continue(())
        });
        let Some((path_text, at)) = path else {
            self.err(
                Diagnostic::error(o.span, "csv(...) needs a file path")
                    .label("e.g. truth = csv(\"../data/reference.csv\")"),
            );
            return None;
        };
        let table = self.read_truth_file(&path_text, at)?;
        let coord_columns = self.truth_coordinates(&table, &path_text, at)?;
        let fields = self.truth_fields(&table, &coord_columns, at);
        if table.columns.len() == coord_columns.len() {
            self.err(
                Diagnostic::error(at, format!("{path_text} has no column of a field"))
                    .label("only coordinates")
                    .help("after the coordinates, one column per field compared (`x,t,u`)"),
            );
            return None;
        }
        if fields.len() + coord_columns.len() < table.columns.len() {
            return None; // a column named nothing: reported
        }
        self.truth_rows_in_domain(&table, &coord_columns, &path_text, at);
        Some(TruthTable {
            path_text,
            table,
            coord_columns,
            fields,
        })
    }

    fn read_truth_file(&mut self, path_text: &str, at: Span) -> Option<Table> {
        let resolved = self.base_dir.join(path_text);
        // Messages name the file as written: the resolved path depends on the machine.
        let parsed = crate::lang::diag::read_text(&resolved)
            .map_err(|e| match e {
                ReadError::Io(io) if io.kind() == std::io::ErrorKind::NotFound => {
                    format!("{path_text} does not exist")
                }
                e => e.describe(path_text),
            })
            .and_then(|text| Table::parse(path_text, &text).map_err(|e| e.to_string()));
        let table = match parsed {
            Ok(t) => t,
            Err(why) => {
                self.err(
                    Diagnostic::error(at, format!("cannot read the truth table: {why}"))
                        .label("this file")
                        .help("the path is relative to the spec file's directory"),
                );
                return None;
            }
        };
        if table.rows.is_empty() || table.rows.len() > MAX_TRUTH_ROWS {
            self.err(
                Diagnostic::error(at, format!("{path_text} has {} rows", table.rows.len()))
                    .label(format!("a truth table needs 1 to {MAX_TRUTH_ROWS} rows")),
            );
            return None;
        }
        Some(table)
    }

    /// The column of each coordinate, or `None` (reported) if one has none.
    fn truth_coordinates(&mut self, t: &Table, path_text: &str, at: Span) -> Option<Vec<usize>> {
        let names: Vec<String> = self.coords.iter().map(|c| c.name.clone()).collect();
        let missing: Vec<&str> = (names.iter())
            .filter(|n| t.column(n).is_none())
            .map(String::as_str)
            .collect();
        if missing.is_empty() {
            return Some(
                names
                    .iter()
                    .map(|n| t.column(n).expect("present"))
                    .collect(),
            );
        }
        self.err(
            Diagnostic::error(
                at,
                format!("{path_text} has no column `{}`", missing.join("`, `")),
            )
            .label("a truth table has a column per coordinate")
            .help(format!("the file's columns are: {}", t.columns.join(", "))),
        );
        None
    }

    /// Each column that is not a coordinate, as the field it names (errors for the others).
    fn truth_fields(&mut self, t: &Table, coords: &[usize], at: Span) -> Vec<TruthColumn> {
        let mut out = vec![];
        for (column, name) in t.columns.iter().enumerate() {
            if coords.contains(&column) {
                continue;
            }
            let known = self.field_names();
            if !known.iter().any(|k| k == name) {
                let mut d = Diagnostic::error(
                    at,
                    format!("truth column `{name}` is not a field of the spec"),
                )
                .label("a column after the coordinates names a field or network output");
                if let Some(s) = suggest(name, known.iter().map(String::as_str)) {
                    d = d.help(format!("did you mean `{s}`?"));
                }
                self.err(d);
                continue;
            }
            let model = self.name(
                &Name {
                    text: name.clone(),
                    span: at,
                },
                &Cx::new(What::Body),
            );
            self.check_jet_order(model, at);
            out.push(TruthColumn {
                field: name.clone(),
                model,
                column,
            });
        }
        out
    }

    /// The spec's fields and network outputs, by name (sorted, for stable suggestions).
    fn field_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (self.symbols.iter())
            .filter(|(_, (s, _))| matches!(s, Symbol::Field(_) | Symbol::Output(_)))
            .map(|(n, _)| n.clone())
            .collect();
        names.sort();
        names
    }

    /// A row whose point is outside the domain: the network was never trained there.
    fn truth_rows_in_domain(&mut self, t: &Table, coords: &[usize], path_text: &str, at: Span) {
        for (c, &col) in self.coords.clone().iter().zip(coords) {
            let bad =
                (t.rows.iter().zip(&t.lines)).find(|(r, _)| !(r[col] >= c.lo && r[col] <= c.hi));
            if let Some((row, line)) = bad {
                self.err(
                    Diagnostic::error(
                        at,
                        format!(
                            "{path_text}:{line}: {} = {} is outside the domain's [{}, {}]",
                            c.name,
                            fmt_num(row[col]),
                            fmt_num(c.lo),
                            fmt_num(c.hi)
                        ),
                    )
                    .label("the network is only trained within the domain"),
                );
            }
        }
    }
}
