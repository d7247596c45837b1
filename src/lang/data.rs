//! Observation tables: small numeric CSV files with a header row of column names.
//!
//! Lines starting with `#` are comments (the twin record says there that it is synthetic).
//! Every error names the file, line and column.

use std::fmt;
use std::path::Path;

/// A numeric table.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows of values, one value per column.
    pub rows: Vec<Vec<f64>>,
    /// 1-based source line of each row.
    pub lines: Vec<usize>,
}

/// A CSV problem, with its place.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// File path.
    pub path: String,
    /// 1-based line (0 if the file could not be read).
    pub line: usize,
    /// 1-based column (0 if not applicable).
    pub col: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.col) {
            (0, _) => write!(f, "{}: {}", self.path, self.message),
            (l, 0) => write!(f, "{}:{l}: {}", self.path, self.message),
            (l, c) => write!(f, "{}:{l}:{c}: {}", self.path, self.message),
        }
    }
}

impl std::error::Error for DataError {}

impl Table {
    /// Reads and parses a CSV file.
    pub fn read(path: &Path) -> Result<Table, DataError> {
        let text = super::diag::read_text(path).map_err(|e| {
            let (line, col) = match e {
                super::diag::ReadError::NotUtf8 { line, col, .. } => (line, col),
                _ => (0, 0),
            };
            let message = match e {
                super::diag::ReadError::NotUtf8 { .. } => e.reason(),
                _ => format!("cannot read: {}", e.reason()),
            };
            DataError {
                path: path.display().to_string(),
                line,
                col,
                message,
            }
        })?;
        Table::parse(&path.display().to_string(), &text)
    }

    /// Parses CSV text; `path` is only used in messages.
    pub fn parse(path: &str, text: &str) -> Result<Table, DataError> {
        let err = |line, col, message: String| DataError {
            path: path.into(),
            line,
            col,
            message,
        };
        let mut columns: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        // Excel's "CSV UTF-8" starts with a byte-order mark; it is not part of a column name.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim_end_matches('\r');
            if line.trim().is_empty() || line.trim_start().starts_with('#') {
                continue;
            }
            let fields = split_fields(line);
            match &columns {
                None => {
                    let mut names = Vec::new();
                    for (col, f) in &fields {
                        let n = f.trim();
                        if n.is_empty() {
                            return Err(err(line_no, *col, "empty column name in header".into()));
                        }
                        if names.iter().any(|m| m == n) {
                            return Err(err(line_no, *col, format!("duplicate column `{n}`")));
                        }
                        names.push(n.to_string());
                    }
                    columns = Some(names);
                }
                Some(names) => {
                    if fields.len() != names.len() {
                        return Err(err(
                            line_no,
                            0,
                            format!(
                                "{} fields, but the header has {} columns",
                                fields.len(),
                                names.len()
                            ),
                        ));
                    }
                    let mut row = Vec::with_capacity(fields.len());
                    for (col, f) in &fields {
                        let v: f64 = f.trim().parse().map_err(|_| {
                            err(
                                line_no,
                                *col,
                                format!("`{}` is not a number", shorten(f.trim())),
                            )
                        })?;
                        if !v.is_finite() {
                            return Err(err(
                                line_no,
                                *col,
                                format!("`{}` is not finite", shorten(f.trim())),
                            ));
                        }
                        row.push(v);
                    }
                    rows.push(row);
                    lines.push(line_no);
                }
            }
        }
        let columns = columns.ok_or_else(|| err(0, 0, "no header row".into()))?;
        Ok(Table {
            columns,
            rows,
            lines,
        })
    }

    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The rows a selection names: those whose column `by.0` equals one of the values
    /// `by.1`, in file order, or every row; `None` if the column is not in the table.
    pub fn select(&self, by: Option<&(String, Vec<f64>)>) -> Option<Vec<usize>> {
        let Some((col, vals)) = by else {
            return Some((0..self.rows.len()).collect());
        };
        let c = self.column(col)?;
        let mut rows: Vec<usize> = vals.iter().flat_map(|&v| self.rows_where(c, v)).collect();
        rows.sort();
        rows.dedup();
        Some(rows)
    }

    /// "t = 0.5, x_obs = 1": row `row`'s values in `columns`, for messages.
    pub fn values_at(&self, row: usize, columns: &[usize]) -> String {
        let pairs: Vec<String> = (columns.iter())
            .map(|&c| format!("{} = {}", self.columns[c], self.rows[row][c]))
            .collect();
        pairs.join(", ")
    }

    /// The rows whose `column` equals `value` (to 1e-9 relative).
    pub fn rows_where(&self, column: usize, value: f64) -> Vec<usize> {
        let tol = 1e-9 * value.abs().max(1.0);
        (0..self.rows.len())
            .filter(|&r| (self.rows[r][column] - value).abs() <= tol)
            .collect()
    }
}

/// Splits a line at commas, keeping each field's 1-based starting column.
fn split_fields(line: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, c) in line.char_indices() {
        if c == ',' {
            out.push((line[..start].chars().count() + 1, &line[start..i]));
            start = i + 1;
        }
    }
    out.push((line[..start].chars().count() + 1, &line[start..]));
    out
}

/// A cell as quoted in a message: whole up to 40 characters, else its start and length (a
/// 10 MB cell is not echoed).
fn shorten(cell: &str) -> String {
    const SHOWN: usize = 40;
    match cell.char_indices().nth(SHOWN) {
        None => cell.to_string(),
        Some((cut, _)) => format!("{}... ({} characters)", &cell[..cut], cell.chars().count()),
    }
}

/// The warning of a data file that does not exist, as `check` words it (a loader that needs
/// the data replaces it with an error at the term that reads the file).
pub fn missing_file_message(path_text: &str) -> String {
    format!("data file {path_text} does not exist")
}
