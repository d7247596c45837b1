//! `summary.json`, written once a run finished.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::train::phases::guard::GuardEvent;
use crate::train::record::settings::Settings;

/// The outcome written to `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Final value of each loss term the last phase trained (evaluated on its last batch),
    /// by name.
    pub final_terms: BTreeMap<String, f64>,
    /// The loss terms the last phase did not train (an earlier phase may have, or none):
    /// they have no final value.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub untrained_at_end: Vec<String>,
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
    /// The global step of the state the run ended in when its guard ran out of retries
    /// and stopped it (`exhausted = stop`); the phases after it did not run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_by_guard: Option<u64>,
    /// How each phase ran the network's matrix products (`f32`, `bf16 on AMX tiles`, `bf16 on AVX-512 BF16 dot products`, or
    /// the float type's own where tiles were asked for and the CPU has none), by phase.
    #[serde(default)]
    pub gemm: BTreeMap<String, String>,
    /// The steps each stage of a phase that paces itself (`until`) ran, against its cap,
    /// by phase: `[[ran, planned], ...]` in stage order.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub paced: BTreeMap<String, Vec<[u64; 2]>>,
    /// Each param's value at the end, in the unit its spec wrote (a `deg` param in
    /// degrees), by name; absent without params.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub params: BTreeMap<String, f64>,
    /// Seconds spent scoring while training (`--score-every`), included in the wall times.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scoring_seconds: Option<f64>,
    /// The run's settings.
    pub settings: Settings,
}
