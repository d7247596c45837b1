//! Wet/dry robustness: depth stays non-negative through dam breaks into a dry bed and
//! through vacuum formation, and states at rest stay at rest.

use talus::fv::{FrictionLaw, Problem, SolverConfig, simulate};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Flat frictionless bed with β0 = ε k cos 0 = 1: the classical shallow-water equations with
/// g = 1, for which Ritter's dam-break solution is exact.
fn shallow_water(h0: fn(f64) -> f64, u0: fn(f64) -> f64) -> Problem {
    Problem {
        x_min: 0.0,
        x_max: 10.0,
        bed_angle: Box::new(|_| 0.0),
        h0: Box::new(h0),
        u0: Box::new(u0),
        earth_pressure: Box::new(|_| 1.0),
        tan_delta: 0.0,
        epsilon: 1.0,
        friction: FrictionLaw::AsPrinted,
    }
}

/// Ritter (1892): dam of depth 1 at x = 5 breaking into a dry bed, g = 1.
fn ritter(x: f64, t: f64) -> f64 {
    let s = (x - 5.0) / t;
    if s < -1.0 {
        1.0
    } else if s < 2.0 {
        (2.0 - s).powi(2) / 9.0
    } else {
        0.0
    }
}

#[test]
fn dam_break_into_dry_bed_stays_positive_and_converges_to_ritter() {
    let t = 1.5;
    let mut errors = Vec::new();
    for cells in [100, 200, 400, 800] {
        let p = shallow_water(|x| if x < 5.0 { 1.0 } else { 0.0 }, |_| 0.0);
        let times: Vec<f64> = (1..=15).map(|i| i as f64 * 0.1).collect();
        let sol = simulate(&p, &SolverConfig::new(cells, t).with_output_times(&times)).unwrap();
        assert_eq!(
            sol.stats.depth_clamps, 0,
            "{cells} cells: depth went negative"
        );
        for s in &sol.snapshots {
            assert!(s.h.iter().all(|&h| h >= 0.0 && h.is_finite()));
        }
        let snap = sol.final_state();
        let dx = snap.grid.dx();
        // Exact cell averages by a fine midpoint rule (the profile is smooth but for two kinks).
        let l1: f64 = (0..cells)
            .map(|i| {
                let a = i as f64 * dx;
                let exact = (0..200)
                    .map(|k| ritter(a + (k as f64 + 0.5) * dx / 200.0, t))
                    .sum::<f64>()
                    / 200.0;
                (snap.h[i] - exact).abs() * dx
            })
            .sum();
        // The wet front may not run ahead of the exact front 5 + 2t by more than a cell.
        let wet_end = (0..cells).rev().find(|&i| snap.h[i] > 1e-6).unwrap();
        assert!(snap.grid.centre(wet_end) < 5.0 + 2.0 * t + dx);
        errors.push((cells, l1));
    }
    for w in errors.windows(2) {
        let order = (w[0].1 / w[1].1).log2();
        eprintln!(
            "Ritter L1: {} -> {} cells: {:.3e} -> {:.3e}, order {order:.2}",
            w[0].0, w[1].0, w[0].1, w[1].1
        );
        assert!(order > 0.6, "dam-break L1 order {order:.2}");
    }
    assert!(
        errors[3].1 < 5e-3,
        "L1 error {:.3e} at 800 cells",
        errors[3].1
    );
}

#[test]
fn vacuum_between_receding_halves_stays_positive() {
    // Two halves pulled apart faster than 2(c_L + c_R) = 4: the exact solution has a dry
    // gap between the rarefaction tails at x = 5 ∓ 0.5 t (u ± 2c = ∓0.5).
    let t = 0.8;
    let mut gap_mass = Vec::new();
    for cells in [200, 400, 800] {
        let p = shallow_water(
            |x| if (2.0..8.0).contains(&x) { 1.0 } else { 0.0 },
            |x| if x < 5.0 { -2.5 } else { 2.5 },
        );
        let times: Vec<f64> = (1..=8).map(|i| i as f64 * 0.1).collect();
        let sol = simulate(&p, &SolverConfig::new(cells, t).with_output_times(&times)).unwrap();
        assert_eq!(sol.stats.depth_clamps, 0);
        for s in &sol.snapshots {
            assert!(s.h.iter().all(|&h| h >= 0.0 && h.is_finite()));
            assert!(
                s.u.iter().all(|&u| u.abs() < 10.0),
                "runaway velocity at t = {}",
                s.t
            );
        }
        // The left half hit the wall meanwhile; nothing was lost there.
        assert!(sol.mass.iter().all(|s| s.wall_inflow == 0.0));
        let snap = sol.final_state();
        let dx = snap.grid.dx();
        let gap: f64 = (0..cells)
            .filter(|&i| (snap.grid.centre(i) - 5.0).abs() < 0.5 * t)
            .map(|i| snap.h[i] * dx)
            .sum();
        gap_mass.push(gap);
    }
    // HLL smears the vacuum over a few cells: first order (measured 4.7e-3, 2.4e-3, 1.2e-3).
    eprintln!("mass inside the exact dry gap, 200/400/800 cells: {gap_mass:?}");
    assert!(gap_mass[0] < 1e-2);
    assert!(gap_mass[1] < 0.6 * gap_mass[0] && gap_mass[2] < 0.6 * gap_mass[1]);
}

/// A pile on a 20° plane with δ = 29°: gravity and the earth-pressure gradient stay inside the
/// friction cone everywhere (|sin ζ ∓ β h_x| ≤ tan δ cos ζ for |h_x| ≤ 0.67), so Coulomb
/// friction holds it. After the first steps (before friction has "held" a cell, the HLL
/// dissipation moves a little mass) the state must not change at all.
#[test]
fn coulomb_holds_a_pile_at_rest_exactly() {
    let mut first_change = Vec::new();
    for cells in [100, 200, 400, 800] {
        let p = Problem {
            x_min: 0.0,
            x_max: 8.0,
            bed_angle: Box::new(|_| 20.0 * DEG),
            h0: Box::new(|x| 0.5 * (1.0 - ((x - 3.0) / 1.5f64).powi(2)).max(0.0)),
            u0: Box::new(|_| 0.0),
            earth_pressure: Box::new(|_| 1.2988),
            tan_delta: (29.0 * DEG).tan(),
            epsilon: 0.1,
            friction: FrictionLaw::Coulomb,
        };
        let cfg = SolverConfig::new(cells, 20.0).with_output_times(&[0.0, 2.0]);
        let sol = simulate(&p, &cfg).unwrap();
        let (s0, s2, s20) = (&sol.snapshots[0], &sol.snapshots[1], sol.final_state());
        assert_eq!(
            s2.h, s20.h,
            "{cells} cells: the held pile moved after t = 2"
        );
        assert!(s20.u.iter().all(|&u| u == 0.0));
        let change =
            s0.h.iter()
                .zip(&s2.h)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        first_change.push(change);
    }
    eprintln!(
        "initial settling, max |Δh| for 100..800 cells: {:?}",
        first_change
            .iter()
            .map(|c| format!("{c:.2e}"))
            .collect::<Vec<_>>()
    );
    // Measured 2.9e-4, 1.4e-4, 5.8e-5, 2.8e-5: a transient of one or two steps.
    assert!(first_change.iter().all(|&c| c < 1e-3));
    assert!(first_change[3] < first_change[0] / 4.0);
}

/// The paper's pressure term −β0(x) h_x with β0 varying in x, tested through a state at rest.
/// With AsPrinted friction on a bed flatter than δ, a wedge leaning on the back wall is in
/// equilibrium where β0 h_x = sin ζ − tan δ cos ζ, i.e. h_x = (tan ζ − tan δ)/(ε k). On a bed
/// with tan ζ = 0.5 − 0.1 x that wedge is a parabola, while β0 = ε k cos ζ changes by 20 %
/// across it. A flux-form discretisation of ½β0h² would add −½h²∂xβ0 and hold a different
/// wedge (h_x = (a − ½hβ0')/β0); the solver must keep this one, up to the O(Δx) sloshing
/// that the wall cell and the wedge tip (where the reconstruction is not exact) cause.
#[test]
fn pressure_with_varying_beta_holds_the_papers_equilibrium() {
    let (mu, eps, k) = ((29.0 * DEG).tan(), 0.1, 5.0);
    let ek: f64 = eps * k;
    let tan_zeta = |x: f64| 0.5 - 0.1 * x;
    // h(0) = 1, h' = (0.5 − 0.1x − μ)/(εk): h = 1 + ((0.5 − μ) x − 0.05 x²)/(εk) to its tip.
    let wedge = move |x: f64| (1.0 + ((0.5 - mu) * x - 0.05 * x * x) / ek).max(0.0);

    // The flux-form equilibrium, by RK4 from the same wall depth, for scale.
    let flux_form = {
        let beta = |x: f64| ek * tan_zeta(x).atan().cos();
        let dbeta = |x: f64| (beta(x + 1e-6) - beta(x - 1e-6)) / 2e-6;
        let a = |x: f64| {
            let z = tan_zeta(x).atan();
            z.sin() - mu * z.cos()
        };
        let rhs = move |x: f64, h: f64| (a(x) - 0.5 * h * dbeta(x)) / beta(x);
        let dx = 1e-4;
        let mut table = vec![1.0f64];
        let mut x = 0.0;
        while *table.last().unwrap() > 0.0 {
            let h = *table.last().unwrap();
            let k1 = rhs(x, h);
            let k2 = rhs(x + 0.5 * dx, h + 0.5 * dx * k1);
            let k3 = rhs(x + 0.5 * dx, h + 0.5 * dx * k2);
            let k4 = rhs(x + dx, h + dx * k3);
            table.push(h + dx / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4));
            x += dx;
        }
        move |x: f64| {
            let i = (x / dx) as usize;
            if i + 1 >= table.len() {
                0.0
            } else {
                table[i].max(0.0)
            }
        }
    };
    let fine = 8000;
    let distance: f64 = (0..fine)
        .map(|i| {
            let x = (i as f64 + 0.5) * 4.0 / fine as f64;
            (wedge(x) - flux_form(x)).abs() * 4.0 / fine as f64
        })
        .sum();

    let mut deviations = Vec::new();
    for cells in [100, 200, 400, 800] {
        let p = Problem {
            x_min: 0.0,
            x_max: 8.0,
            bed_angle: Box::new(move |x| tan_zeta(x).atan()),
            h0: Box::new(wedge),
            u0: Box::new(|_| 0.0),
            earth_pressure: Box::new(move |_| k),
            tan_delta: mu,
            epsilon: eps,
            friction: FrictionLaw::AsPrinted,
        };
        let cfg = SolverConfig::new(cells, 20.0).with_output_times(&[0.0]);
        let sol = simulate(&p, &cfg).unwrap();
        let (s0, s1) = (&sol.snapshots[0], sol.final_state());
        let dx = s0.grid.dx();
        let l1: f64 =
            s0.h.iter()
                .zip(&s1.h)
                .map(|(a, b)| (a - b).abs() * dx)
                .sum();
        deviations.push(l1);
    }
    eprintln!(
        "L1 distance to the flux-form wedge {distance:.3e}; drift of the paper's wedge by \
         t = 20, 100..800 cells: {deviations:?}"
    );
    assert!(
        distance > 0.03,
        "the two equilibria must differ for the test to mean anything"
    );
    // Measured: distance 4.9e-2; drift 1.2e-3, 1.1e-4, 2.0e-4, 2.1e-5.
    assert!(deviations.iter().all(|&d| d < distance / 10.0));
    assert!(deviations[3] < distance / 500.0);
}
