//! fv: finite-volume reference solver for the depth-averaged Savage–Hutter model
//! (docs to be completed with measurements).

mod config;
mod csv;
mod edges;
mod error;
mod hll;
mod limiter;
mod problem;
mod solution;
mod solver;

pub use config::SolverConfig;
pub use csv::{write_edges_csv, write_mass_csv, write_snapshots_csv};
pub use edges::{EdgeRow, EdgeSampling, Edges, WetSegment, edge_trajectory, edges_from_samples};
pub use error::FvError;
pub use limiter::Limiter;
pub use problem::{FrictionLaw, Problem, Profile};
pub use solution::{Grid, MassSample, RunStats, Snapshot, Solution};
pub use solver::simulate;
