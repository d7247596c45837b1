//! Matrix products on Intel AMX tiles: bfloat16 operands, float32 accumulation
//! (`tdpbf16ps`), float32 results, for the network's GEMMs at reduced operand precision.
//!
//! - [`detect`]: whether this CPU and kernel let the process use the tiles (CPUID, XCR0 and
//!   the `arch_prctl` permission), once per process; `TALUS_AMX=off` forces the fallback.
//! - [`bf16`]: rounding float32 to bfloat16, and the hi/lo split of the 3-product mode.
//! - [`pack`]: operands rounded and laid out as the tiles load them.
//! - [`tiles`]: the tile instructions themselves (stable `asm!`: Rust's AMX intrinsics are
//!   unstable).
//! - [`gemm`]: `dst (+)= lhs · rhs` for strided float32 matrices, through the above.
//!
//! Where AMX is missing, [`gemm::gemm`] says so and the caller runs its float32 GEMM.

pub mod bf16;
pub mod detect;
pub mod gemm;
mod pack;
mod pack_simd;
mod tiles;

pub use detect::available;
pub use gemm::{LowPrecision, Reuse, gemm, gemm_reusing};
