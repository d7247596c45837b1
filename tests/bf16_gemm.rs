//! The bfloat16 products against a float64 reference: bfloat16 operands within the bfloat16
//! error bound (and visibly not float32), the 3-product split near float32, on the shapes the
//! network runs (the chunk's stacked rows × width, transposed views, odd edges such as the
//! bias column's 129), on whichever tier this CPU runs (AMX tiles, AVX-512 BF16) and in the
//! scalar emulation on every CPU; the AVX-512 kernel bit for bit against that emulation; the
//! dispatch's tiers as `TALUS_BF16` caps them, and the float32 fallback.
//!
//! On a CPU without a tier the hardware products report that they did not run, and the tests
//! say so (on stderr) instead of passing in silence.

use faer::{Accum, Mat, MatMut, MatRef};
use talus::exec::bf16::{self, LowPrecision, Tier, emulate};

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

/// A product under test: false if it did not run.
type Product = fn(MatMut<'_, f32>, Accum, MatRef<'_, f32>, MatRef<'_, f32>, LowPrecision) -> bool;

fn hardware(
    d: MatMut<'_, f32>,
    acc: Accum,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
    mode: LowPrecision,
) -> bool {
    bf16::gemm(d, acc, a, b, mode)
}

fn emulated(
    d: MatMut<'_, f32>,
    acc: Accum,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
    mode: LowPrecision,
) -> bool {
    emulate::gemm(d, acc, a, b, mode);
    true
}

/// One of [`SHAPES`]: its operands as stored, the starting result, and whether the product
/// adds to it.
struct Case {
    a: Mat<f32>,
    b: Mat<f32>,
    start: Mat<f32>,
    ta: bool,
    tb: bool,
    add: bool,
}

impl Case {
    /// The operands as the product takes them (transposed views where the shape says).
    fn operands(&self) -> (MatRef<'_, f32>, MatRef<'_, f32>) {
        fn view(m: &Mat<f32>, t: bool) -> MatRef<'_, f32> {
            if t { m.transpose() } else { m.as_ref() }
        }
        (view(&self.a, self.ta), view(&self.b, self.tb))
    }

    fn accum(&self) -> Accum {
        if self.add { Accum::Add } else { Accum::Replace }
    }
}

/// Each of [`SHAPES`], seeded.
fn cases() -> Vec<Case> {
    let mut seed = 73;
    let mut out = vec![];
    for &(m, k, n, ta, tb, add) in SHAPES {
        let a = if ta {
            random(k, m, &mut seed)
        } else {
            random(m, k, &mut seed)
        };
        let b = if tb {
            random(n, k, &mut seed)
        } else {
            random(k, n, &mut seed)
        };
        let start = random(m, n, &mut seed);
        out.push(Case {
            a,
            b,
            start,
            ta,
            tb,
            add,
        });
    }
    out
}

fn product(mode: LowPrecision, bound: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    product_with(hardware, mode, bound)
}

fn product_with(run: Product, mode: LowPrecision, bound: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let mut out = vec![];
    for case in cases() {
        let ((a, b), start, add) = (case.operands(), &case.start, case.add);
        let (m, k, n) = (a.nrows(), a.ncols(), b.ncols());
        let mut c = if add {
            start.clone()
        } else {
            Mat::<f32>::zeros(m, n)
        };
        if !run(c.as_mut(), case.accum(), a, b, mode) {
            assert!(!bf16::available());
            eprintln!("skipped: no bfloat16 products on this CPU (the float32 fallback runs)");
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

/// With `TALUS_AMX=off` or `TALUS_BF16=off` (set by [`forced_off_falls_back`] for a child
/// run of this test) nothing runs in bfloat16.
#[test]
fn inner_forced_off() {
    if std::env::var("TALUS_AMX").as_deref() != Ok("off")
        && std::env::var("TALUS_BF16").as_deref() != Ok("off")
    {
        return;
    }
    assert_eq!(bf16::tier(), Tier::Off);
    assert!(!bf16::available());
    let a = Mat::<f32>::identity(4, 4);
    let mut c = Mat::<f32>::zeros(4, 4);
    assert!(!bf16::gemm(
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

/// Runs test `name` of this binary in a child with `var=value`; its stdout and stderr.
fn child(name: &str, var: &str, value: &str) -> (String, String) {
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([name, "--exact", "--nocapture"])
        .env_remove("TALUS_AMX")
        .env_remove("TALUS_BF16")
        .env(var, value)
        .output()
        .unwrap();
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{text}{err}");
    assert!(text.contains("1 passed"), "{text}");
    (text, err)
}

#[test]
fn forced_off_falls_back() {
    child("inner_forced_off", "TALUS_AMX", "off");
    child("inner_forced_off", "TALUS_BF16", "off");
}

/// The tier the child runs, printed for [`the_environment_caps_the_tier`].
#[test]
fn inner_tier() {
    eprintln!("tier={}", bf16::tier().name());
}

/// `TALUS_BF16` caps the tier at what it names, never raises it: each cap gives the lower
/// of it and what this CPU has (the best, with no variable).
#[test]
fn the_environment_caps_the_tier() {
    let best = |v: &str| {
        let (_, err) = child("inner_tier", "TALUS_BF16", v);
        err.lines()
            .find_map(|l| l.strip_prefix("tier="))
            .unwrap()
            .to_string()
    };
    let machine = best("amx");
    assert!(["amx", "avx512", "off"].contains(&machine.as_str()));
    let avx = std::arch::is_x86_feature_detected!("avx512bf16")
        && std::arch::is_x86_feature_detected!("avx512bw");
    assert_eq!(
        machine == "off",
        !avx,
        "AVX-512 BF16 here: {avx}, tier {machine}"
    );
    let capped = if machine == "off" { "off" } else { "avx512" };
    assert_eq!(best("avx512"), capped);
    assert_eq!(best("off"), "off");
    eprintln!("this CPU's best bfloat16 tier: {machine}");
}

/// The scalar emulation of the AVX-512 kernel, on every CPU: within the same bounds as the
/// hardware, and bfloat16, not float32.
#[test]
fn the_emulation_is_within_the_bounds() {
    let errs = product_with(emulated, LowPrecision::Bf16, |k| {
        2.0 * U_BF16 + U_BF16 * U_BF16 + (k as f64 + 1.0) * U_F32
    });
    assert_eq!(errs.len(), SHAPES.len());
    for (worst, rel) in errs.iter().take(3) {
        assert!(
            *rel > 1e-4 && *worst > 1e-5,
            "rel {rel:.2e}, worst {worst:.2e}"
        );
    }
    let errs = product_with(emulated, LowPrecision::Bf16x3, |k| {
        3.0 * U_BF16 * U_BF16 + (k as f64 + 1.0) * 2.0 * U_F32
    });
    for (shape, (_, rel)) in SHAPES.iter().zip(&errs) {
        assert!(*rel < 1e-5, "{shape:?}: relative error {rel:.2e}");
    }
}

/// In a child capped at `avx512`: the kernel equals its emulation bit for bit on every
/// shape, in both modes, replacing and adding; skipped, saying so, without AVX-512 BF16.
#[test]
fn inner_avx512_matches_emulation() {
    if std::env::var("TALUS_BF16").as_deref() != Ok("avx512") {
        return;
    }
    if bf16::tier() != Tier::Avx512 {
        eprintln!("skipped: no AVX-512 BF16 on this CPU; the emulation is checked alone");
        return;
    }
    let mut compared = 0;
    for case in cases() {
        let (a, b) = case.operands();
        for mode in [LowPrecision::Bf16, LowPrecision::Bf16x3] {
            let accum = case.accum();
            let (mut hw, mut em) = (case.start.clone(), case.start.clone());
            assert!(bf16::gemm(hw.as_mut(), accum, a, b, mode));
            emulate::gemm(em.as_mut(), accum, a, b, mode);
            for j in 0..hw.ncols() {
                for i in 0..hw.nrows() {
                    assert_eq!(
                        hw[(i, j)].to_bits(),
                        em[(i, j)].to_bits(),
                        "{mode:?} {}x{}·{}x{} at ({i}, {j}): {} vs {}",
                        a.nrows(),
                        a.ncols(),
                        b.nrows(),
                        b.ncols(),
                        hw[(i, j)],
                        em[(i, j)]
                    );
                }
            }
            compared += 1;
        }
    }
    eprintln!("avx512 = emulation, bit for bit, on {compared} products");
}

#[test]
fn the_avx512_kernel_matches_its_emulation_bit_for_bit() {
    let (_, err) = child("inner_avx512_matches_emulation", "TALUS_BF16", "avx512");
    eprint!("{err}");
    assert!(
        err.contains("bit for bit") || err.contains("skipped: no AVX-512 BF16"),
        "{err}"
    );
}
