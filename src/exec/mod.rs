//! Batched numeric engine: the network's Taylor jets and the tape that evaluates a compiled
//! program on column buffers, forward and reverse.
//!
//! Two ways to run a loss term: batched ([`Net::forward`], the tape over the whole batch,
//! [`Net::backward`]; any term), and fused ([`fused`]: forward, tape and backward per chunk of
//! points, every pointwise term of a step in one parallel region; what training uses for
//! them, since it keeps activations in cache).

pub mod activation;
pub mod bf16;
pub mod exact;
pub mod float;
mod flush;
pub mod fused;
pub mod gemm_floor;
mod jets;
pub mod loss;
pub mod net;
mod simd;
pub mod tape;
pub mod team;
pub mod workspace;

pub use float::Float;
pub use net::{LayerShape, Net, NetError};
pub use tape::{Groups, TapeInputs, TapeRun};
pub use workspace::Workspace;
