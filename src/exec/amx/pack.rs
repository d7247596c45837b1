//! Operands rounded to bfloat16 and laid out tile by tile, as [`super::tiles`] loads them.
//!
//! A product's depth K is cut into 32-deep steps and its rows and columns into 16s, padded
//! with zeros. Left operand (M × K): tile (m, s) holds rows 16m.. and depths 32s.., one row
//! of 32 bfloat16 per matrix row. Right operand (K × N): tile (n, s) holds columns 16n.. in
//! VNNI pairs, row j holding (b[32s + 2j][c], b[32s + 2j + 1][c]) for each of its 16 columns.
//!
//! The 3-product mode stacks parts along the depth: left [hi | hi | lo], right [hi; lo; hi],
//! so one product of depth 3K sums a_hi·b_hi + a_hi·b_lo + a_lo·b_hi.

use super::bf16;
use faer::MatRef;

/// bfloat16 elements in one tile.
pub(super) const TILE: usize = 16 * 32;

/// Which bfloat16 part of an operand a depth segment holds.
#[derive(Clone, Copy)]
pub(super) enum Part {
    /// The rounding of the value.
    Hi,
    /// The rounding of what `Hi` leaves.
    Lo,
}

impl Part {
    #[inline]
    fn of(self, v: f32) -> u16 {
        match self {
            Part::Hi => bf16::round(v),
            Part::Lo => bf16::split(v).1,
        }
    }
}

/// How many 16-wide blocks and 32-deep steps an operand occupies.
pub(super) fn blocks(n: usize) -> usize {
    n.div_ceil(16)
}
pub(super) fn steps(depth: usize, parts: usize) -> usize {
    (depth * parts).div_ceil(32)
}

/// Packs `a` (M × K) with depth segments `parts` into `out`: blocks(M) × steps tiles,
/// tile (m, s) at `(m · steps + s) · TILE`.
pub(super) fn left(a: MatRef<'_, f32>, parts: &[Part], out: &mut Vec<u16>) {
    let (m, k) = (a.nrows(), a.ncols());
    let s_n = steps(k, parts.len());
    out.clear();
    out.resize(blocks(m) * s_n * TILE, 0);
    let (ptr, rs, cs) = (a.as_ptr(), a.row_stride(), a.col_stride());
    for (seg, &part) in parts.iter().enumerate() {
        for col in 0..k {
            let depth = seg * k + col;
            let (s, d) = (depth / 32, depth % 32);
            for i in 0..m {
                // SAFETY: i < nrows and col < ncols of `a`.
                let v = unsafe { *ptr.offset(i as isize * rs + col as isize * cs) };
                out[((i / 16) * s_n + s) * TILE + (i % 16) * 32 + d] = part.of(v);
            }
        }
    }
}

/// Packs `b` (K × N) with depth segments `parts` into `out`: blocks(N) × steps tiles,
/// tile (n, s) at `(n · steps + s) · TILE`.
pub(super) fn right(b: MatRef<'_, f32>, parts: &[Part], out: &mut Vec<u16>) {
    let (k, n) = (b.nrows(), b.ncols());
    let s_n = steps(k, parts.len());
    out.clear();
    out.resize(blocks(n) * s_n * TILE, 0);
    let (ptr, rs, cs) = (b.as_ptr(), b.row_stride(), b.col_stride());
    for (seg, &part) in parts.iter().enumerate() {
        for j in 0..n {
            let base = (j / 16) * s_n;
            let lane = (j % 16) * 2;
            for row in 0..k {
                let depth = seg * k + row;
                let (s, d) = (depth / 32, depth % 32);
                // SAFETY: row < nrows and j < ncols of `b`.
                let v = unsafe { *ptr.offset(row as isize * rs + j as isize * cs) };
                out[(base + s) * TILE + (d / 2) * 32 + lane + (d % 2)] = part.of(v);
            }
        }
    }
}
