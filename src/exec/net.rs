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
//! jets are constants (∂x̂_i/∂x_i = 2/(hi_i - lo_i), second derivatives 0).
//!
//! Threads: the batch is split into one range of points per thread (the `Par` of the
//! [`Workspace`]), each range into chunks; every GEMM is a sequential faer GEMM on one chunk,
//! so its output is still in cache for the activation loop (a fused GEMM + elementwise
//! pipeline), and threads only meet to sum their gradient accumulators. Results are
//! deterministic for a given thread count and chunk size.
//!
//! Size: ~1,000 lines, one concept: the network's forward jets and their adjoint share the
//! stored activation blocks and their layout (`block`), which a split would have to expose
//! across files; the activation kernels already live in `activation.rs`.

use super::Float;
use super::activation;
use super::flush::FlushNegligible;
use super::jets::JetPlan;
use super::simd::{Kernel, run_best};
use super::workspace::{Sizes, ThreadState, Workspace, chunks};
use crate::compile::{JetSet, NetConfig};
use crate::expr::Deriv;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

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
/// Parameter layout: the layers in order (hidden layers, then the output layer), each as its
/// weight matrix W (fan_out × fan_in, column-major) followed by its bias b (see
/// [`Net::layers`]).
#[derive(Clone, Debug)]
pub struct Net<F: Float = f32> {
    config: NetConfig,
    /// `config.dims()`, kept so passes do not allocate it.
    dims: Vec<usize>,
    layers: Vec<LayerShape>,
    params: Vec<F>,
    /// Input map x̂ = (x - lo)·scale - 1.
    lo: Vec<F>,
    scale: Vec<F>,
}

/// Whether a pass does all its work or only its GEMMs (for the GEMM floor; with few outputs
/// the output layer's input adjoint, axpys in place of a GEMM, runs in both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    Full,
    GemmOnly,
}

/// Why `config` cannot be built: a shape without layers or an input box that is not a box.
fn check_config(config: &NetConfig) -> Result<(), NetError> {
    let c = config;
    if c.n_in == 0 || c.n_out == 0 || c.hidden.is_empty() || c.hidden.contains(&0) {
        return Err(NetError::BadShape(format!(
            "{} → {:?} → {}",
            c.n_in, c.hidden, c.n_out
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
}

impl<F: Float> Net<F> {
    /// Builds the network with Xavier-uniform weights and zero biases.
    ///
    /// Weights are drawn in parameter order (layer by layer, W column-major) as
    /// a·(2u - 1), a = √(6 / (fan_in + fan_out)), u uniform on [0, 1) from SplitMix64 seeded
    /// with `seed` (53-bit doubles, then rounded to `F`); so nets of either float type built
    /// from one seed hold the same weights up to rounding.
    pub fn new(config: NetConfig, seed: u64) -> Result<Self, NetError> {
        check_config(&config)?;
        let dims = config.dims();
        let mut layers = Vec::with_capacity(dims.len() - 1);
        let mut off = 0;
        for w in dims.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            layers.push(LayerShape {
                fan_in,
                fan_out,
                weight: off,
                bias: off + fan_in * fan_out,
            });
            off += (fan_in + 1) * fan_out;
        }
        let mut rng = SplitMix64(seed);
        let mut params = vec![<F as Float>::zero(); off];
        for l in &layers {
            let a = (6.0 / (l.fan_in + l.fan_out) as f64).sqrt();
            for p in &mut params[l.weight..l.bias] {
                *p = F::from_f64(a * (2.0 * rng.next_f64() - 1.0));
            }
        }
        let lo = config.input_lo.iter().map(|&v| F::from_f64(v)).collect();
        let scale = (config.input_lo.iter().zip(&config.input_hi))
            .map(|(&l, &h)| F::from_f64(2.0 / (h - l)))
            .collect();
        Ok(Net {
            config,
            dims,
            layers,
            params,
            lo,
            scale,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }

    /// Where each layer's W and b sit in [`Net::params`].
    pub fn layers(&self) -> &[LayerShape] {
        &self.layers
    }

    /// All parameters (layout in [`Net::layers`]).
    pub fn params(&self) -> &[F] {
        &self.params
    }

    /// All parameters, mutable (for optimisers).
    pub fn params_mut(&mut self) -> &mut [F] {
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
            dims: self.dims.clone(),
            layers: self.layers.clone(),
            params: conv(&self.params),
            lo: conv(&self.lo),
            scale: conv(&self.scale),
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

    pub(crate) fn run_forward(
        &self,
        ws: &mut Workspace<F>,
        inputs: &[&[F]],
        jets: &JetSet,
        mode: Mode,
    ) -> Result<(), NetError> {
        let n_in = self.config.n_in;
        if inputs.len() != n_in {
            return Err(NetError::InputCount {
                expected: n_in,
                got: inputs.len(),
            });
        }
        let n = inputs[0].len();
        if let Some((index, c)) = inputs.iter().enumerate().find(|(_, c)| c.len() != n) {
            return Err(NetError::InputLen {
                index,
                expected: n,
                got: c.len(),
            });
        }
        for &comp in jets.comps() {
            if let Some(input) = comp.max_index().filter(|&i| i >= n_in) {
                return Err(NetError::JetInput { comp, input, n_in });
            }
        }
        if ws.jets.as_ref() != Some(jets) {
            ws.plan = Some(JetPlan::new(jets));
            ws.jets = Some(jets.clone());
        }
        let (k, requested) = {
            let plan = ws.plan.as_ref().expect("set above");
            (plan.len(), plan.n_requested)
        };
        let chunk = ws.chunk_rows.div_ceil(k).max(1);
        let threads = ws.par.degree().max(1).min(n.div_ceil(chunk).max(1));
        let sizes = Sizes {
            n,
            comps: k,
            requested,
            n_params: self.params.len(),
            threads,
            chunk,
            store_z: self.config.activation.needs_z(),
        };
        ws.prepare(sizes, &self.dims);
        let plan = ws.plan.as_ref().expect("prepared");
        for_each_thread(&mut ws.threads, |ts| {
            self.forward_thread(ts, plan, inputs, chunk, mode)
        });
        if mode == Mode::Full {
            let req = plan.n_requested;
            for o in 0..self.config.n_out {
                for kk in 0..req {
                    for ts in &ws.threads {
                        let dst = o * req * n + kk * n + ts.p0;
                        let src = (o * req + kk) * ts.np;
                        ws.out[dst..dst + ts.np].copy_from_slice(&ts.out[src..src + ts.np]);
                    }
                }
            }
        }
        ws.ready = true;
        Ok(())
    }

    fn forward_thread(
        &self,
        ts: &mut ThreadState<F>,
        plan: &JetPlan,
        inputs: &[&[F]],
        chunk: usize,
        mode: Mode,
    ) {
        let ThreadState {
            p0,
            np,
            xhat,
            z,
            a,
            out,
            zs,
            o,
            s,
            ..
        } = ts;
        let (p0, np) = (*p0, *np);
        if mode == Mode::Full {
            self.normalise(inputs, p0, np, xhat);
        }
        for (start, len) in chunks(np, chunk) {
            let c = ChunkBuffers {
                z: &mut z[..],
                a: &mut a[..],
                zs: &mut zs[..],
                o: &mut o[..],
                s: &mut s[..],
            };
            self.chunk_forward(plan, xhat, np, start, len, c, mode);
            if mode == Mode::Full {
                let rows = plan.len() * len;
                let req = plan.n_requested;
                for j in 0..self.config.n_out {
                    let col = &o[j * rows..(j + 1) * rows];
                    for kk in 0..req {
                        let dst = &mut out[(j * req + kk) * np + start..][..len];
                        dst.copy_from_slice(&col[kk * len..(kk + 1) * len]);
                    }
                }
            }
        }
    }

    /// x̂ = (x - lo)·scale - 1 for points [p0, p0 + np) of `inputs`, input i at
    /// `xhat[i·np..(i+1)·np]`.
    pub(crate) fn normalise(&self, inputs: &[&[F]], p0: usize, np: usize, xhat: &mut [F]) {
        for (i, x) in inputs.iter().enumerate() {
            run_best(Normalise {
                x: &x[p0..p0 + np],
                lo: self.lo[i],
                scale: self.scale[i],
                out: &mut xhat[i * np..(i + 1) * np],
            });
        }
    }

    /// Forward through every layer for one chunk: the `len` points from `start` of a range
    /// whose normalised inputs are `xhat` (input i at [i·np, (i+1)·np)). Layer h's
    /// activation jets are written to `c.a[h]` at offset K·start·(w + 1), as a (K·len) ×
    /// (w + 1) column-major block whose last column is 1 on the value rows and 0 elsewhere:
    /// the next layer's bias is applied to the value rows only, so with that column its
    /// weight and bias gradients are one GEMM, [W̄ | b̄] += z̄ᵀ·[A | 1]. Its pre-activation jets
    /// go to `c.z[h]` at offset K·start·w when the activation's adjoint needs them, else to
    /// scratch; the output jets, bias included, to `c.o` ((K·len) × n_out, column-major).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn chunk_forward(
        &self,
        plan: &JetPlan,
        xhat: &[F],
        np: usize,
        start: usize,
        len: usize,
        c: ChunkBuffers<'_, F>,
        mode: Mode,
    ) {
        let ChunkBuffers { z, a, zs, o, s } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.layers.len() - 1;
        let act = self.config.activation;
        for h in 0..n_hidden {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let range = block(k, start, len, w);
            let zh = if z[h].is_empty() {
                &mut zs[..rows * w]
            } else {
                &mut z[h][range.clone()]
            };
            if h == 0 {
                if full {
                    run_best(FirstLayer {
                        plan,
                        len,
                        w: &self.params[lay.weight..lay.bias],
                        scale: &self.scale,
                        xhat,
                        np,
                        start,
                        z: zh,
                    });
                }
            } else {
                let ap = &a[h - 1][block(k, start, len, wi + 1)];
                gemm(
                    MatMut::from_column_major_slice_mut(zh, rows, w),
                    Accum::Replace,
                    MatRef::from_column_major_slice(&ap[..rows * wi], rows, wi),
                    self.weight(h).transpose(),
                );
            }
            let (ah, ones) = a[h][block(k, start, len, w + 1)].split_at_mut(rows * w);
            if full {
                activation::forward_chunk(act, plan, len, self.bias(h), zh, ah, s);
                let (value, tangents) = ones.split_at_mut(len);
                value.fill(<F as Float>::one());
                tangents.fill(<F as Float>::zero());
            }
        }
        let l = n_hidden;
        let (wi, n_out) = (self.layers[l].fan_in, self.layers[l].fan_out);
        let ap = &a[l - 1][block(k, start, len, wi + 1)];
        let oc = &mut o[..rows * n_out];
        gemm(
            MatMut::from_column_major_slice_mut(oc, rows, n_out),
            Accum::Replace,
            MatRef::from_column_major_slice(&ap[..rows * wi], rows, wi),
            self.weight(l).transpose(),
        );
        if full {
            for (j, &b) in self.bias(l).iter().enumerate() {
                oc[j * rows..j * rows + len]
                    .iter_mut()
                    .for_each(|v| *v += b);
            }
        }
    }

    pub(crate) fn run_backward(
        &self,
        ws: &mut Workspace<F>,
        adjoint: MatRef<'_, F>,
        grad: &mut [F],
        mode: Mode,
    ) -> Result<(), NetError> {
        let shape = match (&ws.shape, ws.ready) {
            (Some(s), true)
                if s.dims == self.dims && s.sizes.store_z == self.config.activation.needs_z() =>
            {
                s.sizes
            }
            _ => return Err(NetError::NoForward),
        };
        if grad.len() != self.params.len() {
            return Err(NetError::ParamLen {
                what: "gradient",
                expected: self.params.len(),
                got: grad.len(),
            });
        }
        let (er, ec) = (shape.requested * shape.n, self.config.n_out);
        if adjoint.nrows() != er || adjoint.ncols() != ec {
            return Err(NetError::AdjointShape {
                rows: adjoint.nrows(),
                cols: adjoint.ncols(),
                expected_rows: er,
                expected_cols: ec,
            });
        }
        let plan = ws.plan.as_ref().expect("prepared");
        for_each_thread(&mut ws.threads, |ts| {
            self.backward_thread(ts, plan, adjoint, shape.n, shape.chunk, mode)
        });
        // Sum the batch's gradient first, then add it, so `grad` gets exactly + ∂L/∂θ.
        let (first, rest) = ws.threads.split_first_mut().expect("at least one thread");
        for ts in rest {
            for (g, t) in first.grad.iter_mut().zip(&ts.grad) {
                *g += *t;
            }
        }
        for (g, t) in grad.iter_mut().zip(&first.grad) {
            *g += *t;
        }
        Ok(())
    }

    fn backward_thread(
        &self,
        ts: &mut ThreadState<F>,
        plan: &JetPlan,
        adjoint: MatRef<'_, F>,
        n: usize,
        chunk: usize,
        mode: Mode,
    ) {
        let ThreadState {
            p0,
            np,
            xhat,
            z,
            a,
            g1,
            g2,
            o,
            s,
            grad,
            ..
        } = ts;
        let (p0, np) = (*p0, *np);
        let k = plan.len();
        let req = plan.n_requested;
        grad.fill(<F as Float>::zero());
        for (start, len) in chunks(np, chunk) {
            let rows = k * len;
            if mode == Mode::Full {
                for j in 0..self.config.n_out {
                    let src = adjoint.col(j);
                    for kk in 0..k {
                        let dst = &mut o[j * rows + kk * len..][..len];
                        if kk >= req {
                            dst.fill(<F as Float>::zero());
                            continue;
                        }
                        let r0 = kk * n + p0 + start;
                        match src.try_as_col_major() {
                            Some(c) => dst.copy_from_slice(&c.as_slice()[r0..r0 + len]),
                            None => dst
                                .iter_mut()
                                .enumerate()
                                .for_each(|(q, v)| *v = src[r0 + q]),
                        }
                    }
                }
            }
            let c = AdjointBuffers {
                z: &z[..],
                a: &a[..],
                o: &mut o[..],
                g1: &mut g1[..],
                g2: &mut g2[..],
                s: &mut s[..],
            };
            self.chunk_backward(plan, xhat, np, start, len, c, grad, mode);
        }
    }

    /// Adjoint of [`Net::chunk_forward`] for the same chunk: `c.o` holds the output adjoint
    /// ((K·len) × n_out, column-major; components a loss does not read are 0), `c.z`/`c.a`
    /// what forward stored; ADDS the chunk's ∂L/∂parameters to `grad`.
    ///
    /// Adjoint entries below [`negligible`](super::flush::negligible) are set to 0 before they enter a GEMM (the output
    /// adjoint here, each layer's z̄ in [`activation::backward_chunk`]). They arise where a
    /// loss reads a vanishing field (softplus of a very negative output: h ≈ 0 on dry ground,
    /// or everywhere after a collapse) and shrink from layer to layer into subnormals, which
    /// take x86's slow microcode path in every GEMM they touch: a collapsed paper run slowed
    /// from 0.1 s to 1-7 s per step.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn chunk_backward(
        &self,
        plan: &JetPlan,
        xhat: &[F],
        np: usize,
        start: usize,
        len: usize,
        c: AdjointBuffers<'_, F>,
        grad: &mut [F],
        mode: Mode,
    ) {
        let AdjointBuffers { z, a, o, g1, g2, s } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.layers.len() - 1;
        let act = self.config.activation;
        let l = n_hidden;
        let lay = self.layers[l];
        let (wi, n_out) = (lay.fan_in, lay.fan_out);
        if full {
            run_best(FlushNegligible {
                x: &mut o[..rows * n_out],
            });
        }
        let oc = &o[..rows * n_out];
        // [W̄ | b̄] += z̄ᵀ·[A | 1] (the stored activations carry the ones column; in GEMM-only
        // mode it is never written, and what this adds is not read).
        let ap = &a[l - 1][block(k, start, len, wi + 1)];
        let om = MatRef::from_column_major_slice(oc, rows, n_out);
        let am = MatRef::from_column_major_slice(ap, rows, wi + 1);
        let mut gwm = MatMut::from_column_major_slice_mut(
            &mut grad[lay.weight..lay.bias + n_out],
            n_out,
            wi + 1,
        );
        if n_out <= FEW_OUTPUTS {
            // With few rows: one GEMV per output is faster than faer's GEMM of that shape
            // (measured, 384 rows, 2 × 32: 1.9 µs for the two GEMVs vs 5.5 µs).
            for j in 0..n_out {
                gemm(
                    gwm.as_mut().row_mut(j).transpose_mut().as_mat_mut(),
                    Accum::Add,
                    am.transpose(),
                    om.col(j).as_mat(),
                );
            }
        } else {
            gemm(gwm, Accum::Add, om.transpose(), am);
        }
        if n_out <= FEW_OUTPUTS {
            // Ā = z̄·W with an inner dimension of a few outputs: a rank-few update, faster
            // as axpys than through faer (1.8 µs per 384-row chunk of the smoke net).
            run_best(FewOutputsAdjoint {
                o: oc,
                w: &self.params[lay.weight..lay.bias],
                n_out,
                out: &mut g1[..rows * wi],
            });
        } else {
            gemm(
                MatMut::from_column_major_slice_mut(&mut g1[..rows * wi], rows, wi),
                Accum::Replace,
                om,
                self.weight(l),
            );
        }
        let (mut cur, mut other) = (g1, g2);
        for h in (0..n_hidden).rev() {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let range = block(k, start, len, w);
            let g = &mut cur[..rows * w];
            if full {
                activation::backward_chunk(
                    act,
                    plan,
                    len,
                    z[h].get(range.clone()).unwrap_or(&[]),
                    &a[h][block(k, start, len, w + 1)][..rows * w],
                    g,
                    s,
                );
            }
            if h == 0 {
                if full {
                    // [W̄ | b̄] += z̄ᵀ · J, with J the chunk's input jets and a column of
                    // ones for the bias (built in the adjoint buffer no longer needed): one
                    // GEMM instead of a reduction per unit and input.
                    let n_in = self.config.n_in;
                    let jm = &mut other[..rows * (n_in + 1)];
                    run_best(InputJets {
                        plan,
                        len,
                        scale: &self.scale,
                        xhat,
                        np,
                        start,
                        out: &mut *jm,
                    });
                    gemm(
                        MatMut::from_column_major_slice_mut(
                            &mut grad[lay.weight..lay.bias + w],
                            w,
                            n_in + 1,
                        ),
                        Accum::Add,
                        MatRef::from_column_major_slice(&*g, rows, w).transpose(),
                        MatRef::from_column_major_slice(&*jm, rows, n_in + 1),
                    );
                }
                break;
            }
            let ap = &a[h - 1][block(k, start, len, wi + 1)];
            let gm = MatRef::from_column_major_slice(&*g, rows, w);
            // [W̄ | b̄] += z̄ᵀ·[A | 1], as for the output layer.
            gemm(
                MatMut::from_column_major_slice_mut(&mut grad[lay.weight..lay.bias + w], w, wi + 1),
                Accum::Add,
                gm.transpose(),
                MatRef::from_column_major_slice(ap, rows, wi + 1),
            );
            gemm(
                MatMut::from_column_major_slice_mut(&mut other[..rows * wi], rows, wi),
                Accum::Replace,
                gm,
                self.weight(h),
            );
            std::mem::swap(&mut cur, &mut other);
        }
    }
}

/// What [`Net::chunk_forward`] writes: per hidden layer the stored pre-activation jets (empty
/// when not needed) and activation jets, pre-activation scratch, the output chunk, and the
/// activation kernels' scratch.
pub(crate) struct ChunkBuffers<'a, F> {
    pub z: &'a mut [Vec<F>],
    pub a: &'a mut [Vec<F>],
    pub zs: &'a mut [F],
    pub o: &'a mut [F],
    pub s: &'a mut [F],
}

/// What [`Net::chunk_backward`] reads and uses: forward's stored jets, the output adjoint
/// (its negligible entries are zeroed in place), two adjoint buffers and the activation
/// kernels' scratch.
pub(crate) struct AdjointBuffers<'a, F> {
    pub z: &'a [Vec<F>],
    pub a: &'a [Vec<F>],
    pub o: &'a mut [F],
    pub g1: &'a mut [F],
    pub g2: &'a mut [F],
    pub s: &'a mut [F],
}

/// Where a chunk's block of a layer's stored jets lies: `len` points from `start`, K jet
/// components, `cols` columns, stored chunk after chunk ((K·len) × cols column-major each).
fn block(k: usize, start: usize, len: usize, cols: usize) -> std::ops::Range<usize> {
    k * start * cols..k * (start + len) * cols
}

/// Runs `f` on every thread's state: inline for one, on the rayon pool for more.
fn for_each_thread<F: Float>(
    threads: &mut [ThreadState<F>],
    f: impl Fn(&mut ThreadState<F>) + Sync + Send,
) {
    if let [one] = threads {
        f(one);
    } else {
        use rayon::prelude::*;
        threads.par_iter_mut().for_each(f);
    }
}

/// x̂ = (x - lo)·scale - 1.
struct Normalise<'a, F> {
    x: &'a [F],
    lo: F,
    scale: F,
    out: &'a mut [F],
}
impl<F: Float> Kernel for Normalise<'_, F> {
    #[inline(always)]
    fn run(self) {
        for (o, &x) in self.out.iter_mut().zip(self.x) {
            *o = (x - self.lo) * self.scale - <F as Float>::one();
        }
    }
}

/// Pre-activation jets of the first layer for one chunk: z = W x̂ (bias is added by the
/// activation kernel), z_i = W[:, i]·scale_i (constant), z_ij = 0.
struct FirstLayer<'a, F> {
    plan: &'a JetPlan,
    len: usize,
    /// W, units × n_in column-major.
    w: &'a [F],
    scale: &'a [F],
    xhat: &'a [F],
    np: usize,
    start: usize,
    z: &'a mut [F],
}
impl<F: Float> Kernel for FirstLayer<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let n_in = self.scale.len();
        let units = self.w.len() / n_in;
        let x = |i: usize| &self.xhat[i * self.np + self.start..][..len];
        for u in 0..units {
            let col = &mut self.z[u * rows..(u + 1) * rows];
            let zv = &mut col[..len];
            let w0 = self.w[u];
            for (v, &x0) in zv.iter_mut().zip(x(0)) {
                *v = w0 * x0;
            }
            for i in 1..n_in {
                let wu = self.w[i * units + u];
                for (v, &xi) in zv.iter_mut().zip(x(i)) {
                    *v += wu * xi;
                }
            }
            for &(kk, i) in &self.plan.first {
                col[kk * len..(kk + 1) * len].fill(self.w[i * units + u] * self.scale[i]);
            }
            for &(kk, _, _) in &self.plan.second {
                col[kk * len..(kk + 1) * len].fill(<F as Float>::zero());
            }
        }
    }
}

/// The first layer's input jets of a chunk as a (K·len) × (n_in + 1) column-major matrix:
/// column i holds input i's normalised value on the value rows, its derivative (the
/// normalisation's scale) on the rows of ∂/∂input i, and 0 on every other row (the
/// normalised inputs are linear in the coordinates, so their second derivatives vanish);
/// the last column is 1 on the value rows (the bias) and 0 elsewhere.
struct InputJets<'a, F> {
    plan: &'a JetPlan,
    len: usize,
    scale: &'a [F],
    xhat: &'a [F],
    np: usize,
    start: usize,
    out: &'a mut [F],
}
impl<F: Float> Kernel for InputJets<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let n_in = self.scale.len();
        let zero = <F as Float>::zero();
        for (i, col) in self.out.chunks_exact_mut(rows).take(n_in + 1).enumerate() {
            let (value, tangents) = col.split_at_mut(len);
            if i < n_in {
                value.copy_from_slice(&self.xhat[i * self.np + self.start..][..len]);
            } else {
                value.fill(<F as Float>::one());
            }
            tangents.fill(zero);
            for &(kk, ii) in &self.plan.first {
                if ii == i {
                    col[kk * len..(kk + 1) * len].fill(self.scale[i]);
                }
            }
        }
    }
}

/// `out = o · W` for an output layer with few outputs: o is (rows × n_out), W (n_out ×
/// fan_in), both column-major; out is (rows × fan_in).
struct FewOutputsAdjoint<'a, F> {
    o: &'a [F],
    w: &'a [F],
    n_out: usize,
    out: &'a mut [F],
}
impl<F: Float> Kernel for FewOutputsAdjoint<'_, F> {
    #[inline(always)]
    fn run(self) {
        let rows = self.o.len() / self.n_out;
        for (k, col) in self.out.chunks_exact_mut(rows).enumerate() {
            let w = &self.w[k * self.n_out..(k + 1) * self.n_out];
            let o0 = &self.o[..rows];
            for (d, &x) in col.iter_mut().zip(o0) {
                *d = x * w[0];
            }
            for (j, &wj) in w.iter().enumerate().skip(1) {
                let oj = &self.o[j * rows..(j + 1) * rows];
                for (d, &x) in col.iter_mut().zip(oj) {
                    *d += x * wj;
                }
            }
        }
    }
}

/// Output counts up to which the output layer's weight gradient runs as one GEMV per output
/// and its input adjoint as axpys ([`FewOutputsAdjoint`]).
const FEW_OUTPUTS: usize = 4;

/// `dst = lhs · rhs` or `dst += lhs · rhs`, sequential: every GEMM of the network runs on
/// one chunk inside one thread's share of the batch.
fn gemm<F: Float>(dst: MatMut<'_, F>, accum: Accum, lhs: MatRef<'_, F>, rhs: MatRef<'_, F>) {
    matmul(dst, accum, lhs, rhs, <F as Float>::one(), Par::Seq);
}
