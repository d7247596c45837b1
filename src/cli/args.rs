//! The command-line flags of each subcommand, as clap parses them.

use std::path::PathBuf;

use crate::train::record::settings::Precision;

#[derive(clap::Args)]
pub(super) struct SweepArgs {
    /// The study file (studies/*.study).
    pub(super) study: PathBuf,
    /// Runs at a time (default: the cores divided by --threads).
    #[arg(long)]
    pub(super) jobs: Option<usize>,
    /// Threads per run (default: the study's, else 1).
    #[arg(long)]
    pub(super) threads: Option<usize>,
    /// Scale every step count (default: the study's).
    #[arg(long, allow_negative_numbers = true)]
    pub(super) budget: Option<f64>,
    /// Scale every point count (default: the study's).
    #[arg(long, allow_negative_numbers = true)]
    pub(super) points: Option<f64>,
    /// Use seeds 0..K instead of the study's.
    #[arg(long, value_name = "K")]
    pub(super) seeds: Option<u64>,
    /// Only these variants (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub(super) only: Vec<String>,
    /// Print what would run, and run nothing.
    #[arg(long)]
    pub(super) dry_run: bool,
    /// Make the tables from the run directories that exist; run nothing.
    #[arg(long)]
    pub(super) collect: bool,
    /// Write a cluster job array instead of running here.
    #[arg(long, value_enum)]
    pub(super) emit: Option<Emit>,
    /// Slurm partition (with --emit slurm).
    #[arg(long)]
    pub(super) partition: Option<String>,
    /// Slurm time limit per run, HH:MM:SS (with --emit slurm).
    #[arg(long, default_value = "02:00:00")]
    pub(super) time: String,
    /// Slurm CPUs per run (with --emit slurm; default: --threads).
    #[arg(long)]
    pub(super) cpus: Option<usize>,
    /// Directory of the runs (runs/<study>/... beneath it).
    #[arg(long, default_value = "runs")]
    pub(super) runs: PathBuf,
    /// Allow jobs × threads to exceed the cores.
    #[arg(long)]
    pub(super) oversubscribe: bool,
}

#[derive(Copy, Clone, PartialEq, Eq, clap::ValueEnum)]
pub(super) enum Emit {
    Slurm,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("points").required(true).args(["at", "grid"])))]
pub(super) struct PredictArgs {
    /// The run directory written by `talus train`.
    pub(super) run: PathBuf,
    /// The points: a CSV file with one column per coordinate of the spec.
    #[arg(long, value_name = "FILE.csv")]
    pub(super) at: Option<PathBuf>,
    /// The points: a tensor grid, lo:hi:n for every coordinate (e.g. x=0:22:221,t=0:14:15).
    #[arg(long, value_name = "x=lo:hi:n,...")]
    pub(super) grid: Option<String>,
    /// What to evaluate, comma-separated, each an expression of the spec: outputs, fields,
    /// derivatives, residuals (e.g. h,u,dx(u),mass). Default: every output and field.
    #[arg(long, value_name = "EXPR,...")]
    pub(super) fields: Vec<String>,
    /// Write the CSV here instead of to standard output.
    #[arg(long, value_name = "FILE")]
    pub(super) out: Option<PathBuf>,
}

/// `talus calibrate`.
#[derive(clap::Args)]
pub(super) struct CalibrateArgs {
    /// The .pinn file: its params, its observation rows, its reference solver.
    pub(super) spec: PathBuf,
    /// Points per param in each round of the grid search (at least 3).
    #[arg(long, default_value_t = 9)]
    pub(super) grid: usize,
    /// Rounds after the first, each narrowing the grid to the best cell and its neighbours.
    #[arg(long, default_value_t = 4)]
    pub(super) rounds: usize,
    /// The solver's cells (default: the spec's).
    #[arg(long)]
    pub(super) cells: Option<usize>,
    /// Write every solve (the params, the misfit) to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub(super) out: Option<PathBuf>,
    /// Override a named setting (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) sets: Vec<String>,
}

/// `talus simulate`.
#[derive(clap::Args)]
pub(super) struct SimulateArgs {
    /// The .pinn file (its evaluate block names the reference solver's roles).
    pub(super) spec: PathBuf,
    /// Grid cells (default: the spec's).
    #[arg(long)]
    pub(super) cells: Option<usize>,
    /// Output times, comma-separated (default: the spec's snapshot times).
    #[arg(long, value_delimiter = ',')]
    pub(super) times: Vec<f64>,
    /// Directory for snapshots.csv (t,x,h,u), edges.csv and mass.csv.
    #[arg(long, default_value = "runs/simulate")]
    pub(super) out: PathBuf,
    /// Instead, write the synthetic twin edge record (t,x_front,x_rear) at --times to FILE.
    #[arg(long, value_name = "FILE")]
    pub(super) twin: Option<PathBuf>,
    /// Replace an existing --twin FILE (without it an existing record is never overwritten:
    /// it may be a real one).
    #[arg(long)]
    pub(super) force: bool,
    /// With --twin: add seeded Gaussian noise of this standard deviation to every edge (the
    /// file says so).
    #[arg(
        long,
        value_name = "SIGMA",
        requires = "twin",
        allow_negative_numbers = true
    )]
    pub(super) noise: Option<f64>,
    /// The seed of --noise [default: 0].
    #[arg(long, requires = "noise")]
    pub(super) seed: Option<u64>,
    /// Override a named setting (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) sets: Vec<String>,
}

#[derive(clap::Args)]
pub(super) struct TrainArgs {
    /// The .pinn file (not needed with --resume).
    pub(super) spec: Option<PathBuf>,
    /// Output directory (default: runs/<spec name>-seed<N>).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Seed of initialisation and sampling; part of the run's identity [default: 0].
    #[arg(long)]
    pub(super) seed: Option<u64>,
    /// Threads for the network and the tape [default: 2]. Part of the run's identity: the
    /// sums of a step split over threads round differently.
    #[arg(long)]
    pub(super) threads: Option<usize>,
    /// Float type of the run [default: f32].
    #[arg(long, value_enum)]
    pub(super) precision: Option<Precision>,
    /// Override a named setting of the spec (repeatable), e.g. --set delta="30 deg".
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) sets: Vec<String>,
    /// Scale every step and iteration count (1 = the spec as written) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    pub(super) budget: Option<f64>,
    /// Scale every point count (1 = the spec as written) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    pub(super) points: Option<f64>,
    /// Adam steps between checkpoints [default: 1000].
    #[arg(long)]
    pub(super) checkpoint_every: Option<u64>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, value_name = "DIR")]
    pub(super) resume: Option<PathBuf>,
    /// Every N Adam steps, write the gradient norm of each loss term, of the total and of the
    /// Adam update to diagnostics.csv (one more evaluation per term on those steps).
    #[arg(long, value_name = "N")]
    pub(super) diagnostics: Option<u64>,
    /// Keep a copy of every checkpoint in checkpoints/<global step>.json (to evaluate the run
    /// as it trained, e.g. for the time to a given accuracy).
    #[arg(long)]
    pub(super) keep_checkpoints: bool,
    /// Every N Adam steps and at every phase's end, score the network as `talus eval` does
    /// (held-out track_err, mass error, against the reference solver) into scores.csv, with
    /// the training seconds so far (scoring's own time left out): time to accuracy.
    #[arg(long, value_name = "N")]
    pub(super) score_every: Option<u64>,
}

#[derive(clap::Args)]
pub(super) struct BenchArgs {
    /// The .pinn file.
    pub(super) spec: PathBuf,
    /// Loss terms in the step (comma-separated; default: every term).
    #[arg(long, value_delimiter = ',')]
    pub(super) terms: Vec<String>,
    /// Override a named setting (repeatable), e.g. --set network.hidden="[32; 3]".
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) sets: Vec<String>,
    /// Scale every point count.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub(super) points: f64,
    /// Timed steps.
    #[arg(long, default_value_t = 20)]
    pub(super) steps: usize,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    pub(super) threads: usize,
    /// Float type.
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    pub(super) precision: Precision,
}
