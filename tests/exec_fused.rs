//! The fused pass (network forward, tape and backward per chunk of points, all pointwise
//! terms in one parallel region) against the batched path that `exec_loss.rs` checks against
//! independent truth: the same term values and the same gradient up to rounding, for every
//! chunk size and thread count, on the paper's loss and on a spec that exercises what the
//! paper's does not (gates, masks, second-order and mixed jets, an activation whose adjoint
//! needs the pre-activations).

mod common;

use faer::Par;
use talus::compile::{TermProgram, net_config};
use talus::exec::loss::{FusedTerms, TermBatch, TermEngine};
use talus::exec::{Float, Net};
use talus::lang::Model;
use talus::train::phases::sample::sample_term;

/// A small deterministic generator for test points (independent of the crate's RNG).
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn paper_model() -> Model {
    let text = std::fs::read_to_string("specs/savage_hutter_curved.pinn").unwrap();
    common::model(&common::with_small_network(&text))
}

/// A spec with a gated, masked, second-order residual (u_xt is requested without u_x or u_t
/// of v, so the network propagates components no loss reads) and sin activations.
fn second_order_model() -> Model {
    common::model(
        "domain x in [0, 2], time t in [0, 1]\n\
         network (x, t) -> (u, v): mlp(hidden = [6, 5], activation = sin, init = xavier)\n\
         equation wave: dt(dt(u)) = d(u, x, 2) + v * dx(dt(v))\n\
         loss pde on interior(37) where t >= 0.3, weight 1 + t: wave^2 * [u >= -0.2]\n\
         loss side on x = 0 (11): (u - sin(t))^2 + v^2\n",
    )
}

/// Draws a batch for every term of `m` at `window` with `points` scale.
fn batches(m: &Model, window: f64, points: f64, seed: u64) -> Vec<TermBatch<f64>> {
    let mut u = lcg(seed);
    (0..m.losses.len())
        .map(|k| {
            let mut b = TermBatch::default();
            sample_term(m, k, window, points, &mut u, &mut b).unwrap();
            b
        })
        .collect()
}

/// Each term's value and the summed gradient by the batched path, term by term.
fn batched(
    m: &Model,
    net: &Net<f64>,
    terms: &[usize],
    b: &[TermBatch<f64>],
    w: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut g = vec![0.0; net.n_params()];
    let v = (terms.iter())
        .map(|&k| {
            TermEngine::<f64>::new(&TermProgram::for_term(m, k).unwrap(), Par::Seq).evaluate(
                net,
                &[],
                &b[k],
                w,
                Some(&mut g),
            )
        })
        .collect();
    (v, g)
}

fn assert_same(what: &str, got: &[f64], want: &[f64]) {
    let scale = want.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    assert!(
        scale > 0.0,
        "{what}: the reference is all zero, the check would be empty"
    );
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= 1e-12 * scale,
            "{what}[{i}]: fused {a} vs batched {b} (scale {scale})"
        );
    }
}

/// The fused pass over `terms` for every chunk size and thread count, against the batched
/// path; returns how many terms were fused.
fn check_model(m: &Model, window: f64, points: f64) -> usize {
    let net = Net::<f64>::new(net_config(m), 7).unwrap();
    let b = batches(m, window, points, 11);
    let engines: Vec<TermEngine<f64>> = (0..m.losses.len())
        .map(|k| TermEngine::new(&TermProgram::for_term(m, k).unwrap(), Par::Seq))
        .collect();
    let fused: Vec<usize> = (0..m.losses.len())
        .filter(|&k| engines[k].fusable(&b[k]))
        .collect();
    let (want_v, want_g) = batched(m, &net, &fused, &b, window);
    let terms: Vec<_> = fused.iter().map(|&k| (&engines[k], &b[k])).collect();
    for par in [Par::Seq, Par::rayon(2)] {
        for rows in [1, 7, 64, 100_000] {
            let mut ft = FusedTerms::<f64>::new(par).with_chunk_rows(rows);
            // Twice on the same buffers: the second run must not see the first's sums.
            for _ in 0..2 {
                let mut v = vec![0.0; fused.len()];
                let mut g = vec![0.0; net.n_params()];
                ft.evaluate(&net, &[], &terms, window, Some(&mut g), &mut v);
                let tag = format!("{par:?}, {rows} rows");
                assert_same(&format!("values ({tag})"), &v, &want_v);
                assert_same(&format!("gradient ({tag})"), &g, &want_g);
                let mut v2 = vec![0.0; fused.len()];
                ft.evaluate(&net, &[], &terms, window, None, &mut v2);
                assert_eq!(v, v2, "values without the gradient ({tag})");
            }
        }
    }
    fused.len()
}

#[test]
fn paper_loss_fused_matches_batched() {
    let m = paper_model();
    // pde, ic, wall and dry (a grid at data rows) fuse; data (explicit coordinates) and mass
    // (an integral) do not.
    let names: Vec<&str> = m.losses.iter().map(|t| t.name.as_str()).collect();
    let b = batches(&m, 6.0, 0.01, 3);
    let fusable: Vec<&str> = (0..m.losses.len())
        .filter(|&k| {
            TermEngine::<f64>::new(&TermProgram::for_term(&m, k).unwrap(), Par::Seq).fusable(&b[k])
        })
        .map(|k| names[k])
        .collect();
    assert_eq!(fusable, ["pde", "ic", "wall", "dry"]);
    assert_eq!(check_model(&m, 6.0, 0.01), 4);
}

#[test]
fn gated_masked_second_order_fused_matches_batched() {
    let m = second_order_model();
    assert_eq!(check_model(&m, 1.0, 1.0), 2);
}

#[test]
fn a_gate_that_passes_nothing_gives_zero() {
    let m = second_order_model();
    let net = Net::<f64>::new(net_config(&m), 7).unwrap();
    let mut b = batches(&m, 1.0, 1.0, 5);
    // Every PDE point before the gate's t >= 0.3.
    b[0].coords[1].iter_mut().for_each(|t| *t *= 0.25);
    let e = TermEngine::<f64>::new(&TermProgram::for_term(&m, 0).unwrap(), Par::Seq);
    let mut ft = FusedTerms::<f64>::new(Par::rayon(2)).with_chunk_rows(5);
    let (mut v, mut g) = (vec![1.0], vec![0.0; net.n_params()]);
    ft.evaluate(&net, &[], &[(&e, &b[0])], 1.0, Some(&mut g), &mut v);
    assert_eq!(v, [0.0]);
    assert!(g.iter().all(|&x| x == 0.0));
}

#[test]
fn f32_fused_agrees_with_f64() {
    let m = paper_model();
    let net64 = Net::<f64>::new(net_config(&m), 7).unwrap();
    let net32: Net<f32> = net64.cast();
    let b64 = batches(&m, 6.0, 0.01, 3);
    let cast = |b: &TermBatch<f64>| TermBatch::<f32> {
        n: b.n,
        coords: b
            .coords
            .iter()
            .map(|c| c.iter().map(|&x| x as f32).collect())
            .collect(),
        inputs: b
            .inputs
            .iter()
            .map(|c| c.iter().map(|&x| x as f32).collect())
            .collect(),
        group_coords: vec![],
        grid_weights: vec![],
    };
    let idx = [0usize, 1, 2];
    let e64: Vec<_> = idx
        .iter()
        .map(|&k| TermEngine::<f64>::new(&TermProgram::for_term(&m, k).unwrap(), Par::Seq))
        .collect();
    let e32: Vec<_> = idx
        .iter()
        .map(|&k| TermEngine::<f32>::new(&TermProgram::for_term(&m, k).unwrap(), Par::Seq))
        .collect();
    let b32: Vec<_> = idx.iter().map(|&k| cast(&b64[k])).collect();
    let t64: Vec<_> = idx.iter().map(|&k| (&e64[k], &b64[k])).collect();
    let t32: Vec<_> = (0..3).map(|i| (&e32[i], &b32[i])).collect();
    let (mut v64, mut g64) = (vec![0.0; 3], vec![0.0; net64.n_params()]);
    let (mut v32, mut g32) = (vec![0.0f32; 3], vec![0.0f32; net64.n_params()]);
    FusedTerms::new(Par::rayon(2)).evaluate(&net64, &[], &t64, 6.0, Some(&mut g64), &mut v64);
    FusedTerms::new(Par::rayon(2)).evaluate(&net32, &[], &t32, 6.0f32, Some(&mut g32), &mut v32);
    for (a, b) in v32.iter().zip(&v64) {
        assert!((a.to_f64() - b).abs() <= 1e-4 * b.abs(), "value {a} vs {b}");
    }
    let scale = g64.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    for (a, b) in g32.iter().zip(&g64) {
        assert!(
            (a.to_f64() - b).abs() <= 1e-4 * scale,
            "gradient {a} vs {b}"
        );
    }
}
