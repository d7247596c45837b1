//! Learning rates: the rate at each step of a phase, from the phase's schedule as the spec
//! gives it ([`LrSchedule`], checked where the spec is) and the phase's planned steps.
//!
//! Kept apart from the optimisers (which take `lr` per step) so a phase can pair any
//! optimiser with any schedule, and a resumed run recomputes the rate from its position.

use crate::lang::model::LrSchedule;

/// The learning rate at step index `t` (0-based) of a phase of `steps` steps.
///
/// A cosine schedule is PyTorch's `CosineAnnealingLR` in closed form, with `T_max` = `steps`:
/// lr(t) = to + ½(from − to)(1 + cos(π t / steps)). Step 0 uses `from` and t = `steps`
/// reaches `to`, so the phase's last step (t = steps − 1) ends just above it, exactly as a
/// PyTorch loop that calls `scheduler.step()` after each `optimizer.step()`. Past `steps` the
/// cosine rises again, as PyTorch's does.
pub fn lr_at(schedule: &LrSchedule, t: u64, steps: u64) -> f64 {
    match *schedule {
        LrSchedule::Constant(lr) => lr,
        LrSchedule::Cosine { from, to } => {
            let phase = std::f64::consts::PI * t as f64 / steps.max(1) as f64;
            to + 0.5 * (from - to) * (1.0 + phase.cos())
        }
    }
}
