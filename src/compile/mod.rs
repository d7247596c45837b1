//! From the checked model's graph to what the engine runs.
//!
//! - [`network`]: the network's configuration a model asks for;
//! - [`jets`]: the jet set, which derivative components of the network a term reads;
//! - [`tape`]: a loss term lowered to straight-line instructions over column buffers;
//! - [`program`]: the [`Program`] the engine runs: per term its tape, sites and jets;
//! - [`report`]: the human-readable compiled form of every residual and loss term.

pub mod jets;
pub mod network;
pub mod program;
pub mod report;
pub mod tape;

pub use jets::{JetSet, JetSetError, MAX_JET_ORDER, jets_read};
pub use network::{Activation, Connections, Features, NetConfig, net_config};
pub use program::{CompileError, LeafSlot, Program, SiteProgram, TermProgram};
pub use tape::{Level, Op, Tape, lower_term};
