//! Studies: a base spec's variants over several seeds, run in parallel here or as a Slurm job
//! array, and tabulated with the spread over seeds.
//!
//! A study sits above training and reads only what runs leave behind:
//!
//! ```text
//! studies/x.study ─file─▶ Study ─plan─▶ runs (variant × seed, identical variants folded)
//!     ─local (talus train + talus eval per run) or slurm (manifest + job array)─▶ run dirs
//!     ─collect (rundir, metric)─▶ records ─tables─▶ tables.md / .csv / .json, figure
//! ```
//!
//! - [`file`]: the study file (grammar `grammar/study.pest`) and its checks;
//! - [`metric`]: the numbers tabulated and where a run directory holds them;
//! - [`plan`]: variants checked against the base, identical ones folded, command lines;
//! - [`action`]: what a run needs next, from its directory's state (`train::run_dir`), and
//!   what its log says;
//! - [`local`]: runs on this machine, `jobs` at a time, with progress;
//! - [`slurm`]: the manifest and job-array script for a cluster;
//! - [`collect`]: one record per run, the same after a local or a cluster sweep;
//! - [`tables`]: the records as tables; [`figure`]: the spread over seeds as a strip plot;
//!   [`tta`]: track_err against training seconds, from runs scored while training;
//! - [`report`]: writing every output file of a sweep; [`error`]: why a sweep stopped.

pub mod action;
pub mod collect;
pub mod error;
pub mod figure;
pub mod file;
pub mod local;
pub mod metric;
pub mod plan;
pub mod report;
pub mod slurm;
pub mod tables;
pub mod tta;
