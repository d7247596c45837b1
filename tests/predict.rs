//! `talus predict`: fields of a trained run at given points, checked against independent
//! truth — the output transform recomputed here from the predicted raw output, derivatives
//! against central finite differences of predicted values, a residual against its own
//! definition from finite differences — and refused inputs, with nothing written.

use std::path::{Path, PathBuf};
use std::process::Command;

use talus::predict::{Axis, Points, Prediction, predict};

/// A tiny trained run of the reference spec (made once per test binary).
fn run_dir() -> PathBuf {
    static RUN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("talus-predict-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(env!("CARGO_BIN_EXE_talus"))
            .args([
                "train",
                "specs/savage_hutter_curved.pinn",
                "--budget",
                "0.002",
            ])
            .args(["--points", "0.02", "--threads", "1", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
    .clone()
}

fn column<'a>(p: &'a Prediction, name: &str) -> &'a [f64] {
    let j = p.columns.iter().position(|c| c == name).unwrap();
    &p.values[j]
}

fn grid(x: (f64, f64, usize), t: (f64, f64, usize)) -> Points {
    let axis = |name: &str, (lo, hi, n): (f64, f64, usize)| Axis {
        name: name.into(),
        lo,
        hi,
        n,
    };
    Points::Grid(vec![axis("t", t), axis("x", x)])
}

fn fields(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

#[test]
fn the_output_transform_is_the_specs() {
    let p = predict(
        &run_dir(),
        &grid((0.0, 22.0, 23), (0.0, 14.0, 4)),
        &fields(&["zh", "h"]),
    )
    .unwrap();
    assert_eq!(
        p.columns,
        ["x", "t", "zh", "h"],
        "coordinates in the spec's order"
    );
    assert_eq!(p.values[0].len(), 23 * 4);
    for (&zh, &h) in column(&p, "zh").iter().zip(column(&p, "h")) {
        // h = softplus(zh, 3)^2 with softplus(a, b) = ln(1 + e^(b a)) / b.
        let expected = ((1.0 + (3.0 * zh).exp()).ln() / 3.0).powi(2);
        assert!(
            (h - expected).abs() <= 1e-12 * expected.max(1e-300),
            "{h} vs {expected}"
        );
    }
}

/// Derivatives on request agree with central differences of the predicted field (step
/// 1e-4: truncation ~1e-8 relative for this smooth network, rounding ~1e-12), second
/// derivatives agree between their two spellings exactly, and the mass residual is
/// dt(h) + dx(h u) of the predicted fields.
#[test]
fn derivatives_and_residuals_match_finite_differences() {
    let dir = run_dir();
    let (x0, t0, e) = (3.7, 2.3, 1e-4);
    let at = |x: f64, t: f64| grid((x, x, 1), (t, t, 1));
    let names = fields(&[
        "u",
        "h",
        "h * u",
        "dx(u)",
        "d(u, x, 2)",
        "dx(dx(u))",
        "dt(h)",
        "mass",
    ]);
    let c = predict(&dir, &at(x0, t0), &names).unwrap();
    let v = |p: &Prediction, n: &str| column(p, n)[0];
    let xp = predict(&dir, &at(x0 + e, t0), &names).unwrap();
    let xm = predict(&dir, &at(x0 - e, t0), &names).unwrap();
    let tp = predict(&dir, &at(x0, t0 + e), &names).unwrap();
    let tm = predict(&dir, &at(x0, t0 - e), &names).unwrap();
    let close = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
            "{what}: {a} vs {b}"
        );
    };
    close(
        v(&c, "dx(u)"),
        (v(&xp, "u") - v(&xm, "u")) / (2.0 * e),
        "dx(u)",
    );
    close(
        v(&c, "dt(h)"),
        (v(&tp, "h") - v(&tm, "h")) / (2.0 * e),
        "dt(h)",
    );
    let second = (v(&xp, "u") - 2.0 * v(&c, "u") + v(&xm, "u")) / (e * e);
    assert!((v(&c, "d(u, x, 2)") - second).abs() <= 1e-3 * (1.0 + second.abs()));
    assert_eq!(v(&c, "d(u, x, 2)"), v(&c, "dx(dx(u))"));
    let residual =
        (v(&tp, "h") - v(&tm, "h")) / (2.0 * e) + (v(&xp, "h * u") - v(&xm, "h * u")) / (2.0 * e);
    close(v(&c, "mass"), residual, "mass residual");
}

/// The same points from a CSV file give the same numbers as from a grid; without fields
/// the prediction has every output and every field of the spec.
#[test]
fn csv_points_and_default_fields() {
    let dir = run_dir();
    let g = predict(&dir, &grid((0.0, 22.0, 5), (1.0, 1.0, 1)), &[]).unwrap();
    assert_eq!(g.columns, ["x", "t", "zh", "u", "h", "k", "beta0"]);
    let csv = dir.join("points.csv");
    let rows: Vec<String> = column(&g, "x").iter().map(|x| format!("1,{x},7")).collect();
    std::fs::write(&csv, format!("t,x,other\n{}\n", rows.join("\n"))).unwrap();
    let c = predict(&dir, &Points::Csv(csv), &[]).unwrap();
    assert_eq!(c, g);
}

fn talus(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_requests_are_refused_and_nothing_is_written() {
    let dir = run_dir();
    let run = dir.to_str().unwrap();
    let out = dir.join("never.csv");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 7] = [
        (
            &["--grid", "x=0:22:3"],
            "gives no values for the coordinate `t`",
        ),
        (
            &["--grid", "x=0:22:3,t=0:1:2,y=0:1:2"],
            "`y` is not a coordinate of the spec",
        ),
        (
            &["--grid", "x=0:22:0,t=0:1:2"],
            "not a number of points >= 1",
        ),
        (
            &["--grid", "x=0:22:100000,t=0:1:1000"],
            "at most 10000000 per prediction",
        ),
        (
            &["--grid", "x=0:1:2,t=0:1:2", "--fields", "dx(v)"],
            "undefined name `v`",
        ),
        (&["--at", "no/such.csv"], "cannot read"),
        // Said as `check` says it, not as a jet component.
        (
            &["--grid", "x=0:1:2,t=0:1:2", "--fields", "d(u,x,3)"],
            "needs the derivative u_xxx of order 3",
        ),
    ];
    for (args, message) in cases {
        let all = [&["predict", run, "--out", o][..], args].concat();
        let (code, err) = talus(&all);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!Path::new(&out).exists(), "{args:?} wrote {o}");
    }
    let (code, err) = talus(&["predict", run, "--fields", "h"]);
    assert_eq!(code, 2, "no points is a usage error: {err}");
}

/// Points outside the domain are predicted (the network extrapolates) with a warning for each
/// coordinate that leaves it; inside, none.
#[test]
fn points_outside_the_domain_are_warned_of() {
    let dir = run_dir();
    let p = predict(&dir, &grid((0.0, 30.0, 4), (-1.0, 1.0, 2)), &fields(&["h"])).unwrap();
    assert_eq!(p.outside.len(), 2, "{:?}", p.outside);
    // x = 30 (2 of 8 points) and t = -1 (4 of 8).
    assert!(p.outside[0].starts_with("2 of 8 points have x outside the domain's [0, 22]"));
    assert!(p.outside[1].starts_with("4 of 8 points have t outside the domain's [0, 14]"));
    let inside = predict(&dir, &grid((0.0, 22.0, 4), (0.0, 14.0, 2)), &fields(&["h"])).unwrap();
    assert!(inside.outside.is_empty());
    let (code, err) = talus(&[
        "predict",
        dir.to_str().unwrap(),
        "--grid",
        "x=0:30:4,t=0:1:2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: 2 of 8 points have x outside"),
        "{err}"
    );
}
