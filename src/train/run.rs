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
//! Size: ~1,070 lines, most of it `train_until`, one function that threads the run's state
//! (network, optimiser, sampler, guard, balance, history) through the phases. Splitting it
//! into a run-directory type, a trainer state and one function per phase kind is item 4 of
//! the structure issue (13); done here piecemeal it would move twice.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use faer::Par;
use serde::{Deserialize, Serialize};

use super::adam::{Adam, AdamConfig};
use super::atomic::write_atomic;
use super::balance::Balancer;
use super::checkpoint::{self, Checkpoint, OptimiserState, Position};
use super::export::{Tensor, write_safetensors};
use super::guard::{GuardCounters, GuardEvent, GuardRun, Snapshot, fresh_stream, is_check};
use super::lbfgs::{Lbfgs, LbfgsConfig, StopReason};
use super::monitor::Monitors;
use super::plan::{PlannedPhase, plan};
use super::rng::TrainRng;
use super::schedule::Schedule;
use super::step::LossRunner;
use crate::compile::{Program, net_config};
use crate::exec::{Float, Net};
use crate::spec::Model;
use crate::spec::model::{Guard, LrSchedule, Optimizer, Watched};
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

/// Why a run stopped early.
#[derive(Debug)]
pub enum TrainError {
    /// Bad input or I/O; nothing was trained.
    Setup(String),
    /// A loss went non-finite; the last good checkpoint is kept.
    NonFinite(String),
    /// The run stopped where it was asked to (a checkpoint was written there).
    Stopped(String),
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::Setup(m) | TrainError::NonFinite(m) | TrainError::Stopped(m) => {
                f.write_str(m)
            }
        }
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

struct History {
    header: String,
    rows: Vec<String>,
}

impl History {
    /// `history.csv`: per row every term's value, the total and the learning rate.
    fn new(m: &Model) -> History {
        History::with_columns(m, "step,phase,window", "", ",total,lr")
    }

    /// `diagnostics.csv`: per row the gradient norm of the total and of each term (0 for a
    /// term not active in the phase), the norm of the Adam update and of the parameters, and
    /// each monitor's value after the step.
    fn diagnostics(m: &Model) -> History {
        let mut tail = ",update,params".to_string();
        for mon in &m.monitors {
            let _ = write!(tail, ",{}", mon.name);
        }
        History::with_columns(m, "step,phase,window,lr,grad_total", "grad_", &tail)
    }

    /// `balance.csv`: per update of a balanced phase, every term's balance weight after it.
    fn balance(m: &Model) -> History {
        History::with_columns(m, "step,phase,window", "lambda_", "")
    }

    /// Drops the rows of global steps at or after `upto`.
    fn truncate_to_step(&mut self, upto: u64) {
        self.rows.retain(|r| {
            r.split(',')
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .is_some_and(|v| v < upto)
        });
    }

    /// An empty table whose header is `head`, a column per loss term (its name after
    /// `prefix`), then `tail`.
    fn with_columns(m: &Model, head: &str, prefix: &str, tail: &str) -> History {
        let mut header = head.to_string();
        for t in &m.losses {
            let _ = write!(header, ",{prefix}{}", t.name);
        }
        header.push_str(tail);
        History {
            header,
            rows: vec![],
        }
    }

    fn push_row(&mut self, step: u64, phase: &str, window: f64, numbers: &[f64]) {
        let mut row = format!("{step},{phase},{window}");
        for v in numbers {
            let _ = write!(row, ",{v:e}");
        }
        self.rows.push(row);
    }

    fn push(&mut self, step: u64, phase: &str, window: f64, values: &[f64], total: f64, lr: f64) {
        let mut row = format!("{step},{phase},{window}");
        for v in values {
            let _ = write!(row, ",{v:e}");
        }
        let _ = write!(row, ",{total:e},{lr:e}");
        self.rows.push(row);
    }

    fn write(&self, path: &Path) -> Result<(), TrainError> {
        let mut s = self.header.clone();
        s.push('\n');
        for r in &self.rows {
            s.push_str(r);
            s.push('\n');
        }
        write_atomic(path, s.as_bytes()).map_err(|e| TrainError::Setup(e.to_string()))
    }

    /// Rows of an earlier run up to (not including) global step `upto`, kept under the
    /// header of `h`.
    fn read(mut h: History, path: &Path, upto: u64) -> Result<History, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| TrainError::Setup(format!("cannot read {}: {e}", path.display())))?;
        for line in text.lines().skip(1) {
            let step: u64 = line
                .split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(u64::MAX);
            if step < upto {
                h.rows.push(line.to_string());
            }
        }
        Ok(h)
    }
}

/// Progress display: a bar on a terminal, plain log lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    last_log: Instant,
    start: Instant,
}

impl Progress {
    fn new(total: u64, done: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} [{elapsed_precise} eta {eta}] {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done);
            b
        });
        Progress {
            bar,
            total,
            last_log: Instant::now(),
            start: Instant::now(),
        }
    }

    fn update(&mut self, pos: u64, msg: impl FnOnce() -> String, force: bool) {
        match &self.bar {
            Some(b) => {
                b.set_position(pos);
                if force || pos % 10 == 0 {
                    b.set_message(msg());
                }
            }
            None => {
                if force || self.last_log.elapsed().as_secs_f64() >= 5.0 {
                    self.last_log = Instant::now();
                    eprintln!(
                        "[{:>7.1}s] {pos}/{} {}",
                        self.start.elapsed().as_secs_f64(),
                        self.total,
                        msg()
                    );
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

fn setup<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, TrainError> {
    r.map_err(|e| TrainError::Setup(e.to_string()))
}

fn term_message(m: &Model, values: &[f64], active: &[usize]) -> String {
    active
        .iter()
        .map(|&k| format!("{} {:.3e}", m.losses[k].name, values[k]))
        .collect::<Vec<_>>()
        .join("  ")
}

/// The Euclidean norm, summed in f64.
fn norm<F: Float>(v: &[F]) -> f64 {
    v.iter()
        .map(|x| x.to_f64() * x.to_f64())
        .sum::<f64>()
        .sqrt()
}

/// Scales `g` down to Euclidean norm `max` if it is longer (global gradient-norm clipping).
pub fn clip_norm<F: Float>(g: &mut [F], max: f64) {
    let n = norm(g);
    if n > max {
        let k = F::from_f64(max / n);
        g.iter_mut().for_each(|x| *x *= k);
    }
}

/// grad_total and the gradient norm of each term (0 where inactive), at the network's
/// parameters on the current batch: `grad` is the total's gradient, before any clipping.
fn gradient_norms<F: Float>(
    m: &Model,
    runner: &mut LossRunner<F>,
    net: &Net<F>,
    active: &[usize],
    window: f64,
    grad: &[F],
) -> Vec<f64> {
    let mut scratch = vec![<F as Float>::zero(); grad.len()];
    let per_term = runner.term_gradient_norms(net, active, window, &mut scratch);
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
fn step_norms<F: Float>(before: &[F], after: &[F]) -> [f64; 2] {
    let step: Vec<f64> = after
        .iter()
        .zip(before)
        .map(|(a, b)| a.to_f64() - b.to_f64())
        .collect();
    [norm(&step), norm(after)]
}

/// The guard's conditions that fail, each with the value found (empty: all hold).
/// `watched` holds the monitors' values, then the terms'; `good` the same at the last check
/// that passed (empty when there was none, and then no growth is measured). Conditions on
/// loss terms not active in the phase are not checked.
fn failed_conditions(
    g: &Guard,
    watched: &[f64],
    good: &[f64],
    n_monitors: usize,
    active: &[usize],
) -> String {
    let mut out = vec![];
    for c in &g.conditions {
        let i = match c.watched {
            Watched::Monitor(i) => i,
            Watched::Term(k) if active.contains(&k) => n_monitors + k,
            Watched::Term(_) => continue,
        };
        let value = match (c.growth, good.get(i)) {
            (false, _) => watched[i],
            (true, Some(&base)) if base > 0.0 => watched[i] / base,
            (true, _) => continue,
        };
        if !c.holds(value) {
            out.push(format!("{}: {value:.4e}", c.text));
        }
    }
    out.join(", ")
}

/// A failed check in words, for the log.
fn describe_event(e: &GuardEvent) -> String {
    let head = format!(
        "guard failed after global step {} (phase `{}`, window {}): {}",
        e.at_step, e.phase, e.window, e.failed
    );
    match e.to_step {
        Some(to) => format!(
            "{head}; back to step {to}, learning rate x {} for the cool-down, fresh samples",
            e.lr_factor
        ),
        None => format!(
            "{head}; no rollback (this phase's retries are used up, or none of its states passed a check), going on"
        ),
    }
}

/// The checkpoint label carrying the wall time spent on the run so far.
const WALL_LABEL: &str = "wall_seconds";
/// The checkpoint label carrying the guard's counters and events (JSON).
const GUARD_LABEL: &str = "guard";
/// Checkpoint label of the terms' balance weights (runs with a balanced phase).
const BALANCE_LABEL: &str = "balance";

/// Trains `m` in float type `F`, writing into `out`. With `resume`, continues from the
/// checkpoint in `out`.
pub fn train<F: Float>(
    m: &Model,
    settings: &Settings,
    spec_text: &str,
    out: &Path,
    resume: bool,
) -> Result<Summary, TrainError> {
    train_until::<F>(m, settings, spec_text, out, resume, None)
}

/// [`train`], stopping with [`TrainError::Stopped`] after global Adam step `stop_after`
/// (a checkpoint is written there, so `--resume` continues exactly).
pub fn train_until<F: Float>(
    m: &Model,
    settings: &Settings,
    spec_text: &str,
    out: &Path,
    resume: bool,
    stop_after: Option<u64>,
) -> Result<Summary, TrainError> {
    let started = Instant::now();
    // Everything that can fail on bad input is checked before the directory is touched.
    let phases = plan(m, settings.budget);
    if phases.is_empty() {
        return Err(TrainError::Setup(
            "the spec has no train block: nothing to run".into(),
        ));
    }
    for p in &m.phases {
        for &k in &p.losses {
            if let crate::spec::model::PointSet::Rows(sel)
            | crate::spec::model::PointSet::RowsGrid { sel, .. } = &m.losses[k].points
            {
                setup(super::sample::selected_rows(m, sel))?;
            }
        }
    }
    let par = if settings.threads > 1 {
        Par::rayon(settings.threads)
    } else {
        Par::Seq
    };
    let program = setup(Program::from_model(m))?;
    let mut net: Net<F> = setup(Net::new(program.net.clone(), settings.seed))?;
    let mut rng = TrainRng::from_seed(settings.seed);
    let mut start = Position { phase: 0, step: 0 };
    let mut adam_state = None;
    let ckpt_path = out.join("checkpoint.json");
    let global = |pos: Position| -> u64 {
        phases[..pos.phase]
            .iter()
            .map(PlannedPhase::steps)
            .sum::<u64>()
            + pos.step
    };
    let mut history = History::new(m);
    let mut diagnostics = History::diagnostics(m);
    // Wall time spent on this run by the processes before this one (resumed runs).
    let mut earlier_seconds = 0.0;
    let mut guard_counters = GuardCounters::default();
    let mut balancer = Balancer::new(m.losses.len());
    let balanced = m.phases.iter().any(|p| p.balance.is_some());
    let mut balance_rows = History::balance(m);
    if resume {
        let c: Checkpoint<F> = setup(checkpoint::load(&ckpt_path, net.n_params()))?;
        setup(net.set_params(&c.params))?;
        rng =
            setup(TrainRng::from_state(&c.rng).map_err(|_| "checkpoint has an invalid RNG state"))?;
        start = c.position;
        if let OptimiserState::Adam(s) = c.optimiser {
            adam_state = Some(s);
        }
        if let Some(text) = c.labels.get(GUARD_LABEL) {
            guard_counters = setup(
                serde_json::from_str(text)
                    .map_err(|e| format!("checkpoint has an invalid guard state: {e}")),
            )?;
        }
        if let Some(text) = c.labels.get(BALANCE_LABEL) {
            balancer = setup(
                serde_json::from_str::<Balancer>(text)
                    .ok()
                    .filter(|b| b.weights.len() == m.losses.len())
                    .ok_or("checkpoint has an invalid balance state"),
            )?;
        }
        earlier_seconds = c
            .labels
            .get(WALL_LABEL)
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|v| v.is_finite() && *v >= 0.0)
            .unwrap_or(0.0);
        history = History::read(History::new(m), &out.join("history.csv"), global(start))?;
        if balanced && out.join("balance.csv").exists() {
            balance_rows =
                History::read(History::balance(m), &out.join("balance.csv"), global(start))?;
        }
        if settings.diagnostics_every.is_some() && out.join("diagnostics.csv").exists() {
            diagnostics = History::read(
                History::diagnostics(m),
                &out.join("diagnostics.csv"),
                global(start),
            )?;
        }
    } else {
        if out.exists()
            && std::fs::read_dir(out)
                .map(|mut d| d.next().is_some())
                .unwrap_or(false)
        {
            return Err(TrainError::Setup(format!(
                "output directory {} already exists and is not empty: choose another --out, or continue it with --resume",
                out.display()
            )));
        }
        setup(std::fs::create_dir_all(out))?;
        setup(write_atomic(&out.join("spec.pinn"), spec_text.as_bytes()))?;
        let json = setup(serde_json::to_string_pretty(settings))?;
        setup(write_atomic(&out.join("settings.json"), json.as_bytes()))?;
        // The schedule and point counts as they will run (after --budget and --points).
        let resolved = serde_json::json!({
            "phases": phases.iter().map(|p| serde_json::json!({
                "name": m.phases[p.phase].name,
                "optimizer": if p.lbfgs { "lbfgs" } else { "adam" },
                "stages": p.stages,
                "terms": m.phases[p.phase].losses.iter().map(|&k| m.losses[k].name.clone()).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "terms": m.losses.iter().map(|t| serde_json::json!({
                "name": t.name,
                "points": t.points.describe(m),
                "per_step": match &t.points {
                    crate::spec::model::PointSet::Interior { n } | crate::spec::model::PointSet::Slice { n, .. } => {
                        Some(super::sample::scaled(*n, settings.points))
                    }
                    crate::spec::model::PointSet::Slices { times, grid, .. } => {
                        Some(super::sample::scaled(*times, settings.points) * grid)
                    }
                    crate::spec::model::PointSet::Rows(_) | crate::spec::model::PointSet::RowsGrid { .. } => None,
                },
            })).collect::<Vec<_>>(),
        });
        let text = setup(serde_json::to_string_pretty(&resolved))?;
        setup(write_atomic(&out.join("plan.json"), text.as_bytes()))?;
    }
    let _ = std::fs::remove_file(out.join("failed.json"));

    let total_steps: u64 = phases.iter().map(PlannedPhase::steps).sum();
    let mut progress = Progress::new(total_steps, global(start));
    let mut runner = LossRunner::<F>::new(m, &program, par);
    let mut grad = vec![<F as Float>::zero(); net.n_params()];
    let mut values_f64 = vec![0.0; m.losses.len()];
    let mut adam_steps = 0u64;
    let mut lbfgs_iterations = 0u64;
    let mut lbfgs_stops = vec![];
    let mut last_values = vec![0.0; m.losses.len()];
    let mut monitors = setup(Monitors::<F>::new(m, par))?;
    let mut guard_run = GuardRun::<F>::resume(guard_counters);
    runner.set_term_scales(&balancer.weights);

    let save = |net: &Net<F>,
                rng: &TrainRng,
                pos: Position,
                opt: OptimiserState<F>,
                guard: &GuardCounters,
                balance: (&Balancer, &History),
                history: &History,
                diagnostics: &History|
     -> Result<(), TrainError> {
        let mut labels = BTreeMap::from([(
            WALL_LABEL.to_string(),
            (earlier_seconds + started.elapsed().as_secs_f64()).to_string(),
        )]);
        if m.guard.is_some() {
            labels.insert(
                GUARD_LABEL.to_string(),
                setup(serde_json::to_string(guard))?,
            );
        }
        if balanced {
            labels.insert(
                BALANCE_LABEL.to_string(),
                setup(serde_json::to_string(balance.0))?,
            );
        }
        let c = Checkpoint {
            position: pos,
            params: net.params().to_vec(),
            optimiser: opt,
            rng: rng.state(),
            labels,
        };
        setup(checkpoint::save(&ckpt_path, &c))?;
        if settings.keep_checkpoints {
            let dir = out.join("checkpoints");
            setup(std::fs::create_dir_all(&dir))?;
            let kept = dir.join(format!("{}.json", global(pos)));
            setup(
                std::fs::copy(&ckpt_path, &kept)
                    .map_err(|e| format!("cannot keep the checkpoint as {}: {e}", kept.display())),
            )?;
        }
        if settings.diagnostics_every.is_some() {
            diagnostics.write(&out.join("diagnostics.csv"))?;
        }
        if balanced {
            balance.1.write(&out.join("balance.csv"))?;
        }
        history.write(&out.join("history.csv"))
    };
    let fail = |msg: String, history: &History| -> TrainError {
        let _ = history.write(&out.join("history.csv"));
        let json = serde_json::json!({ "error": msg });
        let _ = write_atomic(&out.join("failed.json"), json.to_string().as_bytes());
        TrainError::NonFinite(msg)
    };

    for pi in start.phase..phases.len() {
        let pp = &phases[pi];
        let phase = &m.phases[pp.phase];
        let active = &phase.losses;
        let first_step = if pi == start.phase { start.step } else { 0 };
        let n = pp.steps();
        if !pp.lbfgs {
            let Optimizer::Adam { lr, clip, .. } = &phase.optimizer else {
                unreachable!("planned as Adam")
            };
            let schedule = match lr {
                LrSchedule::Constant(v) => setup(Schedule::constant(*v))?,
                LrSchedule::Cosine { from, to } => setup(Schedule::cosine(*from, *to, n))?,
            };
            // One Adam carries its moments from phase to phase, as a single optimiser object
            // with a learning-rate schedule does: fresh moments at a phase start make the
            // first steps full-size in every direction and spike the loss.
            let mut adam = match adam_state.take() {
                Some(s) => setup(Adam::resume(AdamConfig::default(), s))?,
                _ => setup(Adam::new(net.n_params(), AdamConfig::default()))?,
            };
            // The guard of this phase, if it has one; its first good state is where the
            // phase starts (or resumes).
            let guard = m.guard.as_ref().filter(|g| g.phases.contains(&pp.phase));
            if first_step == 0 {
                guard_run.start_phase();
            }
            let mut last_checkpoint = first_step;
            // The phase's start is its first good state if the monitors hold there (term
            // conditions need steps to average over and wait for the first check).
            let start_holds = guard.is_some_and(|gd| {
                let watched = monitors.values(m, &net, pp.window_at(first_step));
                failed_conditions(gd, &watched, &[], m.monitors.len(), &[]).is_empty()
            });
            if start_holds {
                guard_run.passed(
                    Snapshot::new(
                        first_step,
                        net.params().to_vec(),
                        adam.state().clone(),
                        rng.state(),
                        vec![],
                        history.rows.len(),
                        diagnostics.rows.len(),
                    )
                    .with_balance(&balancer.weights),
                );
            }
            // Each term's sum over the steps since the last check, for the guard.
            let mut interval = vec![0.0; m.losses.len()];
            let mut interval_steps = 0usize;
            let mut step = first_step;
            while step < n {
                let window = pp.window_at(step);
                let mut uniform = || rng.uniform();
                setup(runner.sample(m, active, window, settings.points, &mut uniform))?;
                if let Some(b) = phase.balance
                    && Balancer::due(b.every, step)
                {
                    let norms = runner.term_gradient_norms(&net, active, window, &mut grad);
                    balancer.update(active, &norms, b.alpha);
                    runner.set_term_scales(&balancer.weights);
                    let g = global(Position { phase: pi, step });
                    balance_rows.push_row(g, &phase.name, window, &balancer.weights);
                }
                let total = runner.evaluate(&net, active, window, Some(&mut grad));
                for (v, r) in values_f64.iter_mut().zip(&runner.values) {
                    *v = r.to_f64();
                }
                let g = global(Position { phase: pi, step });
                if !total.is_finite() || grad.iter().any(|x| !x.is_finite()) {
                    let bad = active
                        .iter()
                        .find(|&&k| !values_f64[k].is_finite())
                        .map_or("the gradient".to_string(), |&k| {
                            format!("loss term `{}`", m.losses[k].name)
                        });
                    return Err(fail(
                        format!(
                            "{bad} became non-finite at step {step} of phase `{}` (global step {g}, window {window}); the last good checkpoint is {}",
                            phase.name,
                            ckpt_path.display()
                        ),
                        &history,
                    ));
                }
                let backoff = guard.map_or(1.0, |gd| guard_run.lr_factor(gd));
                let rate = schedule.lr(step) * pp.lr_factor(step) * backoff;
                let diagnose = settings
                    .diagnostics_every
                    .is_some_and(|every| g % every == 0);
                // Gradient norms at the step's parameters, before any clipping; the
                // parameters themselves, for the size of the update.
                let before = diagnose.then(|| {
                    let mut row = vec![rate];
                    row.extend(gradient_norms(m, &mut runner, &net, active, window, &grad));
                    (row, net.params().to_vec())
                });
                if let Some(c) = clip {
                    clip_norm(&mut grad, *c);
                }
                adam.step(net.params_mut(), &grad, rate);
                if let Some((mut row, params)) = before {
                    row.extend(step_norms(&params, net.params()));
                    row.extend(monitors.values(m, &net, window));
                    diagnostics.push_row(g, &phase.name, window, &row);
                }
                adam_steps += 1;
                guard_run.tick();
                interval
                    .iter_mut()
                    .zip(&values_f64)
                    .for_each(|(a, v)| *a += v);
                interval_steps += 1;
                history.push(g, &phase.name, window, &values_f64, total.to_f64(), rate);
                last_values.clone_from(&values_f64);
                let done = step + 1;
                step = done;
                let rollbacks = guard_run.counters.events.len();
                progress.update(
                    g + 1,
                    || {
                        let mut msg = format!(
                            "{} w={window} {}",
                            phase.name,
                            term_message(m, &values_f64, active)
                        );
                        if rollbacks > 0 {
                            let _ = write!(msg, "  guard: {rollbacks} failed checks");
                        }
                        msg
                    },
                    false,
                );
                // A guarded phase checkpoints only states that passed a check, so a resumed
                // run never starts from a state the guard would have rolled back.
                let mut checkpoint_due = done < n && done % settings.checkpoint_every == 0;
                if let Some(gd) = guard
                    && is_check(gd, pp, done)
                {
                    // Watched values: the monitors, then each term's mean since the last check.
                    let mut watched = monitors.values(m, &net, window);
                    watched.extend(interval.iter().map(|v| v / interval_steps.max(1) as f64));
                    interval.iter_mut().for_each(|v| *v = 0.0);
                    interval_steps = 0;
                    let failed = failed_conditions(
                        gd,
                        &watched,
                        guard_run.good_values(),
                        m.monitors.len(),
                        active,
                    );
                    if failed.is_empty() {
                        guard_run.passed(
                            Snapshot::new(
                                done,
                                net.params().to_vec(),
                                adam.state().clone(),
                                rng.state(),
                                watched,
                                history.rows.len(),
                                diagnostics.rows.len(),
                            )
                            .with_balance(&balancer.weights),
                        );
                        checkpoint_due =
                            done < n && done - last_checkpoint >= settings.checkpoint_every;
                    } else {
                        checkpoint_due = false;
                        let event = GuardEvent {
                            phase: phase.name.clone(),
                            at_step: g + 1,
                            window,
                            failed,
                            to_step: None,
                            lr_factor: 1.0,
                        };
                        let base = global(Position { phase: pi, step: 0 });
                        let n_events = guard_run.counters.events.len();
                        if let Some(snap) = guard_run.failed(gd, event, base).cloned() {
                            net.params_mut().copy_from_slice(&snap.params);
                            adam = setup(Adam::resume(AdamConfig::default(), snap.adam))?;
                            rng = fresh_stream(&snap.rng, n_events);
                            history.rows.truncate(snap.history_len);
                            diagnostics.rows.truncate(snap.diagnostics_len);
                            if balanced {
                                balancer.weights.clone_from(&snap.balance);
                                runner.set_term_scales(&balancer.weights);
                                balance_rows.truncate_to_step(base + snap.step);
                            }
                            step = snap.step;
                        }
                        if let Some(e) = guard_run.counters.events.get(n_events) {
                            eprintln!("{}", describe_event(e));
                        }
                    }
                } else if guard.is_some() {
                    checkpoint_due = false;
                }
                let stop = stop_after == Some(g + 1);
                if stop || checkpoint_due {
                    last_checkpoint = step;
                    save(
                        &net,
                        &rng,
                        Position { phase: pi, step },
                        OptimiserState::Adam(adam.state().clone()),
                        &guard_run.counters,
                        (&balancer, &balance_rows),
                        &history,
                        &diagnostics,
                    )?;
                }
                if stop {
                    return Err(TrainError::Stopped(format!(
                        "stopped after global step {}",
                        g + 1
                    )));
                }
            }
            adam_state = Some(adam.state().clone());
        } else {
            // L-BFGS moves the parameters by its own rule; Adam starts afresh after it.
            adam_state = None;
            let Optimizer::Lbfgs {
                history: hist,
                strong_wolfe,
                tolerance_grad,
                tolerance_change,
                lr,
                ..
            } = &phase.optimizer
            else {
                unreachable!("planned as L-BFGS")
            };
            // L-BFGS resumes from the start of its phase: the batch is drawn from the RNG
            // state saved there, so a resumed run repeats the same iterations.
            let window = pp.window_at(0);
            let mut uniform = || rng.uniform();
            setup(runner.sample(m, active, window, settings.points, &mut uniform))?;
            let config = LbfgsConfig {
                lr: *lr,
                max_iter: n as usize,
                history_size: *hist,
                tolerance_grad: *tolerance_grad,
                tolerance_change: *tolerance_change,
                max_ls: if *strong_wolfe { 25 } else { 1 },
                ..LbfgsConfig::default()
            };
            let mut opt = setup(Lbfgs::new(config))?;
            let base = global(Position { phase: pi, step: 0 });
            let mut params = net.params().to_vec();
            let mut shadow: Net<F> = net.clone();
            // Each evaluation's total and terms, until an iteration accepts one of them: the
            // history row of an iteration carries the terms at the point it accepted.
            let evaluated: std::cell::RefCell<Vec<(f64, Vec<f64>)>> = Default::default();
            let report = opt.minimize_observed(
                &mut params,
                |x, g| {
                    shadow.set_params(x).expect("same size");
                    let v = runner.evaluate(&shadow, active, window, Some(g));
                    let terms = runner.values.iter().map(|r| r.to_f64()).collect();
                    evaluated.borrow_mut().push((v.to_f64(), terms));
                    v
                },
                |it| {
                    let mut ev = evaluated.borrow_mut();
                    // The accepted point is one the line search evaluated; its loss is the
                    // same number (the last evaluation if, oddly, none matches).
                    let k = ev
                        .iter()
                        .rposition(|(total, _)| total.to_bits() == it.loss.to_bits())
                        .unwrap_or(ev.len().saturating_sub(1));
                    if let Some((_, terms)) = ev.get(k) {
                        history.push(
                            base + it.iteration - 1,
                            &phase.name,
                            window,
                            terms,
                            it.loss,
                            0.0,
                        );
                    }
                    ev.clear();
                    progress.update(
                        base + it.iteration,
                        || {
                            format!(
                                "{} lbfgs loss {:.4e} |g| {:.2e}",
                                phase.name, it.loss, it.grad_max
                            )
                        },
                        false,
                    );
                },
            );
            setup(net.set_params(&params))?;
            // The final per-term values on the fixed batch.
            let total = runner.evaluate(&net, active, window, None).to_f64();
            for (v, r) in values_f64.iter_mut().zip(&runner.values) {
                *v = r.to_f64();
            }
            lbfgs_iterations += report.iterations as u64;
            lbfgs_stops.push(format!(
                "{}: {} after {} iterations ({} evaluations)",
                phase.name, report.reason, report.iterations, report.evaluations
            ));
            if report.reason == StopReason::NonFinite || !total.is_finite() {
                return Err(fail(
                    format!("L-BFGS phase `{}` stopped: {}", phase.name, report.reason),
                    &history,
                ));
            }
            last_values.clone_from(&values_f64);
        }
        progress.update(
            global(Position { phase: pi, step: n }),
            || {
                format!(
                    "{} done: {}",
                    phase.name,
                    term_message(m, &last_values, active)
                )
            },
            true,
        );
        let carried = match &adam_state {
            Some(s) => OptimiserState::Adam(s.clone()),
            None => OptimiserState::Fresh,
        };
        save(
            &net,
            &rng,
            Position {
                phase: pi + 1,
                step: 0,
            },
            carried,
            &guard_run.counters,
            (&balancer, &balance_rows),
            &history,
            &diagnostics,
        )?;
    }
    progress.finish();
    export_weights(m, &net, settings, &out.join("weights.safetensors"))?;
    let final_terms: BTreeMap<String, f64> = m
        .losses
        .iter()
        .zip(&last_values)
        .map(|(t, &v)| (t.name.clone(), v))
        .collect();
    let summary = Summary {
        final_total: last_values.iter().sum(),
        final_terms,
        adam_steps,
        lbfgs_iterations,
        lbfgs_stops,
        wall_seconds: started.elapsed().as_secs_f64(),
        total_wall_seconds: earlier_seconds + started.elapsed().as_secs_f64(),
        guard_events: guard_run.counters.events.clone(),
        settings: settings.clone(),
    };
    let json = setup(serde_json::to_string_pretty(&summary))?;
    setup(write_atomic(&out.join("summary.json"), json.as_bytes()))?;
    Ok(summary)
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
    setup(write_safetensors(path, &tensors, &meta))
}
