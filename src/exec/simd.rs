//! Straight-line elementwise code, compiled for the best instruction set the CPU has.
//!
//! The crate is built for baseline x86-64 (SSE2), where the compiler vectorises the network's
//! activation loops 4 lanes wide at best. [`run_best`] re-compiles a kernel body inside
//! `#[target_feature]` functions (AVX-512, AVX2+FMA) and picks one at run time, so the same
//! generic loops run 16 lanes wide where the machine allows. The elementary functions here
//! ([`tanh_f32`], [`tanh_f64`]) contain no calls and no branches, so they vectorise inside
//! such loops (libm's `tanh` is an opaque call and would serialise the loop).
//!
//! Results do not depend on the instruction set chosen: every lane performs the same IEEE
//! operations as the scalar code, and the compiler contracts nothing on its own. Where the
//! elementary functions want a fused multiply-add they ask for it (`mul_add`), which is
//! correctly rounded everywhere: one instruction under the AVX2+FMA and AVX-512 wrappers,
//! libm's `fma` in the baseline build (slow, but the same result).

/// A kernel body: loops over slices, written so the compiler can vectorise them. Implementors
/// mark `run` `#[inline(always)]` so it is compiled inside each target-feature wrapper.
pub(crate) trait Kernel {
    /// Executes the body.
    fn run(self);
}

/// Runs `k` compiled for AVX-512 or AVX2 when the CPU supports it, else for the baseline.
#[inline]
pub(crate) fn run_best<K: Kernel>(k: K) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports every feature the wrapper is compiled with.
            unsafe { run_avx512(k) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: as above.
            unsafe { run_avx2(k) };
            return;
        }
    }
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
unsafe fn run_avx512<K: Kernel>(k: K) {
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_avx2<K: Kernel>(k: K) {
    k.run()
}

// tanh(x) = E / (E + 2) with E = expm1(2|x|), sign restored at the end. expm1 by the usual
// reduction 2|x| = n ln2 + r, |r| <= ln2/2, E = 2^n expm1(r) + (2^n - 1); expm1(r) by its
// Taylor series (exact rational coefficients, truncated below half an ulp), so E, and hence
// tanh, keeps full relative accuracy near 0 where (e^2x - 1) would cancel. The integer n is
// read from the low mantissa bits of `y log2e + MAGIC` (MAGIC = 1.5 * 2^mantissa_bits), which
// is branch-free and needs no float-to-int conversion. |x| is clamped where tanh rounds to 1,
// so 2^n never overflows; `if ax > CLAMP` (not `min`) lets NaN through.

const MAGIC_F32: f32 = 12_582_912.0;
const MAGIC_F64: f64 = 6_755_399_441_055_744.0;

/// y = n ln2 + r with |r| <= ln2/2: returns (m, r), where m = y log2e + MAGIC holds n in its
/// low mantissa bits. Cody–Waite split of ln 2: LN2_HI has 9 significant bits, so n·LN2_HI
/// is exact.
#[inline(always)]
fn reduce_f32(y: f32) -> (f32, f32) {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let m = y.mul_add(LOG2E, MAGIC_F32);
    let n = m - MAGIC_F32;
    (m, (-n).mul_add(LN2_LO, (-n).mul_add(LN2_HI, y)))
}

/// e^r - 1 for |r| <= ln2/2: r + r^2 (1/2! + r/3! + ... + r^5/7!); the r^8 term is < 2^-26
/// relative.
#[inline(always)]
fn expm1_reduced_f32(r: f32) -> f32 {
    let mut q: f32 = 1.0 / 5040.0;
    q = q.mul_add(r, 1.0 / 720.0);
    q = q.mul_add(r, 1.0 / 120.0);
    q = q.mul_add(r, 1.0 / 24.0);
    q = q.mul_add(r, 1.0 / 6.0);
    q = q.mul_add(r, 0.5);
    (r * r).mul_add(q, r)
}

/// As [`reduce_f32`] in f64 (fdlibm's split: LN2_HI has its low 32 bits zero).
#[inline(always)]
fn reduce_f64(y: f64) -> (f64, f64) {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let m = y.mul_add(LOG2E, MAGIC_F64);
    let n = m - MAGIC_F64;
    (m, (-n).mul_add(LN2_LO, (-n).mul_add(LN2_HI, y)))
}

/// e^r - 1 for |r| <= ln2/2: r + r^2 (1/2! + ... + r^11/13!); the r^14 term is < 2^-55
/// relative.
#[inline(always)]
fn expm1_reduced_f64(r: f64) -> f64 {
    const C: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let mut q = C[11];
    let mut i = 11;
    while i > 0 {
        i -= 1;
        q = q.mul_add(r, C[i]);
    }
    (r * r).mul_add(q, r)
}

/// tanh for f32, within a few ulps of the correctly rounded value, vectorisable.
#[inline(always)]
pub(crate) fn tanh_f32(x: f32) -> f32 {
    // tanh(9) = 1 - 3.0e-8 rounds to 1 in f32.
    const CLAMP: f32 = 9.0;
    let ax = x.abs();
    let ax = if ax > CLAMP { CLAMP } else { ax };
    let y = ax + ax;
    let (m, r) = reduce_f32(y);
    let p = expm1_reduced_f32(r);
    let k = m.to_bits().wrapping_sub(MAGIC_F32.to_bits());
    let s = f32::from_bits(k.wrapping_add(127) << 23);
    let e = s.mul_add(p, s - 1.0);
    (e / (e + 2.0)).copysign(x)
}

/// tanh for f64, within a few ulps of the correctly rounded value, vectorisable.
#[inline(always)]
pub(crate) fn tanh_f64(x: f64) -> f64 {
    // tanh(19.5) = 1 - 2.3e-17 rounds to 1 in f64.
    const CLAMP: f64 = 19.5;
    let ax = x.abs();
    let ax = if ax > CLAMP { CLAMP } else { ax };
    let y = ax + ax;
    let (m, r) = reduce_f64(y);
    let p = expm1_reduced_f64(r);
    let k = m.to_bits().wrapping_sub(MAGIC_F64.to_bits());
    let s = f64::from_bits(k.wrapping_add(1023) << 52);
    let e = s.mul_add(p, s - 1.0);
    (e / (e + 2.0)).copysign(x)
}

// exp(x) by the same reduction x = n ln2 + r, |r| <= ln2/2, e^x = 2^n e^r, with e^r = 1 + r +
// r^2 q(r) from its Taylor series. 2^n is applied as 2^(n>>1) · 2^(n - (n>>1)), two factors
// that are always normal floats, so results that overflow come out +inf and results in the
// subnormal range are rounded rather than wrapped: no branches, and x is clamped only to
// keep n in range (beyond the clamp the true result is inf or rounds to 0 anyway). NaN
// passes through the arithmetic.

/// e^x for f32, within a few ulps of the correctly rounded value, vectorisable.
#[inline(always)]
pub(crate) fn exp_f32(x: f32) -> f32 {
    let xc = if x > 89.0 { 89.0 } else { x };
    let xc = if xc < -104.0 { -104.0 } else { xc };
    let (m, r) = reduce_f32(xc);
    let p = 1.0 + expm1_reduced_f32(r);
    let k = (m.to_bits() as i32).wrapping_sub(MAGIC_F32.to_bits() as i32);
    let k1 = k >> 1;
    let s1 = f32::from_bits(((k1 + 127) as u32) << 23);
    let s2 = f32::from_bits(((k - k1 + 127) as u32) << 23);
    p * s1 * s2
}

/// e^x for f64, within a few ulps of the correctly rounded value, vectorisable.
#[inline(always)]
pub(crate) fn exp_f64(x: f64) -> f64 {
    let xc = if x > 710.0 { 710.0 } else { x };
    let xc = if xc < -746.0 { -746.0 } else { xc };
    let (m, r) = reduce_f64(xc);
    let p = 1.0 + expm1_reduced_f64(r);
    let k = (m.to_bits() as i64).wrapping_sub(MAGIC_F64.to_bits() as i64);
    let k1 = k >> 1;
    let s1 = f64::from_bits(((k1 + 1023) as u64) << 52);
    let s2 = f64::from_bits(((k - k1 + 1023) as u64) << 52);
    p * s1 * s2
}

// ln(1 + y) for 0 <= y <= 1 (what softplus needs: y = e^-|z|). With u = fl(1 + y) in [1, 2],
// ln u = e ln2 + ln(1 + f), e in {0, 1} chosen so 1 + f is within [1/√2·2^e..]: f = u - 1 or
// u/2 - 1, both exact. ln(1 + f) = 2 atanh(s), s = f / (2 + f), |s| <= 0.172, by its odd series.
// Kahan's correction y / (u - 1) restores what rounding 1 + y lost, so small y keep their full
// relative accuracy (ln(1 + y) ≈ y).

/// ln(1 + y) for f32 and 0 <= y <= 1, within a few ulps, vectorisable.
#[inline(always)]
pub(crate) fn ln_1p_unit_f32(y: f32) -> f32 {
    let u = 1.0 + y;
    let big = u > std::f32::consts::SQRT_2;
    let f = if big { u * 0.5 - 1.0 } else { u - 1.0 };
    let s = f / (2.0 + f);
    let s2 = s * s;
    // 2 (s + s^3/3 + ... + s^9/9); the s^11 term is < 2^-28 relative.
    let mut q: f32 = 1.0 / 9.0;
    q = q.mul_add(s2, 1.0 / 7.0);
    q = q.mul_add(s2, 1.0 / 5.0);
    q = q.mul_add(s2, 1.0 / 3.0);
    let l = 2.0 * (s * s2).mul_add(q, s);
    let l = if big { l + std::f32::consts::LN_2 } else { l };
    let d = u - 1.0;
    if d == 0.0 { y } else { l * (y / d) }
}

/// ln(1 + y) for f64 and 0 <= y <= 1, within a few ulps, vectorisable.
#[inline(always)]
pub(crate) fn ln_1p_unit_f64(y: f64) -> f64 {
    let u = 1.0 + y;
    let big = u > std::f64::consts::SQRT_2;
    let f = if big { u * 0.5 - 1.0 } else { u - 1.0 };
    let s = f / (2.0 + f);
    let s2 = s * s;
    // 2 (s + s^3/3 + ... + s^21/21); the s^23 term is < 2^-56 relative.
    let mut q: f64 = 1.0 / 21.0;
    let mut k = 19.0;
    while k > 1.0 {
        q = q.mul_add(s2, 1.0 / k);
        k -= 2.0;
    }
    let l = 2.0 * (s * s2).mul_add(q, s);
    let l = if big { l + std::f64::consts::LN_2 } else { l };
    let d = u - 1.0;
    if d == 0.0 { y } else { l * (y / d) }
}
