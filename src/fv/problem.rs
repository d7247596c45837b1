//! The physical problem the reference solver integrates: bed geometry, initial pile, closure
//! and constants, all as data so the caller (a spec file, a test) decides every number.

use std::fmt;

/// A scalar profile or closure: ζ(x), h0(x), u0(x) or k(u_x).
pub type Profile = Box<dyn Fn(f64) -> f64 + Send + Sync>;

/// How basal friction enters the momentum balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrictionLaw {
    /// The paper's equation as printed: `- tan δ cos ζ` with no sign of u. Material always
    /// feels the constant acceleration `sin ζ - tan δ cos ζ`, so where ζ < δ it decelerates,
    /// turns and slides back upslope instead of stopping.
    AsPrinted,
    /// Coulomb friction opposing motion, `- tan δ cos ζ sgn(u)`, with the set-valued sign at
    /// u = 0: material at rest stays at rest while the driving force is within the friction
    /// limit.
    Coulomb,
}

/// A depth-averaged Savage–Hutter problem on `[x_min, x_max]` (non-dimensional):
///
/// `h_t + (h u)_x = 0`,
/// `u_t + u u_x = sin ζ(x) - tan δ cos ζ(x) [sgn u] - β0 h_x`, `β0 = ε k(u_x) cos ζ(x)`,
///
/// with a rigid reflective wall at `x_min` and open (transmissive) outflow at `x_max`.
pub struct Problem {
    /// Upslope end of the domain, where the rigid back wall stands.
    pub x_min: f64,
    /// Downslope end of the domain (open outflow).
    pub x_max: f64,
    /// Local bed inclination ζ(x) in radians; must stay inside (-π/2, π/2).
    pub bed_angle: Profile,
    /// Initial depth h0(x) ≥ 0.
    pub h0: Profile,
    /// Initial depth-averaged velocity u0(x).
    pub u0: Profile,
    /// Earth-pressure coefficient as a function of the strain rate, k(u_x) ≥ 0.
    pub earth_pressure: Profile,
    /// tan δ, δ the basal friction angle (≥ 0).
    pub tan_delta: f64,
    /// Aspect ratio ε > 0.
    pub epsilon: f64,
    /// Sign convention of the friction term.
    pub friction: FrictionLaw,
}

impl fmt::Debug for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Problem")
            .field("x_min", &self.x_min)
            .field("x_max", &self.x_max)
            .field("tan_delta", &self.tan_delta)
            .field("epsilon", &self.epsilon)
            .field("friction", &self.friction)
            .finish_non_exhaustive()
    }
}
