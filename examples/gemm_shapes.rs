//! GFLOP/s of faer, one thread, on the three GEMM shapes of one chunk of the fused pass
//! (forward Z = A·Wᵀ, weight gradient W̄ += Z̄ᵀ·A, input adjoint Ā = Z̄·W), to tell how far the
//! network's GEMMs are from what the kernel can do at all on this machine.
//!
//! `cargo run --release --example gemm_shapes -- [ROWS [WIDTH]]` (default 384 rows, 128 wide).
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use std::time::Instant;

fn main() {
    let r: usize = std::env::args().nth(1).map_or(384, |v| v.parse().unwrap());
    let w: usize = std::env::args().nth(2).map_or(128, |v| v.parse().unwrap());
    let a = Mat::<f32>::from_fn(r, w, |i, j| ((i * 7 + j) % 13) as f32 * 0.01);
    let g = Mat::<f32>::from_fn(r, w, |i, j| ((i * 5 + j) % 11) as f32 * 0.01);
    let wt = Mat::<f32>::from_fn(w, w, |i, j| ((i * 3 + j) % 7) as f32 * 0.01);
    let mut z = Mat::<f32>::zeros(r, w);
    let mut dw = Mat::<f32>::zeros(w, w);
    let reps = 4000;
    let flops = 2.0 * (r * w * w) as f64 * reps as f64;
    let time = |f: &mut dyn FnMut()| {
        for _ in 0..50 {
            f();
        }
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        flops / t.elapsed().as_secs_f64() / 1e9
    };
    let f1 = time(&mut || {
        matmul(
            z.as_mut(),
            Accum::Replace,
            a.as_ref(),
            wt.transpose(),
            1.0,
            Par::Seq,
        )
    });
    let f2 = time(&mut || {
        matmul(
            dw.as_mut(),
            Accum::Add,
            g.transpose(),
            a.as_ref(),
            1.0,
            Par::Seq,
        )
    });
    let f3 = time(&mut || {
        matmul(
            z.as_mut(),
            Accum::Replace,
            g.as_ref(),
            wt.as_ref(),
            1.0,
            Par::Seq,
        )
    });
    println!(
        "rows {r}: fwd A·Wᵀ {f1:.0}  dW += Gᵀ·A {f2:.0}  Ā = G·W {f3:.0} GFLOP/s (one thread)"
    );
}
