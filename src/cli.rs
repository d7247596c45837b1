//! Command-line front end: clap subcommands mapped onto library calls.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

use crate::compile::report::{Format, compile_report};
use crate::spec::diag::render_all;
use crate::spec::overrides::{Override, load_with};
use crate::spec::{LoadError, load};
use crate::train::run::Settings;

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
    },
    /// Print every residual and loss term expanded in network outputs and their derivatives.
    Compile {
        /// The .pinn file.
        spec: PathBuf,
        /// Print LaTeX instead of plain math.
        #[arg(long)]
        latex: bool,
    },
    /// Run the spec's whole training schedule.
    Train(TrainArgs),
    /// Time one training step against the GEMM floor of the same step.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The .pinn file (not needed with --resume).
    spec: Option<PathBuf>,
    /// Output directory (default: runs/<spec name>-seed<N>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of initialisation and sampling; part of the run's identity.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Threads for the network and the tape.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Float type of the run.
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    precision: Precision,
    /// Override a named setting of the spec (repeatable), e.g. --set delta="30 deg".
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Scale every step and iteration count (1 = the spec as written).
    #[arg(long, default_value_t = 1.0)]
    budget: f64,
    /// Scale every point count (1 = the spec as written).
    #[arg(long, default_value_t = 1.0)]
    points: f64,
    /// Adam steps between checkpoints.
    #[arg(long, default_value_t = 1000)]
    checkpoint_every: u64,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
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
    #[arg(long, default_value_t = 1.0)]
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

#[derive(Copy, Clone, PartialEq, Eq, clap::ValueEnum)]
enum Precision {
    F32,
    F64,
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
        Command::Check { spec } => check(&spec),
        Command::Compile { spec, latex } => {
            compile(&spec, if latex { Format::Latex } else { Format::Plain })
        }
    }
}

fn load_or_report(spec: &PathBuf) -> Option<crate::spec::Model> {
    match load(spec) {
        Ok((model, src, warnings)) => {
            if !warnings.is_empty() {
                eprint!("{}", render_all(&warnings, &src));
            }
            Some(model)
        }
        Err(e @ LoadError::Io(_)) | Err(e @ LoadError::Invalid(..)) => {
            eprint!("{}", e.render());
            None
        }
    }
}

fn check(spec: &PathBuf) -> i32 {
    let Some(model) = load_or_report(spec) else {
        return 1;
    };
    println!("ok: {}", spec.display());
    print!("{}", crate::spec::summary::summary(&model));
    0
}

fn compile(spec: &PathBuf, format: Format) -> i32 {
    let Some(model) = load_or_report(spec) else {
        return 1;
    };
    print!("{}", compile_report(&model, format));
    0
}
