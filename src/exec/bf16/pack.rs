//! Operands rounded to bfloat16 and laid out tile by tile, as [`super::tiles`] loads them.
//!
//! A product's depth K is cut into 32-deep steps and its rows and columns into 16s, padded
//! with zeros. Left operand (M × K): tile (m, s) holds rows 16m.. and depths 32s.., one row
//! of 32 bfloat16 per matrix row. Right operand (K × N): tile (n, s) holds columns 16n.. in
//! VNNI pairs, row j holding (b[32s + 2j][c], b[32s + 2j + 1][c]) for each of its 16 columns.
//!
//! The 3-product mode stacks parts along the depth: left [hi | hi | lo], right [hi; lo; hi],
//! so one product of depth 3K sums a_hi·b_hi + a_hi·b_lo + a_lo·b_hi.
//!
//! Each packer walks its source along the unit stride where there is one (the network's
//! buffers are column-major), since packing, not the tiles, is what costs here.

use super::pack_simd;
use super::round::Part;
use super::tiles::TILE;
use faer::MatRef;

/// How many 16-wide blocks an operand side occupies.
pub(super) fn blocks(n: usize) -> usize {
    n.div_ceil(16)
}

/// How many 32-deep steps a depth of `depth` in `parts` segments occupies.
pub(super) fn steps(depth: usize, parts: usize) -> usize {
    (depth * parts).div_ceil(32)
}

/// A strided float32 matrix read element by element.
#[derive(Clone, Copy)]
struct Src {
    ptr: *const f32,
    rs: isize,
    cs: isize,
}

impl Src {
    fn of(a: MatRef<'_, f32>) -> Src {
        Src {
            ptr: a.as_ptr(),
            rs: a.row_stride(),
            cs: a.col_stride(),
        }
    }

    /// The address of element (i, j), which must lie in the matrix.
    #[inline(always)]
    fn ptr_at(self, i: usize, j: usize) -> *const f32 {
        self.ptr
            .wrapping_offset(i as isize * self.rs + j as isize * self.cs)
    }

    /// Element (i, j). Safety: (i, j) lies in the matrix.
    #[inline(always)]
    unsafe fn at(self, i: usize, j: usize) -> f32 {
        // SAFETY: by the caller.
        unsafe { *self.ptr.offset(i as isize * self.rs + j as isize * self.cs) }
    }
}

/// Sizes `out` to `len` elements. Whole tiles the fast paths write are not zeroed first
/// (zeroing costs as much as a fast pack); `zero_from` is where the padding that must be 0
/// starts (`len`: none; 0: all of it).
fn prepare(out: &mut Vec<u16>, len: usize, zero_from: usize) {
    if out.len() < len {
        out.resize(len, 0);
    }
    out.truncate(len);
    out[zero_from..].fill(0);
}

/// Packs `a` (M × K) with depth segments `parts` into `out`: blocks(M) × steps tiles,
/// tile (m, s) at `(m · steps + s) · TILE`. Row by row: a row's depths are one tile row.
/// `simd`: the AVX-512 BF16 fast paths may run (false: element by element, on any CPU; the
/// same bits).
pub(super) fn left(a: MatRef<'_, f32>, parts: &[Part], out: &mut Vec<u16>, simd: bool) {
    let (m, k) = (a.nrows(), a.ncols());
    let s_n = steps(k, parts.len());
    let len = blocks(m) * s_n * TILE;
    let src = Src::of(a);
    if simd && a.col_stride() == 1 && k % 32 == 0 {
        // Only a partial last block of rows has padding.
        prepare(
            out,
            len,
            if m % 16 == 0 {
                len
            } else {
                (m / 16) * s_n * TILE
            },
        );
        for i in 0..m {
            let row0 = (i / 16) * s_n * TILE + (i % 16) * 32;
            for (seg, &part) in parts.iter().enumerate() {
                for s in 0..k / 32 {
                    let at = row0 + (seg * k / 32 + s) * TILE;
                    // SAFETY: row i holds K = 32·(k/32) floats from column 0, and the
                    // tile row at `at` 32 bfloat16; `simd` says AVX-512 BF16 is here.
                    unsafe {
                        pack_simd::left_row(src.ptr_at(i, 32 * s), part, out[at..].as_mut_ptr())
                    };
                }
            }
        }
        return;
    }
    prepare(out, len, 0);
    for i in 0..m {
        let row0 = (i / 16) * s_n * TILE + (i % 16) * 32;
        for (seg, &part) in parts.iter().enumerate() {
            let mut depth = seg * k;
            for col in 0..k {
                let at = row0 + (depth / 32) * TILE + depth % 32;
                // SAFETY: i < M and col < K.
                out[at] = part.of(unsafe { src.at(i, col) });
                depth += 1;
            }
        }
    }
}

/// Packs `b` (K × N) with depth segments `parts` into `out`: blocks(N) × steps tiles,
/// tile (n, s) at `(n · steps + s) · TILE`. `simd` as for [`left`].
pub(super) fn right(b: MatRef<'_, f32>, parts: &[Part], out: &mut Vec<u16>, simd: bool) {
    let (k, n) = (b.nrows(), b.ncols());
    let s_n = steps(k, parts.len());
    let len = blocks(n) * s_n * TILE;
    // Padding: the columns of a partial last block, or the depths past K·parts (then
    // everything is zeroed, as the element-by-element paths need).
    let last_block = if n % 16 == 0 {
        len
    } else {
        (n / 16) * s_n * TILE
    };
    let src = Src::of(b);
    let at = |depth: usize, j: usize| {
        (j / 16) * s_n * TILE
            + (depth / 32) * TILE
            + ((depth % 32) / 2) * 32
            + (j % 16) * 2
            + depth % 2
    };
    let full = n / 16 * 16;
    if simd && b.row_stride() == 1 && k % 32 == 0 {
        prepare(out, len, last_block);
        // Columns are contiguous: 32 depths of a column are one lane of a tile.
        for (seg, &part) in parts.iter().enumerate() {
            for j in 0..n {
                for s in 0..k / 32 {
                    let tile = ((j / 16) * s_n + seg * k / 32 + s) * TILE;
                    // SAFETY: column j holds K = 32·(k/32) floats from row 0, the tile is
                    // whole; `simd` says AVX-512 BF16 is here.
                    unsafe {
                        pack_simd::right_column(
                            src.ptr_at(32 * s, j),
                            part,
                            out[tile..].as_mut_ptr(),
                            j % 16,
                        )
                    };
                }
            }
        }
        return;
    }
    if b.col_stride() == 1 {
        // Rows are contiguous: two rows of b interleave into one tile row, 16 columns at a
        // time; the columns past the last whole 16 go element by element.
        let vector = simd && k % 2 == 0;
        let whole_depth = (k * parts.len()) % 32 == 0;
        prepare(out, len, if vector && whole_depth { last_block } else { 0 });
        for (seg, &part) in parts.iter().enumerate() {
            for row in 0..k {
                let depth = seg * k + row;
                if vector && row % 2 == 0 {
                    for jb in 0..n / 16 {
                        let at = (jb * s_n + depth / 32) * TILE + ((depth % 32) / 2) * 32;
                        // SAFETY: rows `row`, `row + 1` < K hold columns 16jb..16jb + 16.
                        unsafe {
                            pack_simd::right_row_pair(
                                src.ptr_at(row, 16 * jb),
                                src.ptr_at(row + 1, 16 * jb),
                                part,
                                out[at..].as_mut_ptr(),
                            )
                        };
                    }
                }
                let first = if vector { full } else { 0 };
                for j in first..n {
                    // SAFETY: row < K and j < N.
                    out[at(depth, j)] = part.of(unsafe { src.at(row, j) });
                }
            }
        }
    } else {
        prepare(out, len, 0);
        // Columns (or nothing) are contiguous: walk each column down its depth.
        for (seg, &part) in parts.iter().enumerate() {
            for j in 0..n {
                for row in 0..k {
                    // SAFETY: row < K and j < N.
                    out[at(seg * k + row, j)] = part.of(unsafe { src.at(row, j) });
                }
            }
        }
    }
}
