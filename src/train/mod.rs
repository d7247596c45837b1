//! train (placeholder until its issue lands).

pub mod sample;
pub mod step;
