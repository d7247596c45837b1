//! Persistence of a run: atomic file writes for every output, and checkpoint records that
//! resume a run bit for bit.
//!
//! Every file a run writes goes through [`write_atomic`] (temp file in the same directory,
//! fsync, rename, fsync of the directory), so a crash leaves either the old file or the new
//! one, never a torn one. A checkpoint is a JSON document:
//!
//! ```text
//! { "format": "talus-checkpoint", "version": 1, "dtype": "f32",
//!   "checkpoint": { "position": {"phase": 2, "step": 1200}, "params": "<floats>",
//!                   "optimiser": {"Adam": {"m": "<floats>", "v": "<floats>", "step": 1200}},
//!                   "rng": {"words": [u64, u64, u64, u64]}, "labels": {"key": "value"} } }
//! ```
//!
//! `<floats>` is one string of space-separated numbers, each the shortest decimal that
//! parses back to the same value in the stored dtype (see [`exact`]): JSON numbers would
//! go through serde_json's f64 parser, which is not guaranteed to round-trip every value,
//! and cannot hold NaN or infinities.

use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use crate::exec::Float;
use crate::train::adam::AdamState;
use crate::train::lbfgs::LbfgsState;
use crate::train::rng::{RngState, TrainRng};

/// The `format` field of every checkpoint file.
pub const FORMAT_NAME: &str = "talus-checkpoint";
/// The checkpoint layout this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct WriteError {
    /// The file that was to be written.
    pub path: PathBuf,
    /// What the operating system said.
    #[source]
    pub source: io::Error,
}

/// Writes `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically: `write` fills a temp file in the same directory, which is then
/// fsynced and renamed over `path`, and the directory fsynced so the rename itself is
/// durable. On failure the temp file is removed and `path` is untouched.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), WriteError> {
    let fail = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    let name = path.file_name().ok_or_else(|| {
        fail(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a file name",
        ))
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // The same directory, so the rename cannot cross file systems; pid and a counter, so
    // concurrent writers (processes or threads) never share a temp file.
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        let file = out.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, path)?;
        sync_dir(dir)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(fail)
}

#[cfg(unix)]
fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

#[cfg(not(unix))]
fn sync_dir(_dir: &Path) -> io::Result<()> {
    // Directories cannot be opened for fsync elsewhere; the rename is still atomic.
    Ok(())
}

/// Where in the run a checkpoint was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Position {
    /// Index of the current phase in the run's list of phases.
    pub phase: usize,
    /// Optimiser steps completed within that phase.
    pub step: u64,
}

/// The optimiser's memory at the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "F: Float")]
pub enum OptimiserState<F> {
    /// None to carry over: the checkpoint sits at a phase boundary.
    Fresh,
    /// Adam's moments and step count.
    Adam(AdamState<F>),
    /// L-BFGS's history and counters.
    Lbfgs(LbfgsState),
}

/// Everything needed to continue a run exactly where it stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "F: Float")]
pub struct Checkpoint<F> {
    /// Phase and step reached.
    pub position: Position,
    /// The flat parameter vector.
    #[serde(with = "exact::vec")]
    pub params: Vec<F>,
    /// The current optimiser's state.
    pub optimiser: OptimiserState<F>,
    /// The sampling generator's state.
    pub rng: RngState,
    /// Free-form strings the trainer wants back on resume (e.g. a hash of the spec).
    pub labels: BTreeMap<String, String>,
}

/// A checkpoint that could not be saved or loaded; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Writing failed.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The file does not exist.
    #[error("checkpoint {} does not exist", path.display())]
    Missing {
        /// The file asked for.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("cannot read checkpoint {}: {source}", path.display())]
    Read {
        /// The file asked for.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: io::Error,
    },
    /// The file is not a well-formed checkpoint (truncated, edited, or something else).
    #[error("checkpoint {} is corrupt: {detail}", path.display())]
    Corrupt {
        /// The file read.
        path: PathBuf,
        /// What was wrong.
        detail: String,
    },
    /// The file was written in a layout this build does not read.
    #[error(
        "checkpoint {} has format version {found}; this build reads version {FORMAT_VERSION}",
        path.display()
    )]
    Version {
        /// The file read.
        path: PathBuf,
        /// The version it declares.
        found: u32,
    },
    /// The file is well formed but does not fit the run resuming from it.
    #[error("checkpoint {} does not fit this run: {detail}", path.display())]
    Mismatch {
        /// The file read.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
}

#[derive(Serialize)]
#[serde(bound = "F: Float")]
struct FileOut<'a, F> {
    format: &'static str,
    version: u32,
    dtype: &'static str,
    checkpoint: &'a Checkpoint<F>,
}

/// The fields read before the body, so a future layout gets a version error, not a parse
/// error. Unknown fields (the body) are skipped.
#[derive(Deserialize)]
struct Header {
    format: String,
    version: u32,
    dtype: Option<String>,
}

#[derive(Deserialize)]
#[serde(bound = "F: Float")]
struct FileIn<F> {
    checkpoint: Checkpoint<F>,
}

/// Saves a checkpoint atomically to `path`.
pub fn save<F: Float>(path: &Path, checkpoint: &Checkpoint<F>) -> Result<(), CheckpointError> {
    let record = FileOut {
        format: FORMAT_NAME,
        version: FORMAT_VERSION,
        dtype: F::NAME,
        checkpoint,
    };
    write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &record).map_err(io::Error::other)?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Loads the checkpoint at `path` for a run of `n_params` parameters of type `F`, checking
/// its format, version, dtype and every vector length before handing it out.
pub fn load<F: Float>(path: &Path, n_params: usize) -> Result<Checkpoint<F>, CheckpointError> {
    let bytes = fs::read(path).map_err(|source| match source.kind() {
        io::ErrorKind::NotFound => CheckpointError::Missing {
            path: path.to_path_buf(),
        },
        _ => CheckpointError::Read {
            path: path.to_path_buf(),
            source,
        },
    })?;
    let corrupt = |detail: String| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let mismatch = |detail: String| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        detail,
    };
    let header: Header = serde_json::from_slice(&bytes).map_err(|e| corrupt(e.to_string()))?;
    if header.format != FORMAT_NAME {
        return Err(corrupt(format!(
            "format is {:?}, not {FORMAT_NAME:?}",
            header.format
        )));
    }
    if header.version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: path.to_path_buf(),
            found: header.version,
        });
    }
    match header.dtype.as_deref() {
        None => return Err(corrupt("no dtype".into())),
        Some(d) if d != F::NAME => {
            return Err(mismatch(format!(
                "it holds {d} parameters and this run computes in {}",
                F::NAME
            )));
        }
        Some(_) => {}
    }
    let FileIn { checkpoint } =
        serde_json::from_slice::<FileIn<F>>(&bytes).map_err(|e| corrupt(e.to_string()))?;
    if checkpoint.params.len() != n_params {
        return Err(mismatch(format!(
            "it holds {} parameters and this run has {n_params}",
            checkpoint.params.len()
        )));
    }
    match &checkpoint.optimiser {
        OptimiserState::Fresh => {}
        OptimiserState::Adam(s) => {
            if s.m.len() != n_params || s.v.len() != n_params {
                return Err(corrupt(format!(
                    "Adam moments of lengths {} and {} for {n_params} parameters",
                    s.m.len(),
                    s.v.len()
                )));
            }
        }
        OptimiserState::Lbfgs(s) => s.check_len(n_params).map_err(corrupt)?,
    }
    TrainRng::from_state(&checkpoint.rng).map_err(|e| corrupt(e.to_string()))?;
    Ok(checkpoint)
}

/// Exact text for floats, for serde: each value is written as the shortest decimal that
/// parses back to the identical value of its own type (`{:e}` of f32 or f64), and parsed
/// with Rust's correctly rounded parser. NaN and ±∞ are written `NaN`, `inf`, `-inf`.
pub mod exact {
    use std::fmt::{self, Write as _};

    use serde::de::{self, Deserializer, SeqAccess, Visitor};
    use serde::ser::{SerializeSeq, Serializer};

    use crate::exec::Float;

    /// Appends the exact text of `x`.
    pub fn push_text<F: Float>(x: F, out: &mut String) {
        // An f32 widened to f64 prints with f64's longer digits; print it as f32.
        if F::NAME == "f32" {
            write!(out, "{:e}", x.to_f64() as f32).expect("write to String");
        } else {
            write!(out, "{:e}", x.to_f64()).expect("write to String");
        }
    }

    /// Parses text written by [`push_text`] (or any decimal) to the nearest `F`.
    pub fn parse<F: Float>(s: &str) -> Option<F> {
        if F::NAME == "f32" {
            s.parse::<f32>().ok().map(|v| F::from_f64(v as f64))
        } else {
            s.parse::<f64>().ok().map(F::from_f64)
        }
    }

    fn join<F: Float>(v: &[F]) -> String {
        let mut s = String::with_capacity(v.len() * 16);
        for (i, &x) in v.iter().enumerate() {
            if i > 0 {
                s.push(' ');
            }
            push_text(x, &mut s);
        }
        s
    }

    fn split<F: Float, E: de::Error>(s: &str) -> Result<Vec<F>, E> {
        s.split_ascii_whitespace()
            .enumerate()
            .map(|(i, tok)| {
                parse(tok).ok_or_else(|| E::custom(format!("number {i} is {tok:?}, not a float")))
            })
            .collect()
    }

    struct VecVisitor<F>(std::marker::PhantomData<F>);

    impl<F: Float> Visitor<'_> for VecVisitor<F> {
        type Value = Vec<F>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a string of space-separated floats")
        }
        fn visit_str<E: de::Error>(self, s: &str) -> Result<Vec<F>, E> {
            split(s)
        }
    }

    /// `#[serde(with = "exact::vec")]` for `Vec<F>`: one string of space-separated values.
    pub mod vec {
        use super::*;

        /// Serialises as one string.
        pub fn serialize<F: Float, S: Serializer>(v: &[F], s: S) -> Result<S::Ok, S::Error> {
            s.serialize_str(&join(v))
        }

        /// Deserialises from one string.
        pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(d: D) -> Result<Vec<F>, D::Error> {
            d.deserialize_str(VecVisitor(std::marker::PhantomData))
        }
    }

    /// `#[serde(with = "exact::vecs")]` for `Vec<Vec<F>>`: a list of such strings.
    pub mod vecs {
        use super::*;

        /// Serialises as a list of strings.
        pub fn serialize<F: Float, S: Serializer>(v: &[Vec<F>], s: S) -> Result<S::Ok, S::Error> {
            let mut seq = s.serialize_seq(Some(v.len()))?;
            for row in v {
                seq.serialize_element(&join(row))?;
            }
            seq.end()
        }

        /// Deserialises from a list of strings.
        pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(
            d: D,
        ) -> Result<Vec<Vec<F>>, D::Error> {
            struct Rows<F>(std::marker::PhantomData<F>);
            impl<'de, F: Float> Visitor<'de> for Rows<F> {
                type Value = Vec<Vec<F>>;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str("a list of strings of space-separated floats")
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
                    let mut rows = Vec::new();
                    while let Some(row) = a.next_element_seed(Row::<F>(std::marker::PhantomData))? {
                        rows.push(row);
                    }
                    Ok(rows)
                }
            }
            struct Row<F>(std::marker::PhantomData<F>);
            impl<'de, F: Float> de::DeserializeSeed<'de> for Row<F> {
                type Value = Vec<F>;
                fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Vec<F>, D::Error> {
                    d.deserialize_str(VecVisitor(std::marker::PhantomData))
                }
            }
            d.deserialize_seq(Rows(std::marker::PhantomData))
        }
    }

    /// `#[serde(with = "exact::scalar")]` for one `F`, as a string.
    pub mod scalar {
        use super::*;

        /// Serialises as a string.
        pub fn serialize<F: Float, S: Serializer>(x: &F, s: S) -> Result<S::Ok, S::Error> {
            let mut t = String::new();
            push_text(*x, &mut t);
            s.serialize_str(&t)
        }

        /// Deserialises from a string holding exactly one number.
        pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(d: D) -> Result<F, D::Error> {
            let v: Vec<F> = d.deserialize_str(VecVisitor(std::marker::PhantomData))?;
            match v[..] {
                [x] => Ok(x),
                _ => Err(de::Error::custom(format!(
                    "expected one float, found {}",
                    v.len()
                ))),
            }
        }
    }
}
