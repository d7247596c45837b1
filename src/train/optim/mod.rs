//! The optimisers' maths: [`adam`] and [`lbfgs`] (with their states, which checkpoints
//! carry), and [`schedule`], the learning rate of each step of a phase.

pub mod adam;
pub mod lbfgs;
pub mod schedule;
