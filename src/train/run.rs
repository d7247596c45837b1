//! `talus train`: run a spec's whole schedule, with checkpoints, history, progress and a
//! final summary. Nothing here knows which PDE it trains.
//!
//! An output directory holds: `settings.json` (the run's identity: spec, overrides, seed,
//! threads, precision, budget, points), `plan.json` (phases, stages, steps and point counts
//! as they run), `spec.pinn` (the spec text as run), `history.csv`
//! (one row per optimiser step), `checkpoint.json` (the latest, written atomically),
//! `weights.safetensors` (portable weights) and, only when the run finished, `summary.json`.
//! A run that stopped on a non-finite loss leaves `failed.json` instead of a summary.
//! Optional: `diagnostics.csv` (`--diagnostics N`), `balance.csv` (phases that balance their
//! terms), `checkpoints/` (`--keep-checkpoints`), `scores.csv` (`--score-every N`).
//!
//! The run itself is a `Trainer` (its state: `trainer.rs`) going through the planned
//! phases, each an Adam phase (`phase_adam.rs`) or an L-BFGS phase (`phase_lbfgs.rs`), in a
//! `RunDir` (`run_dir.rs`); errors are [`TrainError`]s (`error.rs`). The settings, summary
//! and weights export have files of their own and are re-exported here.

use std::path::Path;

use crate::compile::Program;
use crate::exec::Float;
use crate::lang::Model;
use crate::lang::model::PointSet;
pub use crate::train::error::TrainError;
use crate::train::memory;
use crate::train::phases::phase_adam::PhaseEnd;
use crate::train::phases::plan::{MAX_PHASE_STEPS, PlannedPhase, plan};
use crate::train::phases::trainer::{RunStart, Trainer};
pub use crate::train::record::settings::{Precision, Settings};
pub use crate::train::record::weights::export_weights;
pub use crate::train::summary::Summary;

/// How a run starts and ends, beyond its settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrainOptions {
    /// Continue the run in the output directory from its checkpoint.
    pub resume: bool,
    /// Stop with [`TrainError::Stopped`] after this global Adam step, with a checkpoint
    /// there, so that `--resume` continues exactly (tests of resumption use it).
    pub stop_after: Option<u64>,
}

/// Trains `m` in float type `F`, writing into `out` (see the module's list of files).
pub fn train<F: Float>(
    m: &Model,
    settings: &Settings,
    spec_text: &str,
    out: &Path,
    options: TrainOptions,
) -> Result<Summary, TrainError> {
    train_scored::<F>(m, None, settings, spec_text, out, options, None)
}

/// [`train`], with `scorer` judging the network every `settings.score_every` steps and at
/// every phase's end into `scores.csv` (see [`crate::train::phases::score`]).
///
/// `program` is `m`'s compiled program when the caller has it (`load::load_for_run`); it is
/// compiled here otherwise.
pub fn train_scored<'a, F: Float>(
    m: &'a Model,
    program: Option<&Program>,
    settings: &'a Settings,
    spec_text: &str,
    out: &Path,
    options: TrainOptions,
    scorer: Option<&'a mut dyn crate::train::phases::score::Scorer>,
) -> Result<Summary, TrainError> {
    // Everything that can fail on bad input is checked before the directory is touched.
    let phases = plan(m, settings.budget);
    if phases.is_empty() {
        return Err(TrainError::NoTrainBlock);
    }
    // A budget of 1e300 saturates every count to u64::MAX: a run that never ends.
    if let Some(p) = phases.iter().find(|p| p.steps() > MAX_PHASE_STEPS) {
        return Err(TrainError::TooLong {
            phase: m.phases[p.phase].name.clone(),
            steps: p.steps(),
            budget: settings.budget,
        });
    }
    for p in &m.phases {
        for &k in &p.losses {
            if let PointSet::Rows(sel) | PointSet::RowsGrid { sel, .. } = &m.losses[k].points {
                crate::train::phases::sample::selected_rows(m, sel)?;
            }
        }
    }
    let compiled;
    let program = match program {
        Some(p) => p,
        None => {
            compiled = Program::from_model(m)?;
            &compiled
        }
    };
    let float_bytes = settings.precision.float_bytes();
    let est = memory::estimate(m, program, settings.points, float_bytes, settings.threads);
    if let Some(why) = memory::refusal(&est) {
        return Err(TrainError::TooBig(why));
    }
    let start = if options.resume {
        RunStart::Resume
    } else {
        RunStart::Fresh {
            spec_text,
            settings_json: serde_json::to_string_pretty(settings).expect("plain data"),
            plan_json: serde_json::to_string_pretty(&resolved_plan(m, &phases, settings))
                .expect("plain data"),
        }
    };
    let identity = settings.identity(spec_text);
    let mut t = Trainer::<F>::new(m, settings, out, phases, program, identity, start, scorer)?;
    t.dir.clear_failed();
    let start = t.start;
    // A run its guard ended (`exhausted = stop`) and that was killed before its summary
    // was written resumes straight to the summary.
    if t.stopped_by_guard().is_none() {
        for pi in start.phase..t.phases.len() {
            t.use_phase_precision(pi);
            if t.phases[pi].lbfgs {
                t.lbfgs_phase(pi)?;
            } else {
                let first_step = if pi == start.phase { start.step } else { 0 };
                let end = t.adam_phase(pi, first_step, options.stop_after)?;
                if end == PhaseEnd::StoppedByGuard {
                    break;
                }
            }
            t.phase_done(pi)?;
        }
    }
    t.finish()
}

/// `plan.json`: the schedule and point counts as they will run (after `--budget` and
/// `--points`).
fn resolved_plan(m: &Model, phases: &[PlannedPhase], settings: &Settings) -> serde_json::Value {
    let phase = |p: &PlannedPhase| {
        serde_json::json!({
            "name": m.phases[p.phase].name,
            "optimizer": if p.lbfgs { "lbfgs" } else { "adam" },
            "stages": p.stages,
            "terms": m.phases[p.phase].losses.iter().map(|&k| m.losses[k].name.clone()).collect::<Vec<_>>(),
        })
    };
    let scaled = |n: usize| crate::train::phases::sample::scaled(n, settings.points);
    let term = |t: &crate::lang::model::LossTerm| {
        let per_step = match &t.points {
            PointSet::Interior { n } | PointSet::Slice { n, .. } => Some(scaled(*n)),
            PointSet::Slices { times, grid, .. } => Some(scaled(*times) * grid),
            PointSet::Rows(_) | PointSet::RowsGrid { .. } => None,
        };
        serde_json::json!({ "name": t.name, "points": t.points.describe(m), "per_step": per_step })
    };
    serde_json::json!({
        "phases": phases.iter().map(phase).collect::<Vec<_>>(),
        "terms": m.losses.iter().map(term).collect::<Vec<_>>(),
    })
}
