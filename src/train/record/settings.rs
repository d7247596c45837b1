//! A run's settings: its identity (spec, overrides, seed, threads, precision, budget,
//! points) and how it records itself, as `settings.json` holds them.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::lang::overrides::Override;

/// The float type a run trains in (also `--precision` of the command line).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// float32 (the default).
    F32,
    /// float64.
    F64,
    /// float32, with the network's GEMM operands in bfloat16 on the bfloat16 tier (float32 where
    /// the CPU has none).
    Bf16,
    /// float32, with each GEMM operand split in two bfloat16 parts, three tile products.
    Bf16x3,
}

impl Precision {
    /// The GEMM operand precision below the float type's, if any.
    pub fn low_precision(self) -> Option<crate::exec::bf16::LowPrecision> {
        use crate::exec::bf16::LowPrecision;
        match self {
            Precision::F32 | Precision::F64 => None,
            Precision::Bf16 => Some(LowPrecision::Bf16),
            Precision::Bf16x3 => Some(LowPrecision::Bf16x3),
        }
    }

    /// Bytes of the float type the run holds its buffers in.
    pub fn float_bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            _ => 4,
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
            Precision::Bf16 => "bf16",
            Precision::Bf16x3 => "bf16x3",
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
    /// Adam steps between rows of `scores.csv` (none when absent): the network scored while
    /// it trains, as `talus eval` scores it. Changes nothing of the run.
    #[serde(default)]
    pub score_every: Option<u64>,
}

impl Settings {
    /// A fingerprint of what the run computes: the spec text as run, the overrides, seed,
    /// precision, budget and points (not the threads or the bookkeeping, which a resumed
    /// run may change). A checkpoint carries it, so a checkpoint of another run is refused.
    /// FNV-1a, 64 bits: stable across builds and platforms, unlike the std hasher.
    pub fn identity(&self, spec_text: &str) -> String {
        let what = serde_json::json!([
            spec_text,
            self.overrides,
            self.seed,
            self.precision,
            self.budget,
            self.points
        ]);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in what.to_string().bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{h:016x}")
    }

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
