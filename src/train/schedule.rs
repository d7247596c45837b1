//! Learning-rate schedules: the learning rate as a function of the step index within a phase.
//!
//! Kept apart from the optimisers (which take `lr` per step) so a phase can pair any
//! optimiser with any schedule, and a resumed run recomputes the rate from its position.

use serde::{Deserialize, Serialize};

/// A learning rate for each step index t = 0, 1, 2, … of a phase.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Schedule {
    /// The same rate at every step.
    Constant {
        /// The rate.
        lr: f64,
    },
    /// PyTorch's `CosineAnnealingLR` in closed form:
    /// lr(t) = lr_min + ½(lr0 − lr_min)(1 + cos(π t / steps)).
    ///
    /// Step t = 0 uses lr0 and t = `steps` reaches lr_min, so a phase of `steps` optimiser
    /// steps (t = 0 … steps−1) ends just above lr_min, exactly as a PyTorch loop that calls
    /// `scheduler.step()` after each `optimizer.step()`. Past `steps` the cosine rises again,
    /// as PyTorch's does; a phase is expected to stop at `steps`.
    Cosine {
        /// Rate at t = 0.
        lr0: f64,
        /// Rate at t = `steps` (PyTorch's `eta_min`).
        lr_min: f64,
        /// Half-period T of the cosine (PyTorch's `T_max`), ≥ 1.
        steps: u64,
    },
}

/// A schedule that cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid learning-rate schedule: {0}")]
pub struct ScheduleError(String);

impl Schedule {
    /// A constant rate, checked finite and ≥ 0.
    pub fn constant(lr: f64) -> Result<Self, ScheduleError> {
        check_rate("lr", lr)?;
        Ok(Schedule::Constant { lr })
    }

    /// Cosine annealing from `lr0` to `lr_min` over `steps` steps, checked.
    pub fn cosine(lr0: f64, lr_min: f64, steps: u64) -> Result<Self, ScheduleError> {
        check_rate("lr0", lr0)?;
        check_rate("lr_min", lr_min)?;
        if steps == 0 {
            return Err(ScheduleError("cosine annealing over 0 steps".into()));
        }
        Ok(Schedule::Cosine { lr0, lr_min, steps })
    }

    /// The learning rate for step index `t` (0-based within the phase).
    pub fn lr(&self, t: u64) -> f64 {
        match *self {
            Schedule::Constant { lr } => lr,
            Schedule::Cosine { lr0, lr_min, steps } => {
                let phase = std::f64::consts::PI * t as f64 / steps as f64;
                lr_min + 0.5 * (lr0 - lr_min) * (1.0 + phase.cos())
            }
        }
    }
}

fn check_rate(name: &str, lr: f64) -> Result<(), ScheduleError> {
    if lr >= 0.0 && lr.is_finite() {
        Ok(())
    } else {
        Err(ScheduleError(format!(
            "{name} = {lr} is not a finite number ≥ 0"
        )))
    }
}
