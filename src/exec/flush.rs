//! Dropping negligible adjoint entries. They arise where a loss reads a vanishing field and
//! shrink from layer to layer into subnormals, which take x86's slow microcode path in every
//! GEMM they touch (see `Net::chunk_backward`); dropped, they cannot change any gradient
//! entry beyond its rounding.

use super::Float;
use super::simd::Kernel;

/// The magnitude below which an adjoint entry is dropped: MIN_POSITIVE / EPSILON (1e-31 in
/// f32, 1e-292 in f64). Its product with any operand ≥ EPSILON is still a normal float, and
/// a contribution that small cannot change a gradient entry of magnitude ≥ MIN_POSITIVE by
/// more than its rounding.
pub(crate) fn negligible<F: Float>() -> F {
    F::MIN_POSITIVE / F::EPSILON
}

/// Sets entries below [`negligible`] in magnitude to 0.
pub(crate) struct FlushNegligible<'a, F> {
    pub x: &'a mut [F],
}
impl<F: Float> Kernel for FlushNegligible<'_, F> {
    #[inline(always)]
    fn run(self) {
        let t = negligible::<F>();
        for v in self.x.iter_mut() {
            *v = if v.abs() < t {
                <F as Float>::zero()
            } else {
                *v
            };
        }
    }
}
