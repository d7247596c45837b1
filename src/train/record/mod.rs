//! What a run leaves in its directory and reads back from it: [`run_dir`] (where each file
//! lives, how far a run got), [`settings`] (its identity), [`resume`] (what `--resume` may
//! change), [`checkpoint`] (parameters and optimiser state, bit-exact), [`rng`] (the random
//! stream and its state), [`held`] (the points of residual-redrawn terms), [`history`] (the tables of losses and scores), [`weights`] and
//! [`export`] (the safetensors file).

pub mod checkpoint;
pub mod export;
pub mod held;
pub(crate) mod history;
pub mod resume;
pub mod rng;
pub mod run_dir;
pub mod settings;
pub mod weights;
