//! Monitors: named scalars of the network's fields on fixed grids (`monitor wet = max(h) on
//! times(8) x grid(256)`), evaluated between steps for guards and diagnostics. Nothing here
//! knows what the fields mean.

use faer::Par;

use crate::compile::{CompileError, TermProgram};
use crate::exec::loss::{TermBatch, TermEngine};
use crate::exec::{Float, Net};
use crate::lang::Model;
use crate::lang::model::{Monitor, Reduce};

/// Engines and grids of every monitor of a model.
pub struct Monitors<F: Float> {
    engines: Vec<TermEngine<F>>,
    batch: TermBatch<F>,
}

impl<F: Float> Monitors<F> {
    /// Compiles every monitor of `m`; networks run with `par`.
    pub fn new(m: &Model, par: Par) -> Result<Monitors<F>, CompileError> {
        let engines = (m.monitors.iter())
            .map(|mon| {
                let p = TermProgram::for_field(m, &mon.name, mon.field)?;
                Ok(TermEngine::new(&p, par))
            })
            .collect::<Result<_, CompileError>>()?;
        Ok(Monitors {
            engines,
            batch: TermBatch::default(),
        })
    }

    /// Every monitor's value at `window` with the params at `params`, in the order of
    /// [`Model::monitors`].
    pub fn values(&mut self, m: &Model, net: &Net<F>, params: &[F], window: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(m.monitors.len());
        for (mon, eng) in m.monitors.iter().zip(&mut self.engines) {
            fill_grid(m, mon, window, &mut self.batch);
            eng.evaluate(net, params, &self.batch, F::from_f64(window), None);
            out.push(reduce(mon.reduce, eng.body_values()));
        }
        out
    }
}

/// The times of a monitor at `window`: `n` times from the time domain's start to the window,
/// both included (one time: the window itself).
pub fn monitor_times(lo: f64, window: f64, n: usize) -> Vec<f64> {
    let hi = window.max(lo);
    match n {
        0 => vec![],
        1 => vec![hi],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

fn fill_grid<F: Float>(m: &Model, mon: &Monitor, window: f64, batch: &mut TermBatch<F>) {
    let (time, space) = (&m.coords[mon.time], &m.coords[mon.space]);
    let times = monitor_times(time.lo, window, mon.times);
    let g = mon.grid;
    batch.n = times.len() * g;
    batch.coords.resize(m.coords.len(), vec![]);
    batch.coords.iter_mut().for_each(Vec::clear);
    for &t in &times {
        for j in 0..g {
            let x = space.lo + (space.hi - space.lo) * j as f64 / (g - 1).max(1) as f64;
            batch.coords[mon.space].push(F::from_f64(x));
            batch.coords[mon.time].push(F::from_f64(t));
        }
    }
}

/// `values` reduced in one pass; a NaN anywhere makes the result NaN (a guard then fails).
pub fn reduce<F: Float>(how: Reduce, values: &[F]) -> f64 {
    // f64::max and f64::min skip NaN; a monitor must not.
    let keep_nan = |f: fn(f64, f64) -> f64| {
        move |a: f64, b: f64| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                f(a, b)
            }
        }
    };
    let it = values.iter().map(|v| v.to_f64());
    match how {
        Reduce::Max => it.fold(f64::NEG_INFINITY, keep_nan(f64::max)),
        Reduce::Min => it.fold(f64::INFINITY, keep_nan(f64::min)),
        Reduce::Mean => it.sum::<f64>() / values.len().max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_span_the_window() {
        assert_eq!(monitor_times(0.0, 2.0, 3), vec![0.0, 1.0, 2.0]);
        assert_eq!(monitor_times(0.0, 0.0, 2), vec![0.0, 0.0]);
        assert_eq!(monitor_times(0.0, 4.0, 1), vec![4.0]);
    }

    #[test]
    fn reductions() {
        let v = [1.0f64, -2.0, 4.0];
        assert_eq!(reduce(Reduce::Max, &v), 4.0);
        assert_eq!(reduce(Reduce::Min, &v), -2.0);
        assert_eq!(reduce(Reduce::Mean, &v), 1.0);
        assert!(reduce(Reduce::Max, &[1.0f64, f64::NAN]).is_nan());
    }
}
