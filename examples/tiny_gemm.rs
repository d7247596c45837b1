//! Microseconds per faer call, one thread, on the output layer's shapes for one chunk of the
//! smoke net (384 rows, 32 wide, 2 outputs), where the call's fixed cost dominates: why the
//! network computes that layer's weight gradient as one GEMV per output (and its input
//! adjoint as axpys) instead of one GEMM.
//!
//! `cargo run --release --example tiny_gemm`
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use std::time::Instant;

fn main() {
    let (rows, width, outputs) = (384, 32, 2);
    let a = Mat::<f32>::from_fn(rows, width, |i, j| ((i * 7 + j) % 13) as f32 * 0.01);
    let g = Mat::<f32>::from_fn(rows, outputs, |i, j| ((i * 5 + j) % 11) as f32 * 0.01);
    let w = Mat::<f32>::from_fn(outputs, width, |i, j| ((i * 3 + j) % 7) as f32 * 0.01);
    let mut z = Mat::<f32>::zeros(rows, outputs);
    let mut abar = Mat::<f32>::zeros(rows, width);
    let mut wbar = Mat::<f32>::zeros(outputs, width);
    let reps = 20_000;
    let time = |f: &mut dyn FnMut()| {
        for _ in 0..100 {
            f();
        }
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        t.elapsed().as_secs_f64() / reps as f64 * 1e6
    };
    for _ in 0..3 {
        let fwd = time(&mut || {
            matmul(
                z.as_mut(),
                Accum::Replace,
                a.as_ref(),
                w.transpose(),
                1.0,
                Par::Seq,
            )
        });
        let wbar_gemm = time(&mut || {
            matmul(
                wbar.as_mut(),
                Accum::Add,
                g.transpose(),
                a.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let wbar_gemv = time(&mut || {
            for j in 0..outputs {
                matmul(
                    wbar.as_mut().row_mut(j).transpose_mut().as_mat_mut(),
                    Accum::Add,
                    a.transpose(),
                    g.col(j).as_mat(),
                    1.0,
                    Par::Seq,
                )
            }
        });
        let abar_gemm = time(&mut || {
            matmul(
                abar.as_mut(),
                Accum::Replace,
                g.as_ref(),
                w.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        println!(
            "forward {fwd:.2} µs | W̄ += z̄ᵀA: GEMM {wbar_gemm:.2} µs, {outputs} GEMVs \
             {wbar_gemv:.2} µs | Ā = z̄W (inner dim {outputs}): GEMM {abar_gemm:.2} µs"
        );
    }
}
