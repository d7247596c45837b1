//! fv: a finite-volume reference solver for the depth-averaged Savage–Hutter model, independent
//! of the PINN. It generates the synthetic "twin" observation record (front and rear edges at
//! the observation times) and the fields h(x, t), u(x, t) that trained networks are checked
//! against.
//!
//! # Model and API
//!
//! `h_t + (hu)_x = 0`, `u_t + u u_x = sin ζ − tan δ cos ζ [sgn u] − β0 h_x`,
//! `β0 = ε k(u_x) cos ζ`, on `[x_min, x_max]` with a rigid wall at `x_min` and open outflow at
//! `x_max`. A [`Problem`] holds ζ(x), h0(x), u0(x) and k(u_x) as closures and tan δ, ε, the
//! domain and the [`FrictionLaw`] as numbers, so a spec (or a test) supplies every value; a
//! [`SolverConfig`] holds cells, Courant number, final and output times and scheme options.
//! [`simulate`] returns a [`Solution`]: [`Snapshot`]s at the output times (landed on exactly),
//! the mass budget after every step, and health counters. [`Snapshot::edges`] and
//! [`edge_trajectory`] read edges the paper's way ([`EdgeSampling`]: n uniform points, outermost
//! points with h > threshold), reporting [`Edges::Dry`] and [`Edges::Split`] as such (the rule is `analysis::edges`). The
//! `write_*_csv` functions write snapshots (`t,x,h,u`), edges (`t,x_front,x_rear,segments`)
//! and the mass budget.
//!
//! # Scheme
//!
//! Conservative variables (h, q = hu) as cell averages (initial averages by adaptive Gauss
//! quadrature, so a kink of h0 costs nothing). Each stage reconstructs h and u piecewise
//! linearly with a limiter ([`Limiter`], MC by default; the u slope is dropped next to a dry
//! cell), solves an HLL Riemann problem at each face with Davis speeds `u ± sqrt(β0 h)` (β0
//! the larger of the two cells') and, against a dry state, the exact dam-break front speed
//! `u ± 2c`, and advances with SSP-RK2 (Heun). Δt = cfl Δx / max signal speed of the first
//! stage; if the second stage's speeds break the positivity bound (Courant ½), the step is
//! redone shorter. Output times are hit exactly (the remainder is split evenly rather than
//! leaving a sliver step).
//!
//! **Pressure.** The paper's term is non-conservative, `−β0 h h_x`, with β0 varying in x
//! (through ζ) and with the flow (through k). The flux form `(½β0h²)_x` equals
//! `β0 h h_x + ½h² ∂xβ0`, i.e. it adds a force `−½h² ∂xβ0` the paper does not have. Instead
//! the momentum flux is split: HLL supplies an advective part and a face value P of "½h²"
//! (its HLL average), and cell i applies its own coefficient, frozen in the cell:
//! `−β0_i (P_{i+½} − P_{i−½}) / Δx`. Since ∂x(½h²) = h h_x exactly, this is a consistent
//! (second-order) discretisation of `−β0 h h_x` with no ∂xβ0 term. Equivalently it is the
//! flux form with face coefficients plus the compensating source
//! `[(β0_{i+½} − β0_i) P_{i+½} − (β0_{i−½} − β0_i) P_{i−½}] / Δx`, evaluated with the same
//! face values, so the two cancel exactly. Mass fluxes are single-valued, so mass is
//! conserved to round-off; momentum is not a conserved quantity of this model anyway. A
//! wedge resting against the wall on a curved bed (h_x = (tan ζ − tan δ)/(εk)) stays put to
//! 2e-5 in L1 with 800 cells, over 2,000 times closer than the flux-form equilibrium is
//! (tests/fv_positivity.rs).
//!
//! **k(u_x).** Per cell, from the central difference of the neighbouring cell velocities
//! (one-sided next to a dry cell; a dry cell takes its wet neighbour's value). The limited
//! slope is not used: at every velocity extremum the limiter returns 0 and would switch k to
//! k(0) there, which the equation does not ask for. Then `β0_i = ε k_i cos ζ_i`.
//!
//! **Sources and friction.** Gravity and `AsPrinted` friction, `h_i (sin ζ_i − tan δ cos ζ_i)`,
//! are explicit. `Coulomb` friction is implicit in its sign and explicit in h: after each
//! Euler stage `q* = q + Δt (fluxes + gravity)`, then `q = 0` if `|q*| ≤ Δt h μ cos ζ`, else
//! `q* ∓ Δt h μ cos ζ` — friction stops material but never reverses it, and wherever u keeps
//! its sign the step equals the AsPrinted one. A cell held in both stages is at rest (the RK
//! average would otherwise only halve its momentum each step), and no mass or momentum
//! crosses a face between held (or dry) cells: HLL's dissipation there would collapse the
//! reconstruction jump that static friction holds, making a deposit creep. A Coulomb pile
//! inside the friction cone settles by < 3e-4 and then does not change at all.
//!
//! **Wet/dry and boundaries.** Limited face depths lie between neighbouring averages, so HLL
//! with the dry-front speeds at Courant ≤ ½ keeps h ≥ 0 ([`RunStats::depth_clamps`] counts
//! any round-off negative; it was 0 in every run measured here). A cell with h ≤ `dry_depth` is dry:
//! zero velocity and no outgoing flux. The wall is a mirror ghost (h even, u odd), which makes
//! the wall mass flux exactly zero; the outlet copies the last cell.
//!
//! # Measured
//!
//! Convergence on the exact parabolic cap (second order in L1, tests/fv_exact.rs), the
//! convergence of the chute's edges in the cell count, and how the two friction laws part
//! after t ≈ 13.2 are in docs/reference-solver.md, where they can be kept current.

mod config;
mod csv;
mod edges;
mod error;
pub mod from_spec;
mod hll;
mod limiter;
pub mod model_check;
pub mod outputs;
mod problem;
pub mod role_ranges;
mod solution;
mod solver;
pub mod twin;

pub use config::{MAX_CELLS, MIN_CELLS, SolverConfig};
pub use csv::{write_edges_csv, write_mass_csv, write_snapshots_csv};
pub use edges::{EdgeRow, EdgeSampling, Edges, edge_trajectory, edges_from_samples};
pub use error::FvError;
pub use limiter::Limiter;
pub use problem::{FrictionLaw, Problem, Profile};
pub use solution::{Grid, MassSample, RunStats, Snapshot, Solution};
pub use solver::simulate;
