//! The training loop: [`plan`] (the schedule flattened and scaled by the budget) and
//! [`pace`] (stages that end when their loss stops falling); [`sample`] (the points of each
//! term per step), [`adaptive`] (an interior term's points redrawn where its residual is
//! large) and [`step`] (loss and gradient over the active terms); the `Trainer`
//! (`trainer`) through its Adam and L-BFGS phases (`phase_adam`, `phase_lbfgs`); [`guard`]
//! and [`monitor`] (scalars of the fields between steps, and the rollback they drive);
//! [`causal`] and [`balance`] (causal weights over time slabs, adaptive term weights);
//! [`score`] (the caller's scores every N steps) and `progress` (the progress line).

pub mod adaptive;
pub mod balance;
pub mod causal;
pub mod guard;
pub mod monitor;
pub mod pace;
pub(crate) mod phase_adam;
pub(crate) mod phase_lbfgs;
pub mod plan;
pub(crate) mod progress;
pub mod sample;
pub mod score;
pub mod step;
pub(crate) mod trainer;
