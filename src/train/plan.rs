//! The schedule of a run, flattened: phases in order, each Adam phase split into its
//! curriculum stages, with every step count scaled by the run's budget.

use crate::spec::Model;
use crate::spec::model::{Optimizer, Windows};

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
}

impl PlannedPhase {
    /// Steps in the whole phase.
    pub fn steps(&self) -> u64 {
        self.stages.iter().map(|s| s.steps).sum()
    }

    /// The window at step `step` of the phase.
    pub fn window_at(&self, step: u64) -> f64 {
        let mut left = step;
        for s in &self.stages {
            if left < s.steps {
                return s.window;
            }
            left -= s.steps;
        }
        self.stages.last().map_or(0.0, |s| s.window)
    }

    /// Index of the stage containing `step`.
    pub fn stage_at(&self, step: u64) -> usize {
        let mut left = step;
        for (i, s) in self.stages.iter().enumerate() {
            if left < s.steps {
                return i;
            }
            left -= s.steps;
        }
        self.stages.len().saturating_sub(1)
    }
}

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
            let (stages, lbfgs) = match (&p.optimizer, &p.windows) {
                (Optimizer::Adam { steps, .. }, Windows::Fixed(w)) => (
                    vec![Stage {
                        window: *w,
                        steps: scale(*steps, budget),
                    }],
                    false,
                ),
                (Optimizer::Adam { .. }, Windows::Stages(st)) => (
                    st.iter()
                        .map(|&(w, n)| Stage {
                            window: w,
                            steps: scale(n, budget),
                        })
                        .collect(),
                    false,
                ),
                (Optimizer::Lbfgs { max_iter, .. }, w) => {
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
            }
        })
        .collect()
}
