//! A derivative multi-index: the one way the crate names a derivative of a network output,
//! from the graph's leaves through the compiled jet sets to the network's output blocks.

use std::fmt;

/// Most coordinates a problem may have (x, t and two more).
pub const MAX_COORDS: usize = 4;

/// A derivative multi-index: how many times to differentiate along each coordinate.
/// Ordered by total order first, then by coordinate order (value, dx, dt, dxx, dxt, dtt).
/// The network's inputs are the domain's coordinates in order, so index `c` is also the
/// network's input `c`.
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, Default)]
pub struct Deriv(pub [u8; MAX_COORDS]);

impl Ord for Deriv {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.order()
            .cmp(&other.order())
            .then_with(|| other.0.cmp(&self.0))
    }
}

impl PartialOrd for Deriv {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Deriv {
    /// The value itself (no derivative).
    pub const VALUE: Deriv = Deriv([0; MAX_COORDS]);

    /// ∂/∂x_i.
    pub fn d1(i: usize) -> Deriv {
        Deriv::VALUE.bump(i)
    }

    /// ∂²/∂x_i∂x_j (the same component as ∂²/∂x_j∂x_i).
    pub fn d2(i: usize, j: usize) -> Deriv {
        Deriv::VALUE.bump(i).bump(j)
    }

    /// Total order |α|.
    pub fn order(self) -> u32 {
        self.0.iter().map(|&k| k as u32).sum()
    }

    /// This multi-index differentiated once more along coordinate `c`.
    pub fn bump(self, c: usize) -> Deriv {
        let mut d = self;
        d.0[c] += 1;
        d
    }

    /// The coordinates differentiated by, each as often as it is, in increasing order
    /// (`dxt` → [0, 1], `dxx` → [0, 0]).
    pub fn indices(self) -> impl Iterator<Item = usize> {
        (0..MAX_COORDS).flat_map(move |c| std::iter::repeat_n(c, self.0[c] as usize))
    }

    /// The largest coordinate this differentiates by, if any.
    pub fn max_index(self) -> Option<usize> {
        self.indices().last()
    }
}

impl fmt::Display for Deriv {
    /// `value`, or `d0`, `d0d1`, … by coordinate index (names need the graph: see
    /// [`crate::expr::print::component_name`]).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.order() == 0 {
            return write!(f, "value");
        }
        for i in self.indices() {
            write!(f, "d{i}")?;
        }
        Ok(())
    }
}
