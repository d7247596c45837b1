//! specs/examples/dam_break.pinn: the shallow-water reference solver named from a spec, and
//! the example's PINN, against exact dam-break solutions (g = 1, dam of depth 1 at x = 5).
//!
//! - Ritter (dry bed) and Stoker (wet bed, depth 0.1 downstream) through the spec path: the
//!   spec's text with a sharp dam, `fv::from_spec::problem`, `fv::simulate`, L1 error of h at
//!   t = 2 on 200, 400, 800 cells. Measured: Ritter 1.38e-2, 6.79e-3, 3.37e-3 (orders 1.02,
//!   1.01: the kinks of the rarefaction and the dry front make it first order); Stoker
//!   1.28e-2, 6.85e-3, 3.18e-3 (orders 0.90, 1.11: a shock, first order for any
//!   shock-capturing scheme). The tests assert orders above 0.7 and errors at 800 cells below
//!   4.5e-3, a third above the measured ones.
//! - The example's PINN at half its budget (4,500 Adam steps, ~15 s): over seeds 0-4 its worst
//!   relative L2 error of h against Ritter over the snapshot times measured 0.045-0.078; the
//!   test asserts 0.12 for two seeds. A network that learned no motion scores 0.30 at t = 2
//!   (computed below), so the bound separates a flow from none by 2.5×.

use std::path::PathBuf;

mod common;

use talus::fv::{SolverConfig, simulate};
use talus::lang::Source;
use talus::lang::diag::render_all;
use talus::load::check_source;

const SPEC: &str = "specs/examples/dam_break.pinn";
const SMOOTH_DAM: &str = "h0(x) = 1 - sigmoid(40 * (x - 5))";

/// Ritter's depth at (x, t) for the dam at x = 5.
fn ritter(x: f64, t: f64) -> f64 {
    let s = (x - 5.0) / t;
    if s <= -1.0 {
        1.0
    } else if s < 2.0 {
        (2.0 - s).powi(2) / 9.0
    } else {
        0.0
    }
}

/// Stoker's solution: the middle state (h_m, u_m) joins the rarefaction from the left state
/// (depth 1, at rest) to a shock into depth `hr` at rest. h_m by bisection on
/// 2 (1 - sqrt(h_m)) = (h_m - hr) sqrt((h_m + hr) / (2 h_m hr)).
fn stoker(hr: f64) -> impl Fn(f64, f64) -> f64 {
    let shock = |hm: f64| (hm - hr) * ((hm + hr) / (2.0 * hm * hr)).sqrt();
    let rare = |hm: f64| 2.0 * (1.0 - hm.sqrt());
    let (mut lo, mut hi) = (hr, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if shock(mid) > rare(mid) {
            hi = mid
        } else {
            lo = mid
        }
    }
    let hm = 0.5 * (lo + hi);
    let um = rare(hm);
    let speed = hm * um / (hm - hr);
    move |x, t| {
        let s = (x - 5.0) / t;
        if s <= -1.0 {
            1.0
        } else if s < um - hm.sqrt() {
            (2.0 - s).powi(2) / 9.0
        } else if s < speed {
            hm
        } else {
            hr
        }
    }
}

/// The example spec with its dam replaced by `dam`, loaded and checked.
fn spec_with(dam: &str) -> talus::lang::Model {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join(SPEC)).unwrap();
    assert!(text.contains(SMOOTH_DAM));
    let src = Source::new(SPEC, text.replacen(SMOOTH_DAM, dam, 1));
    let (model, diags) = check_source(&src, &root.join("specs/examples"));
    model.unwrap_or_else(|| panic!("{}", render_all(&diags, &src)))
}

/// L1 errors of the spec's reference solution at t = 2 against `exact`, by cells.
fn l1_errors(dam: &str, exact: &dyn Fn(f64, f64) -> f64, cells: &[usize]) -> Vec<f64> {
    let model = spec_with(dam);
    cells
        .iter()
        .map(|&n| {
            let (problem, _) = talus::fv::from_spec::problem(&model).unwrap();
            let sol = simulate(&problem, &SolverConfig::new(n, 2.0)).unwrap();
            let s = sol.final_state();
            let dx = s.grid.dx();
            // Exact cell averages by a fine midpoint rule.
            (0..n)
                .map(|i| {
                    let a = s.grid.x_min + i as f64 * dx;
                    let avg = (0..100)
                        .map(|k| exact(a + (k as f64 + 0.5) * dx / 100.0, 2.0))
                        .sum::<f64>()
                        / 100.0;
                    (s.h[i] - avg).abs() * dx
                })
                .sum()
        })
        .collect()
}

fn orders(e: &[f64]) -> Vec<f64> {
    e.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn the_spec_s_shallow_water_solver_converges_to_ritter() {
    let e = l1_errors("h0(x) = [x <= 5]", &ritter, &[200, 400, 800]);
    let p = orders(&e);
    assert!(p.iter().all(|&q| q > 0.7), "L1 {e:?}, orders {p:?}");
    assert!(e[2] < 4.5e-3, "L1 at 800 cells {e:?}");
}

#[test]
fn the_spec_s_shallow_water_solver_converges_to_stoker() {
    let exact = stoker(0.1);
    let e = l1_errors("h0(x) = 1 - 0.9 * [x > 5]", &exact, &[200, 400, 800]);
    let p = orders(&e);
    assert!(p.iter().all(|&q| q > 0.7), "L1 {e:?}, orders {p:?}");
    assert!(e[2] < 4.5e-3, "L1 at 800 cells {e:?}");
}

#[test]
fn the_example_pinn_learns_the_dam_break() {
    // What a network that learned no motion would score: the dam itself against Ritter.
    let xs: Vec<f64> = (0..41).map(|i| i as f64 * 0.25).collect();
    let still = |t: f64| {
        let d2: f64 = xs
            .iter()
            .map(|&x| ((x <= 5.0) as u8 as f64 - ritter(x, t)).powi(2))
            .sum();
        let r2: f64 = xs.iter().map(|&x| ritter(x, t).powi(2)).sum();
        (d2 / r2).sqrt()
    };
    assert!(still(2.0) > 0.25, "no motion scores {}", still(2.0));
    for seed in [0, 1] {
        let dir = common::train(SPEC, "dam", seed, &["--budget", "0.5"]);
        let e = talus::evaluate::evaluate(&dir).unwrap();
        let truth = e.report.truth.as_ref().expect("the spec gives a truth");
        let worst = truth.summary.ok().unwrap().worst_rel_l2.unwrap();
        assert!(worst <= 0.12, "seed {seed}: worst relative L2 {worst}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
