//! The generic trainer: samplers, loss terms, phases, optimisers, checkpoints; knows nothing
//! about any particular PDE.

pub mod adam;
pub mod checkpoint;
pub mod export;
pub mod lbfgs;
pub mod rng;
pub mod schedule;
