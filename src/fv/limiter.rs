//! Slope limiters for the MUSCL reconstruction: from the two one-sided differences of a cell,
//! the limited difference across it (slope × Δx).

/// Which limited slope the piecewise-linear reconstruction uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limiter {
    /// Zero slope: the first-order Godunov-type scheme (for comparisons).
    FirstOrder,
    /// minmod: the most dissipative TVD slope.
    Minmod,
    /// van Leer's harmonic slope.
    VanLeer,
    /// Monotonised central (van Leer 1977): central difference unless it would overshoot
    /// twice a one-sided one. Sharpest of the three; the default.
    MonotonizedCentral,
}

impl Limiter {
    /// Limited difference across a cell from its backward (`a`) and forward (`b`) differences.
    /// Every choice satisfies `|result| <= 2 min(|a|, |b|)` with the sign of both, so face
    /// values stay between neighbouring averages (what positivity of the depth relies on).
    #[inline]
    pub fn slope(self, a: f64, b: f64) -> f64 {
        if a * b <= 0.0 {
            return 0.0;
        }
        match self {
            Limiter::FirstOrder => 0.0,
            Limiter::Minmod => {
                if a.abs() < b.abs() {
                    a
                } else {
                    b
                }
            }
            Limiter::VanLeer => 2.0 * a * b / (a + b),
            Limiter::MonotonizedCentral => {
                let m = (2.0 * a.abs()).min(2.0 * b.abs()).min(0.5 * (a + b).abs());
                m.copysign(a)
            }
        }
    }
}
