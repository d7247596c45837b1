//! Times the bfloat16 product (on the tier this CPU runs: AMX tiles or AVX-512 BF16) against faer's float32 GEMM on the network's three product shapes
//! (forward, weight gradient, input adjoint) at one chunk's stacked rows:
//! `cargo run --release --example bf16_shapes [rows] [width]`.

use std::time::Instant;

use faer::{Accum, Mat, Par};
use talus::exec::bf16::{self, LowPrecision};

fn median_us(mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..51)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[25]
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let rows = args.first().copied().unwrap_or(1536);
    let w = args.get(1).copied().unwrap_or(128);
    println!("bfloat16 products: {}", bf16::tier().describe());
    let a = Mat::<f32>::from_fn(rows, w, |i, j| ((i * 7 + j * 3) % 11) as f32 / 11.0 - 0.5);
    let wt = Mat::<f32>::from_fn(w, w, |i, j| ((i * 5 + j) % 13) as f32 / 13.0 - 0.5);
    let a1 = Mat::<f32>::from_fn(rows, w + 1, |i, j| ((i + j) % 9) as f32 / 9.0 - 0.5);
    let mut z = Mat::<f32>::zeros(rows, w);
    let mut gw = Mat::<f32>::zeros(w, w + 1);
    let flops = 2.0 * (rows * w * w) as f64;
    let shapes: [(&str, f64); 3] = [
        ("forward  Z = A·Wᵀ", flops),
        ("weights  W̄ += Z̄ᵀ·[A|1]", flops * (w + 1) as f64 / w as f64),
        ("adjoint  Ā = Z̄·W", flops),
    ];
    for (si, (name, fl)) in shapes.iter().enumerate() {
        let mut run = |mode: Option<LowPrecision>| {
            median_us(|| match (si, mode) {
                (0, None) => faer::linalg::matmul::matmul(
                    z.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    wt.transpose(),
                    1.0,
                    Par::Seq,
                ),
                (0, Some(m)) => assert!(bf16::gemm(
                    z.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    wt.transpose(),
                    m
                )),
                (1, None) => faer::linalg::matmul::matmul(
                    gw.as_mut(),
                    Accum::Add,
                    z.transpose(),
                    a1.as_ref(),
                    1.0,
                    Par::Seq,
                ),
                (1, Some(m)) => assert!(bf16::gemm(
                    gw.as_mut(),
                    Accum::Add,
                    z.transpose(),
                    a1.as_ref(),
                    m
                )),
                (_, None) => faer::linalg::matmul::matmul(
                    z.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    wt.as_ref(),
                    1.0,
                    Par::Seq,
                ),
                (_, Some(m)) => assert!(bf16::gemm(
                    z.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    wt.as_ref(),
                    m
                )),
            })
        };
        let (f32_us, bf_us, x3_us) = (
            run(None),
            run(Some(LowPrecision::Bf16)),
            run(Some(LowPrecision::Bf16x3)),
        );
        let g = |us: f64| fl / us / 1e3;
        println!(
            "{name:<28} f32 {f32_us:7.1} µs ({:4.0} GFLOP/s)  bf16 {bf_us:7.1} µs ({:4.0})  bf16x3 {x3_us:7.1} µs ({:4.0})",
            g(f32_us),
            g(bf_us),
            g(x3_us)
        );
    }
}
