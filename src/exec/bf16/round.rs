//! bfloat16: the top 16 bits of a float32 (8 exponent bits, 7 stored mantissa bits, a
//! relative rounding error of at most 2⁻⁸ = 0.39 %).

/// `v` rounded to the nearest bfloat16 (ties to even), as its bits. NaN stays NaN.
#[inline]
pub fn round(v: f32) -> u16 {
    let bits = v.to_bits();
    if v.is_nan() {
        return ((bits >> 16) | 0x40) as u16;
    }
    let lsb = (bits >> 16) & 1;
    (bits.wrapping_add(0x7fff + lsb) >> 16) as u16
}

/// The float32 a bfloat16's bits stand for.
#[inline]
pub fn widen(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// `v ≈ hi + lo` with both bfloat16: `hi` the rounding of `v`, `lo` that of the remainder,
/// which leaves an error near 2⁻¹⁶ relative (the 3-product mode's operands).
#[inline]
pub fn split(v: f32) -> (u16, u16) {
    let hi = round(v);
    (hi, round(v - widen(hi)))
}

/// Which bfloat16 part of an operand a depth segment holds.
#[derive(Clone, Copy)]
pub(super) enum Part {
    /// The rounding of the value.
    Hi,
    /// The rounding of what `Hi` leaves.
    Lo,
}

impl Part {
    #[inline(always)]
    pub(super) fn of(self, v: f32) -> u16 {
        match self {
            Part::Hi => round(v),
            Part::Lo => split(v).1,
        }
    }
}
