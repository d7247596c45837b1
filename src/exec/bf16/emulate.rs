//! The AVX-512 BF16 product ([`super::dot`]) in plain scalar code, on any CPU: the operands
//! packed element by element, each result summed from zero over the depth pairs in the
//! kernel's order, each step `acc = acc + a[2j+1]·b[2j+1]`, then `acc = acc + a[2j]·b[2j]`
//! with the product exact (two bfloat16 significands fit a float32's) and the sum rounded
//! to nearest even, denormal inputs and results flushed to zero as `vdpbf16ps` does. The
//! hardware path must match it bit for bit (`tests/bf16_gemm.rs`); a Zen 3 so still checks
//! the packing and the arithmetic that a Zen 4 runs.

use super::pack;
use super::round::widen;
use super::tiles::TILE;
use super::{LowPrecision, dot};
use faer::{Accum, MatMut, MatRef};

/// `dst = lhs · rhs` or `dst += lhs · rhs` as [`super::gemm`] computes it on the AVX-512
/// BF16 tier, bit for bit, without any vector instruction.
pub fn gemm(
    dst: MatMut<'_, f32>,
    accum: Accum,
    lhs: MatRef<'_, f32>,
    rhs: MatRef<'_, f32>,
    mode: LowPrecision,
) {
    assert_eq!(lhs.ncols(), rhs.nrows(), "inner dimensions");
    let (lp, rp) = mode.parts();
    let (_, dst, lhs, rhs) = super::gemm::oriented(dst, lhs, rhs);
    let steps = pack::steps(lhs.ncols(), lp.len());
    let (mut left, mut right) = (vec![], vec![]);
    pack::left(lhs, lp, &mut left, false);
    pack::right(rhs, rp, &mut right, false);
    product(dst, accum, &left, &right, steps);
}

/// The scalar twin of [`dot::product`].
fn product(mut dst: MatMut<'_, f32>, accum: Accum, left: &[u16], right: &[u16], steps: usize) {
    let (m, n) = (dst.nrows(), dst.ncols());
    for i in 0..m {
        let a = &left[(i / 16) * steps * TILE + (i % 16) * 32..];
        for c0 in (0..n).step_by(16) {
            let b = &right[(c0 / 16) * steps * TILE..];
            let mut row = [0f32; 16];
            for (c, acc) in row.iter_mut().enumerate() {
                for s in 0..steps {
                    for j in 0..16 {
                        let (a0, a1) = (a[s * TILE + 2 * j], a[s * TILE + 2 * j + 1]);
                        let bt = s * TILE + j * 32 + c * 2;
                        let (b0, b1) = (b[bt], b[bt + 1]);
                        *acc = flush(*acc + operand(a1) * operand(b1));
                        *acc = flush(*acc + operand(a0) * operand(b0));
                    }
                }
            }
            dot::write_row(&mut dst, accum, i, c0, &row);
        }
    }
}

/// A bfloat16 operand as `vdpbf16ps` reads it: a denormal is zero (keeping its sign).
fn operand(b: u16) -> f32 {
    flush(widen(b))
}

/// Denormals to zero of the same sign.
fn flush(v: f32) -> f32 {
    if v.is_subnormal() {
        0f32.copysign(v)
    } else {
        v
    }
}
