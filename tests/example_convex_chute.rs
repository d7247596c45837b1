//! specs/examples/convex_chute.pinn: the spec's momentum equation carries the paper's
//! friction (no sign of u) and its reference solver Coulomb's; `talus check` says the two
//! are the same model where u > 0. This checks that, on this chute and up to its final time,
//! the solver's flow does move downslope everywhere it is wet, so that the comparison of a
//! trained network with the solver is a comparison with the spec's own model; and that the
//! example's network, trained at a fifth of its steps and a quarter of its points, follows the
//! solver's edges. (At 45 degrees
//! near the wall the rear of the pile was held at rest by Coulomb friction at t = 0.25, and
//! with the domain to t = 8 the rear stopped on the flat at t = 7.75: both failed here.)

mod common;

use talus::analysis::Edges;
use talus::fv::simulate;

#[test]
fn the_flow_moves_downslope_wherever_it_is_wet_until_the_end() {
    let path = std::path::Path::new("specs/examples/convex_chute.pinn");
    let (model, _, _) = talus::load::load(path).expect("the example checks");
    let a = talus::fv::model_check::agreement(&model).unwrap();
    assert!(a.note.is_some_and(|n| n.contains("u > 0")));
    let (problem, config) = talus::fv::from_spec::problem(&model).unwrap();
    let times: Vec<f64> = (1..=28).map(|i| 0.25 * i as f64).collect();
    let sol = simulate(&problem, &config.with_output_times(&times)).unwrap();
    assert_eq!(sol.snapshots.len(), times.len());
    for s in &sol.snapshots {
        let wet: Vec<f64> = (s.h.iter().zip(&s.u))
            .filter(|(h, _)| **h > 1e-3)
            .map(|(_, u)| *u)
            .collect();
        assert!(!wet.is_empty(), "t = {}: dry", s.t);
        let min = wet.iter().copied().fold(f64::INFINITY, f64::min);
        // Where, for the message: (x, h, u) of the first cells at rest or moving upslope.
        let at: Vec<(f64, f64, f64)> = (0..s.h.len())
            .filter(|&i| s.h[i] > 1e-3 && s.u[i] <= 0.0)
            .map(|i| (s.grid.centre(i), s.h[i], s.u[i]))
            .take(5)
            .collect();
        assert!(min > 0.0, "t = {}: u = {min} at {at:?}", s.t);
    }
    // The pile reaches the flat runout: the front passes x = 9, where zeta < 5 degrees.
    let last = sol.final_state();
    let front = (0..last.h.len())
        .rev()
        .find(|&i| last.h[i] > 0.025)
        .unwrap();
    assert!(
        last.grid.centre(front) > 9.0,
        "front at {}",
        last.grid.centre(front)
    );
}

/// Over seeds 0-2 at `--budget 0.2 --points 0.25` (4,800 Adam steps, ~20 s on one thread)
/// the network's edges differed from the solver's by at most 0.95 at the snapshot times
/// (the front leads, up to +0.93 at t = 4, the rear lags, down to -0.95 at t = 6: a pile
/// still smeared at this size; its track_err against the solver was 0.32-0.52). With the
/// mass residual at weight 5 it was 1.7 (track_err 0.48-1.43), and before the spec had
/// Fourier features 3.0 (2.6-4.1). The test asserts 2.0 on seed 0.
/// The solver's front moves by more than 7 by t = 7, so a network whose pile stayed where it
/// started would miss by more than that.
#[test]
fn the_example_pinn_follows_the_solver_s_edges_at_small_size() {
    let spec = "specs/examples/convex_chute.pinn";
    let dir = common::train(spec, "convex", 0, &["--budget", "0.2", "--points", "0.25"]);
    let e = talus::evaluate::evaluate(&dir).unwrap();
    let c = e
        .report
        .comparison
        .as_ref()
        .expect("the spec names a reference solver");
    let edges = |e: &Edges| match e {
        Edges::Single { rear, front } => Some((*rear, *front)),
        _ => None,
    };
    let (first, last) = (&c.rows[0], c.rows.last().unwrap());
    let moved = edges(&last.reference).unwrap().1 - edges(&first.reference).unwrap().1;
    assert!(moved > 7.0, "the solver's front moved {moved}");
    for row in &c.rows {
        let (df, dr) = (row.d_front.unwrap(), row.d_rear.unwrap());
        assert!(
            df.abs() <= 2.0 && dr.abs() <= 2.0,
            "t = {}: front {df:+}, rear {dr:+}",
            row.t
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
