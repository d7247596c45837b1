//! The rigid wall at x_min: no mass crosses it, and it acts exactly as a mirror. A flow
//! against the wall on [0, L] must equal, cell for cell, the right half of the mirror-image
//! flow on [−L, L] where the two halves collide at x = 0 with no wall at all.

use talus::fv::{FrictionLaw, Problem, Solution, SolverConfig, simulate};

const L: f64 = 6.0;

/// A pile on a horizontal bed sliding towards x = 0 at speed 0.8 against Coulomb friction,
/// with the sigmoid closure (k depends on u_x, which is even under the mirror). `mirrored`
/// places the image pile on the negative side moving the other way.
fn pile(x_min: f64, mirrored: bool) -> Problem {
    let shape = |x: f64| 0.8 * (1.0 - ((x - 2.0) / 1.0f64).powi(2)).max(0.0);
    let speed = |x: f64| if x < 0.0 { 0.8 } else { -0.8 };
    Problem {
        x_min,
        x_max: L,
        bed_angle: Box::new(|_| 0.0),
        h0: Box::new(move |x| if mirrored { shape(x.abs()) } else { shape(x) }),
        u0: Box::new(speed),
        earth_pressure: Box::new(|ux| {
            let s = 1.0 / (1.0 + (-5.0 * ux).exp());
            s * 1.3 + (1.0 - s) * 5.6
        }),
        tan_delta: 0.15,
        epsilon: 0.5,
        friction: FrictionLaw::Coulomb,
    }
}

fn run(p: &Problem, cells: usize) -> Solution {
    let cfg = SolverConfig::new(cells, 3.0).with_output_times(&[0.5, 1.0, 2.0]);
    simulate(p, &cfg).unwrap()
}

#[test]
fn wall_lets_no_mass_through() {
    let sol = run(&pile(0.0, false), 300);
    // The pile does reach the wall: depth in the wall cell becomes substantial.
    let peak_at_wall = sol.snapshots.iter().map(|s| s.h[0]).fold(0.0, f64::max);
    assert!(
        peak_at_wall > 0.3,
        "pile never reached the wall ({peak_at_wall})"
    );
    for s in &sol.mass {
        assert_eq!(s.wall_inflow, 0.0, "mass crossed the wall by t = {}", s.t);
    }
    let m0 = sol.mass[0].mass;
    for s in &sol.mass {
        assert!(
            (s.mass - m0).abs() / m0 < 1e-12,
            "mass changed at t = {}",
            s.t
        );
    }
}

#[test]
fn wall_acts_as_a_mirror() {
    // Measured worst deviation: 1.9e-12 (round-off growing over ~600 steps).
    let n = 300;
    let walled = run(&pile(0.0, false), n);
    let free = run(&pile(-L, true), 2 * n);
    for (a, b) in walled.snapshots.iter().zip(&free.snapshots) {
        assert_eq!(a.t, b.t);
        // Nothing reaches the far wall of the doubled domain.
        assert!(b.h[..n / 4].iter().all(|&h| h == 0.0));
        for i in 0..n {
            let (hw, hf) = (a.h[i], b.h[n + i]);
            let (uw, uf) = (a.u[i], b.u[n + i]);
            assert!(
                (hw - hf).abs() < 1e-10 && (uw - uf).abs() < 1e-10,
                "t = {}, cell {i}: wall (h {hw}, u {uw}) vs mirror (h {hf}, u {uf})",
                a.t
            );
            // And the free run is symmetric itself.
            assert!((b.h[n - 1 - i] - hf).abs() < 1e-10 && (b.u[n - 1 - i] + uf).abs() < 1e-10);
        }
    }
}
