//! The AMX product against a float64 reference: bfloat16 operands within the bfloat16 error
//! bound (and visibly not float32), the 3-product split near float32, on the shapes the
//! network runs (the chunk's stacked rows × width, transposed views, odd edges such as the
//! bias column's 129), and the float32 fallback when AMX is switched off.
//!
//! On a CPU without AMX the products report that they did not run, and the tests say so
//! instead of passing in silence: they check that the fallback is what ran.

use faer::{Accum, Mat, MatRef};
use talus::exec::amx::{self, LowPrecision};

/// Unit roundoff of bfloat16 (8 significant bits) and of float32.
const U_BF16: f64 = 1.0 / 256.0;
const U_F32: f64 = 1.0 / 16_777_216.0;

fn random(rows: usize, cols: usize, seed: &mut u64) -> Mat<f32> {
    Mat::from_fn(rows, cols, |_, _| {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    })
}

/// Reference product in float64, and Σ_k |a_ik| |b_kj| (what rounding errors scale with).
fn reference(a: MatRef<'_, f32>, b: MatRef<'_, f32>) -> (Mat<f64>, Mat<f64>) {
    let (m, k, n) = (a.nrows(), a.ncols(), b.ncols());
    let mut c = Mat::zeros(m, n);
    let mut s = Mat::zeros(m, n);
    for j in 0..n {
        for i in 0..m {
            for p in 0..k {
                let (x, y) = (a[(i, p)] as f64, b[(p, j)] as f64);
                c[(i, j)] += x * y;
                s[(i, j)] += (x * y).abs();
            }
        }
    }
    (c, s)
}

/// Largest error of `got` in units of Σ|a||b|, and the relative Frobenius error.
fn errors(got: MatRef<'_, f32>, want: &Mat<f64>, scale: &Mat<f64>) -> (f64, f64) {
    let (mut worst, mut num, mut den) = (0f64, 0f64, 0f64);
    for j in 0..want.ncols() {
        for i in 0..want.nrows() {
            let e = got[(i, j)] as f64 - want[(i, j)];
            worst = worst.max(e.abs() / scale[(i, j)].max(f64::MIN_POSITIVE));
            num += e * e;
            den += want[(i, j)] * want[(i, j)];
        }
    }
    (worst, (num / den).sqrt())
}

/// (m, k, n, left transposed, right transposed, accumulate): the forward product (stacked
/// rows × width by width × width), the weight gradient (width × rows by rows × width + 1),
/// the input adjoint, and odd sizes that leave partial tiles on every edge.
const SHAPES: &[(usize, usize, usize, bool, bool, bool)] = &[
    (384, 128, 128, false, true, false),
    (128, 384, 129, true, false, true),
    (384, 128, 128, false, false, false),
    (37, 45, 19, false, false, true),
    (16, 32, 16, false, false, false),
    (1, 1, 1, false, false, false),
    (100, 3, 65, true, true, false),
    (40, 64, 24, false, false, false),
    (24, 64, 40, true, false, true),
];

fn product(mode: LowPrecision, bound: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let mut seed = 73;
    let mut out = vec![];
    for &(m, k, n, ta, tb, add) in SHAPES {
        let a_store = if ta {
            random(k, m, &mut seed)
        } else {
            random(m, k, &mut seed)
        };
        let b_store = if tb {
            random(n, k, &mut seed)
        } else {
            random(k, n, &mut seed)
        };
        let a = if ta {
            a_store.transpose()
        } else {
            a_store.as_ref()
        };
        let b = if tb {
            b_store.transpose()
        } else {
            b_store.as_ref()
        };
        let start = random(m, n, &mut seed);
        let mut c = if add {
            start.clone()
        } else {
            Mat::<f32>::zeros(m, n)
        };
        let accum = if add { Accum::Add } else { Accum::Replace };
        if !amx::gemm(c.as_mut(), accum, a, b, mode) {
            assert!(!amx::available());
            eprintln!("AMX not available here: the float32 fallback runs instead");
            return vec![];
        }
        let (mut want, scale) = reference(a, b);
        if add {
            for j in 0..n {
                for i in 0..m {
                    want[(i, j)] += start[(i, j)] as f64;
                }
            }
        }
        let (worst, rel) = errors(c.as_ref(), &want, &scale);
        let limit = bound(k);
        assert!(
            worst <= limit,
            "{mode:?} {m}×{k}·{k}×{n}: error {worst:.3e} Σ|ab| above the bound {limit:.3e}"
        );
        out.push((worst, rel));
    }
    out
}

#[test]
fn bf16_product_is_within_the_bfloat16_bound() {
    // Each operand rounded (u each, u² for both), then float32 accumulation over k terms
    // (the result's own rounding included).
    let errs = product(LowPrecision::Bf16, |k| {
        2.0 * U_BF16 + U_BF16 * U_BF16 + (k as f64 + 1.0) * U_F32
    });
    // And it is bfloat16, not float32 in disguise: the big shapes' errors are far above
    // float32's.
    for (worst, rel) in errs.iter().take(3) {
        eprintln!("bf16: worst {worst:.2e} Σ|ab|, relative {rel:.2e}");
        assert!(
            *rel > 1e-4 && *worst > 1e-5,
            "rel {rel:.2e}, worst {worst:.2e}"
        );
    }
}

#[test]
fn split_product_is_near_float32() {
    // The dropped a_lo·b_lo (u²), the roundings of the two lo parts (u² each), accumulation.
    let errs = product(LowPrecision::Bf16x3, |k| {
        3.0 * U_BF16 * U_BF16 + (k as f64 + 1.0) * 2.0 * U_F32
    });
    for (shape, (worst, rel)) in SHAPES.iter().zip(&errs) {
        eprintln!("bf16x3 {shape:?}: worst {worst:.2e} Σ|ab|, relative {rel:.2e}");
        assert!(*rel < 1e-5, "{shape:?}: relative error {rel:.2e}");
    }
}

/// With `TALUS_AMX=off` (set by [`forced_off_falls_back`] for a child run of this test)
/// nothing runs on the tiles.
#[test]
fn inner_forced_off() {
    if std::env::var("TALUS_AMX").as_deref() != Ok("off") {
        return;
    }
    assert!(!amx::available());
    let a = Mat::<f32>::identity(4, 4);
    let mut c = Mat::<f32>::zeros(4, 4);
    assert!(!amx::gemm(
        c.as_mut(),
        Accum::Replace,
        a.as_ref(),
        a.as_ref(),
        LowPrecision::Bf16
    ));
    assert_eq!(
        c,
        Mat::<f32>::zeros(4, 4),
        "an unavailable product leaves dst untouched"
    );
}

#[test]
fn forced_off_falls_back() {
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["inner_forced_off", "--exact", "--nocapture"])
        .env("TALUS_AMX", "off")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("1 passed"), "{text}");
}
