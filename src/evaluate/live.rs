//! The scores of `talus eval` for a network in training (`talus train --score-every N`):
//! held-out track_err, mass error and track_err against the reference solver, computed by
//! the same functions from the same rows and times, so the last row of `scores.csv` is
//! what `talus eval` reports for the finished run. The reference is solved once, up front.

use super::{EvalError, EvalGrid, Rows, scores};
use crate::analysis::Observation;
use crate::exec::Net;
use crate::fv::Solution;
use crate::lang::Model;
use crate::train::phases::score::Scorer;
use crate::train::record::settings::Settings;
use crate::trained::TrainedRun;

/// Scores a network of `model` as `talus eval` scores a finished run of it.
pub struct LiveScorer {
    /// The model and settings, with the network being scored.
    run: TrainedRun,
    holdout: Vec<Observation>,
    times: Vec<f64>,
    reference: Option<Solution>,
}

impl LiveScorer {
    /// The scorer of `model`'s runs; `None` if its evaluate block names no edge field (a
    /// spec scored against exact solutions only, which `talus eval` scores after the run).
    pub fn new(model: &Model, settings: &Settings) -> Result<Option<LiveScorer>, EvalError> {
        if model.evaluation.edge_field.is_none() {
            return Ok(None);
        }
        let net = Net::new(crate::compile::net_config(model), 0)?;
        let run = TrainedRun {
            model: model.clone(),
            settings: settings.clone(),
            net,
            finished: false,
            programs: Default::default(),
        };
        EvalGrid::new(&run)?;
        let Rows { holdout, times, .. } = Rows::of(model)?;
        let reference = scores::reference_solution(model, &times)?;
        Ok(Some(LiveScorer {
            run,
            holdout,
            times,
            reference,
        }))
    }

    fn scores(&self) -> Result<Vec<f64>, EvalError> {
        let grid = EvalGrid::new(&self.run)?;
        let mut out = vec![];
        if !self.holdout.is_empty() {
            let edges = scores::held_out(&grid, &self.holdout)?;
            out.push(summary(edges.as_ref().map(|e| &e.summary), |s| s.track_err));
        }
        let mass = scores::mass(&grid, &self.times, self.reference.as_ref())?;
        out.push(summary(Some(&mass.summary), |s| s.max_rel_err_pct));
        if let Some(sol) = &self.reference {
            let c = scores::comparison(&grid, sol, &self.times)?;
            out.push(summary(Some(&c.summary), |s| s.edges.track_err));
        }
        Ok(out)
    }
}

/// A summary's number, NaN where the score failed (a dry row, say).
fn summary<T>(s: Option<&crate::analysis::Scored<T>>, f: impl Fn(&T) -> f64) -> f64 {
    s.and_then(|s| s.ok()).map_or(f64::NAN, f)
}

impl Scorer for LiveScorer {
    fn names(&self) -> Vec<String> {
        let mut names = vec![];
        if !self.holdout.is_empty() {
            names.push("track_err".to_string());
        }
        names.push("mass_err".to_string());
        if self.reference.is_some() {
            names.push("ref_track_err".to_string());
        }
        names
    }

    fn score(
        &mut self,
        net: &Net<f64>,
        params: &[f64],
    ) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
        // The network whole, not only its parameters: an f32 run's input scaling is
        // f32-rounded, and `talus eval` scores it so.
        self.run.net = net.clone();
        if !params.is_empty() {
            // The reference solves the model with the params as they are now, as
            // `talus eval` would with the run's state.
            self.run.model.set_param_values(params);
            self.reference = scores::reference_solution(&self.run.model, &self.times)?;
        }
        Ok(self.scores()?)
    }
}
