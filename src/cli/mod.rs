//! Command-line front end: clap parses the flags ([`args`]), and each subcommand hands them
//! to the room that does the work (`load`, `train`, `evaluate`, `predict`, `fv`, `study`),
//! prints what it returns, and turns its error into a message and an exit code
//! ([`error`]). No command holds logic of its own beyond checking a flag's range.

mod args;
mod commands;
mod error;
mod sweep;
mod train;

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

use crate::compile::report::Format;
use crate::lang::diag::render_all;
use crate::lang::overrides::Override;
use args::{BenchArgs, CalibrateArgs, PredictArgs, SimulateArgs, SweepArgs, TrainArgs};
use error::{CliError, exit_code};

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
    /// Fit the spec's params with the reference solver alone: the classical baseline of an
    /// inverse problem, against the observation rows its loss terms train on.
    Calibrate(CalibrateArgs),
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
        Command::Check { spec, sets } => exit_code(commands::check(&spec, &sets)),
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
            exit_code(commands::compile(&spec, format, &sets))
        }
        Command::Train(a) => train::train(a),
        Command::Bench(a) => exit_code(commands::bench(a)),
        Command::Simulate(a) => exit_code(commands::simulate(a)),
        Command::Calibrate(a) => exit_code(commands::calibrate(a)),
        Command::Eval { run } => commands::eval(&run),
        Command::Predict(a) => exit_code(commands::predict(a)),
        Command::Sweep(a) => exit_code(sweep::sweep(a)),
        Command::Builtins => {
            print!("{}", crate::expr::reference::builtins_reference());
            0
        }
    }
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

/// The `--set`s parsed.
fn parse_sets(sets: &[String]) -> Result<Vec<Override>, CliError> {
    Ok(sets
        .iter()
        .map(|s| Override::parse(s))
        .collect::<Result<_, _>>()?)
}

/// Checks `--threads` and starts the process's thread pool with that many.
fn init_threads(threads: usize) -> Result<(), CliError> {
    crate::exec::team::check_threads(threads)?;
    // A second initialisation keeps the first pool (only one per process).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global();
    Ok(())
}

/// Loads a spec with overrides (relative data paths start at `base`), printing its
/// warnings, or its diagnostics as [`CliError::Shown`].
fn load_spec(
    spec: &Path,
    base: &Path,
    overrides: &[Override],
) -> Result<crate::lang::Model, CliError> {
    crate::load::load_with_base(spec, base, overrides)
        .map(warned)
        .map_err(refused)
}

/// The model of a load, its warnings printed.
fn warned((model, src, warnings): crate::load::Loaded) -> crate::lang::Model {
    if !warnings.is_empty() {
        eprint!("{}", render_all(&warnings, &src));
    }
    model
}

/// A spec that does not load: its diagnostics printed, the error [`CliError::Shown`].
fn refused(e: crate::lang::LoadError) -> CliError {
    eprint!("{}", e.render());
    CliError::Shown
}

/// The spec's own directory, absolute: a run records it, so relative data paths resolve
/// the same from wherever the run is resumed or evaluated.
fn spec_dir(spec: &Path) -> Result<PathBuf, CliError> {
    let dir = match spec.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    dir.canonicalize().map_err(|source| CliError::Read {
        path: spec.to_path_buf(),
        source,
    })
}

/// The directory relative data paths of a spec start at, as given (for `check`, `compile`).
fn spec_dir_or_dot(spec: &Path) -> PathBuf {
    spec.parent().map(Path::to_path_buf).unwrap_or_default()
}
