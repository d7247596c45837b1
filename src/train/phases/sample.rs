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
use crate::lang::Model;
use crate::lang::data::Table;
use crate::lang::model::{PointSet, RowSelect};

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
    batch.inputs.clear();
    batch.group_coords.clear();
    batch.grid_weights.clear();
    batch.coords.resize(m.coords.len(), vec![]);
    let mut sampler = Sampler { m, window, uniform };
    match &m.losses[k].points {
        PointSet::Interior { n } => scattered(&mut sampler, scaled(*n, points), None, batch),
        PointSet::Slice { coord, at, n } => {
            scattered(&mut sampler, scaled(*n, points), Some((*coord, *at)), batch)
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
        } => rows_grid(m, sel, *grid, (*space, *time), batch)?,
        PointSet::Slices {
            times,
            stratified,
            grid,
            space,
            time,
        } => {
            let times = scaled(*times, points);
            slices(
                &mut sampler,
                times,
                *stratified,
                *grid,
                (*space, *time),
                batch,
            )
        }
    }
    Ok(())
}

/// Fills `batch` with `n` points drawn uniformly in the domain, time in the window (the
/// points of `interior(n)`, and the candidates of a residual-based redraw).
pub fn sample_interior<F: Float>(
    m: &Model,
    n: usize,
    window: f64,
    uniform: &mut dyn FnMut() -> f64,
    batch: &mut TermBatch<F>,
) {
    batch.inputs.clear();
    batch.group_coords.clear();
    batch.grid_weights.clear();
    batch.coords.resize(m.coords.len(), vec![]);
    let mut sampler = Sampler { m, window, uniform };
    scattered(&mut sampler, n, None, batch);
}

/// The time axis of `m` within `window`: the coordinate, its start, and the window's end
/// (the window clamped to the domain). None for a model without time.
pub fn time_span(m: &Model, window: f64) -> Option<(usize, f64, f64)> {
    let t = m.time?;
    let coord = &m.coords[t];
    Some((t, coord.lo, window.clamp(coord.lo, coord.hi)))
}

/// Uniform draws over the domain, with time restricted to the window.
struct Sampler<'a> {
    m: &'a Model,
    window: f64,
    uniform: &'a mut dyn FnMut() -> f64,
}

impl Sampler<'_> {
    /// The upper bound of coordinate `c`: the window for time, the domain's end otherwise.
    fn hi(&self, c: usize) -> f64 {
        match time_span(self.m, self.window) {
            Some((t, _, hi)) if t == c => hi,
            _ => self.m.coords[c].hi,
        }
    }

    /// One draw of coordinate `c`, uniform in [lo, hi).
    fn draw(&mut self, c: usize) -> f64 {
        let lo = self.m.coords[c].lo;
        lo + (self.hi(c) - lo) * (self.uniform)()
    }
}

/// `n` points drawn uniformly, point-major so a point's coordinates come from consecutive
/// numbers; `fixed` holds one coordinate at a value (a slice such as `t = 0`).
fn scattered<F: Float>(
    sampler: &mut Sampler,
    n: usize,
    fixed: Option<(usize, f64)>,
    batch: &mut TermBatch<F>,
) {
    batch.n = n;
    for c in batch.coords.iter_mut() {
        c.clear();
    }
    for i in 0..n {
        if stop_requested(i) {
            batch.n = i;
            break;
        }
        for c in 0..batch.coords.len() {
            let v = match fixed {
                Some((fc, at)) if fc == c => at,
                _ => sampler.draw(c),
            };
            batch.coords[c].push(F::from_f64(v));
        }
    }
}

/// The spacing of `g` grid nodes over the domain of coordinate `c`, and its start.
fn grid_spacing(m: &Model, c: usize, g: usize) -> (f64, f64) {
    let (lo, hi) = (m.coords[c].lo, m.coords[c].hi);
    (lo, (hi - lo) / (g - 1) as f64)
}

/// A grid of `g` space points at each selected row's time, row-major, with the row's columns
/// repeated at each of its points.
fn rows_grid<F: Float>(
    m: &Model,
    sel: &RowSelect,
    g: usize,
    (space, time): (usize, usize),
    batch: &mut TermBatch<F>,
) -> Result<(), SampleError> {
    let rows = selected_rows(m, sel)?;
    let table = m.datasets[sel.dataset]
        .table
        .as_ref()
        .expect("selected_rows checked");
    let t_col = table
        .column(&m.coords[time].name)
        .expect("checked: the data has the time column");
    batch.n = rows.len() * g;
    let (lo, dx) = grid_spacing(m, space, g);
    for c in batch.coords.iter_mut() {
        c.clear();
    }
    for &r in &rows {
        for j in 0..g {
            batch.coords[space].push(F::from_f64(lo + j as f64 * dx));
            batch.coords[time].push(F::from_f64(table.rows[r][t_col]));
        }
    }
    batch.inputs = row_inputs(m, table, &rows, g);
    Ok(())
}

/// A grid of `g` space points at each of `t` times drawn in the window (one in each of `t`
/// equal sub-intervals when `stratified`), group-major, with the trapezoid weights.
fn slices<F: Float>(
    sampler: &mut Sampler,
    t: usize,
    stratified: bool,
    g: usize,
    (space, time): (usize, usize),
    batch: &mut TermBatch<F>,
) {
    let m = sampler.m;
    batch.n = t * g;
    let (lo, dx) = grid_spacing(m, space, g);
    let ts: Vec<F> = if stratified {
        let (t_lo, t_top) = (m.coords[time].lo, sampler.hi(time));
        let width = (t_top - t_lo) / t as f64;
        (0..t)
            .map(|i| F::from_f64(t_lo + (i as f64 + (sampler.uniform)()) * width))
            .collect()
    } else {
        (0..t).map(|_| F::from_f64(sampler.draw(time))).collect()
    };
    for c in batch.coords.iter_mut() {
        c.clear();
    }
    for &tv in &ts {
        for j in 0..g {
            batch.coords[space].push(F::from_f64(lo + j as f64 * dx));
            batch.coords[time].push(tv);
        }
    }
    batch.group_coords = vec![vec![]; m.coords.len()];
    batch.group_coords[time] = ts;
    batch.grid_weights = (0..g)
        .map(|j| F::from_f64(if j == 0 || j == g - 1 { dx / 2.0 } else { dx }))
        .collect();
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
        let src = crate::lang::Source::new("t.pinn", &text);
        crate::lang::check_source(&src, std::path::Path::new("."))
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
