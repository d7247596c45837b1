//! The generic trainer: samplers, loss terms, phases, optimisers, checkpoints; knows nothing
//! about any particular PDE.
//!
//! - [`sample`]: points of each term per step; [`step`]: loss + gradient over active terms;
//! - [`plan`]: the schedule flattened and scaled by the budget; [`run`]: the whole run, a
//!   `Trainer` (its state) through `phase_adam` and `phase_lbfgs` in a [`run_dir`], stopping
//!   with an [`error`] if it must;
//! - [`adam`], [`lbfgs`], [`schedule`]: optimisers and learning rates; [`pace`]: stages
//!   that end when their loss stops falling;
//! - [`causal`], [`balance`]: causal weights over time slabs of a term, and adaptive term
//!   weights from gradient norms;
//! - [`monitor`], [`guard`]: scalars of the fields between steps, and the rollback they drive;
//! - [`memory`]: what a run will allocate, estimated before anything is;
//! - [`rng`], [`checkpoint`], [`exact`], [`atomic`], [`export`]: reproducibility and outputs
//!   (bit-exact float text, files that are whole or absent);
//! - [`score`]: the caller's scores of the network every N steps, with the training time;
//! - [`bench`]: step time against the GEMM floor.

pub mod adam;
pub mod atomic;
pub mod balance;
pub mod bench;
pub mod causal;
pub mod checkpoint;
pub mod error;
pub mod exact;
pub mod export;
pub mod guard;
mod history;
pub mod lbfgs;
pub mod memory;
pub mod monitor;
pub mod pace;
mod phase_adam;
mod phase_lbfgs;
pub mod plan;
mod progress;
pub mod rng;
pub mod run;
pub mod run_dir;
pub mod sample;
pub mod schedule;
pub mod score;
pub mod settings;
pub mod step;
pub mod summary;
mod trainer;
pub mod weights;
