//! The schedule of a run, flattened: phases in order, each Adam phase split into its
//! curriculum stages, with every step count scaled by the run's budget.

use crate::lang::Model;
use crate::lang::model::{Optimiser, Plateau, Windows};

/// One contiguous stretch of steps with one window.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Stage {
    /// The window during these steps.
    pub window: f64,
    /// Number of steps (Adam) or the iteration limit (L-BFGS).
    pub steps: u64,
}

/// A phase as it will run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlannedPhase {
    /// Index into the model's phases.
    pub phase: usize,
    /// Stages in order.
    pub stages: Vec<Stage>,
    /// Whether this is an L-BFGS phase.
    pub lbfgs: bool,
    /// Warm-up steps at the start of each stage (scaled like the stages; 0: none).
    pub warmup: u64,
    /// Steps over which the window widens from the previous stage's (scaled; 0: a jump).
    #[serde(default)]
    pub ramp: u64,
    /// Stages that end on a plateau of the loss (`until`), their steps then a cap.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub until: Option<Plateau>,
}

impl PlannedPhase {
    /// Steps in the whole phase.
    pub fn steps(&self) -> u64 {
        self.stages.iter().map(|s| s.steps).sum()
    }

    /// The window at step `step` of the phase: the stage's, or during the first `ramp` steps
    /// of a stage after the first, (k + 1) / ramp of the way from the previous stage's.
    pub fn window_at(&self, step: u64) -> f64 {
        let mut left = step;
        for (i, s) in self.stages.iter().enumerate() {
            if left < s.steps {
                if i > 0 && left < self.ramp {
                    let prev = self.stages[i - 1].window;
                    return prev + (s.window - prev) * (left + 1) as f64 / self.ramp as f64;
                }
                return s.window;
            }
            left -= s.steps;
        }
        self.stages.last().map_or(0.0, |s| s.window)
    }

    /// The stage that the first `done` steps of the phase end in, with its first and last
    /// step counts (a stage's last step belongs to it, so a check at a stage's end counts
    /// there); `None` past the phase's end.
    pub fn stage_span(&self, done: u64) -> Option<(usize, u64, u64)> {
        let mut start = 0;
        for (i, s) in self.stages.iter().enumerate() {
            let end = start + s.steps;
            if done <= end {
                return Some((i, start, end));
            }
            start = end;
        }
        None
    }

    /// The window ramp of stage `i` (the first stage has none).
    pub fn ramp_of(&self, i: usize) -> u64 {
        if i > 0 { self.ramp } else { 0 }
    }

    /// Ends the stage that `done` steps of the phase fall in at `done` (past its start;
    /// `done` at its end changes nothing): the phase is then that much shorter.
    pub fn end_stage_at(&mut self, done: u64) {
        if let Some((i, start, _)) = self.stage_span(done)
            && done > start
        {
            self.stages[i].steps = done - start;
        }
    }

    /// Undoes [`end_stage_at`](Self::end_stage_at) for every stage not finished after
    /// `done` steps (a rollback to there): they get their steps of `planned` back.
    pub fn restore_stages_after(&mut self, done: u64, planned: &PlannedPhase) {
        let mut start = 0;
        for (s, p) in self.stages.iter_mut().zip(&planned.stages) {
            if start + s.steps > done {
                s.steps = p.steps;
            }
            start += s.steps;
        }
    }

    /// The index of [`stage_span`](Self::stage_span)'s stage (the last stage past the end).
    pub fn stage_after(&self, done: u64) -> usize {
        self.stage_span(done)
            .map_or(self.stages.len().saturating_sub(1), |(i, _, _)| i)
    }

    /// The factor on the learning rate at `step`: (k + 1) / warmup in the k-th step of a
    /// stage while k < warmup, 1 after it (and always 1 without a warm-up).
    pub fn lr_factor(&self, step: u64) -> f64 {
        if self.warmup == 0 {
            return 1.0;
        }
        let mut left = step;
        for s in &self.stages {
            if left < s.steps {
                break;
            }
            left -= s.steps;
        }
        ((left + 1) as f64 / self.warmup as f64).min(1.0)
    }
}

/// Most steps (or iterations) of one phase after `--budget`: a billion Adam steps of the
/// smallest network take days.
pub const MAX_PHASE_STEPS: u64 = 1_000_000_000;

/// Scales a count by the budget; never below 1 so every stage still runs.
pub fn scale(n: u64, budget: f64) -> u64 {
    ((n as f64 * budget).round() as u64).max(1)
}

/// Flattens the model's schedule with step counts scaled by `budget`.
pub fn plan(m: &Model, budget: f64) -> Vec<PlannedPhase> {
    m.phases
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (stages, lbfgs) = match (&p.optimiser, &p.windows) {
                (Optimiser::Adam { steps, .. }, Windows::Fixed(w)) => (
                    vec![Stage {
                        window: *w,
                        steps: scale(*steps, budget),
                    }],
                    false,
                ),
                (Optimiser::Adam { .. }, Windows::Stages(st)) => (
                    st.iter()
                        .map(|&(w, n)| Stage {
                            window: w,
                            steps: scale(n, budget),
                        })
                        .collect(),
                    false,
                ),
                (Optimiser::Lbfgs { max_iter, .. }, w) => {
                    let window = match w {
                        Windows::Fixed(w) => *w,
                        Windows::Stages(s) => s.last().map_or(0.0, |x| x.0),
                    };
                    (
                        vec![Stage {
                            window,
                            steps: scale(*max_iter, budget),
                        }],
                        true,
                    )
                }
            };
            PlannedPhase {
                phase: i,
                stages,
                lbfgs,
                warmup: if p.warmup == 0 {
                    0
                } else {
                    scale(p.warmup, budget)
                },
                ramp: if p.ramp == 0 {
                    0
                } else {
                    scale(p.ramp, budget)
                },
                until: if lbfgs { None } else { p.until },
            }
        })
        .collect()
}

#[cfg(test)]
mod warmup_tests {
    use super::*;

    /// An Adam phase of two stages, `(window, steps)` each.
    fn two_stages(a: (f64, u64), b: (f64, u64), warmup: u64, ramp: u64) -> PlannedPhase {
        let stage = |(window, steps)| Stage { window, steps };
        PlannedPhase {
            phase: 0,
            stages: vec![stage(a), stage(b)],
            lbfgs: false,
            warmup,
            ramp,
            until: None,
        }
    }

    #[test]
    fn the_learning_rate_ramps_up_at_the_start_of_every_stage() {
        let p = two_stages((1.0, 5), (2.0, 3), 4, 0);
        let f: Vec<f64> = (0..8).map(|s| p.lr_factor(s)).collect();
        assert_eq!(f, [0.25, 0.5, 0.75, 1.0, 1.0, 0.25, 0.5, 0.75]);
        let none = PlannedPhase {
            warmup: 0,
            ..p.clone()
        };
        assert!((0..8).all(|s| none.lr_factor(s) == 1.0));
    }

    #[test]
    fn a_stage_owns_its_last_step_and_the_steps_before_it() {
        let p = two_stages((1.0, 3), (2.0, 2), 0, 0);
        let st: Vec<usize> = (1..=6).map(|d| p.stage_after(d)).collect();
        assert_eq!(st, [0, 0, 0, 1, 1, 1]);
    }

    #[test]
    fn the_window_widens_over_the_ramp_from_the_previous_stage() {
        let p = two_stages((1.0, 3), (3.0, 6), 0, 4);
        let w: Vec<f64> = (0..9).map(|s| p.window_at(s)).collect();
        // The first stage does not ramp; the second goes 1 -> 3 in four steps.
        assert_eq!(w, [1.0, 1.0, 1.0, 1.5, 2.0, 2.5, 3.0, 3.0, 3.0]);
        let jump = PlannedPhase { ramp: 0, ..p };
        assert_eq!(jump.window_at(3), 3.0);
    }

    #[test]
    fn a_stage_ended_early_shortens_the_phase_and_a_rollback_before_it_undoes_that() {
        let planned = two_stages((1.0, 5), (3.0, 6), 0, 2);
        let mut p = planned.clone();
        p.end_stage_at(3);
        assert_eq!(
            (p.steps(), p.window_at(3)),
            (9, 2.0),
            "stage 2 starts at step 3"
        );
        let mut kept = p.clone();
        kept.restore_stages_after(3, &planned);
        assert_eq!(kept, p, "a rollback to the stage's end keeps it");
        p.restore_stages_after(2, &planned);
        assert_eq!(p, planned);
        let mut at_end = planned.clone();
        at_end.end_stage_at(5);
        assert_eq!(at_end, planned, "ending a stage at its end changes nothing");
    }
}
