//! An Adam phase: per step, fresh points, the loss and its gradient, the update; around the
//! steps, the guard's checks (and rollbacks) and the checkpoints.

use std::fmt::Write as _;

use crate::exec::{Float, Net};
use crate::interrupt;
use crate::lang::Model;
use crate::lang::model::{Guard, Optimiser};
use crate::train::error::TrainError;
use crate::train::optim::adam::{Adam, AdamConfig};
use crate::train::optim::schedule::lr_at;
use crate::train::phases::balance::Balancer;
use crate::train::phases::guard::{GuardEvent, Snapshot, Verdict, fresh_stream, is_check};
use crate::train::phases::guard::{describe_event, failed_conditions};
use crate::train::phases::progress::{param_message, term_message};
use crate::train::phases::step::LossRunner;
use crate::train::phases::trainer::{
    Trainer, loss_and_gradient, set_trained_vector, trained_vector,
};
use crate::train::record::checkpoint::{OptimiserState, Position};

/// Each term's sum over the steps since the guard's last check.
struct Interval {
    sums: Vec<f64>,
    steps: usize,
}

impl Interval {
    /// The means since the last check, and a fresh start.
    fn take_means(&mut self) -> Vec<f64> {
        let n = self.steps.max(1) as f64;
        let means = self.sums.iter().map(|v| v / n).collect();
        self.sums.iter_mut().for_each(|v| *v = 0.0);
        self.steps = 0;
        means
    }
}

/// How an Adam phase ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(in crate::train) enum PhaseEnd {
    /// All its steps done.
    Done,
    /// Its guard ran out of retries and ended the run (`exhausted = stop`).
    StoppedByGuard,
}

/// What a failed guard check sends the phase to.
enum Turn {
    /// Retry from this step of the phase.
    Back(u64),
    /// End the run at this step of the phase (the state restored there).
    Stop(u64),
}

impl<F: Float> Trainer<'_, F> {
    /// Runs Adam phase `pi` from its step `first_step`; with `stop_after`, stops with
    /// [`TrainError::Stopped`] after that global step (a checkpoint is written there).
    pub(in crate::train) fn adam_phase(
        &mut self,
        pi: usize,
        first_step: u64,
        stop_after: Option<u64>,
    ) -> Result<PhaseEnd, TrainError> {
        let (m, mut pp) = (self.m, self.phases[pi].clone());
        let phase = &m.phases[pp.phase];
        let mut n = pp.steps();
        let Optimiser::Adam { lr, clip, .. } = &phase.optimiser else {
            unreachable!("planned as Adam")
        };
        // The rate follows the phase's planned length, not a length its pacing shortens.
        let planned_steps = n;
        // One Adam carries its moments from phase to phase, as a single optimiser object
        // with a learning-rate schedule does: fresh moments at a phase start make the
        // first steps full-size in every direction and spike the loss.
        let mut adam = match self.adam_state.take() {
            Some(s) => Adam::resume(AdamConfig::default(), s)?,
            _ => Adam::new(self.n_trained(), AdamConfig::default())?,
        };
        let guard = m.guard.as_ref().filter(|g| g.phases.contains(&pp.phase));
        if first_step == 0 {
            self.guard_run.start_phase();
        }
        if let Some(gd) = guard {
            self.guard_phase_start(gd, pi, first_step, &adam);
        }
        let mut interval = Interval {
            sums: vec![0.0; m.losses.len()],
            steps: 0,
        };
        let mut last_checkpoint = first_step;
        let mut step = first_step;
        while step < n {
            let window = pp.window_at(step);
            let rate = lr_at(lr, step, planned_steps)
                * pp.lr_factor(step)
                * guard.map_or(1.0, |gd| self.guard_run.lr_factor(gd));
            // A step a stop request cut short was dropped whole: the state is that of the
            // last whole step, which the stop below checkpoints.
            let taken = self.adam_step(pi, step, window, rate, *clip, &mut adam)?;
            let (checkpoint_due, stop_at) = if taken {
                (interval.sums.iter_mut().zip(&self.values)).for_each(|(a, v)| *a += v);
                interval.steps += 1;
                let g = self.global(Position { phase: pi, step });
                let done = step + 1;
                step = done;
                // A guarded phase checkpoints only states that passed a check, so a resumed
                // run never starts from a state the guard would have rolled back.
                let mut checkpoint_due = done < n && done % self.settings.checkpoint_every == 0;
                if let Some(gd) = guard {
                    checkpoint_due = false;
                    if is_check(gd, &pp, done) {
                        let watched = interval.take_means();
                        match self.guard_check(gd, pi, done, window, watched, &mut adam)? {
                            Some(Turn::Back(to)) => {
                                // The rollback gave back the stages not finished there.
                                step = to;
                                pp = self.phases[pi].clone();
                                n = pp.steps();
                            }
                            Some(Turn::Stop(at)) => {
                                let opt = OptimiserState::Adam(adam.state().clone());
                                self.save(
                                    Position {
                                        phase: pi,
                                        step: at,
                                    },
                                    opt,
                                )?;
                                // No phase follows: Adam's moments need not be carried on.
                                return Ok(PhaseEnd::StoppedByGuard);
                            }
                            None => {
                                let since = done - last_checkpoint;
                                checkpoint_due = done < n
                                    && since >= self.settings.checkpoint_every
                                    && interrupt::requested().is_none();
                            }
                        }
                    }
                }
                // Scored only where the state stands (not one the guard just left).
                if step == done {
                    self.score(pi, done, false);
                    if self.stage_learned(pi, done) {
                        self.end_stage_at(pi, done);
                        pp = self.phases[pi].clone();
                        n = pp.steps();
                    }
                }
                (checkpoint_due, (stop_after == Some(g + 1)).then_some(g + 1))
            } else {
                // Points drawn by residual in the dropped step are drawn again by its rerun.
                let g = self.global(Position { phase: pi, step });
                self.runner.forget_held(Some(g));
                (false, None)
            };
            // Interrupted, a guarded phase keeps its last checkpoint: the state now has
            // not passed a check.
            let signal = interrupt::requested();
            if stop_at.is_some() || checkpoint_due || (signal.is_some() && guard.is_none()) {
                last_checkpoint = step;
                let opt = OptimiserState::Adam(adam.state().clone());
                self.save(Position { phase: pi, step }, opt)?;
            }
            if let Some(at) = stop_at {
                return Err(TrainError::Stopped(at));
            }
            if let Some(signal) = signal {
                let at = Position {
                    phase: pi,
                    step: last_checkpoint,
                };
                return Err(self.interrupted(signal, at));
            }
        }
        self.adam_state = Some(adam.state().clone());
        Ok(PhaseEnd::Done)
    }

    /// One Adam step of phase `pi` at `step`: fresh points, balance weights if due, loss
    /// and gradient, diagnostics if due, clipping, the update, the history row. False if a
    /// stop request cut the step's passes short: the step is then dropped whole (its draws
    /// from the generator too), so a checkpoint written next resumes exactly.
    fn adam_step(
        &mut self,
        pi: usize,
        step: u64,
        window: f64,
        rate: f64,
        clip: Option<f64>,
        adam: &mut Adam<F>,
    ) -> Result<bool, TrainError> {
        let m = self.m;
        let rng_before = self.rng.clone();
        let phase = &m.phases[self.phases[pi].phase];
        let active = &phase.losses;
        let g = self.global(Position { phase: pi, step });
        let rng = &mut self.rng;
        let mut uniform = || rng.uniform();
        let (at, state) = (
            (g, window, self.settings.points),
            (&self.net, self.params.values()),
        );
        (self.runner).sample_step(m, active, at, state, &mut uniform)?;
        let mut cut_short = || {
            let cut = interrupt::requested().is_some();
            if cut {
                self.rng = rng_before.clone();
            }
            cut
        };
        if cut_short() {
            // The draws were left early (see `sample::stop_requested`).
            return Ok(false);
        }
        if let Some(b) = phase.balance
            && Balancer::due(b.every, step)
        {
            let (net, params) = (&self.net, self.params.values());
            let norms =
                (self.runner).term_gradient_norms(net, params, active, window, &mut self.grad);
            if cut_short() {
                return Ok(false);
            }
            self.balancer.update(active, &norms, b.alpha);
            self.runner.set_term_scales(&self.balancer.weights);
            (self.balance_rows).push_row(g, &phase.name, window, &self.balancer.weights);
        }
        let (runner, state) = (&mut self.runner, (&self.net, &self.params));
        let total = loss_and_gradient(runner, state, active, window, &mut self.grad);
        if cut_short() {
            return Ok(false);
        }
        for (v, r) in self.values.iter_mut().zip(&self.runner.values) {
            *v = r.to_f64();
        }
        if !total.is_finite() || self.grad.iter().any(|x| !x.is_finite()) {
            let term = (active.iter())
                .find(|&&k| !self.values[k].is_finite())
                .map(|&k| m.losses[k].name.clone());
            let checkpoint = Some(self.dir.checkpoint()).filter(|c| c.exists());
            return Err(self.fail(TrainError::NonFinite {
                term,
                phase: phase.name.clone(),
                step,
                global: g,
                window,
                checkpoint,
            }));
        }
        let diagnose = (self.settings.diagnostics_every).is_some_and(|every| g % every == 0);
        // Gradient norms at the step's parameters, before any clipping; the parameters
        // themselves, for the size of the update.
        let before = diagnose.then(|| {
            let mut row = vec![rate];
            let (runner, net, params) = (&mut self.runner, &self.net, self.params.values());
            row.extend(gradient_norms(
                m,
                runner,
                (net, params),
                active,
                window,
                &self.grad,
            ));
            (
                row,
                trained_vector(&self.net, &self.params),
                adam.state().clone(),
            )
        });
        if let Some(c) = clip {
            clip_norm(&mut self.grad, c);
        }
        // The row of this step shows the params the loss was evaluated at.
        let shown = self.params.shown(m);
        let param_rate = rate * phase.param_rate;
        let (weights, grad) = (self.net.params_mut(), &self.grad);
        (self.params)
            .update(|raw| adam.step_groups(&mut [(weights, rate), (raw, param_rate)], grad));
        if let Some((mut row, before, state)) = before {
            row.extend(step_norms(
                &before,
                &trained_vector(&self.net, &self.params),
            ));
            row.extend(
                self.monitors
                    .values(m, &self.net, self.params.values(), window),
            );
            if cut_short() {
                // The diagnostics' passes were left early: undo the update too.
                set_trained_vector(&mut self.net, &mut self.params, &before)?;
                *adam = Adam::resume(*adam.config(), state).expect("the phase's own config");
                return Ok(false);
            }
            self.diagnostics.push_row(g, &phase.name, window, &row);
        }
        self.tally.adam_steps += 1;
        self.guard_run.tick();
        let at = (g, phase.name.as_str(), window);
        (self.history).push(at, &self.values, (total.to_f64(), rate), &shown);
        self.last_values.clone_from(&self.values);
        self.last_active = Some(active.clone());
        let rollbacks = self.guard_run.counters.events.len();
        let values = &self.values;
        self.progress.update(
            g + 1,
            || {
                let mut msg = format!(
                    "{} w={window:.3} {}",
                    phase.name,
                    term_message(m, values, active)
                );
                if !shown.is_empty() {
                    let _ = write!(msg, "  | {}", param_message(m, &shown));
                }
                if rollbacks > 0 {
                    let _ = write!(msg, "  guard: {rollbacks} failed checks");
                }
                msg
            },
            false,
        );
        Ok(true)
    }

    /// Whether the stage that `done` steps of phase `pi` fall in has stopped learning
    /// before its end (the phase's `until`; see [`crate::train::phases::pace`]).
    fn stage_learned(&self, pi: usize, done: u64) -> bool {
        let pp = &self.phases[pi];
        let (Some(rule), Some((i, start, end))) = (pp.until, pp.stage_span(done)) else {
            return false;
        };
        let k = done - start;
        if done >= end || !crate::train::phases::pace::due(&rule, pp.ramp_of(i), k) {
            return false;
        }
        let totals = (self.history).last_totals(2 * rule.every as usize, self.m.losses.len());
        crate::train::phases::pace::plateaued(&rule, &totals)
    }

    /// The guarded phase's start (or resume point) is its first good state if the monitors
    /// hold there (term conditions need steps to average over and wait for the first check).
    fn guard_phase_start(&mut self, gd: &Guard, pi: usize, first_step: u64, adam: &Adam<F>) {
        let m = self.m;
        let window = self.phases[pi].window_at(first_step);
        let watched = self
            .monitors
            .values(m, &self.net, self.params.values(), window);
        if failed_conditions(gd, &watched, &[], m.monitors.len(), &[]).is_empty() {
            let snap = self.snapshot(first_step, adam, vec![]);
            self.guard_run.passed(snap);
        }
    }

    /// The state after `step` steps of the phase, as the guard keeps it.
    fn snapshot(&self, step: u64, adam: &Adam<F>, watched: Vec<f64>) -> Snapshot<F> {
        Snapshot::new(
            step,
            self.trained(),
            adam.state().clone(),
            self.rng.state(),
            watched,
            self.history.rows.len(),
            self.diagnostics.rows.len(),
        )
        .with_balance(&self.balancer.weights)
    }

    /// A guard check after `done` steps of phase `pi`, with each term's mean since the last
    /// check. Passed: the state is the new good one, and `None`. Failed: back to a good
    /// state and the step to resume at while retries are left; then `None` (train on), or
    /// the step the run ends at (`exhausted = stop`), its state restored.
    fn guard_check(
        &mut self,
        gd: &Guard,
        pi: usize,
        done: u64,
        window: f64,
        term_means: Vec<f64>,
        adam: &mut Adam<F>,
    ) -> Result<Option<Turn>, TrainError> {
        let m = self.m;
        let phase = &m.phases[self.phases[pi].phase];
        // Watched values: the monitors, then each term's mean since the last check.
        let mut watched = self
            .monitors
            .values(m, &self.net, self.params.values(), window);
        if interrupt::requested().is_some() {
            // The monitors' passes were left early: no verdict on partial values. The
            // phase keeps its last checkpoint (see `adam_phase`).
            return Ok(None);
        }
        watched.extend(term_means);
        let good = self.guard_run.good_values();
        let failed = failed_conditions(gd, &watched, good, m.monitors.len(), &phase.losses);
        if failed.is_empty() {
            let snap = self.snapshot(done, adam, watched);
            self.guard_run.passed(snap);
            return Ok(None);
        }
        let event = GuardEvent {
            phase: phase.name.clone(),
            at_step: self.global(Position {
                phase: pi,
                step: done,
            }),
            window,
            failed,
            to_step: None,
            lr_factor: 1.0,
            stopped: false,
        };
        let base = self.global(Position { phase: pi, step: 0 });
        let n_events = self.guard_run.counters.events.len();
        let stage = self.phases[pi].stage_after(done);
        let turn = match self.guard_run.failed(gd, event, base, stage) {
            Verdict::Retry(snap) => {
                let snap = snap.clone();
                self.go_back(pi, &snap, base, adam)?;
                self.rng = fresh_stream(&snap.rng, n_events);
                Some(Turn::Back(snap.step))
            }
            Verdict::Stop(Some(snap)) => {
                let snap = snap.clone();
                self.go_back(pi, &snap, base, adam)?;
                Some(Turn::Stop(snap.step))
            }
            Verdict::Stop(None) => Some(Turn::Stop(done)),
            Verdict::GoOn => None,
        };
        if let Some(e) = self.guard_run.counters.events.get(n_events) {
            eprintln!("{}", describe_event(e));
        }
        Ok(turn)
    }

    /// Restores the state of `snap` (a good state of phase `pi`, which starts at global
    /// step `base`): parameters, Adam's moments, the sampler, the stages not finished there
    /// and the tables up to it.
    fn go_back(
        &mut self,
        pi: usize,
        snap: &Snapshot<F>,
        base: u64,
        adam: &mut Adam<F>,
    ) -> Result<(), TrainError> {
        self.set_trained(&snap.params)?;
        // Points held since a residual-based redraw are redrawn with the restored network.
        self.runner.forget_held(None);
        let planned = &self.planned[pi];
        (self.phases[pi]).restore_stages_after(snap.step, planned);
        self.sync_total();
        *adam = Adam::resume(AdamConfig::default(), snap.adam.clone())?;
        self.rng = crate::train::record::rng::TrainRng::from_state(&snap.rng)
            .expect("a state the run was in");
        self.history.rows.truncate(snap.history_len);
        if let Some(log) = &mut self.scores {
            log.table.truncate_to_step(base + snap.step + 1);
        }
        self.diagnostics.rows.truncate(snap.diagnostics_len);
        if let Some(values) = self.history.last_terms(self.m.losses.len()) {
            self.last_values = values;
        }
        if self.balanced {
            self.balancer.weights.clone_from(&snap.balance);
            self.runner.set_term_scales(&self.balancer.weights);
            self.balance_rows.truncate_to_step(base + snap.step);
        }
        Ok(())
    }
}

/// The Euclidean norm, summed in f64.
fn norm<F: Float>(v: &[F]) -> f64 {
    v.iter()
        .map(|x| x.to_f64() * x.to_f64())
        .sum::<f64>()
        .sqrt()
}

/// Scales `g` down to Euclidean norm `max` if it is longer (global gradient-norm clipping).
pub(in crate::train) fn clip_norm<F: Float>(g: &mut [F], max: f64) {
    let n = norm(g);
    if n > max {
        let k = F::from_f64(max / n);
        g.iter_mut().for_each(|x| *x *= k);
    }
}

/// grad_total and the gradient norm of each term (0 where inactive), at the network's
/// parameters on the current batch: `grad` is the total's gradient, before any clipping.
pub(in crate::train) fn gradient_norms<F: Float>(
    m: &Model,
    runner: &mut LossRunner<F>,
    (net, params): (&Net<F>, &[F]),
    active: &[usize],
    window: f64,
    grad: &[F],
) -> Vec<f64> {
    let mut scratch = vec![<F as Float>::zero(); grad.len()];
    let per_term = runner.term_gradient_norms(net, params, active, window, &mut scratch);
    let mut row = vec![norm(grad)];
    row.extend((0..m.losses.len()).map(|k| {
        active
            .iter()
            .position(|&a| a == k)
            .map_or(0.0, |i| per_term[i])
    }));
    row
}

/// The norm of an Adam update (`after` − `before`) and of the parameters after it.
pub(in crate::train) fn step_norms<F: Float>(before: &[F], after: &[F]) -> [f64; 2] {
    let step: Vec<f64> = after
        .iter()
        .zip(before)
        .map(|(a, b)| a.to_f64() - b.to_f64())
        .collect();
    [norm(&step), norm(after)]
}
