//! The paper's curved chute, built from the reference spec (ζ = 60° e^{−0.1x}, δ = 29°, ε = 0.1, sigmoid k):
//! grid convergence of the front and rear edges, and how the two friction laws part ways
//! once the flow decelerates to rest.

use talus::fv::{EdgeSampling, FrictionLaw, SolverConfig, edge_trajectory, simulate};

mod common;
use common::chute;

/// Edges at t = 2.5, 6.0, 11.0 (before any material turns, so both laws agree) sampled far
/// finer than the paper's 1,200 points, so that sampling does not mask the grid error. The
/// change from one grid to the next must shrink as the cells double.
#[test]
fn chute_edges_converge_under_refinement() {
    let times = [2.5, 6.0, 11.0];
    let sampling = EdgeSampling {
        n_points: 22_001,
        threshold: 0.025,
    };
    let edges: Vec<Vec<(f64, f64)>> = [200, 400, 800, 1600]
        .into_iter()
        .map(|cells| {
            let cfg = SolverConfig::new(cells, 11.0);
            let (rows, _) =
                edge_trajectory(&chute(FrictionLaw::Coulomb), &cfg, &times, &sampling).unwrap();
            rows.iter()
                .map(|r| r.edges.outermost().expect("the avalanche is on the chute"))
                .collect()
        })
        .collect();
    for k in 0..times.len() {
        let change = |g: usize| {
            let (a, b) = (edges[g][k], edges[g + 1][k]);
            ((a.0 - b.0).abs(), (a.1 - b.1).abs())
        };
        let (c0, c1, c2) = (change(0), change(1), change(2));
        eprintln!(
            "t = {}: rear changes {:.4} {:.4} {:.4}, front changes {:.4} {:.4} {:.4}",
            times[k], c0.0, c1.0, c2.0, c0.1, c1.1, c2.1
        );
        assert!(
            c1.0 < c0.0 && c2.0 < c1.0,
            "rear at t = {} does not converge",
            times[k]
        );
        assert!(
            c1.1 < c0.1 && c2.1 < c1.1,
            "front at t = {} does not converge",
            times[k]
        );
        // Measured at t = 2.5: rear 0.062, 0.028, 0.013; front 0.039, 0.012, 0.002.
        assert!(
            c2.0 < c0.0 / 3.0 && c2.1 < c0.1 / 3.0,
            "slower than first order"
        );
    }
}

/// Where the bed flattens below δ the flow decelerates. While every wet parcel still moves
/// downslope the two friction laws are the same equation (and the solver takes identical
/// steps); once the slowest parcels stop (t ≈ 13.25), AsPrinted friction keeps pulling them
/// back upslope while Coulomb friction holds them.
#[test]
fn friction_laws_agree_until_the_flow_turns_then_part() {
    let times = [13.2, 14.0];
    let cfg = SolverConfig::new(550, 14.0).with_output_times(&times);
    let printed = simulate(&chute(FrictionLaw::AsPrinted), &cfg).unwrap();
    let coulomb = simulate(&chute(FrictionLaw::Coulomb), &cfg).unwrap();
    let sampling = EdgeSampling {
        n_points: 1200,
        threshold: 0.025,
    };
    let (p13, c13) = (
        printed.snapshot_at(13.2).unwrap(),
        coulomb.snapshot_at(13.2).unwrap(),
    );
    let max_diff = p13
        .h
        .iter()
        .zip(&c13.h)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        max_diff < 1e-3,
        "laws differ by {max_diff} already at t = 13.2"
    );
    assert_eq!(p13.edges(&sampling).unwrap(), c13.edges(&sampling).unwrap());

    let (p14, c14) = (printed.final_state(), coulomb.final_state());
    // Coulomb: the deposit is at rest.
    assert!(
        c14.u.iter().all(|&u| u == 0.0),
        "Coulomb deposit still moving"
    );
    // AsPrinted: all wet material is sliding back upslope.
    let wet_u: Vec<f64> = (0..550)
        .filter(|&i| p14.h[i] > 0.025)
        .map(|i| p14.u[i])
        .collect();
    assert!(
        wet_u.iter().all(|&u| u < 0.0),
        "AsPrinted material not sliding back"
    );
    let (p_rear, _) = p14.edges(&sampling).unwrap().outermost().unwrap();
    let (c_rear, _) = c14.edges(&sampling).unwrap().outermost().unwrap();
    assert!(
        p_rear < c_rear - 0.05,
        "AsPrinted rear {p_rear} should have retreated upslope of the Coulomb deposit {c_rear}"
    );
}
