//! The generic trainer: samplers, loss terms, phases, optimisers, checkpoints; knows nothing
//! about any particular PDE. Three rooms and the run that uses them:
//!
//! - [`optim`]: the optimisers' maths (Adam, L-BFGS) and the learning rate of a step;
//! - [`phases`]: the loop: the schedule planned and paced, the points of each step drawn,
//!   loss and gradient, the phases of Adam and L-BFGS on a `Trainer`, the guard and its
//!   monitors, causal and balanced term weights, scores and progress while training;
//! - [`record`]: what a run leaves and reads back: its directory and settings, checkpoints,
//!   the random stream's state, history tables, the weights file, what a resume may change;
//! - [`run`]: the whole run (plan, directory, trainer, summary), stopping with an [`error`]
//!   if it must; [`summary`]: what `summary.json` says; [`memory`]: what a run will
//!   allocate, estimated before anything is; [`bench`]: step time against the GEMM floor.

pub mod bench;
pub mod error;
pub mod memory;
pub mod optim;
pub mod params;
pub mod phases;
pub mod record;
pub mod run;
pub mod summary;
