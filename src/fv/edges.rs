//! Front and rear edges as the paper measures them: sample h on a uniform grid of points over
//! the domain and take the outermost points above a threshold. A dry record, or a flow broken
//! into several wet stretches, is reported as such rather than as a made-up position.

use super::config::SolverConfig;
use super::error::FvError;
use super::problem::Problem;
use super::solution::{Snapshot, Solution};
use super::solver::simulate;

/// How edges are read off a depth profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeSampling {
    /// Number of uniformly spaced sample points over [x_min, x_max], both ends included.
    pub n_points: usize,
    /// A sample is wet when h > threshold.
    pub threshold: f64,
}

impl EdgeSampling {
    fn validate(&self) -> Result<(), FvError> {
        if self.n_points < 2 {
            return Err(FvError::BadParameter {
                name: "n_points",
                value: self.n_points as f64,
                requirement: "at least 2",
            });
        }
        if !(self.threshold.is_finite() && self.threshold >= 0.0) {
            return Err(FvError::BadParameter {
                name: "threshold",
                value: self.threshold,
                requirement: "finite and >= 0",
            });
        }
        Ok(())
    }

    /// The sample points over `[x_min, x_max]`.
    pub fn points(&self, x_min: f64, x_max: f64) -> Vec<f64> {
        let step = (x_max - x_min) / (self.n_points - 1) as f64;
        (0..self.n_points)
            .map(|i| {
                if i + 1 == self.n_points {
                    x_max
                } else {
                    x_min + i as f64 * step
                }
            })
            .collect()
    }
}

// The edge rule itself (outermost samples with h > threshold, dry and split profiles
// reported as such) lives in `analysis::edges`, so the twin record and the evaluation of a
// trained network read edges with the same code.
pub use crate::analysis::edges::{Edges, edges_from_samples};

impl Snapshot {
    /// Edges of this snapshot, sampling its (piecewise-linear) depth.
    pub fn edges(&self, sampling: &EdgeSampling) -> Result<Edges, FvError> {
        sampling.validate()?;
        let xs = sampling.points(self.grid.x_min, self.grid.x_max);
        let hs: Vec<f64> = xs.iter().map(|&x| self.depth_at(x)).collect();
        edges_from_samples(&xs, &hs, sampling.threshold).map_err(|e| FvError::Edges(e.to_string()))
    }
}

/// Edges at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeRow {
    /// Time.
    pub t: f64,
    /// Edges then.
    pub edges: Edges,
}

impl Solution {
    /// Edges of every snapshot, in time order.
    pub fn edge_rows(&self, sampling: &EdgeSampling) -> Result<Vec<EdgeRow>, FvError> {
        self.snapshots
            .iter()
            .map(|s| {
                Ok(EdgeRow {
                    t: s.t,
                    edges: s.edges(sampling)?,
                })
            })
            .collect()
    }
}

/// Runs `problem` to `config.t_final` with output at `times` (replacing the configured output
/// times) and returns the edges at exactly those times, in the order given, together with the
/// full solution.
pub fn edge_trajectory(
    problem: &Problem,
    config: &SolverConfig,
    times: &[f64],
    sampling: &EdgeSampling,
) -> Result<(Vec<EdgeRow>, Solution), FvError> {
    sampling.validate()?;
    let run = config.clone().with_output_times(times);
    let solution = simulate(problem, &run)?;
    let rows = times
        .iter()
        .map(|&t| {
            let snap = solution
                .snapshot_at(t)
                .expect("every requested output time is recorded");
            Ok(EdgeRow {
                t,
                edges: snap.edges(sampling)?,
            })
        })
        .collect::<Result<Vec<_>, FvError>>()?;
    Ok((rows, solution))
}
