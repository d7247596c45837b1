//! talus: a compiler and trainer for physics-informed neural networks (PINNs) of
//! depth-averaged flows.
//!
//! The pipeline reads in one direction, and so do the modules:
//!
//! ```text
//! .pinn text ─parse─▶ lang::ast ─check─▶ lang::Model ─lower─▶ expr::Graph ─compile─▶ compile::Program
//!                                                      (per term: tape, sites, jets; the network) │
//!          train: sample ─▶ exec::Net jets ─▶ exec tape forward ─▶ losses ─▶ reverse ─▶ optimiser
//! ```
//!
//! `fv` (a finite-volume reference solver) and `analysis` (edges, errors, figures, from plain
//! samples) sit beside the pipeline; `evaluate` (`talus eval`) brings a trained run, the
//! solver and the analysis together (`trained` reads a run back from its directory), and
//! `study` runs and tabulates many runs; `calibrate` fits a spec's params with the solver
//! alone (the classical baseline of an inverse problem). `lang` is the spec language's front end (parse,
//! check, the model); `load` is how the commands load a spec: `lang`'s checks, then those of
//! the blocks it hands on (the reference solver's roles, which `fv` decodes). `atomic` is how
//! every file is written (whole or not at all). `interrupt` is the process's stop request:
//! set by SIGINT/SIGTERM, read by the trainer between steps and by the engine between
//! chunks, so a step of any size is left within a chunk's time.
#![warn(missing_docs)]

pub mod analysis;
pub mod atomic;
pub mod calibrate;
pub mod cli;
pub mod compile;
pub mod evaluate;
pub mod exec;
pub mod expr;
pub mod fv;
pub mod interrupt;
pub mod lang;
pub mod load;
pub mod predict;
pub mod snapshot;
pub mod study;
pub mod train;
pub mod trained;
