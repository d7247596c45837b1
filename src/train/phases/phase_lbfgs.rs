//! An L-BFGS phase: one batch drawn at the phase's start, minimised to the optimiser's
//! stopping rule, a history row per accepted iteration.

use std::cell::RefCell;

use crate::exec::{Float, Net};
use crate::interrupt;
use crate::lang::model::Optimiser;
use crate::train::error::TrainError;
use crate::train::optim::lbfgs::{Lbfgs, LbfgsConfig, StopReason};
use crate::train::params::Params;
use crate::train::phases::trainer::{Trainer, loss_and_gradient, set_trained_vector};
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
        let g = self.global(Position { phase: pi, step: 0 });
        let rng = &mut self.rng;
        let mut uniform = || rng.uniform();
        let (at, state) = (
            (g, window, self.settings.points),
            (&self.net, self.params.values()),
        );
        (self.runner).sample_step(m, active, at, state, &mut uniform)?;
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
        let mut x0 = self.trained();
        let mut shadow: (Net<F>, Params<F>) = (self.net.clone(), self.params.clone());
        let frozen = phase.params_frozen();
        let n_net = self.net.n_params();
        // Each evaluation's total and terms, until an iteration accepts one of them: the
        // history row of an iteration carries the terms at the point it accepted.
        // (total, terms, params as shown) of each evaluation.
        type Evaluated = Vec<(f64, Vec<f64>, Vec<f64>)>;
        let evaluated: RefCell<Evaluated> = Default::default();
        let (runner, history, progress) = (&mut self.runner, &mut self.history, &mut self.progress);
        let report = opt.minimize_observed(
            &mut x0,
            |x, g| {
                // A stop signal ends the minimisation: every evaluation from then on is
                // NaN, which L-BFGS refuses at once. The phase is not taken (below).
                if interrupt::requested().is_some() {
                    return F::from_f64(f64::NAN);
                }
                let (net, params) = &mut shadow;
                set_trained_vector(net, params, x).expect("same size");
                let v = loss_and_gradient(runner, (net, params), active, window, g);
                if frozen {
                    // No gradient, no step: L-BFGS's directions stay zero there.
                    g[n_net..].fill(<F as Float>::zero());
                }
                if interrupt::requested().is_some() {
                    // The passes were left early: the value is partial.
                    return F::from_f64(f64::NAN);
                }
                let terms = runner.values.iter().map(|r| r.to_f64()).collect();
                evaluated
                    .borrow_mut()
                    .push((v.to_f64(), terms, params.shown(m)));
                v
            },
            |it| {
                let mut ev = evaluated.borrow_mut();
                // The accepted point is one the line search evaluated; its loss is the
                // same number (the last evaluation if, oddly, none matches).
                let k = (ev.iter())
                    .rposition(|(total, ..)| total.to_bits() == it.loss.to_bits())
                    .unwrap_or(ev.len().saturating_sub(1));
                if let Some((_, terms, shown)) = ev.get(k) {
                    let step = base + it.iteration - 1;
                    let at = (step, phase.name.as_str(), window);
                    history.push(at, terms, (it.loss, 0.0), shown);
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
        self.set_trained(&x0)?;
        // The final per-term values on the fixed batch.
        let (net, params) = (&self.net, self.params.values());
        let total = (self.runner)
            .evaluate(net, params, active, window, None)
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
        self.last_active = Some(active.clone());
        Ok(())
    }
}
