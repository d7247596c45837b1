//! Command-line front end: clap subcommands mapped onto library calls.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::compile::report::{Format, compile_report};
use crate::spec::diag::render_all;
use crate::spec::{LoadError, load};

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
