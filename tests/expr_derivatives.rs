//! The derivative table, egg-style: each row is `expression => printed ∂/∂x`, and every
//! coordinate-only row is also checked numerically against a central finite difference at
//! several points (f64, relative 1e-6).

mod common;

use talus::expr::eval::{Point, eval_at};
use talus::expr::print::plain;

/// (expression, expected printed form of its x-derivative)
const TABLE: &[(&str, &str)] = &[
    // Every built-in.
    ("sin(x)", "cos(x)"),
    ("cos(x)", "-sin(x)"),
    ("tan(x)", "1 + tan(x)^2"),
    ("exp(2 * x)", "2 * exp(2 * x)"),
    ("log(x)", "1 / x"),
    ("sqrt(x)", "1 / (2 * sqrt(x))"),
    ("abs(x - 0.5)", "[x - 0.5 > 0] - [x - 0.5 < 0]"),
    ("tanh(x)", "1 - tanh(x)^2"),
    ("sigmoid(x)", "sigmoid(x) * (1 - sigmoid(x))"),
    ("softplus(x, 3)", "sigmoid(3 * x)"),
    ("softplus(x, t)", "sigmoid(t * x)"),
    ("max(x, t)", "[x >= t]"),
    ("min(x, t)", "[x <= t]"),
    // Operators.
    ("x^3", "3 * x^2"),
    ("x * t", "t"),
    ("x / t", "1 / t"),
    ("t / x", "-(t / x^2)"),
    ("2^x", "0.693147 * 2^x"),
    ("x^t", "t * x^(t - 1)"),
    ("t^x", "t^x * log(t)"),
    ("-x^2", "-(2 * x)"),
    // Composites and the chain rule.
    ("sin(x)^2", "2 * sin(x) * cos(x)"),
    ("exp(-0.1 * x) * t", "-(0.1 * exp(-0.1 * x) * t)"),
    (
        "softplus(sin(x) * t, 3)^2",
        "2 * softplus(sin(x) * t, 3) * (sigmoid(3 * (sin(x) * t)) * (cos(x) * t))",
    ),
    (
        "sigmoid(5 * x) * 1.3 + (1 - sigmoid(5 * x)) * 5.6",
        "6.5 * (sigmoid(5 * x) * (1 - sigmoid(5 * x))) - 28 * (sigmoid(5 * x) * (1 - sigmoid(5 * x)))",
    ),
    (
        "max(0, 1 - ((x - 1.25) / 1.25)^2)",
        "-([0 < 1 - (0.8 * (x - 1.25))^2] * (1.28 * (x - 1.25)))",
    ),
    (
        "cos(1.0472 * exp(-0.1 * x))",
        "sin(1.0472 * exp(-0.1 * x)) * (0.10472 * exp(-0.1 * x))",
    ),
    // Masks pass no gradient; constants and the other coordinate vanish.
    ("[x > 0.5] * x", "[x > 0.5]"),
    ("t^2 + 3", "0"),
    // Higher and mixed derivatives through the operators of the language.
    ("d(sin(x), x, 2)", "-cos(x)"),
    ("dt(x^2 * t^2)", "2 * x * (2 * t)"),
];

/// Network-leaf rows: symbolic only (the leaves are evaluated by the engine).
const LEAF_TABLE: &[(&str, &str)] = &[
    ("zh", "zh_x"),
    (
        "softplus(zh, 3)^2",
        "2 * softplus(zh, 3) * (sigmoid(3 * zh) * zh_x)",
    ),
    ("zh * u", "zh_x * u + zh * u_x"),
    ("dt(u)", "u_xt"),
    ("dx(u)", "u_xx"),
    (
        "sigmoid(5 * dx(u))",
        "sigmoid(5 * u_x) * (1 - sigmoid(5 * u_x)) * (5 * u_xx)",
    ),
    (
        "u * [softplus(zh, 3)^2 >= 0.01]",
        "u_x * [softplus(zh, 3)^2 >= 0.01]",
    ),
];

fn lowered(expr: &str) -> (talus::lang::Model, talus::expr::Id, talus::expr::Id) {
    let m = common::model_with(&format!("f = {expr}\ndf = dx(f)"));
    let f = m.field("f").expect("f");
    let df = m.field("df").expect("df");
    (m, f, df)
}

#[test]
fn derivative_table_prints_as_expected() {
    let mut failures = vec![];
    for (expr, want) in TABLE.iter().chain(LEAF_TABLE) {
        let (m, _, df) = lowered(expr);
        let got = plain(&m.graph, df);
        if got != *want {
            failures.push(format!("d/dx {expr}\n   want {want}\n    got {got}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn derivative_table_matches_central_differences() {
    let points = [(0.3, 0.7), (0.55, 0.2), (0.8, 0.9), (0.62, 0.45)];
    for (expr, _) in TABLE {
        let (m, f, df) = lowered(expr);
        for &(x, t) in &points {
            let at = |x: f64| {
                eval_at(
                    &m.graph,
                    f,
                    Point {
                        coords: &[x, t],
                        window: 0.0,
                        inputs: &[],
                        params: &[],
                    },
                )
                .unwrap()
            };
            let h = 1e-5;
            let fd = (at(x + h) - at(x - h)) / (2.0 * h);
            let sym = eval_at(
                &m.graph,
                df,
                Point {
                    coords: &[x, t],
                    window: 0.0,
                    inputs: &[],
                    params: &[],
                },
            )
            .unwrap();
            let scale = sym.abs().max(fd.abs()).max(1.0);
            // Second derivatives are compared against a difference of first derivatives.
            assert!(
                (sym - fd).abs() <= 1e-6 * scale,
                "d/dx {expr} at (x={x}, t={t}): symbolic {sym}, finite difference {fd}"
            );
        }
    }
}

#[test]
fn mixed_derivatives_commute() {
    let m = common::model_with(
        "f = softplus(sin(x) * t^2, 3) * exp(-x * t)\nfxt = dx(dt(f))\nftx = dt(dx(f))",
    );
    let (a, b) = (m.field("fxt").unwrap(), m.field("ftx").unwrap());
    for &(x, t) in &[(0.2, 0.4), (0.7, 0.9)] {
        let p = Point {
            coords: &[x, t],
            window: 0.0,
            inputs: &[],
            params: &[],
        };
        let va = eval_at(&m.graph, a, p).unwrap();
        let vb = eval_at(&m.graph, b, p).unwrap();
        assert!((va - vb).abs() <= 1e-12 * va.abs().max(1.0), "{va} vs {vb}");
        // and against a 2-D central difference of f
        let f = m.field("f").unwrap();
        let e = |x: f64, t: f64| {
            eval_at(
                &m.graph,
                f,
                Point {
                    coords: &[x, t],
                    window: 0.0,
                    inputs: &[],
                    params: &[],
                },
            )
            .unwrap()
        };
        let h = 1e-4;
        let fd =
            (e(x + h, t + h) - e(x + h, t - h) - e(x - h, t + h) + e(x - h, t - h)) / (4.0 * h * h);
        assert!(
            (va - fd).abs() <= 1e-6 * va.abs().max(1.0),
            "{va} vs fd {fd}"
        );
    }
}

#[test]
fn leaf_derivatives_are_shared_not_duplicated() {
    // Hash-consing: the same sub-expression built twice is one node.
    let m = common::model_with("a = sigmoid(5 * dx(u))\nb = sigmoid(5 * dx(u))");
    assert_eq!(m.field("a"), m.field("b"));
}
