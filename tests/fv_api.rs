//! The solver's contract with its caller: bad problem data and bad settings come back as
//! errors naming the culprit, and output times are landed on exactly.

use talus::fv::{FrictionLaw, FvError, Limiter, Problem, SolverConfig, simulate};

fn pile() -> Problem {
    Problem {
        x_min: 0.0,
        x_max: 5.0,
        bed_angle: Box::new(|_| 0.6),
        h0: Box::new(|x| (1.0 - (x - 1.5f64).powi(2)).max(0.0)),
        u0: Box::new(|_| 0.0),
        earth_pressure: Box::new(|_| 1.0),
        tan_delta: 0.5,
        epsilon: 0.1,
        friction: FrictionLaw::Coulomb,
    }
}

fn err(p: &Problem, cfg: &SolverConfig) -> FvError {
    simulate(p, cfg).expect_err("the run should have been refused")
}

#[test]
fn bad_problem_data_is_reported() {
    let cfg = SolverConfig::new(50, 0.5);
    let p = Problem {
        x_max: 0.0,
        ..pile()
    };
    assert!(matches!(err(&p, &cfg), FvError::BadDomain { .. }));
    let p = Problem {
        tan_delta: -0.1,
        ..pile()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadParameter {
            name: "tan_delta",
            ..
        }
    ));
    let p = Problem {
        epsilon: 0.0,
        ..pile()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadParameter {
            name: "epsilon",
            ..
        }
    ));
    let p = Problem {
        h0: Box::new(|x| 0.5 - x),
        ..pile()
    };
    match err(&p, &cfg) {
        FvError::BadProfile {
            name: "h0",
            x,
            value,
            ..
        } => {
            assert!(x > 0.5 && (value - (0.5 - x)).abs() < 1e-15)
        }
        e => panic!("unexpected {e:?}"),
    }
    let p = Problem {
        u0: Box::new(|_| f64::NAN),
        ..pile()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadProfile { name: "u0", .. }
    ));
    let p = Problem {
        bed_angle: Box::new(|x| if x > 4.0 { 1.7 } else { 0.6 }),
        ..pile()
    };
    assert!(matches!(err(&p, &cfg), FvError::BadProfile { name: "zeta", x, .. } if x > 4.0));
    // A closure that goes negative only once the flow extends (u_x > 0).
    let p = Problem {
        earth_pressure: Box::new(|ux| 1.0 - 100.0 * ux),
        ..pile()
    };
    match err(&p, &cfg) {
        FvError::BadClosure { u_x, value, t } => {
            assert!(u_x > 0.0 && value < 0.0 && t > 0.0);
            let msg = FvError::BadClosure { u_x, value, t }.to_string();
            assert!(msg.starts_with("earth-pressure closure k("), "{msg}");
        }
        e => panic!("unexpected {e:?}"),
    }
}

#[test]
fn bad_settings_are_reported() {
    let p = pile();
    let base = SolverConfig::new(50, 0.5);
    let cfg = SolverConfig {
        cells: 3,
        ..base.clone()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadParameter { name: "cells", .. }
    ));
    let cfg = SolverConfig {
        cfl: 0.7,
        ..base.clone()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadParameter { name: "cfl", .. }
    ));
    // The first-order scheme is positive up to Courant number 1.
    let cfg = SolverConfig {
        cfl: 0.9,
        limiter: Limiter::FirstOrder,
        ..base.clone()
    };
    assert!(simulate(&p, &cfg).is_ok());
    let cfg = base.clone().with_output_times(&[0.2, 0.6]);
    assert!(matches!(err(&p, &cfg), FvError::BadOutputTime { t, .. } if t == 0.6));
    let cfg = SolverConfig {
        dry_depth: 0.0,
        ..base.clone()
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::BadParameter {
            name: "dry_depth",
            ..
        }
    ));
    let cfg = SolverConfig {
        max_steps: 3,
        ..base
    };
    assert!(matches!(
        err(&p, &cfg),
        FvError::TooManySteps { max_steps: 3, .. }
    ));
}

#[test]
fn output_times_are_hit_exactly() {
    let times = [0.0, 0.013, 0.1, 0.1, 0.35];
    let cfg = SolverConfig::new(100, 0.4).with_output_times(&times);
    let sol = simulate(&pile(), &cfg).unwrap();
    // Sorted, deduplicated, with t_final appended.
    let got: Vec<f64> = sol.snapshots.iter().map(|s| s.t).collect();
    assert_eq!(got, vec![0.0, 0.013, 0.1, 0.35, 0.4]);
    for &t in &got {
        assert!(sol.mass.iter().any(|m| m.t == t), "no step ends at t = {t}");
    }
    // The t = 0 snapshot is the initial state, untouched.
    assert!(sol.snapshots[0].u.iter().all(|&u| u == 0.0));
    // No sliver steps: the CFL step (≈ 0.074 here) exceeds every gap but one, and output
    // times are approached by splitting the remainder evenly, so the shortest step is the
    // shortest gap (0 → 0.013), taken whole.
    assert!(sol.stats.dt_max > 0.05, "{:?}", sol.stats);
    assert_eq!(sol.stats.dt_min, 0.013, "{:?}", sol.stats);
    assert_eq!(sol.stats.depth_clamps, 0);
}
