//! The state a run threads through its phases — network, sampler, loss runner, monitors,
//! guard, balance weights, tables, progress — and what is done with all of it at once:
//! starting fresh or from a checkpoint, saving a checkpoint, failing, and the summary.
//! The phases themselves are [`crate::train::phases::phase_adam`] and [`crate::train::phases::phase_lbfgs`].

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use faer::Par;

use crate::compile::Program;
use crate::exec::bf16::LowPrecision;
use crate::exec::{Float, Net};
use crate::interrupt::Signal;
use crate::lang::Model;
use crate::lang::model::OperandPrecision;
use crate::train::error::TrainError;
use crate::train::optim::adam::AdamState;
use crate::train::params::Params;
use crate::train::phases::balance::Balancer;
use crate::train::phases::guard::{GuardCounters, GuardRun};
use crate::train::phases::monitor::Monitors;
use crate::train::phases::plan::PlannedPhase;
use crate::train::phases::progress::{Progress, term_message};
use crate::train::phases::score::{ScoreLog, Scorer};
use crate::train::phases::step::LossRunner;
use crate::train::record::checkpoint::{self, Checkpoint, OptimiserState, Position};
use crate::train::record::held;
use crate::train::record::history::History;
use crate::train::record::rng::TrainRng;
use crate::train::record::run_dir::RunDir;
use crate::train::record::settings::Settings;
use crate::train::record::weights::export_weights;
use crate::train::summary::Summary;

/// The checkpoint label carrying the wall time spent on the run so far.
const WALL_LABEL: &str = "wall_seconds";
/// The checkpoint label carrying the guard's counters and events (JSON).
const GUARD_LABEL: &str = "guard";
/// Checkpoint label of the terms' balance weights (runs with a balanced phase).
const BALANCE_LABEL: &str = "balance";
/// Checkpoint label of the counts so far (Adam steps, L-BFGS iterations and stops), so a
/// resumed run's summary counts the whole run.
const TALLY_LABEL: &str = "tally";
/// Checkpoint label of the run's identity ([`Settings::identity`]): a checkpoint from
/// another run (another seed, spec or budget) is refused, not continued.
const IDENTITY_LABEL: &str = "identity";
/// Checkpoint label of the seconds spent scoring so far (`--score-every`), which the
/// training time of `scores.csv` leaves out.
const SCORING_LABEL: &str = "scoring_seconds";
/// Checkpoint label of every phase's stage lengths as they run (stages that ended on a
/// plateau are shorter than planned: `until`).
const STAGES_LABEL: &str = "stages";
/// Checkpoint label of the number of history rows at the checkpoint: the history is
/// written before the checkpoint, so on resume it holds at least these rows, or it was
/// lost or edited.
const HISTORY_LABEL: &str = "history_rows";
/// Checkpoint label of the points held by terms redrawn by their residual (see
/// [`crate::train::record::held`]).
const HELD_LABEL: &str = "adaptive_points";

/// How products in `mode` run for float type `F` on this machine, in words.
fn gemm_label<F: Float>(mode: Option<LowPrecision>) -> String {
    match mode {
        None => F::NAME.to_string(),
        Some(m) if F::BF16_OPERANDS && crate::exec::bf16::available() => {
            format!("{} on {}", m.name(), crate::exec::bf16::tier().describe())
        }
        Some(m) => format!(
            "{} ({} asked; no bfloat16 products here)",
            F::NAME,
            m.name()
        ),
    }
}

/// The trained vector of `net` and `params`: the weights, then the params' unconstrained
/// numbers.
pub(in crate::train) fn trained_vector<F: Float>(net: &Net<F>, params: &Params<F>) -> Vec<F> {
    let mut x = net.params().to_vec();
    x.extend_from_slice(params.raw());
    x
}

/// Sets the trained vector of `net` and `params` (see [`trained_vector`]).
pub(in crate::train) fn set_trained_vector<F: Float>(
    net: &mut Net<F>,
    params: &mut Params<F>,
    x: &[F],
) -> Result<(), TrainError> {
    let n = net.n_params();
    net.set_params(&x[..n])?;
    params.set_raw(&x[n..]);
    Ok(())
}

/// The loss over `active` at `window` on the runner's batches and its gradient by the
/// trained vector, written to `grad`.
pub(in crate::train) fn loss_and_gradient<F: Float>(
    runner: &mut LossRunner<F>,
    (net, params): (&Net<F>, &Params<F>),
    active: &[usize],
    window: f64,
    grad: &mut [F],
) -> F {
    let total = runner.evaluate(net, params.values(), active, window, Some(&mut *grad));
    params.chain(&mut grad[net.n_params()..]);
    total
}

fn phases_total(phases: &[PlannedPhase]) -> u64 {
    phases.iter().map(PlannedPhase::steps).sum()
}

/// How a run begins: in a fresh directory with its identity and plan, or from the
/// checkpoint of the directory's run.
pub(in crate::train) enum RunStart<'s> {
    Fresh {
        spec_text: &'s str,
        settings_json: String,
        plan_json: String,
    },
    Resume,
}

/// Counts for the summary.
#[derive(Default, serde::Serialize, serde::Deserialize)]
pub(in crate::train) struct Tally {
    pub adam_steps: u64,
    pub lbfgs_iterations: u64,
    pub lbfgs_stops: Vec<String>,
}

/// Everything a run carries from step to step and phase to phase.
pub(in crate::train) struct Trainer<'a, F: Float> {
    pub m: &'a Model,
    pub settings: &'a Settings,
    pub dir: RunDir,
    pub phases: Vec<PlannedPhase>,
    /// The phases as planned, before any stage ended early.
    pub planned: Vec<PlannedPhase>,
    /// Where the run starts (a fresh run: phase 0, step 0).
    pub start: Position,
    pub net: Net<F>,
    /// The spec's params; with the network's weights they make the trained vector.
    pub params: Params<F>,
    pub rng: TrainRng,
    pub runner: LossRunner<F>,
    pub monitors: Monitors<F>,
    /// The gradient buffer of every step, over the trained vector.
    pub grad: Vec<F>,
    /// The terms' values at the last evaluation, and at the last step of a phase.
    pub values: Vec<f64>,
    pub last_values: Vec<f64>,
    /// The terms the last step or L-BFGS phase trained (`None` before the first in this
    /// process): the others have no final value.
    pub last_active: Option<Vec<usize>>,
    pub history: History,
    pub diagnostics: History,
    pub balance_rows: History,
    pub balancer: Balancer,
    /// Whether any phase balances its terms (then the weights are checkpointed).
    pub balanced: bool,
    pub guard_run: GuardRun<F>,
    pub progress: Progress,
    /// Adam's moments, carried from one Adam phase to the next.
    pub adam_state: Option<AdamState<F>>,
    pub tally: Tally,
    /// The scores while training (`--score-every`), if asked for and a scorer given.
    pub scores: Option<ScoreLog<'a>>,
    started: Instant,
    /// Wall time spent on this run by the processes before this one (resumed runs).
    earlier_seconds: f64,
    /// Of those, the seconds spent scoring.
    earlier_scoring: f64,
    /// [`Settings::identity`] of this run.
    identity: String,
}

impl<'a, F: Float> Trainer<'a, F> {
    /// A fresh run of `program` in `out`, or the run in `out` continued from its
    /// checkpoint. The network and monitors are built before a fresh directory is claimed,
    /// so bad input leaves nothing behind.
    pub fn new(
        m: &'a Model,
        settings: &'a Settings,
        out: &Path,
        phases: Vec<PlannedPhase>,
        program: &Program,
        identity: String,
        start: RunStart<'_>,
        scorer: Option<&'a mut dyn Scorer>,
    ) -> Result<Trainer<'a, F>, TrainError> {
        let par = if settings.threads > 1 {
            Par::rayon(settings.threads)
        } else {
            Par::Seq
        };
        let net: Net<F> = Net::new(program.net.clone(), settings.seed)?;
        let monitors = Monitors::new(m, par)?;
        let resume = matches!(start, RunStart::Resume);
        let dir = match start {
            RunStart::Resume => RunDir::resumed(out)?,
            RunStart::Fresh {
                spec_text,
                settings_json,
                plan_json,
            } => RunDir::create(out, spec_text, &settings_json, &plan_json)?,
        };
        let params = Params::new(m);
        let n_trained = net.n_params() + params.len();
        let total = phases_total(&phases);
        let mut t = Trainer {
            m,
            settings,
            dir,
            planned: phases.clone(),
            phases,
            start: Position { phase: 0, step: 0 },
            net,
            params,
            rng: TrainRng::from_seed(settings.seed),
            runner: LossRunner::new(m, program, par),
            monitors,
            grad: vec![<F as Float>::zero(); n_trained],
            values: vec![0.0; m.losses.len()],
            last_values: vec![0.0; m.losses.len()],
            last_active: None,
            history: History::new(m),
            diagnostics: History::diagnostics(m),
            balance_rows: History::balance(m),
            balancer: Balancer::new(m.losses.len()),
            balanced: m.phases.iter().any(|p| p.balance.is_some()),
            guard_run: GuardRun::resume(GuardCounters::default()),
            progress: Progress::new(total, 0),
            adam_state: None,
            tally: Tally::default(),
            scores: scorer
                .zip(settings.score_every)
                .map(|(s, every)| ScoreLog::new(s, every)),
            started: Instant::now(),
            earlier_seconds: 0.0,
            earlier_scoring: 0.0,
            identity,
        };
        if resume {
            t.dir.remove_stale_temp_files();
            // A run killed before its first checkpoint starts again from its first step.
            if t.dir.checkpoint().exists() {
                t.restore()?;
            }
        }
        t.runner.set_term_scales(&t.balancer.weights);
        t.progress.resume_at(t.global(t.start));
        Ok(t)
    }

    /// How many numbers are trained: the network's weights and the params.
    pub fn n_trained(&self) -> usize {
        self.net.n_params() + self.params.len()
    }

    /// The trained vector: the network's weights, then the params' unconstrained numbers.
    pub fn trained(&self) -> Vec<F> {
        trained_vector(&self.net, &self.params)
    }

    /// Sets the trained vector (see [`Trainer::trained`]).
    pub fn set_trained(&mut self, x: &[F]) -> Result<(), TrainError> {
        set_trained_vector(&mut self.net, &mut self.params, x)
    }

    /// Global step of a position: the steps of the phases before it, plus its own.
    pub fn global(&self, pos: Position) -> u64 {
        let before: u64 = self.phases[..pos.phase].iter().map(|p| p.steps()).sum();
        before + pos.step
    }

    /// Restores the network, sampler, optimiser, guard, balance, the points held by
    /// residual-redrawn terms and tables from the checkpoint.
    fn restore(&mut self) -> Result<(), TrainError> {
        let m = self.m;
        let path = self.dir.checkpoint();
        let c: Checkpoint<F> = checkpoint::load(&path, self.n_trained())?;
        if let Some(id) = c.labels.get(IDENTITY_LABEL)
            && *id != self.identity
        {
            return Err(TrainError::NotThisRun { path });
        }
        if let Some(k) = c.params.iter().position(|v| !v.to_f64().is_finite()) {
            return Err(TrainError::SavedState {
                what: "parameter",
                detail: format!(": parameter {k} is {}", c.params[k].to_f64()),
            });
        }
        self.set_trained(&c.params)?;
        self.rng = TrainRng::from_state(&c.rng)?;
        if let Some(text) = c.labels.get(STAGES_LABEL) {
            self.restore_stages(text)?;
        }
        self.start = self.checked_position(c.position)?;
        if let OptimiserState::Adam(s) = c.optimiser {
            self.adam_state = Some(s);
        }
        if let Some(text) = c.labels.get(GUARD_LABEL) {
            let counters = serde_json::from_str(text).map_err(|e| TrainError::SavedState {
                what: "guard",
                detail: format!(": {e}"),
            })?;
            self.guard_run = GuardRun::resume(counters);
        }
        if let Some(text) = c.labels.get(BALANCE_LABEL) {
            self.balancer = (serde_json::from_str::<Balancer>(text).ok())
                .filter(|b| b.weights.len() == m.losses.len())
                .ok_or(TrainError::SavedState {
                    what: "balance",
                    detail: String::new(),
                })?;
        }
        if let Some(text) = c.labels.get(HELD_LABEL) {
            held::restore(m, &mut self.runner, text, self.settings.points).map_err(|detail| {
                TrainError::SavedState {
                    what: "adaptive points",
                    detail,
                }
            })?;
        }
        if let Some(text) = c.labels.get(TALLY_LABEL) {
            self.tally = serde_json::from_str(text).map_err(|e| TrainError::SavedState {
                what: "tally",
                detail: format!(": {e}"),
            })?;
        }
        let seconds = |label| {
            (c.labels.get(label))
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v >= 0.0)
                .unwrap_or(0.0)
        };
        self.earlier_seconds = seconds(WALL_LABEL);
        self.earlier_scoring = seconds(SCORING_LABEL);
        let upto = self.global(self.start);
        self.history = History::read(History::new(m), &self.dir.history(), upto)?;
        let expected = c
            .labels
            .get(HISTORY_LABEL)
            .and_then(|v| v.parse::<usize>().ok());
        if let Some(rows) = expected
            && self.history.rows.len() != rows
        {
            return Err(TrainError::HistoryLost {
                path: self.dir.history(),
                found: self.history.rows.len(),
                expected: rows,
                step: upto,
            });
        }
        if self.balanced && self.dir.balance().exists() {
            self.balance_rows = History::read(History::balance(m), &self.dir.balance(), upto)?;
        }
        if self.settings.diagnostics_every.is_some() && self.dir.diagnostics().exists() {
            let diag = History::diagnostics(m);
            self.diagnostics = History::read(diag, &self.dir.diagnostics(), upto)?;
        }
        if let Some(log) = &mut self.scores
            && self.dir.scores().exists()
        {
            log.read(&self.dir.scores(), upto)?;
        }
        Ok(())
    }

    /// The stage lengths a checkpoint ran with: as many phases and stages as planned, each
    /// stage at least one step and at most its planned steps.
    fn restore_stages(&mut self, text: &str) -> Result<(), TrainError> {
        let bad = || TrainError::SavedState {
            what: "stages",
            detail: String::new(),
        };
        let lengths: Vec<Vec<u64>> = serde_json::from_str(text).map_err(|_| bad())?;
        if lengths.len() != self.planned.len() {
            return Err(bad());
        }
        for ((p, plan), ls) in self.phases.iter_mut().zip(&self.planned).zip(&lengths) {
            if ls.len() != plan.stages.len() {
                return Err(bad());
            }
            for ((s, planned), &l) in p.stages.iter_mut().zip(&plan.stages).zip(ls) {
                if l == 0 || l > planned.steps {
                    return Err(bad());
                }
                s.steps = l;
            }
        }
        self.sync_total();
        Ok(())
    }

    /// Ends the stage of phase `pi` that `done` steps fall in, there (`until`).
    pub fn end_stage_at(&mut self, pi: usize, done: u64) {
        self.phases[pi].end_stage_at(done);
        self.sync_total();
    }

    /// The progress display's total after the stages changed length.
    pub fn sync_total(&mut self) {
        self.progress.set_total(phases_total(&self.phases));
    }

    /// A checkpoint's position, if it lies in this run's plan: within a phase, or at the
    /// start of the phase after the last (a finished plan).
    fn checked_position(&self, pos: Position) -> Result<Position, TrainError> {
        let n = self.phases.len();
        let fits = match self.phases.get(pos.phase) {
            Some(p) => pos.step <= p.steps(),
            None => pos.phase == n && pos.step == 0,
        };
        if fits {
            Ok(pos)
        } else {
            Err(TrainError::PastThePlan {
                phase: pos.phase,
                step: pos.step,
                phases: n,
            })
        }
    }

    /// Writes the tables up to `pos`, then a checkpoint at `pos` with the optimiser state
    /// `opt`. In this order a kill between the two leaves tables that run past the old
    /// checkpoint (a resume drops the extra rows), never tables short of the checkpoint.
    pub fn save(&self, pos: Position, opt: OptimiserState<F>) -> Result<(), TrainError> {
        if self.settings.diagnostics_every.is_some() {
            self.diagnostics.write(&self.dir.diagnostics())?;
        }
        if self.balanced {
            self.balance_rows.write(&self.dir.balance())?;
        }
        if let Some(log) = &self.scores {
            log.table.write(&self.dir.scores())?;
        }
        self.history.write(&self.dir.history())?;
        let wall = self.earlier_seconds + self.started.elapsed().as_secs_f64();
        let mut labels = BTreeMap::from([
            (WALL_LABEL.to_string(), wall.to_string()),
            (
                SCORING_LABEL.to_string(),
                self.scoring_seconds().to_string(),
            ),
            (IDENTITY_LABEL.to_string(), self.identity.clone()),
            (
                HISTORY_LABEL.to_string(),
                self.history.rows.len().to_string(),
            ),
        ]);
        if self.m.guard.is_some() {
            let json = serde_json::to_string(&self.guard_run.counters).expect("plain data");
            labels.insert(GUARD_LABEL.to_string(), json);
        }
        if self.balanced {
            let json = serde_json::to_string(&self.balancer).expect("plain data");
            labels.insert(BALANCE_LABEL.to_string(), json);
        }
        if self.phases.iter().any(|p| p.until.is_some()) {
            let lengths: Vec<Vec<u64>> = (self.phases.iter())
                .map(|p| p.stages.iter().map(|s| s.steps).collect())
                .collect();
            let json = serde_json::to_string(&lengths).expect("plain data");
            labels.insert(STAGES_LABEL.to_string(), json);
        }
        if let Some(json) = held::label(self.m, &self.runner) {
            labels.insert(HELD_LABEL.to_string(), json);
        }
        let tally = serde_json::to_string(&self.tally).expect("plain data");
        labels.insert(TALLY_LABEL.to_string(), tally);
        let c = Checkpoint {
            position: pos,
            params: self.trained(),
            optimiser: opt,
            rng: self.rng.state(),
            labels,
        };
        checkpoint::save(&self.dir.checkpoint(), &c)?;
        if self.settings.keep_checkpoints {
            self.dir.keep_checkpoint(self.global(pos))?;
        }
        Ok(())
    }

    /// Seconds spent scoring over the whole run (every process of it).
    fn scoring_seconds(&self) -> f64 {
        self.earlier_scoring + self.scores.as_ref().map_or(0.0, |s| s.seconds)
    }

    /// Seconds of training so far over the whole run, scoring's own time left out.
    fn train_seconds(&self) -> f64 {
        self.earlier_seconds + self.started.elapsed().as_secs_f64() - self.scoring_seconds()
    }

    /// A row of `scores.csv` for the state after step `step` of phase `pi`, if the run
    /// scores and (unless `always`) a row is due there; at most one row per global step.
    pub fn score(&mut self, pi: usize, step: u64, always: bool) {
        let done = self.global(Position { phase: pi, step });
        let due = (self.scores.as_ref())
            .is_some_and(|log| (always || log.due(done)) && log.table.last_step() != Some(done));
        if !due {
            return;
        }
        let seconds = self.train_seconds();
        let pp = &self.phases[pi];
        let (name, window) = (&self.m.phases[pp.phase].name, pp.window_at(step));
        if let Some(log) = &mut self.scores {
            log.record(
                &self.net,
                &self.params.values_f64(),
                done,
                name,
                window,
                seconds,
            );
        }
    }

    /// The end of phase `pi`: its last values shown, and a checkpoint at the next phase's
    /// start carrying Adam's moments (none after L-BFGS).
    pub fn phase_done(&mut self, pi: usize) -> Result<(), TrainError> {
        let m = self.m;
        self.score(pi, self.phases[pi].steps(), true);
        let phase = &m.phases[self.phases[pi].phase];
        let end = self.global(Position {
            phase: pi,
            step: self.phases[pi].steps(),
        });
        let values = &self.last_values;
        let msg = || {
            format!(
                "{} done: {}",
                phase.name,
                term_message(m, values, &phase.losses)
            )
        };
        self.progress.update(end, msg, true);
        let carried = match &self.adam_state {
            Some(s) => OptimiserState::Adam(s.clone()),
            None => OptimiserState::Fresh,
        };
        self.save(
            Position {
                phase: pi + 1,
                step: 0,
            },
            carried,
        )
    }

    /// A stop signal arrived; the run resumes from the checkpoint at `at`, if it has one.
    pub fn interrupted(&self, signal: Signal, at: Position) -> TrainError {
        TrainError::Interrupted {
            signal,
            resume_from: (self.dir.checkpoint().exists()).then(|| self.global(at)),
            dir: self.dir.root().to_path_buf(),
        }
    }

    /// The run diverged: the history so far and `failed.json` are written (best effort;
    /// the last good checkpoint stays as it is), and `err` is returned.
    pub fn fail(&self, err: TrainError) -> TrainError {
        let _ = self.history.write(&self.dir.history());
        self.dir.mark_failed(&err);
        err
    }

    /// The GEMM operand precision of spec phase `phase`: its own `precision = ...`, else
    /// the run's `--precision`.
    fn phase_precision(&self, phase: usize) -> Option<LowPrecision> {
        match self.m.phases[phase].precision {
            Some(OperandPrecision::Full) => None,
            Some(OperandPrecision::Bf16) => Some(LowPrecision::Bf16),
            Some(OperandPrecision::Bf16x3) => Some(LowPrecision::Bf16x3),
            None => self.settings.precision.low_precision(),
        }
    }

    /// Sets the network's GEMM precision for planned phase `pi`.
    pub fn use_phase_precision(&mut self, pi: usize) {
        let mode = self.phase_precision(self.phases[pi].phase);
        self.net.set_low_precision(mode);
    }

    /// The global step of the state the guard ended the run in (`exhausted = stop`), if it
    /// did.
    pub fn stopped_by_guard(&self) -> Option<u64> {
        let last = self.guard_run.counters.events.last()?;
        last.stopped.then(|| last.to_step.unwrap_or(last.at_step))
    }

    /// Each term's value at the last step, for the terms the last phase trained, and the
    /// names of the others (a term no longer trained has no final value: never print a 0).
    fn final_terms(&self) -> (BTreeMap<String, f64>, Vec<String>) {
        let trained = |k: usize| self.last_active.as_ref().is_none_or(|a| a.contains(&k));
        let (mut values, mut others) = (BTreeMap::new(), Vec::new());
        for (k, (t, &v)) in self.m.losses.iter().zip(&self.last_values).enumerate() {
            if trained(k) {
                values.insert(t.name.clone(), v);
            } else {
                others.push(t.name.clone());
            }
        }
        (values, others)
    }

    /// The end of the run: weights exported, `summary.json` written.
    pub fn finish(self) -> Result<Summary, TrainError> {
        self.progress.finish();
        export_weights(self.m, &self.net, self.settings, &self.dir.weights())?;
        let (final_terms, untrained_at_end) = self.final_terms();
        let wall = self.started.elapsed().as_secs_f64();
        let stopped_by_guard = self.stopped_by_guard();
        let gemm = (self.phases.iter())
            .map(|p| {
                let mode = self.phase_precision(p.phase);
                (self.m.phases[p.phase].name.clone(), gemm_label::<F>(mode))
            })
            .collect();
        let paced = (self.phases.iter().zip(&self.planned))
            .filter(|(p, _)| p.until.is_some())
            .map(|(p, plan)| {
                let steps = (p.stages.iter().zip(&plan.stages))
                    .map(|(s, c)| [s.steps, c.steps])
                    .collect();
                (self.m.phases[p.phase].name.clone(), steps)
            })
            .collect();
        let scoring_seconds = self.scores.is_some().then(|| self.scoring_seconds());
        let params = (self.m.params.iter().zip(self.params.shown(self.m)))
            .map(|(p, v)| (p.name.clone(), v))
            .collect();
        let summary = Summary {
            paced,
            params,
            scoring_seconds,
            final_total: self.last_values.iter().sum(),
            final_terms,
            untrained_at_end,
            adam_steps: self.tally.adam_steps,
            lbfgs_iterations: self.tally.lbfgs_iterations,
            lbfgs_stops: self.tally.lbfgs_stops,
            wall_seconds: wall,
            total_wall_seconds: self.earlier_seconds + wall,
            stopped_by_guard,
            guard_events: self.guard_run.counters.events.clone(),
            gemm,
            settings: self.settings.clone(),
        };
        let json = serde_json::to_string_pretty(&summary).expect("plain data");
        crate::atomic::write_atomic(&self.dir.summary(), json.as_bytes())?;
        Ok(summary)
    }
}
