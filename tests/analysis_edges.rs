//! Edge extraction on hand-made profiles whose wet grid points can be counted by hand.

use talus::analysis::{AnalysisError, Edges, edges_from_samples, uniform_grid};

const THR: f64 = 0.025;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// A cap of height 1 and half-width `g` centred at `c`, 0 outside.
fn cap(xs: &[f64], c: f64, g: f64) -> Vec<f64> {
    xs.iter()
        .map(|&x| (1.0 - ((x - c) / g).powi(2)).max(0.0))
        .collect()
}

#[test]
fn uniform_grid_has_exact_ends_and_equal_steps() {
    let xs = uniform_grid(0.0, 22.0, 1200);
    assert_eq!(xs.len(), 1200);
    assert_eq!(xs[0], 0.0);
    assert_eq!(xs[1199], 22.0);
    let dx = 22.0 / 1199.0;
    for w in xs.windows(2) {
        assert!((w[1] - w[0] - dx).abs() < 1e-12);
    }
    assert_eq!(uniform_grid(1.0, 2.0, 1), vec![1.0]);
    assert!(uniform_grid(1.0, 2.0, 0).is_empty());
}

#[test]
fn single_bump_gives_outermost_wet_points() {
    // Grid step 0.1 on [0, 10]; cap centre 5, half-width 2: wet where |x - 5| < 2 sqrt(0.975)
    // = 1.9748, i.e. grid points 3.1 ..= 6.9 (x = 3.0 and 7.0 have h = 0).
    let xs = uniform_grid(0.0, 10.0, 101);
    match edges_from_samples(&xs, &cap(&xs, 5.0, 2.0), THR).unwrap() {
        Edges::Single { rear, front } => {
            assert!(close(rear, 3.1), "{rear}");
            assert!(close(front, 6.9), "{front}");
        }
        other => panic!("expected Single, got {other:?}"),
    }
}

#[test]
fn threshold_is_strict() {
    let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
    let hs = [0.0, THR, 0.03, THR, 0.0];
    assert_eq!(
        edges_from_samples(&xs, &hs, THR).unwrap(),
        Edges::Single {
            rear: 2.0,
            front: 2.0
        }
    );
}

#[test]
fn two_bumps_are_split_with_both_stretches() {
    // Bumps at 3 and 8, half-width 1: wet 2.1..=3.9 and 7.1..=8.9.
    let xs = uniform_grid(0.0, 10.0, 101);
    let hs: Vec<f64> = cap(&xs, 3.0, 1.0)
        .iter()
        .zip(cap(&xs, 8.0, 1.0))
        .map(|(a, b)| a + b)
        .collect();
    match edges_from_samples(&xs, &hs, THR).unwrap() {
        Edges::Split {
            rear,
            front,
            segments,
        } => {
            assert!(close(rear, 2.1) && close(front, 8.9), "{rear} {front}");
            assert_eq!(segments.len(), 2);
            let expect = [(2.1, 3.9), (7.1, 8.9)];
            for (s, e) in segments.iter().zip(expect) {
                assert!(close(s.0, e.0) && close(s.1, e.1), "{s:?} vs {e:?}");
            }
        }
        other => panic!("expected Split, got {other:?}"),
    }
}

#[test]
fn all_dry_is_dry() {
    let xs = uniform_grid(0.0, 22.0, 1200);
    assert_eq!(
        edges_from_samples(&xs, &vec![0.0; 1200], THR).unwrap(),
        Edges::Dry
    );
    // A collapsed network: small but positive everywhere.
    assert_eq!(
        edges_from_samples(&xs, &vec![0.02; 1200], THR).unwrap(),
        Edges::Dry
    );
}

#[test]
fn edges_at_the_domain_boundary() {
    // A pile against the back wall x = 0 and one that reaches the end of the domain.
    let xs = uniform_grid(0.0, 22.0, 1200);
    let wall = cap(&xs, 0.0, 1.25);
    match edges_from_samples(&xs, &wall, THR).unwrap() {
        Edges::Single { rear, .. } => assert_eq!(rear, 0.0),
        other => panic!("{other:?}"),
    }
    let out = cap(&xs, 22.0, 3.0);
    match edges_from_samples(&xs, &out, THR).unwrap() {
        Edges::Single { front, .. } => assert_eq!(front, 22.0),
        other => panic!("{other:?}"),
    }
    let full = vec![1.0; 1200];
    assert_eq!(
        edges_from_samples(&xs, &full, THR).unwrap(),
        Edges::Single {
            rear: 0.0,
            front: 22.0
        }
    );
}

#[test]
fn non_finite_samples_are_not_mistaken_for_dry() {
    let xs = [0.0, 1.0, 2.0, 3.0];
    let hs = [0.5, f64::NAN, 0.5, f64::INFINITY];
    assert_eq!(
        edges_from_samples(&xs, &hs, THR).unwrap(),
        Edges::NonFinite {
            count: 2,
            first_x: 1.0
        }
    );
    assert_eq!(
        Edges::NonFinite {
            count: 2,
            first_x: 1.0
        }
        .outermost(),
        None
    );
}

#[test]
fn bad_input_is_an_error_value() {
    let xs = [0.0, 1.0, 2.0];
    assert_eq!(
        edges_from_samples(&xs, &[1.0, 1.0], THR),
        Err(AnalysisError::LengthMismatch {
            what: "depth samples",
            expected: 3,
            found: 2
        })
    );
    assert_eq!(
        edges_from_samples(&[0.0, 1.0, 1.0], &[1.0; 3], THR),
        Err(AnalysisError::GridNotIncreasing {
            index: 2,
            value: 1.0
        })
    );
    assert_eq!(
        edges_from_samples(&[0.0], &[1.0], THR),
        Err(AnalysisError::GridTooShort(1))
    );
    assert_eq!(
        edges_from_samples(&xs, &[1.0; 3], -0.1),
        Err(AnalysisError::BadThreshold(-0.1))
    );
}
