//! Weights export as safetensors, a format a Python user loads without talus
//! (`safetensors.numpy.load_file`, or by hand with the standard library).
//!
//! Layout, as specified by the safetensors project:
//! 1. 8 bytes: N, the header length, as an unsigned little-endian u64;
//! 2. N bytes: a UTF-8 JSON object mapping each tensor name to
//!    `{"dtype": "F32"|"F64", "shape": [..], "data_offsets": [begin, end]}` plus an optional
//!    `"__metadata__"` object of string → string, padded with spaces so the data starts at an
//!    8-byte boundary;
//! 3. the tensors' raw little-endian values, row-major, back to back in the order given;
//!    offsets count from the first data byte.
//!
//! The caller names the tensors and gives their shapes (e.g. `layers.0.weight` as
//! [out, in]); this module only checks that names are unique and shapes match the data.
//!
//! Written here rather than with the `safetensors` crate: that crate writes `__metadata__`
//! from a `HashMap`, in an order that changes from process to process, so two runs of the
//! same training would leave files that differ by bytes, and a resumed run could not be
//! checked bit for bit against an uninterrupted one. The tests read what is written with
//! the crate's reader as well as by hand.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde_json::{Map, Value, json};

use crate::atomic::{WriteError, write_atomic_with};
use crate::exec::Float;

/// One tensor to export: a name, a shape, and its values in row-major order.
#[derive(Clone, Copy, Debug)]
pub struct Tensor<'a, F> {
    /// Name in the file (unique, not `__metadata__`).
    pub name: &'a str,
    /// Dimensions; their product must equal `data.len()` (an empty shape is a scalar).
    pub shape: &'a [usize],
    /// The values.
    pub data: &'a [F],
}

/// An export that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The tensors given cannot form a valid file.
    #[error("cannot export weights to {}: {detail}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the tensors.
        detail: String,
    },
    /// Writing failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// The safetensors dtype name of `F`.
pub fn dtype_name<F: Float>() -> &'static str {
    if F::BYTES == 4 { "F32" } else { "F64" }
}

/// Writes `tensors` and `metadata` to `path` as a safetensors file, atomically.
pub fn write_safetensors<F: Float>(
    path: &Path,
    tensors: &[Tensor<'_, F>],
    metadata: &BTreeMap<String, String>,
) -> Result<(), ExportError> {
    let header = header(tensors, metadata).map_err(|Invalid(detail)| ExportError::Invalid {
        path: path.to_path_buf(),
        detail,
    })?;
    write_atomic_with(path, |w| {
        w.write_all(&(header.len() as u64).to_le_bytes())?;
        w.write_all(&header)?;
        let mut bytes = Vec::new();
        for t in tensors {
            bytes.clear();
            t.data.iter().for_each(|&x| x.push_le_bytes(&mut bytes));
            w.write_all(&bytes)?;
        }
        Ok(())
    })?;
    Ok(())
}

/// What is wrong with the tensors given.
struct Invalid(String);

/// The padded JSON header, after checking names and shapes.
fn header<F: Float>(
    tensors: &[Tensor<'_, F>],
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, Invalid> {
    let width = F::BYTES;
    let mut root = Map::new();
    if !metadata.is_empty() {
        root.insert("__metadata__".into(), json!(metadata));
    }
    let mut seen = BTreeSet::new();
    let mut offset = 0usize;
    for t in tensors {
        if t.name.is_empty() || t.name == "__metadata__" {
            return Err(Invalid(format!("{:?} cannot name a tensor", t.name)));
        }
        if !seen.insert(t.name) {
            return Err(Invalid(format!("two tensors are named {:?}", t.name)));
        }
        let count = t.shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        if count != Some(t.data.len()) {
            return Err(Invalid(format!(
                "tensor {:?} has shape {:?} but {} values",
                t.name,
                t.shape,
                t.data.len()
            )));
        }
        let end = offset + t.data.len() * width;
        root.insert(
            t.name.to_string(),
            json!({
                "dtype": dtype_name::<F>(),
                "shape": t.shape,
                "data_offsets": [offset, end],
            }),
        );
        offset = end;
    }
    let mut bytes =
        serde_json::to_vec(&Value::Object(root)).expect("strings and numbers serialise");
    // Spaces up to a multiple of 8, so the data is aligned for a zero-copy loader.
    bytes.resize(bytes.len().div_ceil(8) * 8, b' ');
    Ok(bytes)
}
