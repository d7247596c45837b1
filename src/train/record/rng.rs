//! The trainer's seeded random stream: where sample points come from.
//!
//! A run must be reproducible from its seed and resumable from a checkpoint bit for bit, so
//! the generator's whole state is a plain value ([`RngState`]) that a checkpoint stores and
//! restores. The generator is xoshiro256++ (Blackman & Vigna) from `rand_xoshiro`, seeded
//! from a `u64` by four splitmix64 outputs; it implements `rand`'s `Rng` so `rand`'s
//! distributions work on it, but the trainer's own draws go through [`TrainRng::uniform`],
//! whose bit-level definition is fixed here rather than borrowed from a `rand` version.

use std::convert::Infallible;

use rand_core::{Rng, SeedableRng, TryRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// 2^-53: the spacing of the 53-bit grid [`TrainRng::uniform`] draws from.
const UNIT_53: f64 = 1.0 / (1u64 << 53) as f64;

/// The complete state of a [`TrainRng`]: the four xoshiro256++ words, in the reference
/// implementation's order `s[0..4]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// xoshiro256++ state words; never all zero.
    pub words: [u64; 4],
}

/// A restored state that no generator can be in.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("random-generator state is all zeros, which xoshiro256++ can never reach")]
pub struct InvalidRngState;

/// The seeded generator behind every random draw of a training run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrainRng {
    inner: Xoshiro256PlusPlus,
}

impl TrainRng {
    /// A generator whose stream depends only on `seed`.
    pub fn from_seed(seed: u64) -> Self {
        TrainRng {
            inner: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// The state to checkpoint: restoring it continues the stream exactly here.
    pub fn state(&self) -> RngState {
        let bytes = self.inner.state();
        let mut words = [0u64; 4];
        for (w, chunk) in words.iter_mut().zip(bytes.chunks_exact(8)) {
            *w = u64::from_le_bytes(chunk.try_into().expect("8-byte chunk"));
        }
        RngState { words }
    }

    /// Rebuilds the generator from a checkpointed state.
    ///
    /// The all-zero state is rejected rather than silently remapped (as `from_seed` of
    /// `rand_xoshiro` would), since a resumed run must continue the stream it saved or fail.
    pub fn from_state(state: &RngState) -> Result<Self, InvalidRngState> {
        if state.words == [0; 4] {
            return Err(InvalidRngState);
        }
        let mut bytes = [0u8; 32];
        for (chunk, w) in bytes.chunks_exact_mut(8).zip(state.words) {
            chunk.copy_from_slice(&w.to_le_bytes());
        }
        Ok(TrainRng {
            inner: Xoshiro256PlusPlus::from_seed(bytes),
        })
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// Uniform on [0, 1): the top 53 bits of the next word times 2^-53, so every value is a
    /// multiple of 2^-53 and 1 is never returned.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * UNIT_53
    }

    /// Uniform on [lo, hi) for finite `lo < hi`, as `lo + (hi - lo)·u`.
    ///
    /// Rounding can carry `lo + (hi - lo)·u` up to `hi` when u is close to 1; such a draw is
    /// discarded and redrawn, which keeps the half-open interval without biasing the rest.
    #[inline]
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        debug_assert!(lo < hi && (hi - lo).is_finite(), "uniform_in({lo}, {hi})");
        loop {
            let x = lo + (hi - lo) * self.uniform();
            if x < hi {
                return x;
            }
        }
    }
}

/// Lets `rand`'s distributions draw from the trainer's stream.
impl TryRng for TrainRng {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.inner.next_u32())
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.inner.next_u64())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        self.inner.fill_bytes(dst);
        Ok(())
    }
}
