//! The MLP: parameters, Xavier initialisation, and the Taylor-jet forward pass with its
//! stacked adjoint, at GEMM speed.
//!
//! Forward carries, for every point, the value and exactly the jet components a [`JetSet`]
//! asks for. Because z_ij = W a_ij is linear like z = W a + b, all K components of a chunk of
//! points are stacked as rows and each layer is ONE GEMM `Z = A Wᵀ` over the K·len rows (bias on
//! the value rows only), followed by the jet rules of the activation ([`super::activation`]).
//! Backward is the adjoint of exactly that: per layer `W̄ += Z̄ᵀ A` and `Ā = Z̄ W`, two GEMMs,
//! with the activation's jet adjoint in between; no reverse-over-reverse.
//!
//! The first layer has n_in (≈ 2) inputs, so it is elementwise rather than a GEMM: its input
//! jets are constants (∂x̂_i/∂x_i = 2/(hi_i - lo_i), second derivatives 0). With Fourier
//! features the first layer reads the features' jets instead (sin of a fixed elementwise
//! layer), and is a GEMM like the others.
//!
//! Connections between hidden layers ([`Connections`]) change what a layer passes on: its
//! activation (plain), plus its input (residual), or the activation's gate between the two
//! encoders (modified). Both are linear or bilinear in the jets, so their jet rules and
//! adjoints are exact and cheap (`gate.rs`); the activation's own adjoint still reads the
//! activation's stored jets, which are kept apart from the layer's output.
//!
//! Threads: the batch is split into one range of points per thread (the `Par` of the
//! [`Workspace`]), each range into chunks; every GEMM is a sequential faer GEMM on one chunk,
//! so its output is still in cache for the activation loop (a fused GEMM + elementwise
//! pipeline), and threads only meet to sum their gradient accumulators. Results are
//! deterministic for a given thread count and chunk size.
//!
//! The network lives in five files: this one (configuration checks, initialisation, the
//! parameters and the public forward/backward), `pass.rs` (a batch split over threads, each
//! range into chunks), `chunk.rs` (one chunk through every layer, forward and adjoint: the
//! GEMMs and the activation jets on the stored blocks), `kernels.rs` (the elementwise
//! loops of the first layer and the input map) and `gate.rs` (the connections' jet rules).

mod chunk;
mod gate;
mod kernels;
mod pass;

use super::Float;
use super::bf16::LowPrecision;
use super::workspace::Workspace;
use crate::compile::{Connections, Features, JetSet, NetConfig};
use crate::expr::Deriv;
use faer::MatRef;

/// Where one affine layer's parameters sit in the flat parameter vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayerShape {
    /// Inputs of the layer.
    pub fan_in: usize,
    /// Outputs (units) of the layer.
    pub fan_out: usize,
    /// Offset of W (fan_out × fan_in, column-major: W[o, i] at `weight + i·fan_out + o`).
    pub weight: usize,
    /// Offset of b (fan_out entries), right after W.
    pub bias: usize,
}

/// An error a caller can cause: a bad configuration or mismatched buffers.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NetError {
    /// No inputs, outputs or hidden layers, or a layer of width 0.
    #[error(
        "network shape {0}: needs n_in ≥ 1, n_out ≥ 1 and at least one hidden layer, all widths ≥ 1"
    )]
    BadShape(String),
    /// Input bounds of the wrong count or not finite with lo < hi.
    #[error("input {index}: bounds [{lo}, {hi}] must be finite with lo < hi")]
    BadBounds {
        /// Input index.
        index: usize,
        /// Lower bound (NaN if missing).
        lo: f64,
        /// Upper bound (NaN if missing).
        hi: f64,
    },
    /// Wrong number of input columns.
    #[error("expected {expected} input columns, got {got}")]
    InputCount {
        /// n_in.
        expected: usize,
        /// Columns given.
        got: usize,
    },
    /// Input columns of different lengths.
    #[error("input column {index} has {got} points, column 0 has {expected}")]
    InputLen {
        /// Column index.
        index: usize,
        /// Length of column 0.
        expected: usize,
        /// Length of this column.
        got: usize,
    },
    /// A jet component differentiates by an input the network does not have.
    #[error("jet component {comp} refers to input {input}, but the network has {n_in} inputs")]
    JetInput {
        /// The component.
        comp: Deriv,
        /// Its largest input index.
        input: usize,
        /// n_in.
        n_in: usize,
    },
    /// A parameter or gradient slice of the wrong length.
    #[error("{what} has {got} entries, the network has {expected} parameters")]
    ParamLen {
        /// "parameter slice" or "gradient".
        what: &'static str,
        /// n_params.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An output adjoint whose shape differs from the forward output.
    #[error(
        "output adjoint is {rows}×{cols}, the forward output was {expected_rows}×{expected_cols}"
    )]
    AdjointShape {
        /// Rows given.
        rows: usize,
        /// Columns given.
        cols: usize,
        /// Rows of the forward output.
        expected_rows: usize,
        /// Columns of the forward output.
        expected_cols: usize,
    },
    /// Backward on a workspace that holds no forward pass of this network.
    #[error("backward needs a forward pass of the same network on this workspace first")]
    NoForward,
}

/// A multilayer perceptron over float type `F`, with its parameters in one flat vector.
///
/// Parameter layout: the layers in order (hidden layers, the output layer, then the encoders
/// of modified connections), each as its weight matrix W (fan_out × fan_in, column-major)
/// followed by its bias b (see [`Net::layers`]); then the fixed Fourier matrix, if any,
/// whose gradient is always 0.
#[derive(Clone, Debug)]
pub struct Net<F: Float = f32> {
    config: NetConfig,
    layers: Vec<LayerShape>,
    params: Vec<F>,
    /// Input map x̂ = (x - lo)·scale - 1.
    lo: Vec<F>,
    scale: Vec<F>,
    /// Offset of the Fourier matrix B (count × n_in, column-major) in `params`, and the
    /// features' phases: 0 for the sines, π/2 for the cosines (sin(z + π/2) = cos z).
    fourier: Option<(usize, Vec<F>)>,
    /// The operand precision of the hidden layers' GEMMs, if below the float type's.
    low_precision: Option<LowPrecision>,
    /// The parameters' version: new whenever they may have changed, so packed copies of
    /// the weights (the AMX path's) are made once per version.
    stamp: u64,
}

/// A version no parameters had before (see [`Net`]'s `stamp`).
fn new_stamp() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// Whether a pass does all its work or only its GEMMs (for the GEMM floor; with few outputs
/// the output layer's input adjoint, axpys in place of a GEMM, runs in both).
///
/// The floor runs the very passes the step runs, with this flag, rather than a copy of their
/// GEMM schedule: a copy would drift from the step it is the floor of, and the flag is read
/// once per chunk and layer, not per element (`talus bench` measured no difference).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    Full,
    GemmOnly,
}

/// Why `config` cannot be built: a shape without layers, connections between layers of
/// different widths, no features, or an input box that is not a box.
fn check_config(config: &NetConfig) -> Result<(), NetError> {
    let c = config;
    let shape = || format!("{} → {:?} → {}", c.n_in, c.hidden, c.n_out);
    if c.n_in == 0 || c.n_out == 0 || c.hidden.is_empty() || c.hidden.contains(&0) {
        return Err(NetError::BadShape(shape()));
    }
    if c.connections != Connections::Plain && c.hidden.iter().any(|&w| w != c.hidden[0]) {
        return Err(NetError::BadShape(format!(
            "{} with {} connections: the hidden layers must be of one width",
            shape(),
            c.connections.word()
        )));
    }
    if let Features::Fourier { count, scale } = c.features
        && (count == 0 || !(scale.is_finite() && scale > 0.0))
    {
        return Err(NetError::BadShape(format!(
            "{}: Fourier features need count ≥ 1 and a finite scale > 0, got {count} and {scale}",
            shape()
        )));
    }
    for i in 0..c.n_in.max(c.input_lo.len()).max(c.input_hi.len()) {
        let lo = c.input_lo.get(i).copied().unwrap_or(f64::NAN);
        let hi = c.input_hi.get(i).copied().unwrap_or(f64::NAN);
        let ok = i < c.n_in && lo.is_finite() && hi.is_finite() && lo < hi;
        if !ok {
            return Err(NetError::BadBounds { index: i, lo, hi });
        }
    }
    Ok(())
}

/// SplitMix64 (Steele, Lea, Flood 2014): the whole generator is these few lines, so the
/// initial weights are the same on every platform and every version of every dependency.
struct SplitMix64(u64);
impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform on [0, 1) with 53 random bits.
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller, one of the pair; 1 - u keeps the logarithm finite).
    fn next_normal(&mut self) -> f64 {
        let (u1, u2) = (self.next_f64(), self.next_f64());
        (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl<F: Float> Net<F> {
    /// Builds the network with Xavier-uniform weights and zero biases.
    ///
    /// Weights are drawn in parameter order (layer by layer, W column-major; the hidden
    /// layers, the output layer, then the encoders) as a·(2u - 1), a = √(6 / (fan_in +
    /// fan_out)), u uniform on [0, 1) from SplitMix64 seeded with `seed` (53-bit doubles, then
    /// rounded to `F`); so nets of either float type built from one seed hold the same weights
    /// up to rounding. The Fourier matrix B comes last, N(0, scale²) by Box–Muller from the
    /// same stream.
    pub fn new(config: NetConfig, seed: u64) -> Result<Self, NetError> {
        check_config(&config)?;
        let dims = config.dims();
        let width = config.hidden[0];
        let shapes = dims.windows(2).map(|w| (w[0], w[1]));
        let encoders = std::iter::repeat_n((config.embedded(), width), config.n_encoders());
        let mut layers = Vec::with_capacity(dims.len() + 1);
        let mut off = 0;
        for (fan_in, fan_out) in shapes.chain(encoders) {
            layers.push(LayerShape {
                fan_in,
                fan_out,
                weight: off,
                bias: off + fan_in * fan_out,
            });
            off += (fan_in + 1) * fan_out;
        }
        let mut rng = SplitMix64(seed);
        let mut params = vec![<F as Float>::zero(); off + config.n_fixed()];
        for l in &layers {
            let a = (6.0 / (l.fan_in + l.fan_out) as f64).sqrt();
            for p in &mut params[l.weight..l.bias] {
                *p = F::from_f64(a * (2.0 * rng.next_f64() - 1.0));
            }
        }
        let fourier = match config.features {
            Features::Plain => None,
            Features::Fourier { count, scale } => {
                for p in &mut params[off..] {
                    *p = F::from_f64(scale * rng.next_normal());
                }
                let half_pi = F::from_f64(std::f64::consts::FRAC_PI_2);
                let phase = (0..2 * count)
                    .map(|u| {
                        if u < count {
                            <F as Float>::zero()
                        } else {
                            half_pi
                        }
                    })
                    .collect();
                Some((off, phase))
            }
        };
        let lo = config.input_lo.iter().map(|&v| F::from_f64(v)).collect();
        let scale = (config.input_lo.iter().zip(&config.input_hi))
            .map(|(&l, &h)| F::from_f64(2.0 / (h - l)))
            .collect();
        Ok(Net {
            config,
            layers,
            params,
            lo,
            scale,
            fourier,
            low_precision: None,
            stamp: new_stamp(),
        })
    }

    /// Runs the hidden layers' GEMMs with bfloat16 operands (`Some`, on the bfloat16 tier, where
    /// the CPU has them) or at the float type's own precision (`None`). Master weights,
    /// accumulations and everything else stay in the float type.
    pub fn set_low_precision(&mut self, mode: Option<LowPrecision>) {
        self.low_precision = mode;
    }

    /// The GEMM precision asked for (see [`Net::set_low_precision`]).
    pub fn low_precision(&self) -> Option<LowPrecision> {
        self.low_precision
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }

    /// Where each layer's W and b sit in [`Net::params`]: the hidden layers, the output
    /// layer, then the encoders U and V of modified connections.
    pub fn layers(&self) -> &[LayerShape] {
        &self.layers
    }

    /// Index in [`Net::layers`] of encoder `e` (0: U, 1: V) of modified connections.
    fn encoder(&self, e: usize) -> usize {
        self.config.hidden.len() + 1 + e
    }

    /// The fixed Fourier matrix B (count × n_in, column-major), if the net has features.
    fn fourier_matrix(&self) -> Option<&[F]> {
        let (off, _) = self.fourier.as_ref()?;
        Some(&self.params[*off..])
    }

    /// All parameters (layout in [`Net::layers`]).
    pub fn params(&self) -> &[F] {
        &self.params
    }

    /// All parameters, mutable (for optimisers).
    pub fn params_mut(&mut self) -> &mut [F] {
        self.stamp = new_stamp();
        &mut self.params
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// Overwrites all parameters from a slice of length [`Net::n_params`].
    pub fn set_params(&mut self, p: &[F]) -> Result<(), NetError> {
        if p.len() != self.params.len() {
            return Err(NetError::ParamLen {
                what: "parameter slice",
                expected: self.params.len(),
                got: p.len(),
            });
        }
        self.stamp = new_stamp();
        self.params.copy_from_slice(p);
        Ok(())
    }

    /// The same network over another float type (parameters rounded or widened).
    pub fn cast<G: Float>(&self) -> Net<G> {
        let conv = |v: &[F]| {
            v.iter()
                .map(|x| G::from_f64(x.to_f64()))
                .collect::<Vec<G>>()
        };
        Net {
            config: self.config.clone(),
            layers: self.layers.clone(),
            params: conv(&self.params),
            lo: conv(&self.lo),
            scale: conv(&self.scale),
            fourier: (self.fourier.as_ref()).map(|(off, phase)| (*off, conv(phase))),
            low_precision: self.low_precision,
            stamp: new_stamp(),
        }
    }

    fn weight(&self, l: usize) -> MatRef<'_, F> {
        let s = self.layers[l];
        MatRef::from_column_major_slice(&self.params[s.weight..s.bias], s.fan_out, s.fan_in)
    }

    fn bias(&self, l: usize) -> &[F] {
        let s = self.layers[l];
        &self.params[s.bias..s.bias + s.fan_out]
    }

    /// Evaluates the jets `jets` of every output at the N points `inputs` (one slice of N
    /// physical coordinates per input) and returns them as a (K·N) × n_out column-major
    /// matrix: output j's component k (in `jets` order) is rows [k·N, (k+1)·N) of column j.
    /// Stores in `ws` what [`Net::backward`] needs.
    pub fn forward<'w>(
        &self,
        ws: &'w mut Workspace<F>,
        inputs: &[&[F]],
        jets: &JetSet,
    ) -> Result<MatRef<'w, F>, NetError> {
        self.run_forward(ws, inputs, jets, Mode::Full)?;
        Ok(ws.output())
    }

    /// Given the adjoint (∂L/∂output) of the last forward output on `ws` (same shape, any
    /// strides), ADDS ∂L/∂parameters to `grad` (layout of [`Net::params`]), so several batches
    /// accumulate into one gradient. The parameters must not have changed since that forward.
    pub fn backward(
        &self,
        ws: &mut Workspace<F>,
        adjoint: MatRef<'_, F>,
        grad: &mut [F],
    ) -> Result<(), NetError> {
        self.run_backward(ws, adjoint, grad, Mode::Full)
    }
}
