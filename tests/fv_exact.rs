//! The finite-volume solver against the exact parabolic-cap similarity solution of the
//! Savage–Hutter equations on a planar bed with constant k (Savage & Hutter 1989):
//! `h = (Λ/g)(1 − η²)`, `η = (x − x0 − a t²/2)/g`, `u = a t + η g'`, `g'' = 2βΛ/g²`.

use talus::fv::{EdgeSampling, FrictionLaw, Problem, SolverConfig, simulate};

const DEG: f64 = std::f64::consts::PI / 180.0;
// Slope 40° over δ = 29°: a = sin ζ − tan δ cos ζ = 0.218 exceeds 2βΛ/g0² = 0.159, so the rear
// velocity a t − g'(t) is positive for all t > 0 (g'' decreases) and both friction laws agree.
const ZETA: f64 = 40.0 * DEG;
const DELTA: f64 = 29.0 * DEG;
const EPS: f64 = 0.1;
const K: f64 = 1.2988;
const LAMBDA: f64 = 1.25;
const G0: f64 = 1.25;
const X0: f64 = 2.5;
const T_END: f64 = 4.0;
const X_MAX: f64 = 12.0;

fn accel() -> f64 {
    ZETA.sin() - DELTA.tan() * ZETA.cos()
}

fn beta() -> f64 {
    EPS * K * ZETA.cos()
}

/// t(g) in closed form (energy integral of g'' = 2βΛ/g²).
fn time_of_spread(g: f64) -> f64 {
    let s = g / G0;
    G0.powf(1.5) / (2.0 * (beta() * LAMBDA).sqrt())
        * ((s * (s - 1.0)).sqrt() + (s.sqrt() + (s - 1.0).sqrt()).ln())
}

/// g(t) by bisection on the closed form t(g), which increases monotonically from t(g0) = 0.
fn spread_closed_form(t: f64) -> f64 {
    let (mut lo, mut hi) = (G0, G0 + 1.0);
    while time_of_spread(hi) < t {
        hi = G0 + 2.0 * (hi - G0);
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if time_of_spread(mid) < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// (g, g') at t by classical RK4 on g'' = 2βΛ/g², independent of the closed form.
fn spread_ode(t: f64, steps: usize) -> (f64, f64) {
    let c = 2.0 * beta() * LAMBDA;
    let f = |y: [f64; 2]| [y[1], c / (y[0] * y[0])];
    let dt = t / steps as f64;
    let mut y = [G0, 0.0];
    for _ in 0..steps {
        let k1 = f(y);
        let k2 = f([y[0] + 0.5 * dt * k1[0], y[1] + 0.5 * dt * k1[1]]);
        let k3 = f([y[0] + 0.5 * dt * k2[0], y[1] + 0.5 * dt * k2[1]]);
        let k4 = f([y[0] + dt * k3[0], y[1] + dt * k3[1]]);
        for j in 0..2 {
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    (y[0], y[1])
}

/// Exact cell average of h over [xa, xb]: ∫(Λ/g)(1 − η²) dx = Λ [η − η³/3] with η clipped to
/// the cap.
fn exact_cell_average(xa: f64, xb: f64, t: f64, g: f64) -> f64 {
    let centre = X0 + 0.5 * accel() * t * t;
    let eta = |x: f64| ((x - centre) / g).clamp(-1.0, 1.0);
    let prim = |e: f64| e - e * e * e / 3.0;
    LAMBDA * (prim(eta(xb)) - prim(eta(xa))) / (xb - xa)
}

fn cap_problem(friction: FrictionLaw) -> Problem {
    Problem {
        x_min: 0.0,
        x_max: X_MAX,
        bed_angle: Box::new(|_| ZETA),
        h0: Box::new(|x| LAMBDA / G0 * (1.0 - ((x - X0) / G0).powi(2)).max(0.0)),
        u0: Box::new(|_| 0.0),
        earth_pressure: Box::new(|_| K),
        tan_delta: DELTA.tan(),
        epsilon: EPS,
        friction,
    }
}

#[test]
fn closed_form_spread_matches_ode_integration() {
    for t in [0.5, 1.0, 2.0, T_END] {
        let g_closed = spread_closed_form(t);
        let (g_ode, gp) = spread_ode(t, 4000);
        assert!(
            (g_closed - g_ode).abs() < 1e-10,
            "t = {t}: closed form {g_closed} vs RK4 {g_ode}"
        );
        // The test's premise: the rear moves downslope, so Coulomb's sgn(u) = 1 throughout.
        assert!(accel() * t - gp > 0.0, "rear velocity must stay positive");
    }
}

struct Run {
    cells: usize,
    l1: f64,
    spread_err: f64,
}

fn run(cells: usize, friction: FrictionLaw) -> Run {
    let cfg = SolverConfig::new(cells, T_END);
    let sol = simulate(&cap_problem(friction), &cfg).unwrap();
    let snap = sol.final_state();
    let g = spread_closed_form(T_END);
    let dx = snap.grid.dx();
    let l1: f64 = (0..cells)
        .map(|i| {
            let xa = i as f64 * dx;
            (snap.h[i] - exact_cell_average(xa, xa + dx, T_END, g)).abs() * dx
        })
        .sum();
    // Spread measured the paper's way, against the exact spread at the same threshold:
    // h = threshold at |η| = sqrt(1 − threshold g/Λ).
    let sampling = EdgeSampling {
        n_points: 24_001,
        threshold: 0.025,
    };
    let (rear, front) = snap.edges(&sampling).unwrap().outermost().unwrap();
    let exact_spread = 2.0 * g * (1.0 - sampling.threshold * g / LAMBDA).sqrt();
    Run {
        cells,
        l1,
        spread_err: ((front - rear) - exact_spread).abs(),
    }
}

/// Observed order of the L1 error of h against the exact cell averages, cells 100 → 800
/// (measured: 1.63, 1.71, 1.74; 1.72, 1.79 on to 3,200 cells). The threshold-edge spread is
/// printed too but not asserted on: its error is about first order on coarse grids (0.89,
/// 0.95) and then erratic (it changes sign), because the limiter is first order in the few
/// cells at each dry front where h crosses the threshold.
#[test]
fn parabolic_cap_converges_at_second_order() {
    for friction in [FrictionLaw::AsPrinted, FrictionLaw::Coulomb] {
        let runs: Vec<Run> = [100, 200, 400, 800]
            .into_iter()
            .map(|n| run(n, friction))
            .collect();
        for w in runs.windows(2) {
            let order_l1 = (w[0].l1 / w[1].l1).log2();
            let order_spread = (w[0].spread_err / w[1].spread_err).log2();
            eprintln!(
                "{friction:?} cells {:>4} -> {:>4}: L1 {:.3e} -> {:.3e} (order {order_l1:.2}), \
                 spread err {:.3e} -> {:.3e} (order {order_spread:.2})",
                w[0].cells, w[1].cells, w[0].l1, w[1].l1, w[0].spread_err, w[1].spread_err
            );
            assert!(
                order_l1 >= 1.5,
                "{friction:?}: observed L1 order {order_l1:.2} between {} and {} cells",
                w[0].cells,
                w[1].cells
            );
        }
        let finest = runs.last().unwrap();
        // Mass is 5/3; an L1 error of 4e-4 at 800 cells is 0.02 % of it.
        assert!(finest.l1 < 5e-4, "L1 error {:.3e} at 800 cells", finest.l1);
        assert!(
            finest.spread_err < 2e-3,
            "spread error {:.3e} at 800 cells",
            finest.spread_err
        );
    }
}

/// The velocity field too: u = a t + η g' is linear across the cap; compare mass-weighted.
#[test]
fn parabolic_cap_velocity_matches() {
    let cells = 800;
    let sol = simulate(
        &cap_problem(FrictionLaw::AsPrinted),
        &SolverConfig::new(cells, T_END),
    )
    .unwrap();
    let snap = sol.final_state();
    let g = spread_closed_form(T_END);
    let (_, gp) = spread_ode(T_END, 4000);
    let centre = X0 + 0.5 * accel() * T_END * T_END;
    let dx = snap.grid.dx();
    let (mut err, mut mass) = (0.0, 0.0);
    for i in 0..cells {
        let x = snap.grid.centre(i);
        let eta = (x - centre) / g;
        if eta.abs() < 0.9 {
            err += snap.h[i] * (snap.u[i] - (accel() * T_END + eta * gp)).abs() * dx;
            mass += snap.h[i] * dx;
        }
    }
    let mean_err = err / mass;
    eprintln!("mass-weighted velocity error at {cells} cells: {mean_err:.3e}");
    // Speeds are O(1) (a t = 0.87, g' ≈ 0.5); measured 1.8e-5.
    assert!(
        mean_err < 1e-4,
        "mass-weighted velocity error {mean_err:.3e}"
    );
}
