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
//! terms), `checkpoints/` (`--keep-checkpoints`).
//!
//! The run itself is a [`Trainer`] (its state: `trainer.rs`) going through the planned
//! phases, each an Adam phase (`phase_adam.rs`) or an L-BFGS phase (`phase_lbfgs.rs`), in a
//! [`RunDir`] (`run_dir.rs`); errors are [`TrainError`]s (`error.rs`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use super::error::TrainError;
use super::export::{Tensor, write_safetensors};
use super::guard::GuardEvent;
use super::plan::{PlannedPhase, plan};
use super::trainer::{RunStart, Trainer};
use crate::compile::{Program, net_config};
use crate::exec::{Float, Net};
use crate::spec::Model;
use crate::spec::model::PointSet;
use crate::spec::overrides::Override;

/// The float type a run trains in (also `--precision` of the command line).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// float32 (the default).
    F32,
    /// float64.
    F64,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        })
    }
}

/// The identity of a run: everything needed to reproduce or resume it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The spec file as given.
    pub spec: String,
    /// Directory that relative data paths start from (absolute).
    pub spec_dir: PathBuf,
    /// `--set` overrides, in order.
    pub overrides: Vec<(String, String)>,
    /// Sampling and initialisation seed.
    pub seed: u64,
    /// Threads.
    pub threads: usize,
    /// The float type of the run; `settings.json` names it `"f32"` or `"f64"`, and any other
    /// name is an error when the directory is read, never a silent f32.
    pub precision: Precision,
    /// Step/iteration scale (1 = the spec as written).
    pub budget: f64,
    /// Point-count scale.
    pub points: f64,
    /// Adam steps between checkpoints.
    pub checkpoint_every: u64,
    /// Adam steps between rows of `diagnostics.csv` (none when absent). Diagnostics cost one
    /// evaluation per term on the rows' steps and change nothing of the run.
    #[serde(default)]
    pub diagnostics_every: Option<u64>,
    /// Keep every checkpoint as `checkpoints/<global step>.json` besides the latest.
    #[serde(default)]
    pub keep_checkpoints: bool,
}

impl Settings {
    /// The `--set` overrides as the spec loader takes them.
    pub fn overrides(&self) -> Vec<Override> {
        self.overrides
            .iter()
            .map(|(k, v)| Override {
                key: k.clone(),
                value: v.clone(),
            })
            .collect()
    }
}

/// The outcome written to `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Final value of each loss term (evaluated on the last batch), by name.
    pub final_terms: BTreeMap<String, f64>,
    /// Sum of the final terms.
    pub final_total: f64,
    /// Adam steps taken.
    pub adam_steps: u64,
    /// L-BFGS iterations taken.
    pub lbfgs_iterations: u64,
    /// Why each L-BFGS phase stopped, in words.
    pub lbfgs_stops: Vec<String>,
    /// Wall time of this process's part of the run (seconds).
    pub wall_seconds: f64,
    /// Wall time of the whole run, over every process that worked on it (seconds); the
    /// earlier processes' part is carried in the checkpoint.
    #[serde(default)]
    pub total_wall_seconds: f64,
    /// Every failed guard check: where, why, and where the run went back to.
    #[serde(default)]
    pub guard_events: Vec<GuardEvent>,
    /// The run's settings.
    pub settings: Settings,
}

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
    // Everything that can fail on bad input is checked before the directory is touched.
    let phases = plan(m, settings.budget);
    if phases.is_empty() {
        return Err(TrainError::NoTrainBlock);
    }
    for p in &m.phases {
        for &k in &p.losses {
            if let PointSet::Rows(sel) | PointSet::RowsGrid { sel, .. } = &m.losses[k].points {
                super::sample::selected_rows(m, sel)?;
            }
        }
    }
    let program = Program::from_model(m)?;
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
    let mut t = Trainer::<F>::new(m, settings, out, phases, &program, start)?;
    t.dir.clear_failed();
    let start = t.start;
    for pi in start.phase..t.phases.len() {
        if t.phases[pi].lbfgs {
            t.lbfgs_phase(pi)?;
        } else {
            let first_step = if pi == start.phase { start.step } else { 0 };
            t.adam_phase(pi, first_step, options.stop_after)?;
        }
        t.phase_done(pi)?;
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
    let scaled = |n: usize| super::sample::scaled(n, settings.points);
    let term = |t: &crate::spec::model::LossTerm| {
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

/// Writes the weights as safetensors: `layers.{l}.weight` with shape [fan_out, fan_in]
/// (row-major, the PyTorch convention) and `layers.{l}.bias`, plus metadata on the
/// input normalisation and the outputs.
pub fn export_weights<F: Float>(
    m: &Model,
    net: &Net<F>,
    settings: &Settings,
    path: &Path,
) -> Result<(), TrainError> {
    let p = net.params();
    let mut names = vec![];
    let mut data: Vec<(Vec<usize>, Vec<F>)> = vec![];
    for (l, s) in net.layers().iter().enumerate() {
        let mut w = vec![<F as Float>::zero(); s.fan_in * s.fan_out];
        for o in 0..s.fan_out {
            for i in 0..s.fan_in {
                w[o * s.fan_in + i] = p[s.weight + i * s.fan_out + o];
            }
        }
        names.push(format!("layers.{l}.weight"));
        data.push((vec![s.fan_out, s.fan_in], w));
        names.push(format!("layers.{l}.bias"));
        data.push((vec![s.fan_out], p[s.bias..s.bias + s.fan_out].to_vec()));
    }
    let tensors: Vec<Tensor<'_, F>> = names
        .iter()
        .zip(&data)
        .map(|(n, (shape, d))| Tensor {
            name: n,
            shape,
            data: d,
        })
        .collect();
    let mut meta = BTreeMap::new();
    let cfg = net_config(m);
    meta.insert(
        "format".into(),
        "talus mlp: a = act(W a + b) per hidden layer, affine output layer".into(),
    );
    meta.insert("activation".into(), m.network.activation.name().into());
    meta.insert(
        "inputs".into(),
        m.network
            .inputs
            .iter()
            .map(|&c| m.coords[c].name.clone())
            .collect::<Vec<_>>()
            .join(","),
    );
    meta.insert("outputs".into(), m.network.outputs.join(","));
    meta.insert("input_lo".into(), format!("{:?}", cfg.input_lo));
    meta.insert("input_hi".into(), format!("{:?}", cfg.input_hi));
    meta.insert(
        "input_map".into(),
        "each input mapped to [-1, 1]: 2 (x - lo) / (hi - lo) - 1".into(),
    );
    meta.insert("spec".into(), settings.spec.clone());
    meta.insert("seed".into(), settings.seed.to_string());
    Ok(write_safetensors(path, &tensors, &meta)?)
}
