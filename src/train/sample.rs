//! Drawing the points of each loss term for one step, as the term's point set says.
//!
//! Time is restricted to the current window: interior and boundary points have
//! t ~ U[t_lo, window], and the sampled times of integral terms too. Rows terms take their
//! selected data rows (gating by the window happens in the tape, so a row's contribution
//! switches on exactly when the window reaches it). Integral terms are laid out group-major:
//! point `g * m + k` is grid node `k` at sampled time `g`. Grids at data rows are laid out
//! the same way, row-major, with the row's columns repeated at each of its points.

use std::fmt;

use crate::exec::Float;
use crate::exec::loss::TermBatch;
use crate::spec::Model;
use crate::spec::data::Table;
use crate::spec::model::{PointSet, RowSelect};

/// A term that cannot be sampled (its data is missing).
#[derive(Clone, Debug, PartialEq)]
pub struct SampleError(pub String);

impl fmt::Display for SampleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SampleError {}

/// The rows a selection picks, in file order.
pub fn selected_rows(m: &Model, sel: &RowSelect) -> Result<Vec<usize>, SampleError> {
    let ds = &m.datasets[sel.dataset];
    let table = ds.table.as_ref().ok_or_else(|| {
        SampleError(format!(
            "data set `{}` needs {}, which does not exist (generate the synthetic twin with `talus simulate`)",
            ds.name, ds.path_text
        ))
    })?;
    Ok(table
        .select(sel.by.as_ref())
        .expect("the column was checked"))
}

/// The graph's data inputs at `rows` of `table`, each row's value `repeat` times in a row
/// (empty for inputs that are not columns of the table).
fn row_inputs<F: Float>(m: &Model, table: &Table, rows: &[usize], repeat: usize) -> Vec<Vec<F>> {
    (m.graph.input_names.iter())
        .map(|name| match table.column(name) {
            Some(c) => (rows.iter())
                .flat_map(|&r| std::iter::repeat_n(F::from_f64(table.rows[r][c]), repeat))
                .collect(),
            None => vec![],
        })
        .collect()
}

/// Number of points term `k` draws per step, after scaling counts by `points` (≥ 1 each).
pub fn scaled(n: usize, points: f64) -> usize {
    ((n as f64 * points).round() as usize).max(1)
}

/// Whether to leave a draw at point `i` for a stop request, polled every 2^16 points: a
/// billion points take seconds to draw, and a stop must not wait for them. The batch then
/// holds the points drawn so far, and the trainer drops the step (see `phase_adam`).
fn stop_requested(i: usize) -> bool {
    i % (1 << 16) == 0 && crate::interrupt::requested().is_some()
}

/// Fills `batch` with the points of term `k` at `window`; `uniform` yields U[0, 1).
pub fn sample_term<F: Float>(
    m: &Model,
    k: usize,
    window: f64,
    points: f64,
    uniform: &mut dyn FnMut() -> f64,
    batch: &mut TermBatch<F>,
) -> Result<(), SampleError> {
    let nc = m.coords.len();
    let time = m.time;
    let t_hi = |c: usize| {
        if Some(c) == time {
            window.clamp(m.coords[c].lo, m.coords[c].hi)
        } else {
            m.coords[c].hi
        }
    };
    let mut draw = |c: usize| {
        let lo = m.coords[c].lo;
        F::from_f64(lo + (t_hi(c) - lo) * uniform())
    };
    batch.inputs.clear();
    batch.group_coords.clear();
    batch.grid_weights.clear();
    batch.coords.resize(nc, vec![]);
    match &m.losses[k].points {
        PointSet::Interior { n } => {
            let n = scaled(*n, points);
            batch.n = n;
            for c in batch.coords.iter_mut() {
                c.clear();
            }
            // Point-major draws so a point's coordinates come from consecutive numbers.
            for i in 0..n {
                if stop_requested(i) {
                    batch.n = i;
                    break;
                }
                for c in 0..nc {
                    let v = draw(c);
                    batch.coords[c].push(v);
                }
            }
        }
        PointSet::Slice { coord, at, n } => {
            let n = scaled(*n, points);
            batch.n = n;
            for c in batch.coords.iter_mut() {
                c.clear();
            }
            for i in 0..n {
                if stop_requested(i) {
                    batch.n = i;
                    break;
                }
                for c in 0..nc {
                    let v = if c == *coord {
                        F::from_f64(*at)
                    } else {
                        draw(c)
                    };
                    batch.coords[c].push(v);
                }
            }
        }
        PointSet::Rows(sel) => {
            let rows = selected_rows(m, sel)?;
            let table = m.datasets[sel.dataset]
                .table
                .as_ref()
                .expect("selected_rows checked");
            batch.n = rows.len();
            batch.coords.clear();
            batch.inputs = row_inputs(m, table, &rows, 1);
        }
        PointSet::RowsGrid {
            sel,
            grid,
            space,
            time,
        } => {
            let rows = selected_rows(m, sel)?;
            let table = m.datasets[sel.dataset]
                .table
                .as_ref()
                .expect("selected_rows checked");
            let t_col = table
                .column(&m.coords[*time].name)
                .expect("checked: the data has the time column");
            let g = *grid;
            batch.n = rows.len() * g;
            let (lo, hi) = (m.coords[*space].lo, m.coords[*space].hi);
            let dx = (hi - lo) / (g - 1) as f64;
            for c in batch.coords.iter_mut() {
                c.clear();
            }
            for &r in &rows {
                for j in 0..g {
                    batch.coords[*space].push(F::from_f64(lo + j as f64 * dx));
                    batch.coords[*time].push(F::from_f64(table.rows[r][t_col]));
                }
            }
            // Every column of a row at each of its grid points.
            batch.inputs = row_inputs(m, table, &rows, g);
        }
        PointSet::Slices {
            times,
            stratified,
            grid,
            space,
            time,
        } => {
            let (t, g) = (scaled(*times, points), *grid);
            batch.n = t * g;
            let (lo, hi) = (m.coords[*space].lo, m.coords[*space].hi);
            let dx = (hi - lo) / (g - 1) as f64;
            let ts: Vec<F> = if *stratified {
                // One uniform time in each of t equal sub-intervals of [t_lo, window].
                let (t_lo, t_top) = (m.coords[*time].lo, t_hi(*time));
                let width = (t_top - t_lo) / t as f64;
                (0..t)
                    .map(|i| F::from_f64(t_lo + (i as f64 + uniform()) * width))
                    .collect()
            } else {
                (0..t).map(|_| draw(*time)).collect()
            };
            for c in batch.coords.iter_mut() {
                c.clear();
            }
            for &tv in &ts {
                for j in 0..g {
                    batch.coords[*space].push(F::from_f64(lo + j as f64 * dx));
                    batch.coords[*time].push(tv);
                }
            }
            batch.group_coords = vec![vec![]; nc];
            batch.group_coords[*time] = ts;
            batch.grid_weights = (0..g)
                .map(|j| F::from_f64(if j == 0 || j == g - 1 { dx / 2.0 } else { dx }))
                .collect();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(times: &str) -> Model {
        let text = format!(
            "domain x in [0, 1], time t in [0, 2]\n\
             network (x, t) -> (u): mlp(hidden = [4], activation = tanh, init = xavier)\n\
             loss mass on {times} x grid(3): (integral(u, x) - 1)^2\n"
        );
        let src = crate::spec::Source::new("t.pinn", &text);
        crate::spec::check_source(&src, std::path::Path::new("."))
            .0
            .expect("valid")
    }

    fn times(spec: &str, draws: &[f64]) -> Vec<f64> {
        let m = model(spec);
        let mut it = draws.iter().copied();
        let mut batch = TermBatch::<f64>::default();
        sample_term(&m, 0, 1.6, 1.0, &mut || it.next().unwrap(), &mut batch).unwrap();
        batch.group_coords[1].clone()
    }

    #[test]
    fn stratified_times_fall_one_in_each_part_of_the_window() {
        // Window [0, 1.6] in 4 parts of 0.4: the i-th draw lands in the i-th part.
        let got = times("times(4, stratified)", &[0.5, 0.0, 0.99, 0.25]);
        let want = [0.2, 0.4, 0.8 + 0.396, 1.2 + 0.1];
        for (a, b) in got.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{got:?}");
        }
        // The same draws i.i.d.: anywhere in the window.
        let iid = times("times(4)", &[0.5, 0.0, 0.99, 0.25]);
        assert_eq!(iid, vec![0.8, 0.0, 0.99 * 1.6, 0.4]);
    }
}
