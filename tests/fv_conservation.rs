//! Mass conservation of the finite-volume solver: exact (to round-off) while nothing leaves
//! the domain, and an exact budget (mass + outflow) when material leaves through x_max.

use talus::fv::{FrictionLaw, Problem, SolverConfig, simulate};

const DEG: f64 = std::f64::consts::PI / 180.0;

mod common;
use common::chute;

#[test]
fn mass_is_conserved_to_round_off_on_the_chute() {
    for friction in [FrictionLaw::AsPrinted, FrictionLaw::Coulomb] {
        let sol = simulate(&chute(friction), &SolverConfig::new(400, 14.0)).unwrap();
        let m0 = sol.mass[0].mass;
        // Cell averages of the pile by adaptive quadrature, kink included: ∫h0 = 5/3.
        assert!((m0 - 5.0 / 3.0).abs() < 1e-13, "initial mass {m0}");
        for s in &sol.mass {
            // Nothing reaches the ends (the wall is tested on its own).
            assert_eq!(s.outflow, 0.0, "{friction:?}: outflow at t = {}", s.t);
            assert_eq!(s.wall_inflow, 0.0, "{friction:?}: wall flux at t = {}", s.t);
            let rel = (s.mass - m0).abs() / m0;
            assert!(
                rel < 1e-12,
                "{friction:?}: relative mass drift {rel:e} at t = {}",
                s.t
            );
        }
        assert!(sol.stats.steps > 500, "the run must actually have stepped");
        assert_eq!(sol.stats.depth_clamps, 0);
    }
}

#[test]
fn mass_budget_closes_when_material_leaves() {
    // A steep plane: the pile accelerates off the open end at x = 6.
    let p = Problem {
        x_min: 0.0,
        x_max: 6.0,
        bed_angle: Box::new(|_| 45.0 * DEG),
        h0: Box::new(|x| (1.0 - ((x - 3.0) / 1.0f64).powi(2)).max(0.0)),
        u0: Box::new(|_| 1.0),
        earth_pressure: Box::new(|_| 2.0),
        tan_delta: (20.0 * DEG).tan(),
        epsilon: 0.1,
        friction: FrictionLaw::Coulomb,
    };
    let sol = simulate(&p, &SolverConfig::new(300, 3.0)).unwrap();
    let last = sol.mass.last().unwrap();
    let m0 = sol.mass[0].mass;
    assert!(
        last.outflow > 0.5 * m0,
        "most of the pile should have left, outflow {}",
        last.outflow
    );
    let err = sol.max_mass_budget_error();
    assert!(err < 1e-12, "mass + outflow drifts by {err:e} (relative)");
}
