//! train (placeholder until its issue lands).

pub mod sample;
pub mod step;
pub mod plan;
pub mod run;
pub mod bench;
