//! The floating-point type the numeric engine is generic over (f32 by default, f64 on request).
//!
//! One small trait instead of a numeric-tower dependency: the tape, the network and the
//! optimisers need exactly these operations, and faer needs `RealField` for its GEMMs.

use std::fmt::{Debug, Display};

/// A real float usable by the tape, the network jets, faer GEMMs and the optimisers.
pub trait Float:
    faer::traits::RealField
    + Copy
    + Send
    + Sync
    + Debug
    + Display
    + Default
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::ops::AddAssign
    + std::ops::SubAssign
    + std::ops::MulAssign
    + std::ops::DivAssign
    + std::iter::Sum
    + 'static
{
    /// Name for logs and run records ("f32" / "f64").
    const NAME: &'static str;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Smallest positive normal value (below it, floats are subnormal).
    const MIN_POSITIVE: Self;
    /// Bytes of one value in memory and in files.
    const BYTES: usize;
    /// Whether the network's products of this type can take bfloat16 operands (float32's
    /// do, on the bfloat16 tier; float64's stay float64).
    const BF16_OPERANDS: bool;
    /// Appends the value's little-endian bytes ([`Float::BYTES`] of them).
    fn push_le_bytes(self, out: &mut Vec<u8>);
    /// Appends the shortest decimal that parses back to this very value of this type: an
    /// f32 widened to f64 would print with f64's longer digits.
    fn push_shortest(self, out: &mut String);
    /// Parses a decimal to the nearest value of this type (correctly rounded).
    fn parse_nearest(s: &str) -> Option<Self>;
    /// Converts from f64 (rounding for f32).
    fn from_f64(v: f64) -> Self;
    /// Widens to f64.
    fn to_f64(self) -> f64;
    /// 0.
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// 1.
    fn one() -> Self {
        Self::from_f64(1.0)
    }
    /// e^self.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Tangent.
    fn tan(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Hyperbolic tangent in branch-free, call-free arithmetic (within a few ulps of `tanh`),
    /// so loops over slices vectorise; the network's activation uses it.
    fn tanh_fast(self) -> Self;
    /// e^self in branch-free, call-free arithmetic (within a few ulps of `exp`), so loops
    /// over slices vectorise.
    fn exp_fast(self) -> Self;
    /// self^p for a float exponent.
    fn powf(self, p: Self) -> Self;
    /// self^n for an integer exponent.
    fn powi(self, n: i32) -> Self;
    /// ln(1 + e^self) without overflow, in branch-free, call-free arithmetic (within a few
    /// ulps), so loops over slices vectorise.
    fn ln_1p_exp(self) -> Self;
    /// The larger of two values (NaN-propagating is not required).
    fn max(self, o: Self) -> Self;
    /// The smaller of two values.
    fn min(self, o: Self) -> Self;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// `dst (+)= lhs · rhs` with bfloat16 operands (rounded as `mode` says) on the bfloat16 tier (AMX tiles or AVX-512 BF16),
    /// `rhs` packed once per `reuse` (see [`super::bf16::Reuse`]); false, with `dst`
    /// untouched, where that cannot run (float64, or no bfloat16 tier).
    fn low_precision_gemm(
        dst: faer::MatMut<'_, Self>,
        accum: faer::Accum,
        lhs: faer::MatRef<'_, Self>,
        rhs: faer::MatRef<'_, Self>,
        mode: super::bf16::LowPrecision,
        reuse: Option<super::bf16::Reuse>,
    ) -> bool;
}

/// What float64 does for [`Float::low_precision_gemm`]: its products stay float64.
fn no_low_precision(
    _: faer::MatMut<'_, f64>,
    _: faer::Accum,
    _: faer::MatRef<'_, f64>,
    _: faer::MatRef<'_, f64>,
    _: super::bf16::LowPrecision,
    _: Option<super::bf16::Reuse>,
) -> bool {
    false
}

macro_rules! impl_float {
    ($t:ty, $name:literal, $bf16:literal, $tanh_fast:path, $exp_fast:path, $ln_1p_unit:path, $low_gemm:path) => {
        impl Float for $t {
            const NAME: &'static str = $name;
            const EPSILON: Self = <$t>::EPSILON;
            const MIN_POSITIVE: Self = <$t>::MIN_POSITIVE;
            const BYTES: usize = std::mem::size_of::<$t>();
            const BF16_OPERANDS: bool = $bf16;
            #[inline(always)]
            fn push_le_bytes(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn push_shortest(self, out: &mut String) {
                use std::fmt::Write as _;
                write!(out, "{self:e}").expect("write to String");
            }
            fn parse_nearest(s: &str) -> Option<Self> {
                s.parse::<$t>().ok()
            }
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <$t>::cos(self)
            }
            #[inline(always)]
            fn tan(self) -> Self {
                <$t>::tan(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline(always)]
            fn tanh_fast(self) -> Self {
                $tanh_fast(self)
            }
            #[inline(always)]
            fn exp_fast(self) -> Self {
                $exp_fast(self)
            }
            #[inline(always)]
            fn powf(self, p: Self) -> Self {
                <$t>::powf(self, p)
            }
            #[inline(always)]
            fn powi(self, n: i32) -> Self {
                <$t>::powi(self, n)
            }
            #[inline(always)]
            fn ln_1p_exp(self) -> Self {
                // ln(1 + e^z) = max(z, 0) + ln(1 + e^-|z|); never overflows.
                let pos = if self > 0.0 { self } else { 0.0 };
                pos + $ln_1p_unit($exp_fast(-self.abs()))
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            fn low_precision_gemm(
                dst: faer::MatMut<'_, Self>,
                accum: faer::Accum,
                lhs: faer::MatRef<'_, Self>,
                rhs: faer::MatRef<'_, Self>,
                mode: super::bf16::LowPrecision,
                reuse: Option<super::bf16::Reuse>,
            ) -> bool {
                $low_gemm(dst, accum, lhs, rhs, mode, reuse)
            }
        }
    };
}
impl_float!(
    f32,
    "f32",
    true,
    super::simd::tanh_f32,
    super::simd::exp_f32,
    super::simd::ln_1p_unit_f32,
    super::bf16::gemm_reusing
);
impl_float!(
    f64,
    "f64",
    false,
    super::simd::tanh_f64,
    super::simd::exp_f64,
    super::simd::ln_1p_unit_f64,
    no_low_precision
);

/// The engine's elementary functions for the built-ins' value kernels
/// (`expr::builtins::Real`): the branch-free exp, tanh and ln(1 + e^x) of [`Float`], which
/// vectorise inside the tape's loops, and the standard library's for the rest.
pub struct Vectorised<F>(std::marker::PhantomData<F>);

impl<F: Float> crate::expr::builtins::Real for Vectorised<F> {
    type F = F;
    #[inline(always)]
    fn num(c: f64) -> F {
        F::from_f64(c)
    }
    #[inline(always)]
    fn sin(x: F) -> F {
        Float::sin(x)
    }
    #[inline(always)]
    fn cos(x: F) -> F {
        Float::cos(x)
    }
    #[inline(always)]
    fn tan(x: F) -> F {
        Float::tan(x)
    }
    #[inline(always)]
    fn exp(x: F) -> F {
        x.exp_fast()
    }
    #[inline(always)]
    fn ln(x: F) -> F {
        Float::ln(x)
    }
    #[inline(always)]
    fn sqrt(x: F) -> F {
        Float::sqrt(x)
    }
    #[inline(always)]
    fn abs(x: F) -> F {
        Float::abs(x)
    }
    #[inline(always)]
    fn tanh(x: F) -> F {
        x.tanh_fast()
    }
    #[inline(always)]
    fn ln_1p_exp(x: F) -> F {
        Float::ln_1p_exp(x)
    }
    #[inline(always)]
    fn sigmoid(x: F) -> F {
        // e^-|x| never overflows; σ(x) = 1/(1+e) for x >= 0, e/(1+e) below.
        let one = <F as Float>::one();
        let e = (-Float::abs(x)).exp_fast();
        let s = one / (one + e);
        if x >= <F as Float>::zero() { s } else { e * s }
    }
    #[inline(always)]
    fn max(x: F, y: F) -> F {
        Float::max(x, y)
    }
    #[inline(always)]
    fn min(x: F, y: F) -> F {
        Float::min(x, y)
    }
}
