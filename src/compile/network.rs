//! The network a model asks for: its shape, input box and nonlinearity. The compiler fixes
//! it ([`net_config`]); the engine builds and runs it (`exec::Net`; the activation's jet
//! kernels live in `exec/activation.rs`).

use serde::{Deserialize, Serialize};

use crate::lang::Model;
use crate::lang::model::Activation as SpecActivation;
pub use crate::lang::model::{Connections, Features};

/// The hidden-layer nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh(z) (σ' = 1 - a², σ'' = -2aσ').
    Tanh,
    /// sin(z).
    Sin,
    /// ln(1 + e^z).
    Softplus,
    /// z / (1 + e^-z) (swish, SiLU).
    Swish,
    /// z/2 · (1 + tanh(√(2/π) (z + 0.044715 z³))): GELU in its tanh form (JAX's default).
    Gelu,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// Shape and input box of an MLP `n_in → hidden… → n_out`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetConfig {
    /// Number of inputs (coordinates).
    pub n_in: usize,
    /// Number of outputs.
    pub n_out: usize,
    /// Widths of the hidden layers, in order (at least one).
    pub hidden: Vec<usize>,
    /// Nonlinearity of every hidden layer (the output layer is affine).
    pub activation: Activation,
    /// Lower bound of each input; input i is mapped linearly from [lo_i, hi_i] to [-1, 1]
    /// inside the network, and jets are derivatives w.r.t. the unmapped (physical) inputs.
    pub input_lo: Vec<f64>,
    /// Upper bound of each input.
    pub input_hi: Vec<f64>,
    /// The input embedding.
    #[serde(default, skip_serializing_if = "is_default")]
    pub features: Features,
    /// The connections between hidden layers.
    #[serde(default, skip_serializing_if = "is_default")]
    pub connections: Connections,
}

impl NetConfig {
    /// Layer sizes of the trained chain: its input width ([`NetConfig::embedded`]), hidden…,
    /// n_out.
    pub fn dims(&self) -> Vec<usize> {
        let mut d = vec![self.embedded()];
        d.extend(&self.hidden);
        d.push(self.n_out);
        d
    }

    /// Width of what the first hidden layer reads: n_in, or the Fourier features.
    pub fn embedded(&self) -> usize {
        match self.features {
            Features::Plain => self.n_in,
            Features::Fourier { count, .. } => 2 * count,
        }
    }

    /// Number of encoder layers (U and V of the modified MLP), each embedded → hidden[0].
    pub fn n_encoders(&self) -> usize {
        match self.connections {
            Connections::Modified => 2,
            _ => 0,
        }
    }

    /// Entries of the fixed Fourier matrix B (stored after the trained weights).
    pub fn n_fixed(&self) -> usize {
        match self.features {
            Features::Plain => 0,
            Features::Fourier { count, .. } => count * self.n_in,
        }
    }

    /// Number of trained parameters: the layers' weights and biases, encoders included.
    pub fn n_trained(&self) -> usize {
        let layers: usize = self.dims().windows(2).map(|w| (w[0] + 1) * w[1]).sum();
        let width = self.hidden.first().copied().unwrap_or(0);
        layers + self.n_encoders() * (self.embedded() + 1) * width
    }

    /// Total number of parameters: [`NetConfig::n_trained`] then [`NetConfig::n_fixed`].
    pub fn n_params(&self) -> usize {
        self.n_trained() + self.n_fixed()
    }
}

/// The network configuration a model asks for. The checker has made the network's inputs
/// the domain's coordinates in order, so input i is coordinate i.
pub fn net_config(m: &Model) -> NetConfig {
    NetConfig {
        n_in: m.network.inputs.len(),
        n_out: m.network.outputs.len(),
        hidden: m.network.hidden.clone(),
        activation: match m.network.activation {
            SpecActivation::Tanh => Activation::Tanh,
            SpecActivation::Sin => Activation::Sin,
            SpecActivation::Softplus => Activation::Softplus,
            SpecActivation::Swish => Activation::Swish,
            SpecActivation::Gelu => Activation::Gelu,
        },
        input_lo: m.network.inputs.iter().map(|&c| m.coords[c].lo).collect(),
        input_hi: m.network.inputs.iter().map(|&c| m.coords[c].hi).collect(),
        features: m.network.features,
        connections: m.network.connections,
    }
}
