//! Command-line front end: clap subcommands mapped onto library calls.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

use crate::compile::report::{Format, compile_report};
use crate::spec::diag::render_all;
use crate::spec::overrides::Override;
use crate::train::run::{Precision, Settings};

#[derive(Parser)]
#[command(
    name = "talus",
    version,
    about = "Equation-spec compiler and trainer for PINNs of depth-averaged flows"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check a spec; print a summary or the diagnostics.
    Check {
        /// The .pinn file.
        spec: PathBuf,
        /// Override a named setting (repeatable), as `train --set` does.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
    },
    /// Print every residual and loss term expanded in network outputs and their derivatives.
    Compile {
        /// The .pinn file.
        spec: PathBuf,
        /// Print LaTeX instead of plain math (the same as --format latex).
        #[arg(long)]
        latex: bool,
        /// plain (six significant digits), latex, exact (every constant in full) or json.
        #[arg(long, value_parser = ["plain", "latex", "exact", "json"], default_value = "plain")]
        format: String,
        /// Override a named setting (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
    },
    /// Run the spec's whole training schedule.
    Train(TrainArgs),
    /// Time one training step against the GEMM floor of the same step.
    Bench(BenchArgs),
    /// Solve the spec's model with the finite-volume reference solver.
    Simulate(SimulateArgs),
    /// Score a trained run: held-out edges, mass, the reference solver; figures.
    Eval {
        /// The run directory written by `talus train`.
        run: PathBuf,
    },
    /// The trained network's outputs and any field of its spec at given points, as CSV.
    Predict(PredictArgs),
    /// Run a study's variants over its seeds (train + eval each), then tabulate them.
    Sweep(SweepArgs),
    /// List the language's built-in functions (with their derivatives) and forms.
    Builtins,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// The study file (studies/*.study).
    study: PathBuf,
    /// Runs at a time (default: the cores divided by --threads).
    #[arg(long)]
    jobs: Option<usize>,
    /// Threads per run (default: the study's, else 1).
    #[arg(long)]
    threads: Option<usize>,
    /// Scale every step count (default: the study's).
    #[arg(long, allow_negative_numbers = true)]
    budget: Option<f64>,
    /// Scale every point count (default: the study's).
    #[arg(long, allow_negative_numbers = true)]
    points: Option<f64>,
    /// Use seeds 0..K instead of the study's.
    #[arg(long, value_name = "K")]
    seeds: Option<u64>,
    /// Only these variants (comma-separated).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Print what would run, and run nothing.
    #[arg(long)]
    dry_run: bool,
    /// Make the tables from the run directories that exist; run nothing.
    #[arg(long)]
    collect: bool,
    /// Write a cluster job array instead of running here.
    #[arg(long, value_enum)]
    emit: Option<Emit>,
    /// Slurm partition (with --emit slurm).
    #[arg(long)]
    partition: Option<String>,
    /// Slurm time limit per run, HH:MM:SS (with --emit slurm).
    #[arg(long, default_value = "02:00:00")]
    time: String,
    /// Slurm CPUs per run (with --emit slurm; default: --threads).
    #[arg(long)]
    cpus: Option<usize>,
    /// Directory of the runs (runs/<study>/... beneath it).
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Allow jobs × threads to exceed the cores.
    #[arg(long)]
    oversubscribe: bool,
}

#[derive(Copy, Clone, PartialEq, Eq, clap::ValueEnum)]
enum Emit {
    Slurm,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("points").required(true).args(["at", "grid"])))]
struct PredictArgs {
    /// The run directory written by `talus train`.
    run: PathBuf,
    /// The points: a CSV file with one column per coordinate of the spec.
    #[arg(long, value_name = "FILE.csv")]
    at: Option<PathBuf>,
    /// The points: a tensor grid, lo:hi:n for every coordinate (e.g. x=0:22:221,t=0:14:15).
    #[arg(long, value_name = "x=lo:hi:n,...")]
    grid: Option<String>,
    /// What to evaluate, comma-separated, each an expression of the spec: outputs, fields,
    /// derivatives, residuals (e.g. h,u,dx(u),mass). Default: every output and field.
    #[arg(long, value_name = "EXPR,...")]
    fields: Vec<String>,
    /// Write the CSV here instead of to standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// The .pinn file (its evaluate block names the reference solver's roles).
    spec: PathBuf,
    /// Grid cells (default: the spec's).
    #[arg(long)]
    cells: Option<usize>,
    /// Output times, comma-separated (default: the spec's snapshot times).
    #[arg(long, value_delimiter = ',')]
    times: Vec<f64>,
    /// Directory for snapshots.csv (t,x,h,u), edges.csv and mass.csv.
    #[arg(long, default_value = "runs/simulate")]
    out: PathBuf,
    /// Instead, write the synthetic twin edge record (t,x_front,x_rear) at --times to FILE.
    #[arg(long, value_name = "FILE")]
    twin: Option<PathBuf>,
    /// Replace an existing --twin FILE (without it an existing record is never overwritten:
    /// it may be a real one).
    #[arg(long)]
    force: bool,
    /// Override a named setting (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The .pinn file (not needed with --resume).
    spec: Option<PathBuf>,
    /// Output directory (default: runs/<spec name>-seed<N>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of initialisation and sampling; part of the run's identity [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Threads for the network and the tape [default: 2]. Part of the run's identity: the
    /// sums of a step split over threads round differently.
    #[arg(long)]
    threads: Option<usize>,
    /// Float type of the run [default: f32].
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Override a named setting of the spec (repeatable), e.g. --set delta="30 deg".
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Scale every step and iteration count (1 = the spec as written) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    budget: Option<f64>,
    /// Scale every point count (1 = the spec as written) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    points: Option<f64>,
    /// Adam steps between checkpoints [default: 1000].
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Every N Adam steps, write the gradient norm of each loss term, of the total and of the
    /// Adam update to diagnostics.csv (one more evaluation per term on those steps).
    #[arg(long, value_name = "N")]
    diagnostics: Option<u64>,
    /// Keep a copy of every checkpoint in checkpoints/<global step>.json (to evaluate the run
    /// as it trained, e.g. for the time to a given accuracy).
    #[arg(long)]
    keep_checkpoints: bool,
    /// Every N Adam steps and at every phase's end, score the network as `talus eval` does
    /// (held-out track_err, mass error, against the reference solver) into scores.csv, with
    /// the training seconds so far (scoring's own time left out): time to accuracy.
    #[arg(long, value_name = "N")]
    score_every: Option<u64>,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// The .pinn file.
    spec: PathBuf,
    /// Loss terms in the step (comma-separated; default: every term).
    #[arg(long, value_delimiter = ',')]
    terms: Vec<String>,
    /// Override a named setting (repeatable), e.g. --set network.hidden="[32; 3]".
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Scale every point count.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    points: f64,
    /// Timed steps.
    #[arg(long, default_value_t = 20)]
    steps: usize,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Float type.
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    precision: Precision,
}

/// Runs the CLI and returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::Check { spec, sets } => check(&spec, &sets),
        Command::Compile {
            spec,
            latex,
            format,
            sets,
        } => {
            let format = match (latex, format.as_str()) {
                (true, _) | (_, "latex") => Format::Latex,
                (_, "exact") => Format::Exact,
                (_, "json") => Format::Json,
                _ => Format::Plain,
            };
            compile(&spec, format, &sets)
        }
        Command::Train(a) => train(a),
        Command::Bench(a) => bench(a),
        Command::Simulate(a) => simulate(a),
        Command::Eval { run } => eval(&run),
        Command::Predict(a) => predict(a),
        Command::Sweep(a) => sweep(a),
        Command::Builtins => {
            print!("{}", crate::expr::reference::builtins_reference());
            0
        }
    }
}

fn check(spec: &Path, sets: &[String]) -> i32 {
    let Some(model) = load_with_sets(spec, sets) else {
        return 1;
    };
    println!("ok: {}", spec.display());
    print!("{}", crate::spec::summary::summary(&model));
    if let Some(a) = crate::fv::model_check::agreement(&model) {
        println!(
            "  reference  solves the spec's equations {}",
            a.equations.join(", ")
        );
        if let Some(note) = a.note {
            println!("             {note}");
        }
    }
    0
}

/// The spec with `--set` overrides applied; errors are shown here.
fn load_with_sets(spec: &Path, sets: &[String]) -> Option<crate::spec::Model> {
    let overrides = parse_sets(sets).map_err(|e| eprintln!("error: {e}")).ok()?;
    load_spec(spec, &spec_dir_or_dot(spec), &overrides)
}

fn compile(spec: &Path, format: Format, sets: &[String]) -> i32 {
    let Some(model) = load_with_sets(spec, sets) else {
        return 1;
    };
    print!("{}", compile_report(&model, format));
    0
}

/// The directory relative data paths of a spec start at (as `spec::load` takes it).
fn spec_dir_or_dot(spec: &Path) -> PathBuf {
    spec.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// A failed write to stdout or stderr (`talus check spec > /dev/full`) ends the process with
/// an error message and exit code 1 instead of a panic's backtrace and 101. The standard
/// library's `print!` panics with "failed printing to stdout"; every command prints through
/// it, so this catches the whole class at one place.
pub fn exit_cleanly_on_output_errors() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(rest) = message.strip_prefix("failed printing to ") {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "error: cannot write to {rest}");
            std::process::exit(1);
        }
        default(info);
    }));
}

fn parse_sets(sets: &[String]) -> Result<Vec<Override>, String> {
    sets.iter().map(|s| Override::parse(s)).collect()
}

fn init_threads(threads: usize) -> Result<(), String> {
    crate::exec::team::check_threads(threads)?;
    // A second initialisation keeps the first pool (only one per process).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global();
    Ok(())
}

/// Loads a spec with overrides; relative data paths start at `base`.
fn load_spec(spec: &Path, base: &Path, overrides: &[Override]) -> Option<crate::spec::Model> {
    match crate::load::load_with_base(spec, base, overrides) {
        Ok((model, src, warnings)) => {
            if !warnings.is_empty() {
                eprint!("{}", render_all(&warnings, &src));
            }
            Some(model)
        }
        Err(e) => {
            eprint!("{}", e.render());
            None
        }
    }
}

fn spec_dir(spec: &Path) -> Result<PathBuf, String> {
    let dir = match spec.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    dir.canonicalize()
        .map_err(|e| format!("cannot read {}: {e}", spec.display()))
}

/// Runs a command body; an empty error message means the diagnostics were already shown.
fn exit_code(r: Result<(), String>) -> i32 {
    match r {
        Ok(()) => 0,
        Err(e) => {
            if !e.is_empty() {
                eprintln!("error: {e}");
            }
            1
        }
    }
}

fn train(a: TrainArgs) -> i32 {
    crate::interrupt::install();
    let code = exit_code(train_run(a));
    // Stopped by Ctrl-C or `kill` (with a checkpoint): the status a shell expects of it.
    match crate::interrupt::requested() {
        Some(signal) if code != 0 => signal.exit_code(),
        _ => code,
    }
}

fn train_run(a: TrainArgs) -> Result<(), String> {
    {
        let budget = a.budget.unwrap_or(1.0);
        let points = a.points.unwrap_or(1.0);
        if !(budget > 0.0 && budget.is_finite()) || !(points > 0.0 && points.is_finite()) {
            return Err("--budget and --points must be positive numbers".into());
        }
        if a.checkpoint_every == Some(0) {
            return Err("--checkpoint-every must be at least 1".into());
        }
        if a.diagnostics == Some(0) {
            return Err("--diagnostics must be at least 1".into());
        }
        if a.score_every == Some(0) {
            return Err("--score-every must be at least 1".into());
        }
        let (settings, out, resume) = match &a.resume {
            Some(dir) => (resumed_settings(&a, dir)?, dir.clone(), true),
            None => {
                let spec = a
                    .spec
                    .clone()
                    .ok_or("talus train needs a SPEC (or --resume DIR)")?;
                let stem = spec
                    .file_stem()
                    .map_or("run".into(), |s| s.to_string_lossy().into_owned());
                let seed = a.seed.unwrap_or(0);
                let out = a
                    .out
                    .clone()
                    .unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-seed{seed}")));
                let overrides = parse_sets(&a.sets)?;
                let s = Settings {
                    spec: spec.display().to_string(),
                    spec_dir: spec_dir(&spec)?,
                    overrides: overrides
                        .iter()
                        .map(|o| (o.key.clone(), o.value.clone()))
                        .collect(),
                    seed,
                    threads: a.threads.unwrap_or(2),
                    precision: a.precision.unwrap_or(Precision::F32),
                    budget,
                    points,
                    checkpoint_every: a.checkpoint_every.unwrap_or(1000),
                    diagnostics_every: a.diagnostics,
                    keep_checkpoints: a.keep_checkpoints,
                    score_every: a.score_every,
                };
                (s, out, false)
            }
        };
        init_threads(settings.threads)?;
        let overrides = settings.overrides();
        // A resumed run reads the spec as it was run, from its own directory.
        let spec_path = if resume {
            out.join("spec.pinn")
        } else {
            PathBuf::from(&settings.spec)
        };
        let model =
            load_spec(&spec_path, &settings.spec_dir, &overrides).ok_or_else(String::new)?;
        let original = std::fs::read_to_string(&spec_path).map_err(|e| e.to_string())?;
        let options = crate::train::run::TrainOptions {
            resume,
            stop_after: None,
        };
        let mut scorer = match settings.score_every {
            Some(_) => crate::evaluate::LiveScorer::new(&model, &settings)
                .map_err(|e| format!("--score-every: {e}"))?,
            None => None,
        };
        let scorer = scorer
            .as_mut()
            .map(|s| s as &mut dyn crate::train::score::Scorer);
        let summary = if settings.precision == Precision::F64 {
            crate::train::run::train_scored::<f64>(
                &model, &settings, &original, &out, options, scorer,
            )
        } else {
            crate::train::run::train_scored::<f32>(
                &model, &settings, &original, &out, options, scorer,
            )
        }
        .map_err(|e| e.to_string())?;
        println!("trained: {}", out.display());
        if let Some(step) = summary.stopped_by_guard {
            println!(
                "  stopped by its guard in the state of step {step}: no retries left, the phases after it did not run"
            );
        }
        for (name, v) in &summary.final_terms {
            println!("  {name:<8} {v:.4e}");
        }
        println!("  total    {:.4e}", summary.final_total);
        for s in &summary.lbfgs_stops {
            println!("  {s}");
        }
        for (phase, stages) in &summary.paced {
            let (ran, cap): (u64, u64) =
                stages.iter().fold((0, 0), |a, s| (a.0 + s[0], a.1 + s[1]));
            let each: Vec<String> = stages.iter().map(|s| s[0].to_string()).collect();
            println!(
                "  {phase}: {ran} of {cap} steps, paced by its plateau rule (stages {})",
                each.join(", ")
            );
        }
        println!("  wall time {:.1} s", summary.wall_seconds);
        Ok(())
    }
}

/// The settings of the run in `dir`, which `--resume` continues as it started: a flag that
/// would change what it computes is refused unless it repeats the run's own value.
fn resumed_settings(a: &TrainArgs, dir: &Path) -> Result<Settings, String> {
    let cannot = |why: String| format!("cannot resume {}: {why}", dir.display());
    // A finished run has nothing left to train; resuming it would rewrite its summary.
    if dir.join("summary.json").exists() {
        return Err(cannot(format!(
            "the run is finished (it has a summary.json); evaluate it with `talus eval {}`",
            dir.display()
        )));
    }
    let settings_path = dir.join("settings.json");
    if !settings_path.exists() && dir.join("spec.pinn").exists() {
        return Err(cannot(
            "it was never fully created (no settings.json): start it again with `talus train SPEC --out DIR`".into(),
        ));
    }
    if !settings_path.exists() {
        return Err(cannot(format!(
            "{} holds no run (no settings.json); start one with `talus train SPEC --out {}`",
            dir.display(),
            dir.display()
        )));
    }
    let text = std::fs::read_to_string(&settings_path)
        .map_err(|e| cannot(format!("{}: {e}", settings_path.display())))?;
    let mut s: Settings = serde_json::from_str(&text)
        .map_err(|e| cannot(format!("settings.json is not valid: {e}")))?;
    let mut conflicts = Vec::new();
    let mut differs = |flag: &str, given: Option<String>, run: String| {
        if let Some(given) = given
            && given != run
        {
            conflicts.push(format!("{flag} {given} (the run's: {run})"));
        }
    };
    differs("--seed", a.seed.map(|v| v.to_string()), s.seed.to_string());
    differs(
        "--threads",
        a.threads.map(|v| v.to_string()),
        s.threads.to_string(),
    );
    differs(
        "--precision",
        a.precision.map(|v| v.to_string()),
        s.precision.to_string(),
    );
    differs(
        "--budget",
        a.budget.map(|v| v.to_string()),
        s.budget.to_string(),
    );
    differs(
        "--points",
        a.points.map(|v| v.to_string()),
        s.points.to_string(),
    );
    let sets: Vec<String> = s
        .overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    if !a.sets.is_empty() && a.sets != sets {
        let run = if sets.is_empty() {
            "none".into()
        } else {
            sets.join(" ")
        };
        conflicts.push(format!("--set {} (the run's: {run})", a.sets.join(" ")));
    }
    if let Some(spec) = &a.spec {
        let same = std::fs::read(spec).ok() == std::fs::read(dir.join("spec.pinn")).ok();
        if !same {
            conflicts.push(format!(
                "{} (the run's spec is its own copy, {})",
                spec.display(),
                dir.join("spec.pinn").display()
            ));
        }
    }
    if !conflicts.is_empty() {
        return Err(cannot(format!(
            "a resumed run keeps the settings it started with, and these differ: {}. Leave them out, or start a new run with --out",
            conflicts.join("; ")
        )));
    }
    // How the run records itself may change on resume.
    if let Some(n) = a.checkpoint_every {
        s.checkpoint_every = n;
    }
    s.keep_checkpoints |= a.keep_checkpoints;
    if a.diagnostics.is_some() {
        s.diagnostics_every = a.diagnostics;
    }
    if a.score_every.is_some() {
        s.score_every = a.score_every;
    }
    Ok(s)
}

fn bench(a: BenchArgs) -> i32 {
    exit_code((|| -> Result<(), String> {
        if !(a.points > 0.0 && a.points.is_finite()) {
            return Err(format!(
                "--points must be a positive number, got {}",
                a.points
            ));
        }
        init_threads(a.threads)?;
        let overrides = parse_sets(&a.sets)?;
        let model = load_spec(&a.spec, &spec_dir(&a.spec)?, &overrides).ok_or_else(String::new)?;
        let terms: Vec<usize> = if a.terms.is_empty() {
            (0..model.losses.len()).collect()
        } else {
            a.terms
                .iter()
                .map(|n| {
                    model
                        .losses
                        .iter()
                        .position(|t| t.name == *n)
                        .ok_or(format!("no loss term named `{n}`"))
                })
                .collect::<Result<_, _>>()?
        };
        let par = if a.threads > 1 {
            faer::Par::rayon(a.threads)
        } else {
            faer::Par::Seq
        };
        let cfg = crate::train::bench::BenchConfig {
            terms,
            steps: a.steps.max(1),
            warmup: 3,
            points: a.points,
            par,
            low_precision: a.precision.low_precision(),
        };
        let hidden: Vec<String> = model.network.hidden.iter().map(|h| h.to_string()).collect();
        let label = format!(
            "{} hidden [{}], {} threads, {}",
            a.spec.display(),
            hidden.join(", "),
            a.threads,
            a.precision
        );
        let label = match a.precision.low_precision() {
            Some(_) if !crate::exec::bf16::available() => {
                format!("{label} (no bfloat16 products here: they run in f32)")
            }
            Some(_) => format!("{label} on {}", crate::exec::bf16::tier().describe()),
            None => label,
        };
        let r = if a.precision == Precision::F64 {
            crate::train::bench::bench::<f64>(&model, &cfg)
        } else {
            crate::train::bench::bench::<f32>(&model, &cfg)
        }
        .map_err(|e| e.to_string())?;
        print!("{}", r.table(&label));
        Ok(())
    })())
}

fn simulate(a: SimulateArgs) -> i32 {
    use crate::train::atomic::write_atomic;
    exit_code((|| -> Result<(), String> {
        let overrides = parse_sets(&a.sets)?;
        let model = load_spec(&a.spec, &spec_dir(&a.spec)?, &overrides).ok_or_else(String::new)?;
        if let Some(c) = a.cells
            && !(crate::fv::MIN_CELLS..=crate::fv::MAX_CELLS).contains(&c)
        {
            return Err(format!(
                "--cells must be at least {} and at most {}, got {c}",
                crate::fv::MIN_CELLS,
                crate::fv::MAX_CELLS
            ));
        }
        if let Some(path) = &a.twin {
            if a.times.is_empty() {
                return Err("--twin needs the observation --times".into());
            }
            if path.exists() && !a.force {
                return Err(format!(
                    "{} exists: --twin does not overwrite an observation record (it may be a real one); pass --force to replace it",
                    path.display()
                ));
            }
            let command: Vec<String> = std::env::args().collect();
            let command = format!("talus {}", command[1..].join(" "));
            let (text, warnings) =
                crate::fv::twin::twin_record(&model, &a.times, a.cells, &command)
                    .map_err(|e| e.to_string())?;
            for w in warnings {
                eprintln!("warning: {w}");
            }
            write_atomic(path, text.as_bytes()).map_err(|e| e.to_string())?;
            println!(
                "wrote {} ({} rows, SYNTHETIC)",
                path.display(),
                a.times.len()
            );
            return Ok(());
        }
        let (problem, mut config) =
            crate::fv::from_spec::problem(&model).map_err(|e| e.to_string())?;
        if let Some(c) = a.cells {
            config.cells = c;
        }
        let times = if a.times.is_empty() {
            model.evaluation.snapshots.clone()
        } else {
            // Asked for these times only: stop at the last (the end of the domain otherwise
            // adds a snapshot nobody asked for).
            let last = a.times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            config.t_final = config.t_final.min(last);
            a.times.clone()
        };
        let config = config.with_output_times(&times);
        let solution = crate::fv::simulate(&problem, &config).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(&a.out)
            .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
        let mut buf = vec![];
        crate::fv::write_snapshots_csv(&mut buf, &solution.snapshots).map_err(|e| e.to_string())?;
        write_atomic(&a.out.join("snapshots.csv"), &buf).map_err(|e| e.to_string())?;
        let sampling = crate::fv::EdgeSampling {
            n_points: model.evaluation.grid.max(2),
            threshold: model.evaluation.threshold,
        };
        let rows = solution.edge_rows(&sampling).map_err(|e| e.to_string())?;
        let mut buf = vec![];
        crate::fv::write_edges_csv(&mut buf, &rows).map_err(|e| e.to_string())?;
        write_atomic(&a.out.join("edges.csv"), &buf).map_err(|e| e.to_string())?;
        let mut buf = vec![];
        crate::fv::write_mass_csv(&mut buf, &solution.mass).map_err(|e| e.to_string())?;
        write_atomic(&a.out.join("mass.csv"), &buf).map_err(|e| e.to_string())?;
        println!(
            "simulated to t = {} on {} cells: {} snapshots, mass budget error {:.1e}; wrote {}",
            config.t_final,
            config.cells,
            solution.snapshots.len(),
            solution.max_mass_budget_error(),
            a.out.display()
        );
        Ok(())
    })())
}

fn eval(run: &Path) -> i32 {
    match crate::evaluate::evaluate(run) {
        Ok(e) => {
            print!("{}", e.report.render_table());
            for f in &e.files {
                println!("wrote {}", f.display());
            }
            // A failed evaluation (a collapsed run) is a result, reported as such; the exit
            // code says so for scripts.
            if e.report.is_failed() { 3 } else { 0 }
        }
        Err(e) => {
            eprintln!("error: {e}");
            // A run that failed is a failed result, as a collapsed one is.
            if matches!(e, crate::evaluate::EvalError::RunFailed(_)) {
                3
            } else {
                1
            }
        }
    }
}

fn predict(a: PredictArgs) -> i32 {
    use crate::predict::{Points, parse_grid, predict, split_fields};
    exit_code((|| -> Result<(), String> {
        let points = match (&a.at, &a.grid) {
            (Some(file), _) => Points::Csv(file.clone()),
            (None, Some(g)) => Points::Grid(parse_grid(g).map_err(|e| e.to_string())?),
            (None, None) => unreachable!("clap requires one of --at, --grid"),
        };
        let fields: Vec<String> = a.fields.iter().flat_map(|f| split_fields(f)).collect();
        let p = predict(&a.run, &points, &fields).map_err(|e| e.to_string())?;
        let csv = p.to_csv();
        match &a.out {
            Some(path) => {
                crate::train::atomic::write_atomic(path, csv.as_bytes())
                    .map_err(|e| e.to_string())?;
                eprintln!(
                    "wrote {} ({} points, {} fields)",
                    path.display(),
                    p.values.first().map_or(0, Vec::len),
                    p.columns.len() - p.n_coords
                );
            }
            None => {
                use std::io::Write;
                let mut out = std::io::stdout().lock();
                // A closed pipe (`| head`) ends the output; it is not an error.
                let _ = out.write_all(csv.as_bytes());
            }
        }
        Ok(())
    })())
}

fn sweep(a: SweepArgs) -> i32 {
    use crate::study::{file, local, plan, report, slurm};
    exit_code((|| -> Result<(), String> {
        let mut study = file::load(&a.study).map_err(|e| {
            eprint!("{}", e.render());
            String::new()
        })?;
        study.adjust(&file::Adjust {
            budget: a.budget,
            points: a.points,
            seeds: a.seeds,
            threads: a.threads,
        })?;
        let plan = plan::plan(study, &a.runs, &a.only)?;
        for (i, v) in plan.variants.iter().enumerate() {
            if let (plan::VariantPlan::Invalid { rendered, .. }, true) = (v, plan.selected[i]) {
                eprintln!(
                    "variant `{}` does not load; its runs are recorded as failed:",
                    plan.study.variants[i].name
                );
                eprint!("{rendered}");
            }
        }
        if a.dry_run {
            print!("{}", plan.describe());
            return Ok(());
        }
        let exe = std::env::current_exe().map_err(|e| format!("cannot find talus itself: {e}"))?;
        if a.emit == Some(Emit::Slurm) {
            slurm::check_time(&a.time)?;
            let cpus = a.cpus.unwrap_or(plan.study.threads);
            if cpus == 0 {
                return Err("--cpus must be at least 1".into());
            }
            let opts = slurm::SlurmOptions {
                partition: a.partition.clone(),
                time: a.time.clone(),
                cpus,
                exe,
                workdir: std::env::current_dir().map_err(|e| e.to_string())?,
                command: format!(
                    "talus {}",
                    std::env::args().skip(1).collect::<Vec<_>>().join(" ")
                ),
            };
            let (script, manifest) = slurm::write(&plan, &opts)?;
            println!(
                "wrote {} ({} array tasks) and {}",
                script.display(),
                plan.runs.len(),
                manifest.display()
            );
            println!("submit: sbatch {}", script.display());
            println!("then:   talus sweep {} --collect", a.study.display());
            return Ok(());
        }
        if !a.collect {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let jobs = a.jobs.unwrap_or((cores / plan.study.threads).max(1));
            if jobs == 0 {
                return Err("--jobs must be at least 1".into());
            }
            if jobs * plan.study.threads > cores && !a.oversubscribe {
                return Err(format!(
                    "{jobs} jobs × {} threads exceed this machine's {cores} cores; lower --jobs or --threads, or pass --oversubscribe",
                    plan.study.threads
                ));
            }
            let t = local::run(&plan, &local::LocalOptions { jobs, exe })?;
            eprintln!(
                "sweep: {} runs: {} trained, {} resumed, {} evaluated only, {} skipped (finished), {} failed",
                plan.runs.len(),
                t.trained,
                t.resumed,
                t.evaluated,
                t.skipped,
                t.failed
            );
        }
        let (tables, files) = report::write(&plan)?;
        print!("{}", tables.markdown());
        for f in files {
            println!("wrote {}", f.display());
        }
        Ok(())
    })())
}
