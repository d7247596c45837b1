//! The trained network as `weights.safetensors`, readable without talus.

use std::collections::BTreeMap;
use std::path::Path;

use crate::compile::net_config;
use crate::exec::{Float, Net};
use crate::lang::Model;
use crate::train::error::TrainError;
use crate::train::record::export::{Tensor, write_safetensors};
use crate::train::record::settings::Settings;

/// Writes the weights as safetensors: `layers.{l}.weight` with shape [fan_out, fan_in]
/// (row-major, the PyTorch convention) and `layers.{l}.bias`, plus metadata on the
/// input normalisation and the outputs.
pub fn export_weights<F: Float>(
    m: &Model,
    net: &Net<F>,
    settings: &Settings,
    path: &Path,
) -> Result<(), TrainError> {
    let p = net.params();
    let mut names = vec![];
    let mut data: Vec<(Vec<usize>, Vec<F>)> = vec![];
    for (l, s) in net.layers().iter().enumerate() {
        let mut w = vec![<F as Float>::zero(); s.fan_in * s.fan_out];
        for o in 0..s.fan_out {
            for i in 0..s.fan_in {
                w[o * s.fan_in + i] = p[s.weight + i * s.fan_out + o];
            }
        }
        names.push(format!("layers.{l}.weight"));
        data.push((vec![s.fan_out, s.fan_in], w));
        names.push(format!("layers.{l}.bias"));
        data.push((vec![s.fan_out], p[s.bias..s.bias + s.fan_out].to_vec()));
    }
    let tensors: Vec<Tensor<'_, F>> = names
        .iter()
        .zip(&data)
        .map(|(n, (shape, d))| Tensor {
            name: n,
            shape,
            data: d,
        })
        .collect();
    let mut meta = BTreeMap::new();
    let cfg = net_config(m);
    meta.insert(
        "format".into(),
        "talus mlp: a = act(W a + b) per hidden layer, affine output layer".into(),
    );
    meta.insert("activation".into(), m.network.activation.name().into());
    meta.insert(
        "inputs".into(),
        m.network
            .inputs
            .iter()
            .map(|&c| m.coords[c].name.clone())
            .collect::<Vec<_>>()
            .join(","),
    );
    meta.insert("outputs".into(), m.network.outputs.join(","));
    meta.insert("input_lo".into(), format!("{:?}", cfg.input_lo));
    meta.insert("input_hi".into(), format!("{:?}", cfg.input_hi));
    meta.insert(
        "input_map".into(),
        "each input mapped to [-1, 1]: 2 (x - lo) / (hi - lo) - 1".into(),
    );
    meta.insert("spec".into(), settings.spec.clone());
    meta.insert("seed".into(), settings.seed.to_string());
    Ok(write_safetensors(path, &tensors, &meta)?)
}
