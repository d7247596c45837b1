//! Edge errors, mass error and field comparison against numbers computed by hand, failure
//! reporting for dry and non-finite runs, and the text table and JSON forms of a report.

use talus::analysis::{
    AnalysisError, Edges, FieldSnapshot, Observation, Report, Scored, Snapshot, TruthSample,
    compare_fields, edge_metrics, mass_metrics, sig4, trapezoid, truth_metrics, uniform_grid,
};

const THR: f64 = 0.025;

fn obs(t: f64, front: f64, rear: f64) -> Observation {
    Observation { t, front, rear }
}

fn single(rear: f64, front: f64) -> Edges {
    Edges::Single { rear, front }
}

/// The Savage–Hutter cap h = (Λ/g)(1 − η²), η = (x − c)/g; its exact mass is 4Λ/3.
fn cap(xs: &[f64], c: f64, g: f64, lambda: f64) -> Vec<f64> {
    xs.iter()
        .map(|&x| (lambda / g) * (1.0 - ((x - c) / g).powi(2)).max(0.0))
        .collect()
}

#[test]
fn edge_metrics_match_hand_computation() {
    // Δf = −0.5, 0.3; Δr = 0.2, 0: track = (0.25 + 0.04 + 0.09 + 0)/2 = 0.19,
    // rmse_f = sqrt(0.34/2), rmse_r = sqrt(0.04/2), max = 0.5.
    let m = edge_metrics(
        &[obs(1.0, 5.0, 1.0), obs(2.0, 7.0, 1.5)],
        &[single(1.2, 4.5), single(1.5, 7.3)],
    )
    .unwrap();
    let s = m.summary.ok().expect("scored");
    assert_eq!(s.n, 2);
    assert!((s.track_err - 0.19).abs() < 1e-12, "{}", s.track_err);
    assert!((s.rmse_front - 0.17f64.sqrt()).abs() < 1e-12);
    assert!((s.rmse_rear - 0.02f64.sqrt()).abs() < 1e-12);
    assert!((s.max_abs_err - 0.5).abs() < 1e-12);
    assert!((m.rows[0].d_front.unwrap() + 0.5).abs() < 1e-12);
    assert!(m.warnings.is_empty());
}

#[test]
fn a_dry_time_fails_the_score_and_is_named() {
    let rows = [obs(1.7, 5.0, 1.0), obs(5.1, 9.0, 3.0), obs(8.5, 12.0, 5.0)];
    let pred = [single(1.0, 5.0), Edges::Dry, Edges::Dry];
    let m = edge_metrics(&rows, &pred).unwrap();
    assert_eq!(
        m.summary,
        Scored::Failed {
            reason: "dry (no point above threshold) at t = 5.100, 8.500".to_string()
        }
    );
    assert_eq!(m.rows[1].d_front, None);
    // The row that could be scored still shows its difference.
    assert_eq!(m.rows[0].d_front, Some(0.0));

    let mut report = Report::new("dry run");
    report.edges = Some(m);
    assert!(report.is_failed());
    let table = report.render_table();
    let track = table
        .lines()
        .find(|l| l.trim_start().starts_with("track_err"))
        .unwrap();
    assert_eq!(track, "  track_err             FAILED");
    assert!(table.contains("status: FAILED"), "{table}");
    assert!(
        table.contains("failure: edges: dry (no point above threshold) at t = 5.100, 8.500"),
        "{table}"
    );
    assert!(table.contains("DRY"), "{table}");

    let json: serde_json::Value = serde_json::from_str(&report.to_json().unwrap()).unwrap();
    assert_eq!(json["status"], "failed");
    assert_eq!(json["edges"]["summary"]["status"], "failed");
    assert!(json["edges"]["summary"].get("track_err").is_none());
    assert_eq!(json["edges"]["rows"][1]["predicted"]["kind"], "dry");
}

#[test]
fn non_finite_prediction_fails() {
    let m = edge_metrics(
        &[obs(3.4, 5.0, 1.0)],
        &[Edges::NonFinite {
            count: 7,
            first_x: 0.5,
        }],
    )
    .unwrap();
    assert_eq!(m.summary.failure(), Some("non-finite h at t = 3.400"));
}

#[test]
fn split_is_scored_on_outermost_edges_with_a_warning() {
    let split = Edges::Split {
        rear: 1.0,
        front: 6.0,
        segments: vec![(1.0, 2.0), (4.0, 6.0)],
    };
    let m = edge_metrics(&[obs(1.7, 5.0, 1.5)], &[split]).unwrap();
    let s = m.summary.ok().unwrap();
    // Δf = 1, Δr = −0.5: track = 1.25.
    assert!((s.track_err - 1.25).abs() < 1e-12);
    assert_eq!(
        m.warnings,
        vec!["split at t = 1.700: 2 wet stretches [1.000, 2.000] [4.000, 6.000]; outermost edges used".to_string()]
    );
}

#[test]
fn a_front_at_the_domain_end_is_warned_about() {
    let mut m = edge_metrics(
        &[obs(1.7, 3.4, 0.5), obs(5.1, 8.6, 4.1), obs(8.5, 14.4, 8.8)],
        &[single(0.3, 22.0), single(4.0, 21.9), single(8.5, 22.0)],
    )
    .unwrap();
    assert!(m.warnings.is_empty());
    m.warn_fronts_at_end(22.0);
    assert_eq!(
        m.warnings,
        vec![
            "front at the domain's end (x = 22.00) at t = 1.700, 8.500: the wet region reaches \
             the boundary, so those fronts are the domain's, not the flow's"
                .to_string()
        ]
    );
    // Fronts inside the domain leave the warnings as they were.
    let mut inside = edge_metrics(&[obs(1.7, 3.4, 0.5)], &[single(0.3, 3.6)]).unwrap();
    inside.warn_fronts_at_end(22.0);
    assert!(inside.warnings.is_empty());
}

#[test]
fn metric_input_errors_are_values() {
    assert_eq!(
        edge_metrics(&[], &[]),
        Err(AnalysisError::Empty("observed rows"))
    );
    assert_eq!(
        edge_metrics(&[obs(1.0, 2.0, 0.0)], &[]),
        Err(AnalysisError::LengthMismatch {
            what: "predicted edges",
            expected: 1,
            found: 0
        })
    );
    let xs = uniform_grid(0.0, 1.0, 3);
    let snap = Snapshot {
        t: 0.0,
        h: vec![1.0; 3],
    };
    assert_eq!(
        mass_metrics(&xs, &[snap], 0.0, THR),
        Err(AnalysisError::BadMass(0.0))
    );
}

#[test]
fn trapezoid_is_exact_on_piecewise_linear_data() {
    // A hat 0 → 2 → 0 on a non-uniform grid: area 0.5 · 3 · 2 = 3.
    assert!((trapezoid(&[0.0, 0.5, 1.0, 3.0], &[0.0, 1.0, 2.0, 0.0]).unwrap() - 3.0).abs() < 1e-15);
}

#[test]
fn mass_error_of_exact_caps_matches_the_trapezoid_error_formula() {
    // Caps whose ends fall on grid nodes: the trapezoid rule integrates the quadratic with the
    // exact error Λ dx² / (3 g²), so M = 4Λ/3 − Λ dx²/(3 g²) and the relative error is
    // dx² / (4 g²), largest for the narrowest cap (g = 1.25: 100 · 0.025² / 6.25 = 0.01 %).
    let xs = uniform_grid(0.0, 25.0, 1001); // dx = 0.025
    let (lambda, dx) = (1.25, 0.025);
    let gs = [2.0, 1.25, 3.0];
    let snaps: Vec<Snapshot> = gs
        .iter()
        .enumerate()
        .map(|(i, &g)| Snapshot {
            t: i as f64,
            h: cap(&xs, 10.0, g, lambda),
        })
        .collect();
    let m0 = 4.0 * lambda / 3.0;
    let m = mass_metrics(&xs, &snaps, m0, THR).unwrap();
    for (row, g) in m.rows.iter().zip(gs) {
        let exact = m0 - lambda * dx * dx / (3.0 * g * g);
        assert!(
            (row.mass - exact).abs() < 1e-12,
            "g = {g}: {} vs {exact}",
            row.mass
        );
        assert!((row.rel_err_pct - 100.0 * dx * dx / (4.0 * g * g)).abs() < 1e-9);
    }
    let s = m.summary.ok().unwrap();
    assert!(
        (s.max_rel_err_pct - 0.01).abs() < 1e-9,
        "{}",
        s.max_rel_err_pct
    );
    assert_eq!(s.t_at_max, 1.0);
}

#[test]
fn paper_grid_resolves_the_initial_pile_mass_well_below_the_reported_errors() {
    // h0 = 1 − ((x − 1.25)/1.25)² on [0, 2.5], ∫ = 5/3, on the paper's 1,200 points of [0, 22].
    // The cap ends are not grid nodes here; the bound is the interior trapezoid error
    // 2.5 dx² 1.28 / 12 plus, for each end cell, at most slope · dx² = 1.6 dx².
    let xs = uniform_grid(0.0, 22.0, 1200);
    let dx = 22.0 / 1199.0;
    let m = trapezoid(&xs, &cap(&xs, 1.25, 1.25, 1.25)).unwrap();
    let bound = 2.5 * dx * dx * 1.28 / 12.0 + 2.0 * 1.6 * dx * dx;
    assert!((m - 5.0 / 3.0).abs() < bound, "{m} {bound}");
    // ... which is under 0.1 %, so the paper's 0.11-0.20 % mass errors are not grid artefacts.
    assert!(100.0 * bound / (5.0 / 3.0) < 0.1);
}

#[test]
fn a_dry_snapshot_fails_the_mass_score() {
    let xs = uniform_grid(0.0, 25.0, 1001);
    let snaps = [
        Snapshot {
            t: 0.0,
            h: cap(&xs, 10.0, 1.25, 1.25),
        },
        Snapshot {
            t: 14.0,
            h: vec![0.0; 1001],
        },
    ];
    let m = mass_metrics(&xs, &snaps, 5.0 / 3.0, THR).unwrap();
    assert_eq!(
        m.summary.failure(),
        Some("dry (no point above threshold) at t = 14.00")
    );
    assert!((m.rows[1].rel_err_pct - 100.0).abs() < 1e-12);
}

#[test]
fn comparison_of_shifted_and_scaled_fields() {
    // Reference: cap c = 5, g = 2, Λ = 2 (peak 1) on step 0.1; u_ref = 0.
    // t = 1: model h = 1.5 h_ref (same wet nodes 3.1..=6.9), u = u_ref + 0.3.
    //   l1_h = 0.5 · trapezoid(h_ref) = 0.5 (8/3 − 2 · 0.01 / 12); l1_u = 0.3 · 10 = 3;
    //   l1_u_wet = 0.3 · dx · 39 wet nodes (two half cells at the ends) = 1.17.
    // t = 2: model = reference shifted by 5 nodes (0.5): both edges off by +0.5.
    let xs = uniform_grid(0.0, 10.0, 101);
    let h_ref = cap(&xs, 5.0, 2.0, 2.0);
    let reference = vec![
        FieldSnapshot {
            t: 1.0,
            h: h_ref.clone(),
            u: vec![0.0; 101],
        },
        FieldSnapshot {
            t: 2.0,
            h: h_ref.clone(),
            u: vec![0.0; 101],
        },
    ];
    let model = vec![
        FieldSnapshot {
            t: 1.0,
            h: h_ref.iter().map(|h| 1.5 * h).collect(),
            u: vec![0.3; 101],
        },
        FieldSnapshot {
            t: 2.0,
            h: cap(&xs, 5.5, 2.0, 2.0),
            u: vec![0.0; 101],
        },
    ];
    let c = compare_fields(&xs, THR, &model, &reference).unwrap();
    let r = &c.rows[0];
    assert!(
        (r.l1_h - 0.5 * (8.0 / 3.0 - 0.02 / 12.0)).abs() < 1e-12,
        "{}",
        r.l1_h
    );
    assert!((r.l1_u - 3.0).abs() < 1e-12);
    assert!((r.l1_u_wet - 1.17).abs() < 1e-12, "{}", r.l1_u_wet);
    assert!(r.d_front.unwrap().abs() < 1e-12 && r.d_rear.unwrap().abs() < 1e-12);
    assert!((c.rows[1].d_front.unwrap() - 0.5).abs() < 1e-12);
    assert!((c.rows[1].d_rear.unwrap() - 0.5).abs() < 1e-12);
    let s = c.summary.ok().unwrap();
    // (0 + 0 + 0.25 + 0.25) / 2
    assert!((s.edges.track_err - 0.25).abs() < 1e-12);
    assert!((s.max_l1_u - 3.0).abs() < 1e-12);
}

#[test]
fn comparison_fails_on_dry_reference_or_non_finite_velocity() {
    let xs = uniform_grid(0.0, 10.0, 101);
    let wet = cap(&xs, 5.0, 2.0, 2.0);
    let model = vec![FieldSnapshot {
        t: 3.0,
        h: wet.clone(),
        u: vec![f64::NAN; 101],
    }];
    let reference = vec![FieldSnapshot {
        t: 3.0,
        h: vec![0.0; 101],
        u: vec![0.0; 101],
    }];
    let c = compare_fields(&xs, THR, &model, &reference).unwrap();
    assert_eq!(
        c.summary.failure(),
        Some(
            "reference dry (no point above threshold) at t = 3.000; model non-finite u at t = 3.000"
        )
    );
    let late = vec![FieldSnapshot {
        t: 3.5,
        h: wet,
        u: vec![0.0; 101],
    }];
    assert_eq!(
        compare_fields(&xs, THR, &late, &reference),
        Err(AnalysisError::TimeMismatch {
            index: 0,
            a: 3.5,
            b: 3.0
        })
    );
}

#[test]
fn sig4_prints_four_significant_digits() {
    let cases = [
        (0.77, "0.7700"),
        (69.03, "69.03"),
        (120.33, "120.3"),
        (0.16, "0.1600"),
        (9.99996, "10.00"),
        (999.96, "1000"),
        (1234.4, "1234"),
        (12345.6, "1.235e4"),
        (0.001, "0.001000"),
        (0.000123456, "1.235e-4"),
        (-0.5, "-0.5000"),
        (0.0, "0.000"),
        (-0.0, "0.000"),
        (f64::NAN, "NaN"),
        (f64::NEG_INFINITY, "-inf"),
    ];
    for (v, s) in cases {
        assert_eq!(sig4(v), s, "{v}");
    }
}

#[test]
fn report_table_layout() {
    let xs = uniform_grid(0.0, 25.0, 1001);
    let mut report = Report::new("unit check");
    report
        .notes
        .push("grid: 1001 points on [0, 25]; wet: h > 0.025".into());
    report.edges = Some(
        edge_metrics(
            &[obs(1.0, 5.0, 1.0), obs(2.0, 7.0, 1.5)],
            &[single(1.2, 4.5), single(1.5, 7.3)],
        )
        .unwrap(),
    );
    report.mass = Some(
        mass_metrics(
            &xs,
            &[Snapshot {
                t: 0.0,
                h: cap(&xs, 10.0, 1.25, 1.25),
            }],
            5.0 / 3.0,
            THR,
        )
        .unwrap(),
    );
    let expected = "\
evaluation: unit check
  grid: 1001 points on [0, 25]; wet: h > 0.025
status: ok

edges vs observations (2 rows)
  track_err             0.1900
  rmse_front            0.4123
  rmse_rear             0.1414
  max_abs_edge_err      0.5000
           t  front_obs front_pred    d_front   rear_obs  rear_pred     d_rear    profile
       1.000      5.000      4.500    -0.5000      1.000      1.200     0.2000     single
       2.000      7.000      7.300     0.3000      1.500      1.500      0.000     single

mass conservation (M0 = 1.667, 1 time)
  mass_err_max_pct     0.01000
  t_at_max               0.000
           t       mass    err_pct    profile
       0.000      1.667    0.01000     single
";
    assert_eq!(report.render_table(), expected);
}

#[test]
fn truth_table_layout_counts_the_files_rows_not_the_scores() {
    // Two fields at two times of a 3-point table: 6 file rows, 4 scores (the header must say 6,
    // as `check` does).
    let s = |field, t, predicted: &'static [f64], exact: &'static [f64]| TruthSample {
        field,
        t: Some(t),
        predicted,
        exact,
    };
    let mut truth = truth_metrics(&[
        s("u", 0.0, &[1.0, 2.0, 2.0], &[1.0, 2.0, 2.0]),
        s("u", 1.0, &[0.0, 3.0, 4.5], &[0.0, 3.0, 4.0]),
        s("v", 0.0, &[0.0, 0.0, 0.0], &[0.0, 0.0, 0.0]),
        s("v", 1.0, &[1.0, 1.0, 1.0], &[1.0, 1.0, 2.0]),
    ])
    .unwrap();
    truth.source = Some("data/table.csv".into());
    let mut report = Report::new("truth check");
    report.truth = Some(truth.clone());
    let expected = "\
evaluation: truth check
status: ok

against the true values of data/table.csv (6 rows)
  worst_rel_l2          0.4082
  worst_max_abs_err      1.000
       field          t     points     rel_l2    max_abs
           u      0.000          3      0.000      0.000
           u      1.000          3     0.1000     0.5000
           v      0.000          3          -      0.000
           v      1.000          3     0.4082      1.000
";
    assert_eq!(report.render_table(), expected);
    // Exact solutions have no file: their sample points are counted.
    truth.source = None;
    report.truth = Some(truth);
    assert!(
        report
            .render_table()
            .contains("against the exact solution (6 points)"),
        "{}",
        report.render_table()
    );
}
