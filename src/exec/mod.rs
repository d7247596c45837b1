//! Batched numeric engine: the network's Taylor jets and the tape that evaluates a compiled
//! program on column buffers, forward and reverse.

pub mod activation;
pub mod float;
pub mod fused;
pub mod gemm_floor;
pub mod jets;
pub mod loss;
pub mod net;
mod simd;
pub mod tape;
pub mod workspace;

pub use activation::Activation;
pub use float::Float;
pub use jets::{Deriv, JetSet, JetSetError};
pub use net::{LayerShape, Net, NetConfig, NetError};
pub use tape::{Groups, TapeInputs, TapeRun};
pub use workspace::Workspace;
