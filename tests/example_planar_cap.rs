//! specs/examples/planar_cap.pinn against the exact similarity solution of a parabolic cap on
//! a plane (Savage & Hutter 1989): h = (Λ/g)(1 − η²)₊, η = (x − x0 − a t²/2)/g(t), with g(t)
//! from g'' = 2βΛ/g² integrated here by RK4 (tests/fv_exact.rs checks the same g against its
//! closed-form inverse and the reference solver against h).
//!
//! Over seeds 0-2 at half the example's budget (4,500 Adam steps, ~35 s on one shared
//! thread) the relative L2 error of `talus predict`'s h on 121 x 4 points (t = 1, 2, 3, 4)
//! measured 0.081, 0.113, 0.100; the test asserts 0.17 for seed 0, 1.5 times the worst
//! measured. The initial cap left where it was scores 0.79, so the bound separates a cap that
//! slid and spread from one that did not by more than four times.

mod common;

const DEG: f64 = std::f64::consts::PI / 180.0;
const ZETA: f64 = 40.0 * DEG;
const DELTA: f64 = 29.0 * DEG;
const BETA: f64 = 0.1 * 1.2988 * 0.766_044_443_118_978; // ε k cos ζ
const LAMBDA: f64 = 1.25;
const G0: f64 = 1.25;
const X0: f64 = 2.5;

/// g(t) by classical RK4 on g'' = 2βΛ/g², g(0) = g0, g'(0) = 0.
fn spread(t: f64) -> f64 {
    let c = 2.0 * BETA * LAMBDA;
    let f = |y: [f64; 2]| [y[1], c / (y[0] * y[0])];
    let steps = 4000;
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
    y[0]
}

fn exact_h(x: f64, t: f64) -> f64 {
    let a = ZETA.sin() - DELTA.tan() * ZETA.cos();
    let g = spread(t);
    let eta = (x - X0 - 0.5 * a * t * t) / g;
    (LAMBDA / g * (1.0 - eta * eta)).max(0.0)
}

#[test]
fn the_example_pinn_learns_the_similarity_solution() {
    assert!((BETA - 0.1 * 1.2988 * ZETA.cos()).abs() < 1e-12);
    let times = [1.0, 2.0, 3.0, 4.0];
    let xs: Vec<f64> = (0..121).map(|i| 0.1 * i as f64).collect();
    let rel = |h: &dyn Fn(usize, usize) -> f64| {
        let (mut d2, mut e2) = (0.0, 0.0);
        for (i, &t) in times.iter().enumerate() {
            for (j, &x) in xs.iter().enumerate() {
                let e = exact_h(x, t);
                d2 += (h(i, j) - e).powi(2);
                e2 += e * e;
            }
        }
        (d2 / e2).sqrt()
    };
    let still = rel(&|_, j| exact_h(xs[j], 0.0));
    assert!(still > 0.5, "the still cap scores {still}");
    for seed in [0] {
        let dir = common::train(
            "specs/examples/planar_cap.pinn",
            "cap",
            seed,
            &["--budget", "0.5"],
        );
        let values = common::predict_rows(&dir, "h", (0.0, 12.0, 121), &times);
        let err = rel(&|i, j| values[i][j]);
        assert!(err <= 0.17, "seed {seed}: relative L2 {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
