//! Numerical settings of a reference run: grid, time step control, output times and scheme
//! options. Nothing here describes the physics (that is `Problem`).

use super::error::FvError;
use super::limiter::Limiter;

/// Fewest cells the scheme runs on (its reconstruction reads two neighbours a side).
pub const MIN_CELLS: usize = 4;

/// Most cells the solver takes: its time grows with the square of the cells (the CFL step
/// shrinks with them), so 100,000 is already ~2,000× the reference spec's 2,200.
pub const MAX_CELLS: usize = 100_000;

/// How to discretise and integrate a `Problem`.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverConfig {
    /// Number of finite-volume cells on `[x_min, x_max]`.
    pub cells: usize,
    /// Courant number: Δt = cfl Δx / max wave speed. Positivity of the second-order scheme
    /// needs cfl ≤ 1/2 (≤ 1 with `Limiter::FirstOrder`).
    pub cfl: f64,
    /// End of the run.
    pub t_final: f64,
    /// Times in [0, t_final] at which to keep a snapshot; the solver lands on each exactly.
    /// t_final is always added, so the last snapshot is the final state.
    pub output_times: Vec<f64>,
    /// Slope limiter of the MUSCL reconstruction.
    pub limiter: Limiter,
    /// Depth below which a cell counts as dry: its velocity is desingularised towards zero and
    /// it does not contribute velocity gradients. In units of h.
    pub dry_depth: f64,
    /// Safety cap on the number of time steps.
    pub max_steps: usize,
}

impl SolverConfig {
    /// A second-order (MC-limited) run with Courant number 0.45, dry depth 1e-8 and only the
    /// final state as output.
    pub fn new(cells: usize, t_final: f64) -> Self {
        SolverConfig {
            cells,
            cfl: 0.45,
            t_final,
            output_times: vec![t_final],
            limiter: Limiter::MonotonizedCentral,
            dry_depth: 1e-8,
            max_steps: 10_000_000,
        }
    }

    /// The same configuration with these output times.
    pub fn with_output_times(mut self, times: &[f64]) -> Self {
        self.output_times = times.to_vec();
        self
    }

    /// Checks the ranges, and returns the sorted, deduplicated output times (t_final included).
    pub(crate) fn validated_output_times(&self) -> Result<Vec<f64>, FvError> {
        if self.cells < MIN_CELLS {
            return Err(FvError::BadParameter {
                name: "cells",
                value: self.cells as f64,
                requirement: "at least 4",
            });
        }
        if self.cells > MAX_CELLS {
            return Err(FvError::BadParameter {
                name: "cells",
                value: self.cells as f64,
                requirement: "at most 100000",
            });
        }
        let cfl_max = if self.limiter == Limiter::FirstOrder {
            1.0
        } else {
            0.5
        };
        if !(self.cfl > 0.0 && self.cfl <= cfl_max) {
            return Err(FvError::BadParameter {
                name: "cfl",
                value: self.cfl,
                requirement: if cfl_max == 1.0 {
                    "in (0, 1] for the first-order scheme"
                } else {
                    "in (0, 0.5] for the second-order scheme to keep h >= 0"
                },
            });
        }
        if !(self.t_final.is_finite() && self.t_final >= 0.0) {
            return Err(FvError::BadParameter {
                name: "t_final",
                value: self.t_final,
                requirement: "finite and >= 0",
            });
        }
        if !(self.dry_depth.is_finite() && self.dry_depth > 0.0) {
            return Err(FvError::BadParameter {
                name: "dry_depth",
                value: self.dry_depth,
                requirement: "finite and > 0",
            });
        }
        let mut times = Vec::with_capacity(self.output_times.len() + 1);
        for &t in &self.output_times {
            if !(t.is_finite() && (0.0..=self.t_final).contains(&t)) {
                return Err(FvError::BadOutputTime {
                    t,
                    t_final: self.t_final,
                });
            }
            times.push(t);
        }
        times.push(self.t_final);
        times.sort_by(f64::total_cmp);
        times.dedup();
        Ok(times)
    }
}
