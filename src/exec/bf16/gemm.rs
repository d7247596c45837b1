//! `dst (+)= lhs · rhs` for float32 matrices of any strides with bfloat16 operands: rounded
//! (or split in two bfloat16 parts) into the tiles' packs, the products accumulated in
//! float32 on the process's [`Tier`] (AMX tiles, or AVX-512 BF16 dot products on the same
//! packs), the float32 result written to (or added to) `dst`.

use std::cell::RefCell;

use super::pack;
use super::round::Part;
use super::tiles;
use super::tiles::TILE;
use super::{Tier, dot};
use faer::{Accum, MatMut, MatRef};

/// How a product's operands are rounded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LowPrecision {
    /// Each operand rounded to bfloat16: a relative error near 2⁻⁸ per operand.
    Bf16,
    /// Each operand split a = a_hi + a_lo in bfloat16, and a·b ≈ a_hi·b_hi + a_hi·b_lo +
    /// a_lo·b_hi: three tile products, results near float32's.
    Bf16x3,
}

impl LowPrecision {
    /// Its name on the command line and in a spec.
    pub fn name(self) -> &'static str {
        match self {
            LowPrecision::Bf16 => "bf16",
            LowPrecision::Bf16x3 => "bf16x3",
        }
    }

    pub(super) fn parts(self) -> (&'static [Part], &'static [Part]) {
        match self {
            LowPrecision::Bf16 => (&[Part::Hi], &[Part::Hi]),
            LowPrecision::Bf16x3 => (
                &[Part::Hi, Part::Hi, Part::Lo],
                &[Part::Hi, Part::Lo, Part::Hi],
            ),
        }
    }
}

/// A product's right operand is a matrix this thread packed before, unchanged since: the
/// network's weights, the same through every chunk of a pass. `stamp` names the version of
/// the matrix (a new one whenever it may have changed), `slot` which matrix of that version
/// (a layer's weights, or their transpose).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reuse {
    /// Version of the matrix.
    pub stamp: u64,
    /// Which matrix of that version.
    pub slot: usize,
}

/// Each thread's packed operands, reused from product to product, and the packs it keeps
/// for [`Reuse`].
#[derive(Default)]
struct Scratch {
    left: Vec<u16>,
    right: Vec<u16>,
    kept: Vec<Kept>,
}

/// A packed operand kept for reuse: for which matrix, in which mode and on which side.
struct Kept {
    reuse: Reuse,
    mode: LowPrecision,
    as_left: bool,
    pack: Vec<u16>,
}

/// The kept pack for `reuse` (`mode`, side `as_left`), packed by `pack` if not yet.
fn kept(
    all: &mut Vec<Kept>,
    reuse: Reuse,
    mode: LowPrecision,
    as_left: bool,
    pack: impl FnOnce(&mut Vec<u16>),
) -> &[u16] {
    let i = match all.iter().position(|k| k.reuse.slot == reuse.slot) {
        Some(i) => i,
        None => {
            all.push(Kept {
                reuse,
                mode,
                as_left,
                pack: vec![],
            });
            all.len() - 1
        }
    };
    let k = &mut all[i];
    if k.pack.is_empty() || (k.reuse, k.mode, k.as_left) != (reuse, mode, as_left) {
        (k.reuse, k.mode, k.as_left) = (reuse, mode, as_left);
        pack(&mut k.pack);
    }
    &all[i].pack
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// `dst = lhs · rhs` (`Accum::Replace`) or `dst += lhs · rhs` (`Accum::Add`) in `mode`;
/// false, with `dst` untouched, if no bfloat16 product runs here ([`super::tier`] is off;
/// the caller then runs its float32 product).
pub fn gemm(
    dst: MatMut<'_, f32>,
    accum: Accum,
    lhs: MatRef<'_, f32>,
    rhs: MatRef<'_, f32>,
    mode: LowPrecision,
) -> bool {
    gemm_reusing(dst, accum, lhs, rhs, mode, None)
}

/// [`gemm`], with `rhs` packed once per [`Reuse`] on each thread instead of per product.
pub fn gemm_reusing(
    dst: MatMut<'_, f32>,
    accum: Accum,
    lhs: MatRef<'_, f32>,
    rhs: MatRef<'_, f32>,
    mode: LowPrecision,
    reuse: Option<Reuse>,
) -> bool {
    let tier = super::tier();
    if tier == Tier::Off {
        return false;
    }
    assert_eq!(lhs.ncols(), rhs.nrows(), "inner dimensions");
    assert_eq!(
        (dst.nrows(), dst.ncols()),
        (lhs.nrows(), rhs.ncols()),
        "result shape"
    );
    let (lp, rp) = mode.parts();
    let (transposed, dst, lhs, rhs) = oriented(dst, lhs, rhs);
    let steps = pack::steps(lhs.ncols(), lp.len());
    SCRATCH.with_borrow_mut(|s| {
        // The caller's `rhs` is the tiles' left operand when the product runs transposed.
        let (left, right): (&[u16], &[u16]) = match (reuse, transposed) {
            (Some(r), true) => {
                pack::right(rhs, rp, &mut s.right, true);
                (
                    kept(&mut s.kept, r, mode, true, |out| {
                        pack::left(lhs, lp, out, true)
                    }),
                    &s.right,
                )
            }
            (Some(r), false) => {
                pack::left(lhs, lp, &mut s.left, true);
                (
                    &s.left,
                    kept(&mut s.kept, r, mode, false, |out| {
                        pack::right(rhs, rp, out, true)
                    }),
                )
            }
            (None, _) => {
                pack::left(lhs, lp, &mut s.left, true);
                pack::right(rhs, rp, &mut s.right, true);
                (&s.left, &s.right)
            }
        };
        // SAFETY: the tier's instructions are here (checked above; every tier but off has
        // AVX-512 BF16, which the packers used); the packs hold whole tiles.
        unsafe {
            match tier {
                Tier::Amx => tile_product(dst, accum, left, right, steps),
                _ => dot::product(dst, accum, left, right, steps),
            }
        };
    });
    true
}

/// The product as the packs take it: a column-major result is computed as its transpose,
/// dstᵀ = rhsᵀ · lhsᵀ, so the result rows of the kernels are the result's contiguous columns
/// and the network's column-major operands are read along their unit strides by the
/// packers. True if so transposed.
pub(super) fn oriented<'d, 'a>(
    dst: MatMut<'d, f32>,
    lhs: MatRef<'a, f32>,
    rhs: MatRef<'a, f32>,
) -> (bool, MatMut<'d, f32>, MatRef<'a, f32>, MatRef<'a, f32>) {
    if dst.row_stride() == 1 && dst.col_stride() != 1 {
        (true, dst.transpose_mut(), rhs.transpose(), lhs.transpose())
    } else {
        (false, dst, lhs, rhs)
    }
}

/// The packed product, block of 2 × 2 tiles by block, single tiles at odd edges.
unsafe fn tile_product(
    mut dst: MatMut<'_, f32>,
    accum: Accum,
    left: &[u16],
    right: &[u16],
    steps: usize,
) {
    let (m, n) = (dst.nrows(), dst.ncols());
    let (mb, nb) = (pack::blocks(m), pack::blocks(n));
    let tile = |p: &[u16], block: usize, s: usize| p[(block * steps + s) * TILE..].as_ptr();
    let mut out = [0f32; 4 * 256];
    // SAFETY (all blocks below): AMX is available, and each tile pointer addresses a whole
    // tile of the packs (blocks < mb, nb; s < steps).
    unsafe {
        tiles::configure();
        for bi in (0..mb).step_by(2) {
            for bj in (0..nb).step_by(2) {
                let whole = (bi + 2) * 16 <= m && (bj + 2) * 16 <= n;
                if whole && dst.col_stride() == 1 {
                    // Rows of the result are contiguous: the tiles load and store it in place.
                    let (ptr, rs) = (dst.as_ptr_mut(), dst.row_stride());
                    let at = |di: usize, dj: usize| {
                        ptr.wrapping_offset(
                            ((bi + di) * 16) as isize * rs + ((bj + dj) * 16) as isize,
                        )
                    };
                    let c = [at(0, 0), at(0, 1), at(1, 0), at(1, 1)];
                    let stride = rs as usize * 4;
                    match accum {
                        Accum::Replace => tiles::zero_2x2(),
                        Accum::Add => tiles::load_2x2(c.map(|p| p as *const f32), stride),
                    }
                    for s in 0..steps {
                        tiles::step_2x2(
                            tile(left, bi, s),
                            tile(left, bi + 1, s),
                            tile(right, bj, s),
                            tile(right, bj + 1, s),
                        );
                    }
                    tiles::store_2x2_to(c, stride);
                } else if bi + 1 < mb && bj + 1 < nb {
                    tiles::zero_2x2();
                    for s in 0..steps {
                        tiles::step_2x2(
                            tile(left, bi, s),
                            tile(left, bi + 1, s),
                            tile(right, bj, s),
                            tile(right, bj + 1, s),
                        );
                    }
                    tiles::store_2x2(out.as_mut_ptr());
                    for (q, (di, dj)) in [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().enumerate() {
                        write_block(&mut dst, accum, bi + di, bj + dj, &out[q * 256..]);
                    }
                } else {
                    for di in 0..2.min(mb - bi) {
                        for dj in 0..2.min(nb - bj) {
                            tiles::zero_1x1();
                            for s in 0..steps {
                                tiles::step_1x1(tile(left, bi + di, s), tile(right, bj + dj, s));
                            }
                            tiles::store_1x1(out.as_mut_ptr());
                            write_block(&mut dst, accum, bi + di, bj + dj, &out);
                        }
                    }
                }
            }
        }
        tiles::release();
    }
}

/// Writes (or adds) the valid part of a 16 × 16 row-major result block to `dst`.
fn write_block(dst: &mut MatMut<'_, f32>, accum: Accum, bi: usize, bj: usize, block: &[f32]) {
    let rows = 16.min(dst.nrows() - bi * 16);
    let cols = 16.min(dst.ncols() - bj * 16);
    let (ptr, rs, cs) = (dst.as_ptr_mut(), dst.row_stride(), dst.col_stride());
    for c in 0..cols {
        for r in 0..rows {
            let v = block[r * 16 + c];
            let (i, j) = ((bi * 16 + r) as isize, (bj * 16 + c) as isize);
            // SAFETY: i < nrows and j < ncols of `dst`, which this function borrows mutably.
            let d = unsafe { &mut *ptr.offset(i * rs + j * cs) };
            match accum {
                Accum::Replace => *d = v,
                Accum::Add => *d += v,
            }
        }
    }
}
