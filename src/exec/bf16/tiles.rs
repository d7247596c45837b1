//! The AMX tile instructions, in stable `asm!`. Every tile is configured 16 rows × 64 bytes:
//! an accumulator holds 16 × 16 float32, an operand 16 × 32 bfloat16. Operand tiles are
//! stored contiguously (1 KiB each, rows 64 bytes apart), as [`super::pack`] lays them out.
//!
//! Register use: tmm0–tmm3 accumulate a 2 × 2 block of 16 × 16 results (tmm0 alone for a
//! single tile), tmm4–tmm5 hold left operands, tmm6–tmm7 right operands (VNNI pairs).
//!
//! Safety, for every function here: the caller has checked [`super::available`] (the CPU has
//! AMX-BF16 and the kernel granted the tile data), and the pointers address whole tiles.

use std::arch::asm;

/// bfloat16 elements in one operand tile (16 rows of 32).
pub(super) const TILE: usize = 16 * 32;

/// Bytes between the rows of every tile.
const STRIDE: usize = 64;

/// The tile configuration: palette 1, eight tiles of 16 rows × 64 bytes.
#[repr(C, align(64))]
struct Config([u8; 64]);

impl Config {
    fn sixteen_by_sixty_four() -> Config {
        let mut c = [0u8; 64];
        c[0] = 1; // palette 1
        for t in 0..8 {
            c[16 + 2 * t..18 + 2 * t].copy_from_slice(&(STRIDE as u16).to_le_bytes());
            c[48 + t] = 16;
        }
        Config(c)
    }
}

/// Configures this thread's tiles (once per product: the configuration is per thread).
pub(super) unsafe fn configure() {
    let cfg = Config::sixteen_by_sixty_four();
    // SAFETY: see the module docs; `cfg` is a valid 64-byte configuration.
    unsafe { asm!("ldtilecfg [{}]", in(reg) cfg.0.as_ptr(), options(nostack, readonly)) };
}

/// Returns this thread's tiles to the initial state (smaller context switches).
pub(super) unsafe fn release() {
    // SAFETY: see the module docs.
    unsafe { asm!("tilerelease", options(nostack, nomem)) };
}

/// tmm0–tmm3 = 0.
pub(super) unsafe fn zero_2x2() {
    // SAFETY: see the module docs.
    unsafe {
        asm!(
            "tilezero tmm0",
            "tilezero tmm1",
            "tilezero tmm2",
            "tilezero tmm3",
            options(nostack, nomem)
        )
    };
}

/// [tmm0 tmm1; tmm2 tmm3] += [a0; a1] · [b0 b1] for one 32-deep step.
pub(super) unsafe fn step_2x2(a0: *const u16, a1: *const u16, b0: *const u16, b1: *const u16) {
    // SAFETY: see the module docs; each pointer addresses one 1 KiB tile.
    unsafe {
        asm!(
            "tileloadd tmm4, [{a0} + {s}*1]",
            "tileloadd tmm6, [{b0} + {s}*1]",
            "tileloadd tmm5, [{a1} + {s}*1]",
            "tileloadd tmm7, [{b1} + {s}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "tdpbf16ps tmm1, tmm4, tmm7",
            "tdpbf16ps tmm2, tmm5, tmm6",
            "tdpbf16ps tmm3, tmm5, tmm7",
            a0 = in(reg) a0,
            a1 = in(reg) a1,
            b0 = in(reg) b0,
            b1 = in(reg) b1,
            s = in(reg) STRIDE,
            options(nostack, readonly)
        )
    };
}

/// Stores tmm0–tmm3 to four 16 × 16 float32 blocks at `c` (1 KiB apart, in that order).
pub(super) unsafe fn store_2x2(c: *mut f32) {
    // SAFETY: see the module docs; `c` addresses 4 KiB, four contiguous 16 × 16 blocks.
    unsafe { store_2x2_to([c, c.add(256), c.add(512), c.add(768)], STRIDE) };
}

/// tmm0 = 0.
pub(super) unsafe fn zero_1x1() {
    // SAFETY: see the module docs.
    unsafe { asm!("tilezero tmm0", options(nostack, nomem)) };
}

/// tmm0 += a · b for one 32-deep step.
pub(super) unsafe fn step_1x1(a: *const u16, b: *const u16) {
    // SAFETY: see the module docs; each pointer addresses one 1 KiB tile.
    unsafe {
        asm!(
            "tileloadd tmm4, [{a} + {s}*1]",
            "tileloadd tmm6, [{b} + {s}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            a = in(reg) a,
            b = in(reg) b,
            s = in(reg) STRIDE,
            options(nostack, readonly)
        )
    };
}

/// Stores tmm0 to a 16 × 16 float32 block at `c`.
pub(super) unsafe fn store_1x1(c: *mut f32) {
    // SAFETY: see the module docs; `c` addresses 1 KiB.
    unsafe {
        asm!(
            "tilestored [{c} + {s}*1], tmm0",
            c = in(reg) c,
            s = in(reg) STRIDE,
            options(nostack)
        )
    };
}

/// tmm0–tmm3 = the four 16 × 16 float32 blocks at `c` (rows `stride` bytes apart): a
/// product that adds to its result starts from it.
pub(super) unsafe fn load_2x2(c: [*const f32; 4], stride: usize) {
    // SAFETY: see the module docs; each pointer addresses 16 rows of 16 floats.
    unsafe {
        asm!(
            "tileloadd tmm0, [{c0} + {s}*1]",
            "tileloadd tmm1, [{c1} + {s}*1]",
            "tileloadd tmm2, [{c2} + {s}*1]",
            "tileloadd tmm3, [{c3} + {s}*1]",
            c0 = in(reg) c[0],
            c1 = in(reg) c[1],
            c2 = in(reg) c[2],
            c3 = in(reg) c[3],
            s = in(reg) stride,
            options(nostack, readonly)
        )
    };
}

/// Stores tmm0–tmm3 to the four 16 × 16 float32 blocks at `c` (rows `stride` bytes apart).
pub(super) unsafe fn store_2x2_to(c: [*mut f32; 4], stride: usize) {
    // SAFETY: see the module docs; each pointer addresses 16 rows of 16 floats.
    unsafe {
        asm!(
            "tilestored [{c0} + {s}*1], tmm0",
            "tilestored [{c1} + {s}*1], tmm1",
            "tilestored [{c2} + {s}*1], tmm2",
            "tilestored [{c3} + {s}*1], tmm3",
            c0 = in(reg) c[0],
            c1 = in(reg) c[1],
            c2 = in(reg) c[2],
            c3 = in(reg) c[3],
            s = in(reg) stride,
            options(nostack)
        )
    };
}
