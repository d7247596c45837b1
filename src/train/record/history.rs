//! The run's tables, one row per step: `history.csv` (every term, total, learning rate),
//! `diagnostics.csv` (gradient norms, update size, monitors) and `balance.csv` (term
//! weights). Kept in memory and rewritten whole at each checkpoint, so a table on disk always
//! matches the checkpoint beside it; a resumed run reads them back up to its checkpoint.

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::lang::Model;
use crate::train::error::TrainError;

/// One table: its header and rows (comma-separated, no trailing newline).
pub(in crate::train) struct History {
    header: String,
    pub(in crate::train) rows: Vec<String>,
}

impl History {
    /// `history.csv`: per row every term's value, the total, the learning rate and each
    /// param's value (in the unit its spec wrote, column `param_NAME`).
    pub(in crate::train) fn new(m: &Model) -> History {
        let mut tail = ",total,lr".to_string();
        for p in &m.params {
            let _ = write!(tail, ",param_{}", p.name);
        }
        History::with_columns(m, "step,phase,window", "", &tail)
    }

    /// `diagnostics.csv`: per row the gradient norm of the total and of each term (0 for a
    /// term not active in the phase), the norm of the Adam update and of the parameters, and
    /// each monitor's value after the step.
    pub(in crate::train) fn diagnostics(m: &Model) -> History {
        let mut tail = ",update,params".to_string();
        for mon in &m.monitors {
            let _ = write!(tail, ",{}", mon.name);
        }
        History::with_columns(m, "step,phase,window,lr,grad_total", "grad_", &tail)
    }

    /// `balance.csv`: per update of a balanced phase, every term's balance weight after it.
    pub(in crate::train) fn balance(m: &Model) -> History {
        History::with_columns(m, "step,phase,window", "lambda_", "")
    }

    /// The loss terms' values in the last row of `history.csv` (its columns after step,
    /// phase and window), if it has one.
    pub(in crate::train) fn last_terms(&self, n_terms: usize) -> Option<Vec<f64>> {
        let row = self.rows.last()?;
        let values: Option<Vec<f64>> = (row.split(',').skip(3).take(n_terms))
            .map(|v| v.parse().ok())
            .collect();
        values.filter(|v| v.len() == n_terms)
    }

    /// The `total` column of `history.csv`'s last `count` rows (fewer if it has fewer),
    /// oldest first; `n_terms` loss-term columns come before it.
    pub(in crate::train) fn last_totals(&self, count: usize, n_terms: usize) -> Vec<f64> {
        let from = self.rows.len().saturating_sub(count);
        (self.rows[from..].iter())
            .filter_map(|r| r.split(',').nth(3 + n_terms)?.parse().ok())
            .collect()
    }

    /// The step of the last row, if there is one.
    pub(in crate::train) fn last_step(&self) -> Option<u64> {
        self.rows.last()?.split(',').next()?.parse().ok()
    }

    /// Drops the rows of global steps at or after `upto`.
    pub(in crate::train) fn truncate_to_step(&mut self, upto: u64) {
        self.rows.retain(|r| {
            r.split(',')
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .is_some_and(|v| v < upto)
        });
    }

    /// An empty table with this header (comma-separated column names).
    pub(in crate::train) fn plain(header: String) -> History {
        History {
            header,
            rows: vec![],
        }
    }

    /// The header line.
    pub(in crate::train) fn header(&self) -> &str {
        &self.header
    }

    /// An empty table whose header is `head`, a column per loss term (its name after
    /// `prefix`), then `tail`.
    pub(in crate::train) fn with_columns(
        m: &Model,
        head: &str,
        prefix: &str,
        tail: &str,
    ) -> History {
        let mut header = head.to_string();
        for t in &m.losses {
            let _ = write!(header, ",{prefix}{}", t.name);
        }
        header.push_str(tail);
        History {
            header,
            rows: vec![],
        }
    }

    pub(in crate::train) fn push_row(
        &mut self,
        step: u64,
        phase: &str,
        window: f64,
        numbers: &[f64],
    ) {
        let mut row = format!("{step},{phase},{window}");
        for v in numbers {
            let _ = write!(row, ",{v:e}");
        }
        self.rows.push(row);
    }

    /// A row of `history.csv`: `values` of the terms, `total`, `lr`, then `params` (the
    /// params' values in their spec's units).
    pub(in crate::train) fn push(
        &mut self,
        (step, phase, window): (u64, &str, f64),
        values: &[f64],
        (total, lr): (f64, f64),
        params: &[f64],
    ) {
        let mut row = format!("{step},{phase},{window}");
        for v in values {
            let _ = write!(row, ",{v:e}");
        }
        let _ = write!(row, ",{total:e},{lr:e}");
        for v in params {
            let _ = write!(row, ",{v:e}");
        }
        self.rows.push(row);
    }

    pub(in crate::train) fn write(&self, path: &Path) -> Result<(), TrainError> {
        let mut s = self.header.clone();
        s.push('\n');
        for r in &self.rows {
            s.push_str(r);
            s.push('\n');
        }
        Ok(write_atomic(path, s.as_bytes())?)
    }

    /// Rows of an earlier run up to (not including) global step `upto`, kept under the
    /// header of `h`.
    pub(in crate::train) fn read(
        mut h: History,
        path: &Path,
        upto: u64,
    ) -> Result<History, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|source| TrainError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        for line in text.lines().skip(1) {
            let step: u64 = line
                .split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(u64::MAX);
            if step < upto {
                h.rows.push(line.to_string());
            }
        }
        Ok(h)
    }
}
