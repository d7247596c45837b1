//! A finished (or interrupted) run read back from its directory: the model as it was run,
//! its settings, and the network with its last checkpointed parameters — what evaluation
//! needs. Evaluation runs in f64 whatever the training precision.

use std::path::{Path, PathBuf};

use faer::Par;

use crate::compile::{CompileError, TermProgram, net_config};
use crate::exec::loss::{TermBatch, TermEngine};
use crate::exec::{Float, Net, NetError};
use crate::expr::Id;
use crate::lang::Model;
use crate::lang::model::DomainShapeError;
use crate::load::load_with_fields;
use crate::train::params::Params;
use crate::train::record::checkpoint::{self, CheckpointError};
use crate::train::record::run_dir::RunDir;
use crate::train::run::{Precision, Settings};

/// Why a run directory cannot be read back.
#[derive(Debug, thiserror::Error)]
pub enum RunLoadError {
    /// No readable `settings.json`: not a run directory.
    #[error("{} is not a run directory: {source}", dir.display())]
    NotARun {
        /// The directory.
        dir: PathBuf,
        /// Why settings.json could not be read.
        source: std::io::Error,
    },
    /// `settings.json` is not the settings of a run.
    #[error("{}/settings.json is not valid: {source}", dir.display())]
    BadSettings {
        /// The directory.
        dir: PathBuf,
        /// The parse error.
        source: serde_json::Error,
    },
    /// The run's own spec no longer checks (its diagnostics, rendered).
    #[error("the run's own spec does not check:\n{0}")]
    Spec(String),
    /// A field asked for does not check against the run's spec (the diagnostics, rendered).
    #[error("a field asked for is not an expression of the run's spec:\n{0}")]
    Fields(String),
    /// The checkpoint cannot be read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint does not fit the spec's network.
    #[error(transparent)]
    Net(#[from] NetError),
}

/// Why a field of a run cannot be sampled.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// The domain is not one space coordinate and time (sampling on a grid of x at a time).
    #[error("cannot evaluate: {0}")]
    Domain(#[from] DomainShapeError),
    /// The field does not compile.
    #[error("cannot evaluate: {0}")]
    Compile(#[from] CompileError),
}

/// A run directory, loaded.
pub struct TrainedRun {
    /// The model as run (the run's own copy of the spec, with its overrides), its params at
    /// their values in the checkpoint.
    pub model: Model,
    /// The run's settings.
    pub settings: Settings,
    /// The network at the last checkpoint, in f64.
    pub net: Net<f64>,
    /// Whether the run finished (has a summary).
    pub finished: bool,
    /// Each field's compiled program, built on its first evaluation: scoring a run while it
    /// trains evaluates the same fields hundreds of times.
    pub programs: ProgramCache,
}

/// Compiled field programs by field id (see [`TrainedRun::programs`]).
#[derive(Default)]
pub struct ProgramCache(std::cell::RefCell<std::collections::HashMap<Id, TermProgram>>);

/// The network and the params' values at the checkpoint `path` (its vector is the weights,
/// then the params' unconstrained numbers: [`crate::train::params`]).
fn read_params<F: Float>(path: &Path, m: &Model) -> Result<(Net<f64>, Vec<f64>), RunLoadError> {
    let mut net: Net<F> = Net::new(net_config(m), 0)?;
    let n_net = net.n_params();
    let c = checkpoint::load::<F>(path, n_net + m.params.len())?;
    net.set_params(&c.params[..n_net])?;
    let mut params = Params::<F>::new(m);
    params.set_raw(&c.params[n_net..]);
    Ok((net.cast(), params.values_f64()))
}

impl TrainedRun {
    /// Loads `dir` (written by `talus train`).
    pub fn load(dir: &Path) -> Result<TrainedRun, RunLoadError> {
        Self::load_with_fields(dir, &[])
    }

    /// [`TrainedRun::load`], with the model given one more field per expression of `fields`
    /// (named by `lang::overrides::extra_field_name`).
    pub fn load_with_fields(dir: &Path, fields: &[String]) -> Result<TrainedRun, RunLoadError> {
        let files = RunDir::existing(dir);
        let text =
            std::fs::read_to_string(files.settings()).map_err(|source| RunLoadError::NotARun {
                dir: dir.to_path_buf(),
                source,
            })?;
        let settings: Settings =
            serde_json::from_str(&text).map_err(|source| RunLoadError::BadSettings {
                dir: dir.to_path_buf(),
                source,
            })?;
        let overrides = settings.overrides();
        let (mut model, _, _) =
            load_with_fields(&files.spec(), &settings.spec_dir, &overrides, fields).map_err(
                |e| match fields {
                    [] => RunLoadError::Spec(e.render()),
                    _ => RunLoadError::Fields(e.render()),
                },
            )?;
        let ck = files.checkpoint();
        let (net, values) = if settings.precision == Precision::F64 {
            read_params::<f64>(&ck, &model)?
        } else {
            read_params::<f32>(&ck, &model)?
        };
        model.set_param_values(&values);
        Ok(TrainedRun {
            model,
            settings,
            net,
            finished: files.summary().exists(),
            programs: ProgramCache::default(),
        })
    }

    /// Values of a field (an expression of the model's graph at its own points) at the
    /// points `(coords[0][i], coords[1][i], ...)`; `name` names it in a compile error. The
    /// points go through the network in chunks, so any number of them fits in memory.
    pub fn field_at(
        &self,
        name: &str,
        field: Id,
        coords: &[Vec<f64>],
    ) -> Result<Vec<f64>, CompileError> {
        const CHUNK: usize = 8192;
        let n = coords.first().map_or(0, Vec::len);
        let mut cache = self.programs.0.borrow_mut();
        let program = match cache.entry(field) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(TermProgram::for_field(&self.model, name, field)?)
            }
        };
        let mut eng = TermEngine::<f64>::new(program, Par::Seq);
        let params = self.model.param_values();
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(CHUNK) {
            let len = CHUNK.min(n - start);
            let batch = TermBatch {
                n: len,
                coords: coords
                    .iter()
                    .map(|c| c[start..start + len].to_vec())
                    .collect(),
                ..TermBatch::default()
            };
            eng.evaluate(&self.net, &params, &batch, 0.0, None);
            match eng.body_values() {
                [v] => out.extend(std::iter::repeat_n(*v, len)),
                vs => out.extend_from_slice(vs),
            }
        }
        Ok(out)
    }

    /// A field on the points `xs` of the space coordinate at time `t`.
    pub fn field_on_grid(
        &self,
        name: &str,
        field: Id,
        xs: &[f64],
        t: f64,
    ) -> Result<Vec<f64>, FieldError> {
        let (space, time) = self.model.space_time()?;
        let mut coords = vec![vec![]; 2];
        coords[space] = xs.to_vec();
        coords[time] = vec![t; xs.len()];
        Ok(self.field_at(name, field, &coords)?)
    }
}
