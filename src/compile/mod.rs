//! From the checked model's graph to what the engine runs: the jet set each network output
//! needs, and the human-readable compiled form of every residual and loss term.

pub mod jets;
pub mod report;
pub mod tape;

pub use jets::{JetSet, jet_set};
pub use tape::{Level, Op, Tape, lower_term};
