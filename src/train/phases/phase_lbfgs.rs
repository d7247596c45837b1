//! An L-BFGS phase: one batch drawn at the phase's start, minimised to the optimiser's
//! stopping rule, a history row per accepted iteration.

use std::cell::RefCell;

use crate::exec::{Float, Net};
use crate::interrupt;
use crate::lang::model::Optimiser;
use crate::train::error::TrainError;
use crate::train::optim::lbfgs::{Lbfgs, LbfgsConfig, StopReason};
use crate::train::phases::trainer::Trainer;
use crate::train::record::checkpoint::Position;

impl<F: Float> Trainer<'_, F> {
    /// Runs L-BFGS phase `pi` from its start.
    pub(in crate::train) fn lbfgs_phase(&mut self, pi: usize) -> Result<(), TrainError> {
        // L-BFGS moves the parameters by its own rule; Adam starts afresh after it.
        self.adam_state = None;
        let (m, pp) = (self.m, self.phases[pi].clone());
        let phase = &m.phases[pp.phase];
        let active = &phase.losses;
        let Optimiser::Lbfgs {
            history,
            strong_wolfe,
            tolerance_grad,
            tolerance_change,
            lr,
            ..
        } = &phase.optimiser
        else {
            unreachable!("planned as L-BFGS")
        };
        // L-BFGS resumes from the start of its phase: the batch is drawn from the RNG
        // state saved there, so a resumed run repeats the same iterations.
        let window = pp.window_at(0);
        let rng = &mut self.rng;
        let mut uniform = || rng.uniform();
        (self.runner).sample(m, active, window, self.settings.points, &mut uniform)?;
        let mut opt = Lbfgs::new(LbfgsConfig {
            lr: *lr,
            max_iter: pp.steps() as usize,
            history_size: *history,
            tolerance_grad: *tolerance_grad,
            tolerance_change: *tolerance_change,
            max_ls: if *strong_wolfe { 25 } else { 1 },
            ..LbfgsConfig::default()
        })?;
        let base = self.global(Position { phase: pi, step: 0 });
        let mut params = self.net.params().to_vec();
        let mut shadow: Net<F> = self.net.clone();
        // Each evaluation's total and terms, until an iteration accepts one of them: the
        // history row of an iteration carries the terms at the point it accepted.
        let evaluated: RefCell<Vec<(f64, Vec<f64>)>> = Default::default();
        let (runner, history, progress) = (&mut self.runner, &mut self.history, &mut self.progress);
        let report = opt.minimize_observed(
            &mut params,
            |x, g| {
                // A stop signal ends the minimisation: every evaluation from then on is
                // NaN, which L-BFGS refuses at once. The phase is not taken (below).
                if interrupt::requested().is_some() {
                    return F::from_f64(f64::NAN);
                }
                shadow.set_params(x).expect("same size");
                let v = runner.evaluate(&shadow, active, window, Some(g));
                if interrupt::requested().is_some() {
                    // The passes were left early: the value is partial.
                    return F::from_f64(f64::NAN);
                }
                let terms = runner.values.iter().map(|r| r.to_f64()).collect();
                evaluated.borrow_mut().push((v.to_f64(), terms));
                v
            },
            |it| {
                let mut ev = evaluated.borrow_mut();
                // The accepted point is one the line search evaluated; its loss is the
                // same number (the last evaluation if, oddly, none matches).
                let k = (ev.iter())
                    .rposition(|(total, _)| total.to_bits() == it.loss.to_bits())
                    .unwrap_or(ev.len().saturating_sub(1));
                if let Some((_, terms)) = ev.get(k) {
                    let step = base + it.iteration - 1;
                    history.push(step, &phase.name, window, terms, it.loss, 0.0);
                }
                ev.clear();
                let msg = || {
                    format!(
                        "{} lbfgs loss {:.4e} |g| {:.2e}",
                        phase.name, it.loss, it.grad_max
                    )
                };
                progress.update(base + it.iteration, msg, false);
            },
        );
        if let Some(signal) = interrupt::requested() {
            return Err(self.interrupted(signal, Position { phase: pi, step: 0 }));
        }
        self.net.set_params(&params)?;
        // The final per-term values on the fixed batch.
        let total = self
            .runner
            .evaluate(&self.net, active, window, None)
            .to_f64();
        for (v, r) in self.values.iter_mut().zip(&self.runner.values) {
            *v = r.to_f64();
        }
        self.tally.lbfgs_iterations += report.iterations as u64;
        self.tally.lbfgs_stops.push(format!(
            "{}: {} after {} iterations ({} evaluations)",
            phase.name, report.reason, report.iterations, report.evaluations
        ));
        if report.reason == StopReason::NonFinite || !total.is_finite() {
            return Err(self.fail(TrainError::LbfgsStopped {
                phase: phase.name.clone(),
                reason: report.reason.to_string(),
            }));
        }
        self.last_values.clone_from(&self.values);
        Ok(())
    }
}
