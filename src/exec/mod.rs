//! Batched numeric engine: the network's Taylor jets and the tape that evaluates a compiled
//! program on column buffers, forward and reverse.

pub mod float;
pub mod tape;

pub use float::Float;
pub use tape::{Groups, TapeInputs, TapeRun};
