//! Pacing by progress (`until = plateau(every = n, drop = r)` on a phase): a stage ends once
//! its loss has stopped falling, not after a fixed count, so a curriculum moves on when its
//! window is learned and a phase stops when it has converged. The planned steps are the cap.
//!
//! The rule reads only the run's history (the step totals, which a rollback truncates and a
//! resume reads back), so a resumed or rolled-back run decides as the uninterrupted one did.
//! A stage that ended early is shortened in the plan itself (`PlannedPhase::end_stage_at`):
//! windows, stage spans and global steps then follow from the plan as they always do.

use crate::lang::model::Plateau;

/// Whether a check is due `k` steps into a stage whose window ramp lasts `ramp` steps: every
/// `every` steps past the ramp, from the first point that has two whole means behind it.
pub fn due(p: &Plateau, ramp: u64, k: u64) -> bool {
    k > ramp && (k - ramp).is_multiple_of(p.every) && k - ramp >= 2 * p.every
}

/// Whether the loss has stopped falling: the mean of the last `every` step totals is not
/// below (1 − drop) times the mean of the `every` before them (`totals` oldest first; too
/// few of them: still learning).
pub fn plateaued(p: &Plateau, totals: &[f64]) -> bool {
    let e = p.every as usize;
    if e == 0 || totals.len() < 2 * e {
        return false;
    }
    let tail = &totals[totals.len() - 2 * e..];
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (before, last) = (mean(&tail[..e]), mean(&tail[e..]));
    last >= (1.0 - p.drop) * before
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: Plateau = Plateau {
        every: 2,
        drop: 0.1,
    };

    #[test]
    fn checks_start_two_means_past_the_ramp_and_recur_every_mean() {
        let due: Vec<u64> = (1..=12).filter(|&k| super::due(&P, 3, k)).collect();
        assert_eq!(due, [7, 9, 11]);
        let no_ramp: Vec<u64> = (1..=6).filter(|&k| super::due(&P, 0, k)).collect();
        assert_eq!(no_ramp, [4, 6]);
    }

    #[test]
    fn a_fall_of_less_than_drop_is_a_plateau_and_more_is_not() {
        // Means 1.0 then 0.95: a 5 % fall, below the 10 % asked.
        assert!(plateaued(&P, &[1.0, 1.0, 0.9, 1.0]));
        // Means 1.0 then 0.85: still learning.
        assert!(!plateaued(&P, &[1.0, 1.0, 0.8, 0.9]));
        // A rise is a plateau; only the last two means count.
        assert!(plateaued(&P, &[9.0, 9.0, 1.0, 1.0, 1.0, 1.2]));
        assert!(!plateaued(&P, &[1.0, 1.0, 1.0]), "too few totals");
    }
}
