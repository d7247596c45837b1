//! Matrix products with bfloat16 operands and float32 accumulation, for the network's GEMMs
//! at reduced operand precision, on the best path the CPU has: Intel AMX tiles
//! (`tdpbf16ps`), else AVX-512 BF16 dot products (`vdpbf16ps`, e.g. AMD Zen 4), else none.
//!
//! - [`detect`]: which [`Tier`] this process runs, once per process; `TALUS_BF16` forces a
//!   lower one.
//! - [`round`]: rounding float32 to bfloat16, and the hi/lo split of the 3-product mode.
//! - [`pack`]: operands rounded and laid out as the tiles load them; both tiers read them.
//! - [`tiles`]: the AMX tile instructions (stable `asm!`: Rust's AMX intrinsics are
//!   unstable); [`dot`]: the AVX-512 BF16 kernel.
//! - [`gemm`]: `dst (+)= lhs · rhs` for strided float32 matrices, through the above.
//! - [`emulate`]: the AVX-512 BF16 kernel's arithmetic in scalar code, for tests on any CPU.
//!
//! Where neither runs, [`gemm::gemm`] says so and the caller runs its float32 GEMM.

pub mod detect;
mod dot;
pub mod emulate;
pub mod gemm;
mod pack;
mod pack_simd;
pub mod round;
mod tiles;

pub use detect::{Tier, available, tier};
pub use gemm::{LowPrecision, Reuse, gemm, gemm_reusing};
