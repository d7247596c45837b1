//! The generic trainer: samplers, loss terms, phases, optimisers, checkpoints; knows nothing
//! about any particular PDE.

pub mod rng;
pub mod schedule;
