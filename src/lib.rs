//! talus: a compiler and trainer for physics-informed neural networks (PINNs) of
//! depth-averaged flows.
//!
//! The pipeline reads in one direction, and so do the modules:
//!
//! ```text
//! .pinn text ─parse─▶ spec::Spec ─check─▶ spec::Model ─lower─▶ expr::Graph ─compile─▶ compile::Program
//!                                                                              │
//!          train: sample ─▶ exec::Net jets ─▶ exec tape forward ─▶ losses ─▶ reverse ─▶ optimiser
//! ```
//!
//! `fv` (a finite-volume reference solver) and `analysis` (edges, errors, figures) sit beside
//! the pipeline and read the same spec.
#![warn(missing_docs)]

pub mod analysis;
pub mod cli;
pub mod compile;
pub mod exec;
pub mod expr;
pub mod fv;
pub mod spec;
pub mod study;
pub mod train;
