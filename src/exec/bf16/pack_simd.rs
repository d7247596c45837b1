//! The packers' fast paths: AVX-512 BF16 rounding of 16 floats at a time
//! (`vcvtneps2bf16`, round to nearest even) for the layouts the network's column-major
//! buffers give, whole tiles only; [`super::pack`] handles everything else element by
//! element. Safety, for every function: the CPU has AVX-512 F/BW/BF16 (implied by every
//! [`super::Tier`] but off) and the pointers address what the docs say.

use std::arch::x86_64::*;

use super::round::Part;
use super::tiles::TILE;

/// 16 floats at `p` rounded to bfloat16 as `part` says.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
#[inline]
unsafe fn round16(p: *const f32, part: Part) -> __m256i {
    // SAFETY: `p` addresses 16 floats (the caller's promise).
    let v = unsafe { _mm512_loadu_ps(p) };
    let hi: __m256i = unsafe { std::mem::transmute(_mm512_cvtneps_pbh(v)) };
    match part {
        Part::Hi => hi,
        Part::Lo => {
            let widened = _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(hi), 16));
            unsafe { std::mem::transmute(_mm512_cvtneps_pbh(_mm512_sub_ps(v, widened))) }
        }
    }
}

/// One tile row of a left operand: 32 contiguous depths at `src` to `dst`.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
pub(super) unsafe fn left_row(src: *const f32, part: Part, dst: *mut u16) {
    // SAFETY: `src` addresses 32 floats and `dst` 32 bfloat16 (the caller's promise).
    unsafe {
        let a = round16(src, part);
        let b = round16(src.add(16), part);
        _mm256_storeu_si256(dst as *mut __m256i, a);
        _mm256_storeu_si256(dst.add(16) as *mut __m256i, b);
    }
}

/// One tile row of a right operand from two source rows (depths d and d + 1), 16
/// contiguous columns each: their values interleaved in VNNI pairs.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
pub(super) unsafe fn right_row_pair(even: *const f32, odd: *const f32, part: Part, dst: *mut u16) {
    // SAFETY: `even`/`odd` address 16 floats each, `dst` 32 bfloat16.
    unsafe {
        let a = round16(even, part);
        let b = round16(odd, part);
        let both = _mm512_inserti64x4(_mm512_castsi256_si512(a), b, 1);
        let pairs = _mm512_set_epi16(
            31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6, 21, 5, 20,
            4, 19, 3, 18, 2, 17, 1, 16, 0,
        );
        _mm512_storeu_si512(dst as *mut _, _mm512_permutexvar_epi16(pairs, both));
    }
}

/// One column's 32 contiguous depths at `src` into a right-operand tile at `tile`, column
/// `lane` (0..16): pair j goes to tile row j.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
pub(super) unsafe fn right_column(src: *const f32, part: Part, tile: *mut u16, lane: usize) {
    // SAFETY: `src` addresses 32 floats, `tile` one whole tile, lane < 16.
    unsafe {
        let a = round16(src, part);
        let b = round16(src.add(16), part);
        let depths = _mm512_inserti64x4(_mm512_castsi256_si512(a), b, 1);
        let rows = _mm512_add_epi32(
            _mm512_mullo_epi32(
                _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
                _mm512_set1_epi32(16),
            ),
            _mm512_set1_epi32(lane as i32),
        );
        _mm512_i32scatter_epi32::<4>(tile as *mut _, rows, depths);
    }
}

const _: () = assert!(TILE == 512);
