//! Figures of a run, each written as both PNG and SVG from plain data: edge trajectories
//! against observed rows, depth profiles over the curved bed, and loss terms against step.
//!
//! Text is rasterised from a bundled DejaVu Sans through plotters' pure-Rust ab_glyph path,
//! so figures look the same on every machine and need no system font libraries. The SVG
//! files name the family `sans-serif` and leave the glyphs to the viewer.
//!
//! Layout is fixed rather than left to plotters' defaults: a title band (title plus an
//! optional caption line, e.g. "SYNTHETIC twin data"), the chart, and a legend column to its
//! right that is drawn by hand so that it can never cover data or be clipped. Sizes of text
//! and lines scale with the figure height.
//!
//! [`layout`] holds the shared layout; each figure's drawing has a file of its own
//! (`edges.rs`, `profiles.rs`, `losses.rs`, `truth.rs` (a field against its exact solution),
//! `heatmap.rs` (a field over space and time),
//! and `strip.rs`, the spread of a study's runs).

mod edges;
mod heatmap;
mod layout;
mod losses;
mod profiles;
mod strip;
mod truth;

pub use edges::{EdgeTrajectories, plot_edge_trajectories};
pub use heatmap::{HeatMap, plot_heat_map};
pub use layout::{Figure, FigureFiles};
pub use losses::{ColourGroups, LossHistory, plot_losses};
pub use profiles::{DepthProfiles, plot_depth_profiles};
pub use strip::{Strip, StripPoint, plot_strip};
pub use truth::{TruthProfile, TruthProfiles, plot_truth_profiles};
