//! Evaluation of runs as the paper reports them: flow edges from sampled depth profiles,
//! edge errors against observed rows (track_err, RMSE, max error), mass conservation, a
//! side-by-side comparison of two runs, a report (JSON and text table) and figures.
//!
//! Everything takes plain `f64` samples on a grid the caller chose, so the same code scores a
//! trained network, the finite-volume reference or a synthetic test profile. Runs that
//! collapse or diverge are scored as failures that say so, never as numbers.

pub mod compare;
pub mod edges;
pub mod error;
pub mod format;
pub mod grid;
pub mod mass;
pub mod metrics;
pub mod plot;
pub mod quadrature;
pub mod report;
pub mod truth;

pub use compare::{Comparison, ComparisonRow, ComparisonSummary, FieldSnapshot, compare_fields};
pub use edges::{Edges, edges_from_samples, uniform_grid};
pub use error::AnalysisError;
pub use format::sig4;
pub use grid::tensor_grid;
pub use mass::{MassMetrics, MassRow, MassSummary, Snapshot, mass_metrics};
pub use metrics::{EdgeMetrics, EdgeRow, EdgeSummary, Observation, Scored, edge_metrics};
pub use quadrature::trapezoid;
pub use report::Report;
pub use truth::{TruthMetrics, TruthRow, TruthSample, TruthSummary, truth_metrics};
