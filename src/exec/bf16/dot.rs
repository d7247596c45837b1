//! The product of two packs with AVX-512 BF16 dot products (`vdpbf16ps`), for CPUs that have
//! those but no AMX (Zen 4). It reads the packs the tiles read ([`super::pack`]): a right
//! tile's row j is the VNNI pairs (b[2j][c], b[2j+1][c]) of its 16 columns, one zmm register;
//! a left tile's row r holds a[r][2j], a[r][2j+1] as one 32-bit word, broadcast to all
//! lanes. `vdpbf16ps` then adds a[r][2j+1]·b[2j+1][c] and a[r][2j]·b[2j][c] to lane c of
//! row r's accumulator, in that order, each product exact and each sum rounded to float32
//! (round to nearest even, denormals flushed). [`super::emulate`] does the same arithmetic
//! in scalar code.
//!
//! Register blocking: 3 result rows × 8 column tiles (128 columns, the network's width) are
//! 24 accumulators; a depth pair costs eight loads of the right operand and three
//! broadcasts for 24 dot products (broadcasts, not loads, compete with the dot products for
//! Zen 4's vector pipes). Each accumulator sums the whole depth from zero; the result is
//! then stored, or added to `dst` with one more rounding (as [`super::emulate`] does).

use std::arch::x86_64::*;

use super::pack;
use super::tiles::TILE;
use faer::{Accum, MatMut};

/// Rows of a register block.
const ROWS: usize = 3;

/// `dst (+)= left · right` from packs of `steps` depth steps. Safety: the CPU has AVX-512
/// F/BW/BF16, and the packs hold blocks(dst rows) × steps and blocks(dst cols) × steps whole
/// tiles.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
pub(super) unsafe fn product(
    mut dst: MatMut<'_, f32>,
    accum: Accum,
    left: &[u16],
    right: &[u16],
    steps: usize,
) {
    let (m, n) = (dst.nrows(), dst.ncols());
    let (mb, nb) = (pack::blocks(m), pack::blocks(n));
    assert!(left.len() >= mb * steps * TILE && right.len() >= nb * steps * TILE);
    let contiguous = dst.col_stride() == 1;
    // Row i of the left pack (a padding row past M is computed, never written).
    let row = |i: usize| {
        let i = if i < m { i } else { 0 };
        left[(i / 16) * steps * TILE + (i % 16) * 32..].as_ptr()
    };
    for r0 in (0..m).step_by(ROWS) {
        let a: [*const u16; ROWS] = std::array::from_fn(|r| row(r0 + r));
        let rows = ROWS.min(m - r0);
        let mut bj = 0;
        while bj < nb {
            let b = right[bj * steps * TILE..].as_ptr();
            let cols = [8, 4, 2, 1].into_iter().find(|&c| bj + c <= nb).unwrap();
            let mut out = [[0f32; 16]; ROWS * 8];
            let to = if contiguous {
                // Rows of the result are contiguous: the accumulators go there directly.
                Err(Out {
                    ptr: dst.as_ptr_mut(),
                    rs: dst.row_stride(),
                    r0,
                    rows,
                    c0: bj * 16,
                    cols: n - bj * 16,
                    accum,
                })
            } else {
                Ok(&mut out)
            };
            // SAFETY: the packs hold the tiles read (asserted above), the CPU the features;
            // an `Out` addresses rows r0..r0 + rows, columns c0.. of `dst`.
            unsafe {
                match cols {
                    8 => block::<8>(a, b, steps, to),
                    4 => block::<4>(a, b, steps, to),
                    2 => block::<2>(a, b, steps, to),
                    _ => block::<1>(a, b, steps, to),
                }
            }
            if !contiguous {
                for r in 0..rows {
                    for t in 0..cols {
                        write_row(&mut dst, accum, r0 + r, (bj + t) * 16, &out[r * 8 + t]);
                    }
                }
            }
            bj += cols;
        }
    }
}

/// Where a block's results go when the result's rows are contiguous: `dst` rows r0.. (of
/// which `rows` exist), columns c0.. (of which `cols` exist, possibly more than the block's).
struct Out {
    ptr: *mut f32,
    rs: isize,
    r0: usize,
    rows: usize,
    c0: usize,
    cols: usize,
    accum: Accum,
}

/// One register block: `ROWS` rows of the left pack at `a` (the next depth step one tile
/// on) by `C` column tiles from `b` (`steps` tiles apart), summed over every depth step,
/// then into `out[r * 8 + t]` (`Ok`) or stored or added to the result in place with masked
/// stores (`Err`), one float32 rounding for an add as in [`write_row`].
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn block<const C: usize>(
    a: [*const u16; ROWS],
    b: *const u16,
    steps: usize,
    out: Result<&mut [[f32; 16]; ROWS * 8], Out>,
) {
    let mut acc = [[_mm512_setzero_ps(); C]; ROWS];
    for s in 0..steps {
        // SAFETY (the loads below): step s of the block's left rows and of each column tile
        // lies in the packs (the caller's promise).
        let at: [*const u16; ROWS] = std::array::from_fn(|r| unsafe { a[r].add(s * TILE) });
        let bt = unsafe { b.add(s * TILE) };
        for j in 0..16 {
            let av: [__m512bh; ROWS] = std::array::from_fn(|r| unsafe {
                let pair = (at[r].add(2 * j) as *const i32).read_unaligned();
                std::mem::transmute(_mm512_set1_epi32(pair))
            });
            for t in 0..C {
                let bv: __m512bh = unsafe {
                    std::mem::transmute(_mm512_loadu_si512(
                        bt.add(t * steps * TILE + j * 32) as *const _
                    ))
                };
                for r in 0..ROWS {
                    acc[r][t] = _mm512_dpbf16_ps(acc[r][t], av[r], bv);
                }
            }
        }
    }
    match out {
        Ok(out) => {
            for (r, row) in acc.iter().enumerate() {
                for t in 0..C {
                    // SAFETY: `out[r * 8 + t]` is 16 floats.
                    unsafe { _mm512_storeu_ps(out[r * 8 + t].as_mut_ptr(), row[t]) };
                }
            }
        }
        Err(to) => {
            for (r, row) in acc.iter().enumerate().take(to.rows) {
                for t in 0..C {
                    let valid = to.cols.saturating_sub(16 * t).min(16);
                    if valid == 0 {
                        continue;
                    }
                    let mask: __mmask16 = ((1u32 << valid) - 1) as u16;
                    // SAFETY: row r0 + r and the `valid` columns from c0 + 16t lie in `dst`.
                    unsafe {
                        let p = to
                            .ptr
                            .offset((to.r0 + r) as isize * to.rs + (to.c0 + 16 * t) as isize);
                        let v = match to.accum {
                            Accum::Replace => row[t],
                            Accum::Add => _mm512_add_ps(_mm512_maskz_loadu_ps(mask, p), row[t]),
                        };
                        _mm512_mask_storeu_ps(p, mask, v);
                    }
                }
            }
        }
    }
}

/// Stores (or adds) the valid part of result row `i`, columns `c0..c0 + 16`, to `dst`.
pub(super) fn write_row(dst: &mut MatMut<'_, f32>, accum: Accum, i: usize, c0: usize, v: &[f32]) {
    let cols = 16.min(dst.ncols() - c0);
    let (ptr, rs, cs) = (dst.as_ptr_mut(), dst.row_stride(), dst.col_stride());
    for (c, &x) in v[..cols].iter().enumerate() {
        let (i, j) = (i as isize, (c0 + c) as isize);
        // SAFETY: i < nrows (the caller's) and j < ncols of `dst`, borrowed mutably here.
        let d = unsafe { &mut *ptr.offset(i * rs + j * cs) };
        match accum {
            Accum::Replace => *d = x,
            Accum::Add => *d += x,
        }
    }
}
