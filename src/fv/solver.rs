//! The time loop and the semi-discrete right-hand side: MUSCL reconstruction of (h, u), HLL
//! fluxes with a per-cell earth-pressure coefficient, sources, the Coulomb projection, and
//! SSP-RK2 steps that land exactly on the output times. The scheme is explained in the `fv`
//! module docs.

use super::config::SolverConfig;
use super::error::FvError;
use super::hll::{FaceFlux, hll};
use super::limiter::Limiter;
use super::problem::{FrictionLaw, Problem};
use super::solution::{Grid, MassSample, RunStats, Snapshot, Solution, compensated_sum};

/// Ghost cells on each side (the MUSCL stencil reaches two cells).
const G: usize = 2;

/// Integrates `problem` with `config` and returns snapshots at the output times, the mass
/// budget after every step and run counters.
pub fn simulate(problem: &Problem, config: &SolverConfig) -> Result<Solution, FvError> {
    let times = config.validated_output_times()?;
    validate_scalars(problem)?;
    let grid = Grid {
        x_min: problem.x_min,
        x_max: problem.x_max,
        cells: config.cells,
    };
    let mut s = Stepper::new(problem, config, grid)?;
    let mut u = initial_state(problem, grid, config.dry_depth)?;
    let mut u1 = State::zeros(grid.cells);
    let mut u2 = State::zeros(grid.cells);

    let mut stats = RunStats {
        dt_min: f64::INFINITY,
        ..RunStats::default()
    };
    let mut budget = MassSample {
        t: 0.0,
        mass: mass(&u.h, grid.dx()),
        outflow: 0.0,
        wall_inflow: 0.0,
    };
    let mut mass_log = vec![budget];
    let mut snapshots = Vec::with_capacity(times.len());
    let positivity_cfl = if config.limiter == Limiter::FirstOrder {
        1.0
    } else {
        0.5
    };
    let mut t = 0.0;
    for &target in &times {
        while t < target {
            if stats.steps >= config.max_steps {
                return Err(FvError::TooManySteps {
                    max_steps: config.max_steps,
                    t,
                });
            }
            // Stage 1 also yields the signal speeds that set Δt (the Euler update is linear in
            // Δt once the right-hand side is known).
            let f1 = s.rhs(&u, t)?;
            let mut speed = f1.max_speed;
            let (dt, last, f2) = loop {
                let (dt, last) = step_length(config.cfl * grid.dx(), speed, target - t);
                let clamps1 = s.euler(&u, dt, &mut u1);
                let f2 = s.rhs(&u1, t + dt)?;
                // Positivity needs the Courant bound in the second stage too; a thin cell
                // that drains in stage 1 can speed up, so redo the step if it was exceeded.
                if dt * f2.max_speed <= positivity_cfl * grid.dx() {
                    stats.add_clamps(clamps1);
                    break (dt, last, f2);
                }
                stats.rejected_steps += 1;
                speed = speed.max(f2.max_speed);
                s.rhs(&u, t)?;
            };
            stats.add_clamps(s.euler(&u1, dt, &mut u2));
            for i in 0..grid.cells {
                u.h[i] = 0.5 * (u.h[i] + u2.h[i]);
                // Held in both stages means friction dominated the whole step: the cell is at
                // rest now (averaging ½(q^n + 0) would only halve its momentum each step).
                u.held[i] = u1.held[i] && u2.held[i];
                u.q[i] = if u.held[i] {
                    0.0
                } else {
                    desingularise(u.h[i], 0.5 * (u.q[i] + u2.q[i]), config.dry_depth)
                };
            }
            if let Some(cell) =
                (0..grid.cells).find(|&i| !(u.h[i].is_finite() && u.q[i].is_finite()))
            {
                return Err(FvError::NonFinite { t, cell });
            }
            t = if last { target } else { t + dt };
            stats.steps += 1;
            stats.dt_min = stats.dt_min.min(dt);
            stats.dt_max = stats.dt_max.max(dt);
            budget.outflow += 0.5 * dt * (f1.outflow + f2.outflow);
            budget.wall_inflow += 0.5 * dt * (f1.wall_inflow + f2.wall_inflow);
            budget.t = t;
            budget.mass = mass(&u.h, grid.dx());
            mass_log.push(budget);
        }
        snapshots.push(Snapshot {
            t: target,
            grid,
            h: u.h.clone(),
            u: (0..grid.cells)
                .map(|i| velocity(u.h[i], u.q[i], config.dry_depth))
                .collect(),
        });
    }
    if stats.steps == 0 {
        stats.dt_min = 0.0;
    }
    Ok(Solution {
        grid,
        snapshots,
        mass: mass_log,
        stats,
    })
}

/// Conservative state: depth, momentum, and which cells Coulomb friction holds at rest.
struct State {
    h: Vec<f64>,
    q: Vec<f64>,
    /// The last friction projection clamped this cell's momentum to zero (always false for
    /// `AsPrinted`, and false initially: a cell is only "held" once friction has held it).
    held: Vec<bool>,
}

impl State {
    fn zeros(n: usize) -> Self {
        State {
            h: vec![0.0; n],
            q: vec![0.0; n],
            held: vec![false; n],
        }
    }
}

/// Δt from the CFL numerator `cfl_dx` and the signal speed, landing exactly on an output time
/// `remaining` ahead: when two CFL steps would overshoot it, the rest is split evenly instead
/// of leaving a sliver step. Returns (Δt, lands on the target).
fn step_length(cfl_dx: f64, speed: f64, remaining: f64) -> (f64, bool) {
    let dt_cfl = if speed > 0.0 {
        cfl_dx / speed
    } else {
        f64::INFINITY
    };
    if dt_cfl >= remaining {
        (remaining, true)
    } else if 2.0 * dt_cfl >= remaining {
        (0.5 * remaining, false)
    } else {
        (dt_cfl, false)
    }
}

fn validate_scalars(p: &Problem) -> Result<(), FvError> {
    if !(p.x_min.is_finite() && p.x_max.is_finite() && p.x_min < p.x_max) {
        return Err(FvError::BadDomain {
            x_min: p.x_min,
            x_max: p.x_max,
        });
    }
    if !(p.tan_delta.is_finite() && p.tan_delta >= 0.0) {
        return Err(FvError::BadParameter {
            name: "tan_delta",
            value: p.tan_delta,
            requirement: "finite and >= 0",
        });
    }
    if !(p.epsilon.is_finite() && p.epsilon > 0.0) {
        return Err(FvError::BadParameter {
            name: "epsilon",
            value: p.epsilon,
            requirement: "finite and > 0",
        });
    }
    Ok(())
}

/// Cell averages of h0 and h0·u0 by adaptive Gauss–Legendre quadrature: a kink of h0 (the
/// edge of a pile) is bisected down to round-off instead of costing O(Δx²) in its cell, so
/// the discrete initial mass equals ∫h0 dx.
fn initial_state(p: &Problem, grid: Grid, dry: f64) -> Result<State, FvError> {
    let dx = grid.dx();
    let mut state = State::zeros(grid.cells);
    for i in 0..grid.cells {
        let a = grid.x_min + i as f64 * dx;
        let b = if i + 1 == grid.cells {
            grid.x_max
        } else {
            a + dx
        };
        let mut f = |x: f64| -> Result<[f64; 2], FvError> {
            let hx = (p.h0)(x);
            if !(hx.is_finite() && hx >= 0.0) {
                return Err(FvError::BadProfile {
                    name: "h0",
                    x,
                    value: hx,
                    requirement: "finite and >= 0",
                });
            }
            let ux = (p.u0)(x);
            if !ux.is_finite() {
                return Err(FvError::BadProfile {
                    name: "u0",
                    x,
                    value: ux,
                    requirement: "finite",
                });
            }
            Ok([hx, hx * ux])
        };
        let whole = gauss3(&mut f, a, b)?;
        let [hs, qs] = adaptive(&mut f, a, b, whole, 1e-15 * dx, 30)?;
        state.h[i] = hs / (b - a);
        state.q[i] = desingularise(state.h[i], qs / (b - a), dry);
    }
    Ok(state)
}

type Integrand<'a> = dyn FnMut(f64) -> Result<[f64; 2], FvError> + 'a;

/// Three-point Gauss–Legendre rule on [a, b] (exact for quintics).
fn gauss3(f: &mut Integrand<'_>, a: f64, b: f64) -> Result<[f64; 2], FvError> {
    let (m, r) = (0.5 * (a + b), 0.5 * (b - a));
    let z = (0.6f64).sqrt();
    let (l, c, h) = (f(m - r * z)?, f(m)?, f(m + r * z)?);
    let w = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    Ok([0, 1].map(|k| r * (w[0] * l[k] + w[1] * c[k] + w[2] * h[k])))
}

/// Bisects until the halves agree with the whole to `tol` (or `depth` runs out).
fn adaptive(
    f: &mut Integrand<'_>,
    a: f64,
    b: f64,
    whole: [f64; 2],
    tol: f64,
    depth: u32,
) -> Result<[f64; 2], FvError> {
    let m = 0.5 * (a + b);
    let (left, right) = (gauss3(f, a, m)?, gauss3(f, m, b)?);
    let split = [left[0] + right[0], left[1] + right[1]];
    let scale = 1.0 + whole[0].abs().max(whole[1].abs()) / (b - a);
    let converged = (0..2).all(|k| (split[k] - whole[k]).abs() <= tol * scale);
    if converged || depth == 0 {
        return Ok(split);
    }
    let l = adaptive(f, a, m, left, 0.5 * tol, depth - 1)?;
    let r = adaptive(f, m, b, right, 0.5 * tol, depth - 1)?;
    Ok([l[0] + r[0], l[1] + r[1]])
}

fn mass(h: &[f64], dx: f64) -> f64 {
    compensated_sum(h) * dx
}

/// Momentum of a cell after the dry cutoff: a cell with h ≤ `dry` is dry and has no velocity
/// (so round-off momentum in a vanishing layer cannot turn into a huge one, and a film left
/// behind on a steep bed does not keep gathering momentum it cannot act on).
#[inline]
fn desingularise(h: f64, q: f64, dry: f64) -> f64 {
    if h > dry { q } else { 0.0 }
}

#[inline]
fn velocity(h: f64, q: f64, dry: f64) -> f64 {
    if h > dry { q / h } else { 0.0 }
}

/// Negative depths (round-off) set to zero in one Euler stage, and the mass that added.
#[derive(Debug, Default, Clone, Copy)]
struct Clamps {
    count: usize,
    mass: f64,
}

impl RunStats {
    fn add_clamps(&mut self, c: Clamps) {
        self.depth_clamps += c.count;
        self.clamped_mass += c.mass;
    }
}

/// What one evaluation of the right-hand side reports besides dh/dt, dq/dt.
struct StageFluxes {
    max_speed: f64,
    outflow: f64,
    wall_inflow: f64,
}

/// Precomputed geometry and reusable buffers for the right-hand side.
struct Stepper<'a> {
    p: &'a Problem,
    n: usize,
    dx: f64,
    dry: f64,
    limiter: Limiter,
    sin_z: Vec<f64>,
    cos_z: Vec<f64>,
    // Ghost-extended cell values and limited differences (index = cell + G).
    he: Vec<f64>,
    ue: Vec<f64>,
    dhe: Vec<f64>,
    due: Vec<f64>,
    ux: Vec<f64>,
    beta: Vec<f64>,
    // Face quantities, face j between cells j-1 and j (face 0 is the wall, face n the outlet).
    f_mass: Vec<f64>,
    f_adv: Vec<f64>,
    f_prs: Vec<f64>,
    dh: Vec<f64>,
    dq: Vec<f64>,
}

impl<'a> Stepper<'a> {
    fn new(p: &'a Problem, config: &SolverConfig, grid: Grid) -> Result<Self, FvError> {
        let n = grid.cells;
        let mut sin_z = Vec::with_capacity(n);
        let mut cos_z = Vec::with_capacity(n);
        for i in 0..n {
            let x = grid.centre(i);
            let z = (p.bed_angle)(x);
            if !(z.is_finite() && z.abs() < std::f64::consts::FRAC_PI_2) {
                return Err(FvError::BadProfile {
                    name: "zeta",
                    x,
                    value: z,
                    requirement: "finite and inside (-pi/2, pi/2) radians",
                });
            }
            sin_z.push(z.sin());
            cos_z.push(z.cos());
        }
        Ok(Stepper {
            p,
            n,
            dx: grid.dx(),
            dry: config.dry_depth,
            limiter: config.limiter,
            sin_z,
            cos_z,
            he: vec![0.0; n + 2 * G],
            ue: vec![0.0; n + 2 * G],
            dhe: vec![0.0; n + 2 * G],
            due: vec![0.0; n + 2 * G],
            ux: vec![0.0; n],
            beta: vec![0.0; n],
            f_mass: vec![0.0; n + 1],
            f_adv: vec![0.0; n + 1],
            f_prs: vec![0.0; n + 1],
            dh: vec![0.0; n],
            dq: vec![0.0; n],
        })
    }

    /// Fills `dh`, `dq` with the semi-discrete right-hand side at state `u`, without the
    /// Coulomb friction (which `euler` applies implicitly).
    #[allow(clippy::needless_range_loop)] // stencil loops: neighbours are read by index
    fn rhs(&mut self, u: &State, t: f64) -> Result<StageFluxes, FvError> {
        let (n, dx, dry) = (self.n, self.dx, self.dry);
        let (h, q) = (&u.h[..], &u.q[..]);
        for i in 0..n {
            self.he[i + G] = h[i];
            self.ue[i + G] = velocity(h[i], q[i], dry);
        }
        // Wall: mirror image (h even, u odd). Outlet: zero-gradient copy.
        for g in 0..G {
            self.he[G - 1 - g] = h[g];
            self.ue[G - 1 - g] = -self.ue[G + g];
            self.he[n + G + g] = h[n - 1];
            self.ue[n + G + g] = self.ue[n + G - 1];
        }
        let wet = |he: &[f64], e: usize| he[e] > dry;

        // Limited differences in the cells -1..=n that border a face. The velocity slope is
        // dropped next to a dry cell, whose u = 0 is not a velocity of the flow.
        for e in 1..n + 2 * G - 1 {
            let he = &self.he;
            self.dhe[e] = self.limiter.slope(he[e] - he[e - 1], he[e + 1] - he[e]);
            self.due[e] = if wet(he, e - 1) && wet(he, e) && wet(he, e + 1) {
                let ue = &self.ue;
                self.limiter.slope(ue[e] - ue[e - 1], ue[e + 1] - ue[e])
            } else {
                0.0
            };
        }

        // Strain rate for the closure: central difference over wet neighbours, one-sided next
        // to a dry one. A dry cell takes the strain rate of its wetter wet neighbour: it only
        // matters for the pressure that pushes the front into it.
        for i in 0..n {
            let e = i + G;
            let (he, ue) = (&self.he, &self.ue);
            self.ux[i] = match (wet(he, e - 1), wet(he, e), wet(he, e + 1)) {
                (_, false, _) => 0.0,
                (true, true, true) => (ue[e + 1] - ue[e - 1]) / (2.0 * dx),
                (false, true, true) => (ue[e + 1] - ue[e]) / dx,
                (true, true, false) => (ue[e] - ue[e - 1]) / dx,
                (false, true, false) => 0.0,
            };
        }
        for i in 0..n {
            if h[i] > dry {
                continue;
            }
            let left = i > 0 && h[i - 1] > dry;
            let right = i + 1 < n && h[i + 1] > dry;
            self.ux[i] = match (left, right) {
                (true, true) if h[i - 1] >= h[i + 1] => self.ux[i - 1],
                (true, true) | (false, true) => self.ux[i + 1],
                (true, false) => self.ux[i - 1],
                (false, false) => 0.0,
            };
        }
        for i in 0..n {
            let k = (self.p.earth_pressure)(self.ux[i]);
            if !(k.is_finite() && k >= 0.0) {
                return Err(FvError::BadClosure {
                    u_x: self.ux[i],
                    value: k,
                    t,
                });
            }
            self.beta[i] = self.p.epsilon * k * self.cos_z[i];
        }

        let coulomb = self.p.friction == FrictionLaw::Coulomb;
        let mut max_speed = 0.0f64;
        for j in 0..=n {
            let (l, r) = (j + G - 1, j + G);
            let hl = (self.he[l] + 0.5 * self.dhe[l]).max(0.0);
            let ul = self.ue[l] + 0.5 * self.due[l];
            let hr = (self.he[r] - 0.5 * self.dhe[r]).max(0.0);
            let ur = self.ue[r] - 0.5 * self.due[r];
            let beta = self.beta[j.saturating_sub(1)].max(self.beta[j.min(n - 1)]);
            // Between cells that friction holds (or dry ones) nothing flows: the HLL
            // dissipation would collapse a reconstruction jump that static friction holds.
            let (cl, cr) = (j.saturating_sub(1), j.min(n - 1));
            let at_rest = |c: usize| u.held[c] || h[c] <= dry;
            let f = if coulomb && at_rest(cl) && at_rest(cr) {
                FaceFlux::at_rest(hl, hr, beta, dry)
            } else {
                hll(hl, ul, hr, ur, beta, dry)
            };
            self.f_mass[j] = f.mass;
            self.f_adv[j] = f.advect;
            self.f_prs[j] = f.pressure;
            if !f.speed.is_finite() {
                return Err(FvError::NonFinite {
                    t,
                    cell: j.min(n - 1),
                });
            }
            max_speed = max_speed.max(f.speed);
        }

        let friction = match self.p.friction {
            FrictionLaw::AsPrinted => self.p.tan_delta,
            FrictionLaw::Coulomb => 0.0,
        };
        for i in 0..n {
            self.dh[i] = -(self.f_mass[i + 1] - self.f_mass[i]) / dx;
            // −β_i h h_x as −β_i Δ(½h²)/Δx with β frozen in the cell: no −½h²∂xβ appears.
            self.dq[i] = -(self.f_adv[i + 1] - self.f_adv[i]) / dx
                - self.beta[i] * (self.f_prs[i + 1] - self.f_prs[i]) / dx
                + h[i] * (self.sin_z[i] - friction * self.cos_z[i]);
        }
        Ok(StageFluxes {
            max_speed,
            outflow: self.f_mass[n],
            wall_inflow: self.f_mass[0],
        })
    }

    /// Forward-Euler step from `u` with the last `rhs` into `out`, then (Coulomb) the implicit
    /// friction projection and the desingularisation. Returns the depth clamps it needed.
    fn euler(&self, u: &State, dt: f64, out: &mut State) -> Clamps {
        let coulomb = self.p.friction == FrictionLaw::Coulomb;
        let mut clamps = Clamps::default();
        for i in 0..self.n {
            let mut hn = u.h[i] + dt * self.dh[i];
            if hn < 0.0 {
                clamps.count += 1;
                clamps.mass -= hn * self.dx;
                hn = 0.0;
            }
            let mut qn = u.q[i] + dt * self.dq[i];
            let mut held = false;
            if coulomb {
                // Implicit in the sign, explicit in h like gravity: q = q* − Δt h μ cos ζ s
                // with s ∈ sgn(q) solved exactly, so friction stops material but never
                // reverses it, and where u keeps its sign the step equals the AsPrinted one.
                let limit = dt * u.h[i] * self.p.tan_delta * self.cos_z[i];
                if qn.abs() <= limit {
                    qn = 0.0;
                    held = true;
                } else {
                    qn -= limit.copysign(qn);
                }
            }
            out.h[i] = hn;
            out.q[i] = desingularise(hn, qn, self.dry);
            out.held[i] = held;
        }
        clamps
    }
}
