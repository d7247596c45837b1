//! specs/examples/burgers.pinn against the Cole–Hopf solution, computed here by quadrature:
//! u(x, t) = -∫ sin(π(x - η)) f(x - η) g(η) dη / ∫ f(x - η) g(η) dη, with
//! f(y) = exp(-cos(π y) / (2π ν)) and g(η) = exp(-η² / (4 ν t)).
//!
//! Over seeds 0-4 at the spec's budget (6,000 Adam steps, ~17 s on one thread) the relative L2
//! error of `talus predict`'s u on 41 x 4 points (t = 0.25, 0.5, 0.75, 1) measured
//! 0.0017-0.0031; the test asserts 0.01 for two seeds, three times the worst measured. The
//! initial state itself, taken as the solution at every time (a network that learned nothing
//! but the initial condition), is 0.73 away.
//!
//! specs/examples/burgers_sharp.pinn is the classic benchmark at ν = 0.01/π, whose front is
//! about a hundredth wide: its truth table comes from `cole_hopf_sharp` (scaled exponent, a
//! window set by ν, and ∂u/∂x), checked against Basdevant et al.'s steepest slope.

mod common;

const NU: f64 = 0.05;
const PI: f64 = std::f64::consts::PI;
/// The classic benchmark's viscosity (Basdevant et al. 1986; Raissi et al. 2019).
const NU_SHARP: f64 = 0.01 / PI;
/// The z-step of `cole_hopf_sharp` for the shipped table (halving it changes no value by
/// more than 1e-12; see the test).
const H_SHARP: f64 = 0.005;

/// Cole–Hopf by the trapezoid rule in z = η / sqrt(4 ν t) over [-10, 10] (the Gaussian is
/// below e^-100 outside, and the integrand is smooth, so the rule converges exponentially).
fn cole_hopf(x: f64, t: f64) -> f64 {
    cole_hopf_nu(x, t, NU)
}

/// The same at viscosity `nu`.
fn cole_hopf_nu(x: f64, t: f64, nu: f64) -> f64 {
    let s = (4.0 * nu * t).sqrt();
    let n = 4000;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..=n {
        let z = -10.0 + 20.0 * i as f64 / n as f64;
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        let y = x - s * z;
        // f(y) g(η) with the constant factor exp(1 / (2πν)) taken out of both integrals.
        let fg = ((-(PI * y).cos() - 1.0) / (2.0 * PI * nu) - z * z).exp() * w;
        num += (PI * y).sin() * fg;
        den += fg;
    }
    -num / den
}

/// Cole–Hopf at any viscosity, with the slope: (u, ∂u/∂x) at (x, t) by the trapezoid rule
/// with step about `h` in z = η / sqrt(4 ν t). The integrand is exp(E(z)) (times sin(π y) in
/// the numerator), y = x - sqrt(4 ν t) z, E = -cos(π y) / (2πν) - z², which spans e^±1/(2πν)
/// (e^±50 at ν = 0.01/π, overflowing below ν ≈ 2e-4): it is scaled by its largest value on
/// the nodes (log-sum-exp). Window: E ≤ 1/(2πν) - z² and max E ≥ E(0) ≥ -1/(2πν), so outside
/// |z| ≤ sqrt(1/(πν) + 50) the integrand is below e^-50 of its peak. The slope differentiates
/// under the integral: ∂/∂x exp(E) = exp(E) sin(π y) / (2ν), so with N = ∫ sin(π y) e^E,
/// D = ∫ e^E and N' = ∫ (π cos(π y) + sin²(π y) / (2ν)) e^E, u = -N/D and
/// ∂u/∂x = -N'/D + N² / (2ν D²). (The plain rule, `cole_hopf_nu`, measured within 2e-11 of
/// this one at ν = 0.01/π on the sharp table's points; its fixed window and unscaled
/// exponent hold only down to some ν, this rule's at any.)
fn cole_hopf_sharp(x: f64, t: f64, nu: f64, h: f64) -> (f64, f64) {
    let s = (4.0 * nu * t).sqrt();
    let half = (1.0 / (PI * nu) + 50.0).sqrt();
    let n = (2.0 * half / h).ceil() as usize;
    let node = |i: usize| {
        let z = -half + 2.0 * half * i as f64 / n as f64;
        let y = x - s * z;
        (y, -(PI * y).cos() / (2.0 * PI * nu) - z * z)
    };
    let top = (0..=n).map(|i| node(i).1).fold(f64::NEG_INFINITY, f64::max);
    let (mut num, mut den, mut num_x) = (0.0, 0.0, 0.0);
    for i in 0..=n {
        let (y, e) = node(i);
        let w = (e - top).exp() * if i == 0 || i == n { 0.5 } else { 1.0 };
        let (sin, cos) = (PI * y).sin_cos();
        num += sin * w;
        den += w;
        num_x += (PI * cos + sin * sin / (2.0 * nu)) * w;
    }
    (
        -num / den,
        -num_x / den + num * num / (2.0 * nu * den * den),
    )
}

#[test]
fn the_sharp_quadrature_starts_from_the_initial_state_and_keeps_the_walls_at_rest() {
    // At t = 1e-8 the solution has moved from -sin(π x) by about t |u_t| (|u_t| ≤ π/2 + ν π²
    // at t = 0: 1.6e-8) and its slope from -π cos(π x) by t |u_xt| (≤ π² + ν π³: 1e-7).
    for i in 0..=40 {
        let x = -1.0 + 0.05 * i as f64;
        let (u, u_x) = cole_hopf_sharp(x, 1e-8, NU_SHARP, H_SHARP);
        assert!((u + (PI * x).sin()).abs() < 1e-7, "x = {x}: u {u}");
        assert!(
            (u_x + PI * (PI * x).cos()).abs() < 1e-6,
            "x = {x}: u_x {u_x}"
        );
    }
    for t in [0.25, 0.5, 0.75, 1.0] {
        for wall in [-1.0, 1.0] {
            let (u, _) = cole_hopf_sharp(wall, t, NU_SHARP, H_SHARP);
            assert!(u.abs() < 1e-12, "x = {wall}, t = {t}: {u}");
        }
        // Odd in x, and |u| below its initial peak.
        for i in 1..100 {
            let x = 0.01 * i as f64;
            let (a, b) = (
                cole_hopf_sharp(x, t, NU_SHARP, H_SHARP).0,
                cole_hopf_sharp(-x, t, NU_SHARP, H_SHARP).0,
            );
            assert!(
                (a + b).abs() < 1e-12 && a.abs() < 1.0,
                "x = {x}, t = {t}: {a}, {b}"
            );
        }
    }
}

/// Every value of the shipped table moves by far less than its tenth decimal when the step
/// is halved.
#[test]
fn the_sharp_quadrature_is_converged_at_the_tables_step() {
    let mut worst: f64 = 0.0;
    for t in [0.25, 0.5, 0.75, 1.0] {
        for i in 0..=SHARP_POINTS {
            let x = sharp_x(i);
            let (a, a_x) = cole_hopf_sharp(x, t, NU_SHARP, H_SHARP);
            let (b, b_x) = cole_hopf_sharp(x, t, NU_SHARP, H_SHARP / 2.0);
            worst = worst.max((a - b).abs());
            assert!(
                (a_x - b_x).abs() <= 1e-9 * a_x.abs().max(1.0),
                "x = {x}, t = {t}: {a_x}, {b_x}"
            );
        }
    }
    assert!(worst <= 1e-12, "{worst}");
}

/// Basdevant et al. (1986, Computers & Fluids 14:23-41), for this very problem: the steepest
/// slope, at x = 0, is |∂u/∂x| = 152.00516 at t = 1.6037/π.
#[test]
fn the_sharp_quadrature_has_basdevants_steepest_slope() {
    let slope = |t: f64| -cole_hopf_sharp(0.0, t, NU_SHARP, H_SHARP).1;
    let t = 1.6037 / PI;
    let at = slope(t);
    // The published value is rounded to 1e-5 (±5e-6) and its time to 1e-4/π, where the
    // slope is flat: a shift of 5e-5/π moves it by under 1e-6.
    assert!(
        (at - 152.00516).abs() <= 1e-5,
        "|du/dx| at x = 0, t = 1.6037/pi: {at}"
    );
    // The slope from the formula is the slope of u: a central difference of u agrees (its
    // error, h² u_xxx / 6 with u_xxx ≈ 7e6, is about 1e-8 of the slope at h = 1e-6).
    let d = 1e-6;
    let fd = -(cole_hopf_sharp(d, t, NU_SHARP, H_SHARP).0
        - cole_hopf_sharp(-d, t, NU_SHARP, H_SHARP).0)
        / (2.0 * d);
    assert!(
        (fd - at).abs() <= 1e-7 * at,
        "difference {fd}, formula {at}"
    );
    // And it is the steepest in time: golden-section search over t in [1.5, 1.7]/π.
    let (mut a, mut b) = (1.5 / PI, 1.7 / PI);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    while b - a > 1e-7 {
        let (c, e) = (b - g * (b - a), a + g * (b - a));
        if slope(c) > slope(e) {
            b = e;
        } else {
            a = c;
        }
    }
    let (t_max, top) = ((a + b) / 2.0, slope((a + b) / 2.0));
    assert!(
        (t_max * PI - 1.6037).abs() <= 5e-5,
        "steepest at t = {}/pi",
        t_max * PI
    );
    assert!((top - 152.00516).abs() <= 1e-5, "steepest slope {top}");
}

/// At ν = 0.05 the scaled rule and the plain one of the example's table agree.
#[test]
fn the_sharp_quadrature_agrees_with_the_plain_one_at_nu_0_05() {
    for t in [0.25, 0.5, 0.75, 1.0] {
        for i in 0..=40 {
            let x = -1.0 + 0.05 * i as f64;
            let (a, b) = (cole_hopf_sharp(x, t, NU, H_SHARP).0, cole_hopf_nu(x, t, NU));
            assert!((a - b).abs() <= 1e-12, "x = {x}, t = {t}: {a}, {b}");
        }
    }
}

#[test]
fn the_quadrature_starts_from_the_initial_state_and_keeps_the_walls_at_rest() {
    for i in 0..=20 {
        let x = -1.0 + 0.1 * i as f64;
        let u = cole_hopf(x, 1e-8);
        assert!((u + (PI * x).sin()).abs() < 1e-5, "x = {x}: {u}");
        assert!(cole_hopf(-1.0, 0.5).abs() < 1e-12 && cole_hopf(1.0, 0.5).abs() < 1e-12);
    }
    // An odd solution, and decaying: |u| at t = 1 below its initial peak.
    let (a, b) = (cole_hopf(0.3, 0.7), cole_hopf(-0.3, 0.7));
    assert!((a + b).abs() < 1e-12);
    assert!((0..=40).all(|i| cole_hopf(-1.0 + 0.05 * i as f64, 1.0).abs() < 1.0));
}

#[test]
fn the_example_pinn_learns_cole_hopf() {
    let times = [0.25, 0.5, 0.75, 1.0];
    let xs: Vec<f64> = (0..41).map(|i| -1.0 + 0.05 * i as f64).collect();
    let rel = |u: &dyn Fn(f64, f64) -> f64| {
        let (mut d2, mut e2) = (0.0, 0.0);
        for &t in &times {
            for &x in &xs {
                let e = cole_hopf(x, t);
                d2 += (u(x, t) - e).powi(2);
                e2 += e * e;
            }
        }
        (d2 / e2).sqrt()
    };
    let still = rel(&|x, _| -(PI * x).sin());
    assert!(still > 0.5, "the initial state scores {still}");
    for seed in [0, 1] {
        let dir = common::train("specs/examples/burgers.pinn", "burgers", seed, &[]);
        let values = common::predict_rows(&dir, "u", (-1.0, 1.0, 41), &times);
        let err = rel(&|x, t| {
            let i = times.iter().position(|&s| s == t).unwrap();
            let j = ((x + 1.0) / 0.05).round() as usize;
            values[i][j]
        });
        assert!(err <= 0.01, "seed {seed}: relative L2 {err}");
        // `talus eval` scores the same run against the shipped table of true values
        // (`truth = csv(...)`): per time, the same relative L2 as computed here from
        // `predict` and the quadrature.
        let truth = eval_truth(&dir);
        for (i, &t) in times.iter().enumerate() {
            let (mut d2, mut e2) = (0.0, 0.0);
            for (j, &x) in xs.iter().enumerate() {
                let e = cole_hopf(x, t);
                d2 += (values[i][j] - e).powi(2);
                e2 += e * e;
            }
            let here = (d2 / e2).sqrt();
            let row = (truth["rows"].as_array().unwrap().iter())
                .find(|r| r["t"].as_f64() == Some(t))
                .unwrap_or_else(|| panic!("no row at t = {t}: {truth}"));
            let scored = row["rel_l2"].as_f64().unwrap();
            assert!(
                (scored - here).abs() <= 1e-5 * here,
                "t = {t}: eval {scored}, here {here}"
            );
            assert_eq!(row["n"], 41);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `talus eval DIR`'s truth scores (eval.json's `truth`).
fn eval_truth(dir: &std::path::Path) -> serde_json::Value {
    common::talus_ok(&["eval", dir.to_str().unwrap()]);
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval["truth"]["source"], "../../data/burgers_reference.csv");
    eval["truth"].clone()
}

/// The samples of `data/burgers_samples.csv`: the Cole–Hopf solution at ν = 0.05 on a 20 × 10
/// grid of cell centres of [-1, 1] × [0, 1], plus Gaussian noise of standard deviation 0.01
/// (1 % of the largest |u|).
fn burgers_samples() -> String {
    common::noisy_samples(
        |x, t| cole_hopf(x, t),
        (20, (-1.0, 1.0)),
        (10, (0.0, 1.0)),
        0.01,
        0xB0B,
        "# SYNTHETIC samples of Burgers' u (Cole-Hopf, nu = 0.05, u(x,0) = -sin(pi x)) with\n\
         # Gaussian noise, sigma 0.01; made by burgers_samples() in tests/example_burgers.rs\n",
    )
}

/// `data/burgers_reference.csv`, the example's truth table (`truth = csv(...)`): the
/// Cole–Hopf solution at ν = 0.05 on 41 points of [-1, 1] at t = 0, 0.25, 0.5, 0.75 and 1,
/// to ten decimals (the quadrature's own error is far below them).
fn burgers_reference() -> String {
    let mut out = String::from(
        "# Burgers' u (nu = 0.05, u(x,0) = -sin(pi x), u(-1,t) = u(1,t) = 0): the Cole-Hopf\n\
         # solution by quadrature, made by burgers_reference() in tests/example_burgers.rs\n\
         x,t,u\n",
    );
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        for i in 0..=40 {
            let x = -1.0 + 0.05 * i as f64;
            let u = if t == 0.0 {
                -(PI * x).sin()
            } else {
                cole_hopf(x, t)
            };
            let u = if u.abs() < 5e-11 { 0.0 } else { u }; // no "-0.0000000000"
            out.push_str(&format!("{x:.2},{t},{u:.10}\n"));
        }
    }
    out
}

/// Intervals of the sharp table's x grid: a step of 0.0025, so the front (at t = 0.5, u goes
/// from 0 at x = 0 to 0.9 of its peak by x = 0.01) has four points on each side.
const SHARP_POINTS: usize = 800;

/// The sharp table's i-th x, exactly 0 at i = 400.
fn sharp_x(i: usize) -> f64 {
    (2.0 * i as f64 - SHARP_POINTS as f64) / SHARP_POINTS as f64
}

/// `data/burgers_sharp_reference.csv`, the truth table of specs/examples/burgers_sharp.pinn:
/// the Cole–Hopf solution at ν = 0.01/π on 801 points of [-1, 1] at t = 0, 0.25, 0.5, 0.75
/// and 1, to ten decimals (the quadrature's own error is far below them).
fn burgers_sharp_reference() -> String {
    let mut out = String::from(
        "# Burgers' u (nu = 0.01/pi, u(x,0) = -sin(pi x), u(-1,t) = u(1,t) = 0): the Cole-Hopf\n\
         # solution by quadrature, made by burgers_sharp_reference() in tests/example_burgers.rs\n\
         x,t,u\n",
    );
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        for i in 0..=SHARP_POINTS {
            let x = sharp_x(i);
            let u = if t == 0.0 {
                -(PI * x).sin()
            } else {
                cole_hopf_sharp(x, t, NU_SHARP, H_SHARP).0
            };
            let u = if u.abs() < 5e-11 { 0.0 } else { u }; // no "-0.0000000000"
            out.push_str(&format!("{x:.4},{t},{u:.10}\n"));
        }
    }
    out
}

/// The shipped file at `path` is `made` (written first with `TALUS_WRITE_DATA` set).
fn shipped_file_is(path: &str, made: String) {
    if std::env::var_os("TALUS_WRITE_DATA").is_some() {
        std::fs::write(path, &made).unwrap();
    }
    assert_eq!(std::fs::read_to_string(path).unwrap(), made);
}

#[test]
fn the_burgers_reference_file_is_what_its_generator_makes() {
    shipped_file_is("data/burgers_reference.csv", burgers_reference());
}

#[test]
fn the_burgers_sharp_reference_file_is_what_its_generator_makes() {
    shipped_file_is(
        "data/burgers_sharp_reference.csv",
        burgers_sharp_reference(),
    );
}

/// specs/examples/burgers_sharp.pinn states the table's problem: its residual has ν = 0.01/π
/// to the last digit, and `check` finds the whole table as its truth.
#[test]
fn the_sharp_spec_is_scored_against_the_sharp_table() {
    let talus = common::talus_ok;
    let spec = "specs/examples/burgers_sharp.pinn";
    let exact = talus(&["compile", spec, "--format", "exact"]);
    let residual = format!("residual = u_t + u * u_x - {NU_SHARP:?} * u_xx");
    assert!(exact.contains(&residual), "no `{residual}` in {exact}");
    let rows = 5 * (SHARP_POINTS + 1);
    let truth = format!("  truth      u from ../../data/burgers_sharp_reference.csv ({rows} rows)");
    let check = talus(&["check", spec]);
    assert!(check.contains(&truth), "no `{truth}` in {check}");
}

#[test]
fn the_burgers_samples_file_is_what_its_generator_makes() {
    shipped_file_is("data/burgers_samples.csv", burgers_samples());
    // The samples tell the viscosity apart: at 3x the truth the solution is far from them.
    let far = cole_hopf_nu(0.15, 0.75, 0.15) - cole_hopf(0.15, 0.75);
    assert!(far.abs() > 0.1, "{far}");
}

/// The viscosity from noisy samples, 3x off at the start (0.15): within 10 % of 0.05.
#[test]
fn nu_is_recovered_from_noisy_samples() {
    for seed in [0, 1] {
        let dir = common::train(
            "specs/examples/burgers_inverse.pinn",
            "burgers-nu",
            seed,
            &[],
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let nu = summary["params"]["nu"].as_f64().unwrap();
        assert!(
            (nu - NU).abs() <= 0.1 * NU,
            "seed {seed}: nu {nu}, not within 10 % of {NU}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
