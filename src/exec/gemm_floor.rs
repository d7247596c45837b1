//! The GEMM floor of one network forward + backward: the time and FLOPs of its matrix
//! products alone, the yardstick `talus bench` holds the whole pass against.
//!
//! [`gemm_floor`] times exactly the GEMMs [`Net::forward`] + [`Net::backward`] perform, with
//! the same shapes, chunks, threads and buffers, by running the network's own passes with
//! everything but the GEMMs switched off. [`gemm_floor_whole_layer`] times the textbook
//! alternative: one faer GEMM per layer and role over all K·N stacked rows, with faer's own
//! threading, as an unfused implementation would call them.
//!
//! FLOPs count 2 per multiply-add. Per layer after the first, with R = K·N stacked rows
//! (K = propagated jet components): forward Z = A Wᵀ, backward W̄ += Z̄ᵀ A and Ā = Z̄ W, each
//! 2·R·fan_in·fan_out. The first layer (n_in inputs) is elementwise, not a GEMM, and is not
//! counted (the peer scripts' model counts it; it is 0.3 % of the paper's step).

use super::jets::{JetPlan, JetSet};
use super::net::{Mode, Net, NetConfig, NetError};
use super::{Float, Workspace};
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

/// Median seconds, over `reps` repetitions, of the GEMMs alone of one forward + backward of a
/// network `config` on `n` points with jet set `jets`, run exactly as the network runs them
/// (threads of `par`, chunks of `chunk_rows` stacked rows).
pub fn gemm_floor<F: Float>(
    config: &NetConfig,
    n: usize,
    jets: &JetSet,
    par: Par,
    chunk_rows: usize,
    reps: usize,
) -> Result<f64, NetError> {
    let net = Net::<F>::new(config.clone(), 0)?;
    let mut ws = Workspace::new(par).with_chunk_rows(chunk_rows);
    let cols: Vec<Vec<F>> = (0..config.n_in)
        .map(|i| {
            let (lo, hi) = (config.input_lo[i], config.input_hi[i]);
            (0..n)
                .map(|p| F::from_f64(lo + (hi - lo) * ((p * (7 + i)) % 101) as f64 / 100.0))
                .collect()
        })
        .collect();
    let inputs: Vec<&[F]> = cols.iter().map(|c| c.as_slice()).collect();
    let mut grad = vec![<F as Float>::zero(); net.n_params()];
    let adj = Mat::<F>::from_fn(jets.len() * n, config.n_out, |i, j| {
        F::from_f64(((i + 3 * j) % 17) as f64 / 17.0 - 0.5)
    });
    // One full pass first, so the buffers hold realistic values (and are sized).
    net.run_forward(&mut ws, &inputs, jets, Mode::Full)?;
    net.run_backward(&mut ws, adj.as_ref(), &mut grad, Mode::Full)?;
    median(reps, || {
        net.run_forward(&mut ws, &inputs, jets, Mode::GemmOnly)
            .expect("checked above");
        net.run_backward(&mut ws, adj.as_ref(), &mut grad, Mode::GemmOnly)
            .expect("checked above");
    })
    .ok_or(NetError::NoForward)
}

/// Median seconds of one faer GEMM per layer and role over all K·N rows (faer threading
/// `par`): the floor of an unfused implementation of the same forward + backward.
pub fn gemm_floor_whole_layer<F: Float>(
    config: &NetConfig,
    n: usize,
    jets: &JetSet,
    par: Par,
    reps: usize,
) -> Result<f64, NetError> {
    let net = Net::<F>::new(config.clone(), 0)?;
    let rows = JetPlan::new(jets).len() * n;
    let dims = config.dims();
    let fill = |r: usize, c: usize| {
        Mat::<F>::from_fn(r, c, |i, j| {
            F::from_f64(((i * 5 + j) % 19) as f64 / 19.0 - 0.5)
        })
    };
    // acts[l] is layer l's input (rows × dims[l]); zs[l] its output adjoint.
    let acts: Vec<Mat<F>> = dims.iter().map(|&d| fill(rows, d)).collect();
    let mut zs: Vec<Mat<F>> = dims.iter().map(|&d| fill(rows, d)).collect();
    let mut grads: Vec<Mat<F>> = dims.windows(2).map(|w| Mat::zeros(w[1], w[0])).collect();
    let weights: Vec<MatRef<'_, F>> = (0..dims.len() - 1)
        .map(|l| {
            let s = net.layers()[l];
            MatRef::from_column_major_slice(&net.params()[s.weight..s.bias], s.fan_out, s.fan_in)
        })
        .collect();
    let layers = 1..dims.len() - 1;
    median(reps, || {
        for l in layers.clone() {
            let (z, a) = (&mut zs[l + 1], &acts[l]);
            matmul(
                z.as_mut(),
                Accum::Replace,
                a.as_ref(),
                weights[l].transpose(),
                <F as Float>::one(),
                par,
            );
        }
        for l in layers.clone().rev() {
            let (gz, a) = (zs[l + 1].as_ref(), &acts[l]);
            matmul(
                grads[l].as_mut(),
                Accum::Add,
                gz.transpose(),
                a.as_ref(),
                <F as Float>::one(),
                par,
            );
            let (lo, hi) = zs.split_at_mut(l + 1);
            matmul(
                lo[l].as_mut(),
                Accum::Replace,
                hi[0].as_ref(),
                weights[l],
                <F as Float>::one(),
                par,
            );
        }
    })
    .ok_or(NetError::NoForward)
}

/// Median seconds of `f` over `reps` runs, after one warm-up run; None if `reps` is 0.
fn median(reps: usize, mut f: impl FnMut()) -> Option<f64> {
    if reps == 0 {
        return None;
    }
    f();
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    Some(t[reps / 2])
}
