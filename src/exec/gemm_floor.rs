//! The GEMM floor of one network forward + backward: the time and FLOPs of its matrix
//! products alone, the yardstick `talus bench` holds the whole pass against.
//!
//! [`GemmFloor`] runs exactly the GEMMs [`Net::forward`] + [`Net::backward`] perform, with
//! the same shapes, chunks, threads and buffers, by running the network's own passes with
//! everything but the GEMMs switched off. [`WholeLayerFloor`] runs the textbook alternative:
//! one faer GEMM per layer and role over all K·N stacked rows, with faer's own threading, as
//! an unfused implementation would call them. Both expose `run` (so a benchmark can
//! interleave them with the real pass on a noisy machine) and `median_seconds`.
//!
//! FLOPs count 2 per multiply-add. Per layer after the first, with R = K·N stacked rows
//! (K = propagated jet components): forward Z = A Wᵀ, backward W̄ += Z̄ᵀ A and Ā = Z̄ W, each
//! 2·R·fan_in·fan_out. The first layer (n_in inputs) is elementwise, not a GEMM, and is not
//! counted (the peer scripts' model counts it; it is 0.3 % of the paper's step).

use super::jets::JetPlan;
use super::net::{Mode, Net, NetError};
use super::{Float, Workspace};
use crate::compile::JetSet;
use crate::compile::NetConfig;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use std::time::Instant;

/// GEMM FLOPs of one forward + backward of `config` on `n` points with jet set `jets`.
pub fn gemm_flops(config: &NetConfig, n: usize, jets: &JetSet) -> f64 {
    let rows = (JetPlan::new(jets).len() * n) as f64;
    let dims = config.dims();
    dims.windows(2)
        .skip(1)
        .map(|w| 3.0 * 2.0 * rows * (w[0] * w[1]) as f64)
        .sum()
}

/// The GEMMs of one forward + backward of a network on a batch, run exactly as
/// [`Net::forward`] + [`Net::backward`] run them (same shapes, chunks, threads and buffers),
/// with everything else switched off.
pub struct GemmFloor<F: Float> {
    net: Net<F>,
    ws: Workspace<F>,
    jets: JetSet,
    cols: Vec<Vec<F>>,
    adj: Mat<F>,
    grad: Vec<F>,
}

impl<F: Float> GemmFloor<F> {
    /// Sets up a network `config` on `n` points with jet set `jets`, threads of `par`, chunks
    /// of `chunk_rows` stacked rows, and runs one full pass so the buffers hold realistic
    /// values.
    pub fn new(
        config: &NetConfig,
        n: usize,
        jets: &JetSet,
        par: Par,
        chunk_rows: usize,
    ) -> Result<Self, NetError> {
        let net = Net::<F>::new(config.clone(), 0)?;
        let cols: Vec<Vec<F>> = (0..config.n_in)
            .map(|i| {
                let (lo, hi) = (config.input_lo[i], config.input_hi[i]);
                (0..n)
                    .map(|p| F::from_f64(lo + (hi - lo) * ((p * (7 + i)) % 101) as f64 / 100.0))
                    .collect()
            })
            .collect();
        let adj = Mat::<F>::from_fn(jets.len() * n, config.n_out, |i, j| {
            F::from_f64(((i + 3 * j) % 17) as f64 / 17.0 - 0.5)
        });
        let mut me = GemmFloor {
            grad: vec![<F as Float>::zero(); net.n_params()],
            net,
            ws: Workspace::new(par).with_chunk_rows(chunk_rows),
            jets: jets.clone(),
            cols,
            adj,
        };
        me.pass(Mode::Full)?;
        Ok(me)
    }

    fn pass(&mut self, mode: Mode) -> Result<(), NetError> {
        let inputs: Vec<&[F]> = self.cols.iter().map(|c| c.as_slice()).collect();
        self.net
            .run_forward(&mut self.ws, &inputs, &self.jets, mode)?;
        self.net
            .run_backward(&mut self.ws, self.adj.as_ref(), &mut self.grad, mode)
    }

    /// Runs the floor's GEMMs at a low operand precision (or the float type's).
    pub fn set_low_precision(&mut self, mode: Option<super::bf16::LowPrecision>) {
        self.net.set_low_precision(mode);
    }

    /// One forward + backward, GEMMs only.
    pub fn run(&mut self) {
        self.pass(Mode::GemmOnly).expect("checked in new");
    }

    /// Median seconds of [`GemmFloor::run`] over `reps` runs (after one warm-up).
    pub fn median_seconds(&mut self, reps: usize) -> f64 {
        median(reps, || self.run())
    }
}

/// The textbook alternative to [`GemmFloor`]: one faer GEMM per layer and role over all K·N
/// stacked rows, with faer's own threading — the floor of an unfused implementation.
pub struct WholeLayerFloor<F: Float> {
    net: Net<F>,
    par: Par,
    /// `acts[l]`: layer l's input (rows × `dims[l]`); `zs[l]`: its output adjoint.
    acts: Vec<Mat<F>>,
    zs: Vec<Mat<F>>,
    grads: Vec<Mat<F>>,
}

impl<F: Float> WholeLayerFloor<F> {
    /// Sets up the matrices for a network `config` on `n` points with jet set `jets`.
    pub fn new(config: &NetConfig, n: usize, jets: &JetSet, par: Par) -> Result<Self, NetError> {
        let net = Net::<F>::new(config.clone(), 0)?;
        let rows = JetPlan::new(jets).len() * n;
        let dims = config.dims();
        let fill = |r: usize, c: usize| {
            Mat::<F>::from_fn(r, c, |i, j| {
                F::from_f64(((i * 5 + j) % 19) as f64 / 19.0 - 0.5)
            })
        };
        Ok(WholeLayerFloor {
            acts: dims.iter().map(|&d| fill(rows, d)).collect(),
            zs: dims.iter().map(|&d| fill(rows, d)).collect(),
            grads: dims.windows(2).map(|w| Mat::zeros(w[1], w[0])).collect(),
            net,
            par,
        })
    }

    /// One forward + backward, GEMMs only (layers after the first, as [`gemm_flops`] counts).
    pub fn run(&mut self) {
        let (net, par) = (&self.net, self.par);
        let weight = |l: usize| {
            let s = net.layers()[l];
            MatRef::from_column_major_slice(&net.params()[s.weight..s.bias], s.fan_out, s.fan_in)
        };
        let layers = 1..self.acts.len() - 1;
        let one = <F as Float>::one();
        for l in layers.clone() {
            let (z, a) = (&mut self.zs[l + 1], &self.acts[l]);
            matmul(
                z.as_mut(),
                Accum::Replace,
                a.as_ref(),
                weight(l).transpose(),
                one,
                par,
            );
        }
        for l in layers.rev() {
            let (gz, a) = (self.zs[l + 1].as_ref(), &self.acts[l]);
            matmul(
                self.grads[l].as_mut(),
                Accum::Add,
                gz.transpose(),
                a.as_ref(),
                one,
                par,
            );
            let (lo, hi) = self.zs.split_at_mut(l + 1);
            matmul(
                lo[l].as_mut(),
                Accum::Replace,
                hi[0].as_ref(),
                weight(l),
                one,
                par,
            );
        }
    }

    /// Median seconds of [`WholeLayerFloor::run`] over `reps` runs (after one warm-up).
    pub fn median_seconds(&mut self, reps: usize) -> f64 {
        median(reps, || self.run())
    }
}

/// Median seconds of the GEMMs alone of one forward + backward ([`GemmFloor`]).
pub fn gemm_floor<F: Float>(
    config: &NetConfig,
    n: usize,
    jets: &JetSet,
    par: Par,
    chunk_rows: usize,
    reps: usize,
) -> Result<f64, NetError> {
    Ok(GemmFloor::<F>::new(config, n, jets, par, chunk_rows)?.median_seconds(reps))
}

/// Median seconds of `f` over `reps` runs (at least one), after one warm-up run.
fn median(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}
