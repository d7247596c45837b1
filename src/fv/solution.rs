//! What a reference run returns: the grid, snapshots of h and u at the requested times, the
//! mass budget after every step, and counters that show whether the scheme stayed healthy.

/// A uniform grid of `cells` finite volumes on `[x_min, x_max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Left end (the wall).
    pub x_min: f64,
    /// Right end (outflow).
    pub x_max: f64,
    /// Number of cells.
    pub cells: usize,
}

impl Grid {
    /// Cell width.
    pub fn dx(&self) -> f64 {
        (self.x_max - self.x_min) / self.cells as f64
    }

    /// Centre of cell `i`.
    pub fn centre(&self, i: usize) -> f64 {
        self.x_min + (i as f64 + 0.5) * self.dx()
    }

    /// All cell centres.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.cells).map(|i| self.centre(i)).collect()
    }
}

/// The state at one output time: cell averages of h and the depth-averaged velocity u.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time.
    pub t: f64,
    /// Grid the values live on.
    pub grid: Grid,
    /// Cell-average depth, one per cell.
    pub h: Vec<f64>,
    /// Velocity (hu)/h, zero in dry cells.
    pub u: Vec<f64>,
}

impl Snapshot {
    /// Depth at any x in the domain: linear between cell centres, constant in the outer half
    /// cells. Continuous, so threshold crossings are located below the cell width.
    pub fn depth_at(&self, x: f64) -> f64 {
        self.interpolate(&self.h, x)
    }

    /// Velocity at any x, interpolated like [`Snapshot::depth_at`].
    pub fn velocity_at(&self, x: f64) -> f64 {
        self.interpolate(&self.u, x)
    }

    fn interpolate(&self, v: &[f64], x: f64) -> f64 {
        let dx = self.grid.dx();
        let n = self.grid.cells;
        let s = (x - self.grid.x_min) / dx - 0.5;
        if s <= 0.0 {
            return v[0];
        }
        let i = s.floor() as usize;
        if i + 1 >= n {
            return v[n - 1];
        }
        let w = s - i as f64;
        (1.0 - w) * v[i] + w * v[i + 1]
    }

    /// Total mass ∫h dx (compensated sum, so the budget is checked at round-off level).
    pub fn mass(&self) -> f64 {
        compensated_sum(&self.h) * self.grid.dx()
    }
}

/// The mass budget after one step: `mass + outflow - wall_inflow` is conserved to round-off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassSample {
    /// Time.
    pub t: f64,
    /// ∫h dx over the domain.
    pub mass: f64,
    /// Mass that has left through the open end x_max since t = 0.
    pub outflow: f64,
    /// Mass that has entered through the wall at x_min since t = 0 (zero for a correct wall).
    pub wall_inflow: f64,
}

/// Health counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStats {
    /// Accepted time steps.
    pub steps: usize,
    /// Smallest and largest time step taken (the smallest is usually a step cut short to land
    /// on an output time).
    pub dt_min: f64,
    /// Largest time step taken.
    pub dt_max: f64,
    /// Steps redone with a shorter Δt because the second stage exceeded the Courant bound
    /// that positivity needs.
    pub rejected_steps: usize,
    /// Times a cell depth came out negative (round-off) and was set to zero. The scheme is
    /// positivity preserving, so anything but 0 signals a problem.
    pub depth_clamps: usize,
    /// Mass added by those clamps.
    pub clamped_mass: f64,
}

/// Everything a reference run produces.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The grid.
    pub grid: Grid,
    /// Snapshots at the requested output times (and t_final), in time order.
    pub snapshots: Vec<Snapshot>,
    /// Mass budget at t = 0 and after every step.
    pub mass: Vec<MassSample>,
    /// Health counters.
    pub stats: RunStats,
}

impl Solution {
    /// The snapshot taken at time `t` (output times are hit exactly, so this compares exactly
    /// up to a relative 1e-12).
    pub fn snapshot_at(&self, t: f64) -> Option<&Snapshot> {
        self.snapshots
            .iter()
            .find(|s| (s.t - t).abs() <= 1e-12 * t.abs().max(1.0))
    }

    /// The last snapshot: the state at t_final.
    pub fn final_state(&self) -> &Snapshot {
        self.snapshots.last().expect("a run always records t_final")
    }

    /// The mass that left through the open end by the last step, as a fraction of the
    /// initial mass (absolute if that is 0): a loss the budget accounts for, not an error.
    pub fn outflow_fraction(&self) -> f64 {
        let m0 = self.mass[0].mass;
        let scale = if m0 > 0.0 { m0 } else { 1.0 };
        self.mass.last().map_or(0.0, |s| s.outflow / scale)
    }

    /// Largest relative violation of the mass budget over the run:
    /// `max_t |M(t) + outflow(t) - wall_inflow(t) - M(0)| / M(0)` (absolute if M(0) = 0).
    pub fn max_mass_budget_error(&self) -> f64 {
        let m0 = self.mass[0].mass;
        let scale = if m0 > 0.0 { m0 } else { 1.0 };
        self.mass
            .iter()
            .map(|s| (s.mass + s.outflow - s.wall_inflow - m0).abs() / scale)
            .fold(0.0, f64::max)
    }
}

/// Neumaier's compensated sum.
pub(crate) fn compensated_sum(v: &[f64]) -> f64 {
    let mut sum = 0.0f64;
    let mut c = 0.0f64;
    for &x in v {
        let t = sum + x;
        if sum.abs() >= x.abs() {
            c += (sum - t) + x;
        } else {
            c += (x - t) + sum;
        }
        sum = t;
    }
    sum + c
}
