//! `talus eval` against an exact solution, on a spec with no data, no edges and no reference
//! solver: the heat equation of specs/examples/heat.pinn.
//!
//! - The report's numbers are the definition's: recomputed here from `talus predict` at the
//!   same points and the exact solution written out in Rust.
//! - The example learns its solution: over five seeds at the spec's budget (4,000 Adam steps,
//!   under a second each) the worst relative L2 error over the snapshot times measured
//!   0.0016-0.0145; the test asserts 0.03 for each of three seeds, a margin of two over the
//!   worst measured, tight enough that a broken derivative or boundary term (relative errors
//!   of 0.2 and more after training) fails it.

use std::path::PathBuf;
use std::process::Command;

mod common;

use talus::predict::{Axis, Points, predict};

fn train(seed: u32) -> PathBuf {
    common::train("specs/examples/heat.pinn", "heat", seed, &[])
}

#[test]
fn heat_learns_its_exact_solution_and_the_report_says_so_truly() {
    for seed in [0, 1, 2] {
        let dir = train(seed);
        let e = talus::evaluate::evaluate(&dir).unwrap();
        // The profiles and the two heat maps of the one truth field, in both formats.
        for name in ["truth_u", "truth_u_map", "truth_u_error"] {
            for ext in ["png", "svg"] {
                let f = dir.join(format!("{name}.{ext}"));
                assert!(e.files.contains(&f), "{:?}", e.files);
            }
        }
        let svg = std::fs::read_to_string(dir.join("truth_u.svg")).unwrap();
        assert!(svg.contains("u against its exact solution") && svg.contains("t = 0.25"));
        let truth = e.report.truth.as_ref().expect("the spec gives a truth");
        let worst = truth.summary.ok().unwrap().worst_rel_l2.unwrap();
        assert!(worst <= 0.03, "seed {seed}: worst relative L2 {worst}");
        assert_eq!(truth.rows.len(), 3, "one row per snapshot time");
        for row in &truth.rows {
            let t = row.t.unwrap();
            let axis = |name: &str, lo, hi, n| Axis {
                name: name.into(),
                lo,
                hi,
                n,
            };
            let points = Points::Grid(vec![axis("x", 0.0, 1.0, 21), axis("t", t, t, 1)]);
            let p = predict(&dir, &points, &["u".into()]).unwrap();
            let (xs, us) = (&p.values[0], &p.values[2]);
            let exact: Vec<f64> = (xs.iter())
                .map(|x| {
                    (std::f64::consts::PI * x).sin()
                        * (-0.1 * std::f64::consts::PI.powi(2) * t).exp()
                })
                .collect();
            let d2: f64 = us.iter().zip(&exact).map(|(u, e)| (u - e).powi(2)).sum();
            let e2: f64 = exact.iter().map(|e| e * e).sum();
            let rel = (d2 / e2).sqrt();
            let max = (us.iter().zip(&exact))
                .map(|(u, e)| (u - e).abs())
                .fold(0.0, f64::max);
            assert!(
                (row.rel_l2.unwrap() - rel).abs() <= 1e-9 * rel,
                "t = {t}: {row:?} vs {rel}"
            );
            assert!(
                (row.max_abs_err - max).abs() <= 1e-9 * max.max(1e-300),
                "t = {t}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A spec that names nothing to score says so (exit 1) instead of scoring nothing.
#[test]
fn nothing_to_score_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("talus-nothing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("plain.pinn");
    let text = std::fs::read_to_string("specs/examples/heat.pinn").unwrap();
    let cut = text.find("evaluate {").unwrap();
    std::fs::write(&spec, &text[..cut]).unwrap();
    let run = dir.join("run");
    let status = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["train", spec.to_str().unwrap(), "--budget", "0.01", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(status.status.success());
    let out = Command::new(env!("CARGO_BIN_EXE_talus"))
        .arg("eval")
        .arg(&run)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nothing to score"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two space coordinates: heat in a square (specs/examples/heat2d.pinn). Over seeds 0-2 at
/// the spec's budget (2,000 Adam steps, ~3 s each on one thread) the worst relative L2 error
/// measured 0.023-0.048; the test asserts 0.1 for seed 0. `talus eval` draws three heat maps
/// per snapshot time over the plane (network, exact, error); their rows and columns are
/// checked in `evaluate::figures`' unit test.
#[test]
fn a_two_space_field_is_scored_and_drawn_as_maps_per_time() {
    let dir = common::train("specs/examples/heat2d.pinn", "heat2d", 0, &[]);
    let e = talus::evaluate::evaluate(&dir).unwrap();
    let truth = e.report.truth.as_ref().expect("a truth report");
    let worst = truth.summary.ok().unwrap().worst_rel_l2.unwrap();
    assert!(worst <= 0.1, "worst relative L2 {worst}");
    for t in ["0", "0.5"] {
        for kind in ["network", "exact", "error"] {
            for ext in ["png", "svg"] {
                let f = dir.join(format!("truth_u_t{t}_{kind}.{ext}"));
                assert!(f.is_file(), "{} missing", f.display());
                assert!(e.files.contains(&f), "{} not listed", f.display());
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
