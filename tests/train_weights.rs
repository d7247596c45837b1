//! Term weights the trainer computes during a run: causal weights over time slabs, checked
//! against values and gradients worked out by hand from the plain term on the same points.

mod common;

use faer::Par;
use talus::compile::{TermProgram, net_config};
use talus::exec::Net;
use talus::exec::loss::{TermBatch, TermEngine};
use talus::train::phases::sample::sample_term;
use talus::train::phases::step::LossRunner;
use talus::train::record::rng::TrainRng;

const SPEC: &str = "domain x in [0, 2], time t in [0, 1]\n\
    network (x, t) -> (u): mlp(hidden = [6, 6], activation = tanh, init = xavier)\n\
    equation wave: dt(u) + dx(u) = cos(x)\n";

fn spec(option: &str) -> String {
    format!("{SPEC}loss pde on interior(40), weight 1 + t{option}: wave^2\n")
}

/// The plain term's weight · body at each point of `batch`, and its gradient of
/// Σ_{i in slab} weight_i · body_i for the points of each slab.
fn by_hand(
    net: &Net<f64>,
    batch: &TermBatch<f64>,
    window: f64,
    slabs: usize,
) -> (Vec<(f64, f64)>, Vec<Vec<f64>>) {
    let m = common::model(&spec(""));
    let mut eng = TermEngine::<f64>::new(&TermProgram::for_term(&m, 0).unwrap(), Par::Seq);
    eng.evaluate(net, &[], batch, window, None);
    let body = eng.body_values().to_vec();
    let mut sums = vec![(0.0, 0.0); slabs];
    let mut parts: Vec<TermBatch<f64>> = (0..slabs)
        .map(|_| TermBatch {
            coords: vec![vec![], vec![]],
            ..Default::default()
        })
        .collect();
    for i in 0..batch.n {
        let (x, t) = (batch.coords[0][i], batch.coords[1][i]);
        let s = ((t / window * slabs as f64).floor() as usize).min(slabs - 1);
        sums[s].0 += (1.0 + t) * body[i];
        sums[s].1 += 1.0;
        parts[s].coords[0].push(x);
        parts[s].coords[1].push(t);
        parts[s].n += 1;
    }
    let grads = parts
        .iter()
        .map(|p| {
            let mut g = vec![0.0; net.n_params()];
            if p.n > 0 {
                // The engine adds the gradient of the slab's mean; times its count: of the sum.
                eng.evaluate(net, &[], p, window, Some(&mut g));
                g.iter_mut().for_each(|v| *v *= p.n as f64);
            }
            g
        })
        .collect();
    (sums, grads)
}

fn run_causal(option: &str, window: f64) -> (Net<f64>, TermBatch<f64>, f64, Vec<f64>, Vec<f64>) {
    let m = common::model(&spec(option));
    let net: Net<f64> = Net::new(net_config(&m), 3).unwrap();
    let mut runner = LossRunner::<f64>::new(
        &m,
        &talus::compile::Program::from_model(&m).unwrap(),
        Par::Seq,
    );
    let mut rng = TrainRng::from_seed(5);
    runner
        .sample(&m, &[0], window, 1.0, &mut || rng.uniform())
        .unwrap();
    let mut grad = vec![0.0; net.n_params()];
    let value = runner.evaluate(&net, &[], &[0], window, Some(&mut grad));
    // The same points, drawn again from the same stream.
    let mut rng = TrainRng::from_seed(5);
    let mut batch = TermBatch::default();
    sample_term(&m, 0, window, 1.0, &mut || rng.uniform(), &mut batch).unwrap();
    let weights = runner.causal_weights[0].clone();
    (net, batch, value, grad, weights)
}

#[test]
fn causal_weights_match_the_slab_losses_worked_out_by_hand() {
    let (window, slabs, eps) = (0.7, 4, 3.0f64);
    let (net, batch, value, grad, weights) =
        run_causal(&format!(", causal(slabs = {slabs}, eps = {eps})"), window);
    let (sums, grads) = by_hand(&net, &batch, window, slabs);
    assert!(
        sums.iter().all(|s| s.1 > 0.0),
        "every slab has points: {sums:?}"
    );
    let count: f64 = sums.iter().map(|s| s.1).sum();
    assert_eq!(count, 40.0);
    let mut before = 0.0f64;
    let mut want_value = 0.0;
    let mut want_grad = vec![0.0; grad.len()];
    for (s, &(sum, n)) in sums.iter().enumerate() {
        let w = (-eps * before).exp();
        assert!(
            (weights[s] - w).abs() <= 1e-12 * w,
            "slab {s}: {} vs {w}",
            weights[s]
        );
        want_value += w * sum / count;
        for (d, g) in want_grad.iter_mut().zip(&grads[s]) {
            *d += w * g / count;
        }
        before += sum / n;
    }
    // The weights must actually differ, or this test would not see a wrong slab order.
    assert!(weights[3] < 0.9 * weights[0], "{weights:?}");
    assert!(
        (value - want_value).abs() <= 1e-12 * want_value,
        "{value} vs {want_value}"
    );
    let scale = want_grad.iter().map(|g| g.abs()).fold(0.0, f64::max);
    for (i, (a, b)) in grad.iter().zip(&want_grad).enumerate() {
        assert!((a - b).abs() <= 1e-10 * scale, "parameter {i}: {a} vs {b}");
    }
}

#[test]
fn causal_weights_with_eps_zero_are_the_plain_term() {
    let window = 0.9;
    let (_, _, plain, plain_grad, _) = run_causal("", window);
    let (_, _, value, grad, weights) = run_causal(", causal(slabs = 8, eps = 0)", window);
    assert_eq!(weights, vec![1.0; 8]);
    assert!((value - plain).abs() <= 1e-13 * plain, "{value} vs {plain}");
    for (a, b) in grad.iter().zip(&plain_grad) {
        assert!((a - b).abs() <= 1e-11 * b.abs().max(1e-3), "{a} vs {b}");
    }
}

// ---- adaptive term weights (a phase's `balance = grad_norm(...)`) ----------------------------

use std::path::{Path, PathBuf};
use talus::train::run::{Settings, TrainError, TrainOptions, train};

#[test]
fn balanced_total_and_gradient_are_the_weighted_sums_of_the_terms() {
    // tiny.pinn: pde and wall run in the fused pass, data (explicit coordinates) alone.
    let (m, _, _) = talus::load::load(Path::new("tests/specs/tiny.pinn")).unwrap();
    let net: Net<f64> = Net::new(net_config(&m), 2).unwrap();
    let mut runner = LossRunner::<f64>::new(
        &m,
        &talus::compile::Program::from_model(&m).unwrap(),
        Par::Seq,
    );
    let active = [0, 1, 2];
    let mut rng = TrainRng::from_seed(1);
    runner
        .sample(&m, &active, 1.0, 1.0, &mut || rng.uniform())
        .unwrap();
    let lambda = [2.0, 0.5, 3.0];
    let n = net.n_params();
    let (mut values, mut want_grad) = ([0.0; 3], vec![0.0; n]);
    for k in active {
        let mut g = vec![0.0; n];
        values[k] = runner.evaluate(&net, &[], &[k], 1.0, Some(&mut g));
        for (d, v) in want_grad.iter_mut().zip(&g) {
            *d += lambda[k] * v;
        }
    }
    assert!(values.iter().all(|&v| v > 0.0), "{values:?}");
    runner.set_term_scales(&lambda);
    let mut grad = vec![0.0; n];
    let total = runner.evaluate(&net, &[], &active, 1.0, Some(&mut grad));
    let want: f64 = (0..3).map(|k| lambda[k] * values[k]).sum();
    assert!((total - want).abs() <= 1e-13 * want, "{total} vs {want}");
    for k in active {
        assert_eq!(runner.values[k], values[k], "values stay the terms' own");
    }
    let scale = want_grad.iter().map(|g| g.abs()).fold(0.0, f64::max);
    for (a, b) in grad.iter().zip(&want_grad) {
        assert!((a - b).abs() <= 1e-12 * scale, "{a} vs {b}");
    }
    // Gradient norms for the balance are the terms' own, whatever their weights.
    let mut scratch = vec![0.0; n];
    let norms = runner.term_gradient_norms(&net, &[], &active, 1.0, &mut scratch);
    runner.set_term_scales(&[1.0; 3]);
    let plain = runner.term_gradient_norms(&net, &[], &active, 1.0, &mut scratch);
    assert_eq!(norms, plain);
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-weights-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const BALANCE: (&str, &str) = ("stages.balance", "grad_norm(every = 10, alpha = 0.5)");

fn load(s: &Settings, spec: &Path) -> talus::lang::Model {
    talus::load::load_with_base(spec, &s.spec_dir, &s.overrides())
        .map_err(|e| e.render())
        .unwrap()
        .0
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn a_balanced_phase_records_its_weights_weights_the_total_and_resumes_exactly() {
    let s = common::tiny_settings("tiny.pinn", 2, &[BALANCE]);
    let spec = PathBuf::from(&s.spec);
    let text = std::fs::read_to_string(&spec).unwrap();
    let full = tmp("full");
    train::<f64>(&load(&s, &spec), &s, &text, &full, opts(false)).unwrap();
    let bal = csv(&full.join("balance.csv"));
    assert_eq!(
        bal[0],
        [
            "step",
            "phase",
            "window",
            "lambda_pde",
            "lambda_wall",
            "lambda_data"
        ]
    );
    // The `stages` phase runs global steps 20..80: an update before its steps 0, 10, ..., 50.
    let steps: Vec<u64> = bal[1..].iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(steps, vec![20, 30, 40, 50, 60, 70]);
    let lambda =
        |row: &[String]| -> Vec<f64> { row[3..].iter().map(|v| v.parse().unwrap()).collect() };
    let last = lambda(&bal[6]);
    assert!(
        last.iter().all(|&w| w > 0.0) && last.iter().any(|&w| (w - 1.0).abs() > 0.05),
        "{last:?}"
    );
    // history.csv keeps each term's own value; its total is the weighted sum, with the
    // weights of the last update at or before the row (the data term's rows enter at
    // window 0.3: before that it has no gradient and keeps weight 1).
    let hist = csv(&full.join("history.csv"));
    for row in &hist[1..] {
        let step: u64 = row[0].parse().unwrap();
        let w = match bal[1..]
            .iter()
            .rev()
            .find(|b| b[0].parse::<u64>().unwrap() <= step)
        {
            Some(b) if row[1] != "warm" => lambda(b),
            _ => vec![1.0; 3],
        };
        let terms: Vec<f64> = row[3..6].iter().map(|v| v.parse().unwrap()).collect();
        let total: f64 = row[6].parse().unwrap();
        let want: f64 = terms.iter().zip(&w).map(|(v, w)| v * w).sum();
        assert!(
            (total - want).abs() <= 1e-9 * want.abs().max(1e-12),
            "step {step}: {total} vs {want}"
        );
    }
    // Interrupted mid-phase between updates and checkpoints, then resumed: the same run.
    let stopped = tmp("stopped");
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(57),
    };
    let r = train::<f64>(&load(&s, &spec), &s, &text, &stopped, stop);
    assert!(matches!(r, Err(TrainError::Stopped(_))), "{r:?}");
    let resumed_spec = stopped.join("spec.pinn");
    train::<f64>(&load(&s, &resumed_spec), &s, &text, &stopped, opts(true)).unwrap();
    for f in ["history.csv", "balance.csv", "weights.safetensors"] {
        let same = std::fs::read(full.join(f)).unwrap() == std::fs::read(stopped.join(f)).unwrap();
        assert!(
            same,
            "{f} differs after resume ({} vs {})",
            full.display(),
            stopped.display()
        );
    }
}

// ---- grids at data rows (`rows(obs) x grid(m)`) -----------------------------------------------

#[test]
fn a_grid_at_data_rows_equals_the_same_points_written_as_explicit_coordinates() {
    // x in [0, 2] on 5 points (0, 0.5, ..., 2) at each row's time; the mask reads a column.
    let head = "domain x in [0, 2], time t in [0, 1]\n\
        network (x, t) -> (u): mlp(hidden = [6, 6], activation = tanh, init = xavier)\n\
        data obs = csv(\"../tests/specs/tiny_obs.csv\", columns = [t, x_obs, u_obs])\n\
        ux = dx(u)\n";
    let grid = common::model(&format!(
        "{head}loss dry on rows(obs) x grid(5) where t <= window, weight 1 + t:\n\
         (u + ux)^2 * [x > x_obs]\n"
    ));
    let sites: Vec<String> = (0..5)
        .map(|j| {
            let x = j as f64 * 0.5;
            format!("(u({x}, t) + ux({x}, t))^2 * [{x} > x_obs]")
        })
        .collect();
    let explicit = common::model(&format!(
        "{head}loss dry on rows(obs) where t <= window, weight 1 + t:\n({}) / 5\n",
        sites.join(" + ")
    ));
    let net: Net<f64> = Net::new(net_config(&grid), 8).unwrap();
    let eval = |m: &talus::lang::Model| {
        let mut runner = LossRunner::<f64>::new(
            m,
            &talus::compile::Program::from_model(m).unwrap(),
            Par::Seq,
        );
        runner.sample(m, &[0], 1.0, 1.0, &mut || 0.5).unwrap();
        let mut g = vec![0.0; net.n_params()];
        let v = runner.evaluate(&net, &[], &[0], 1.0, Some(&mut g));
        (v, g, runner.batch_len(0))
    };
    let (vg, gg, ng) = eval(&grid);
    let (ve, ge, ne) = eval(&explicit);
    assert_eq!((ng, ne), (10, 2), "5 points at each of 2 rows");
    assert!(vg > 0.0);
    assert!((vg - ve).abs() <= 1e-13 * ve, "{vg} vs {ve}");
    let scale = ge.iter().map(|g| g.abs()).fold(0.0, f64::max);
    for (a, b) in gg.iter().zip(&ge) {
        assert!((a - b).abs() <= 1e-12 * scale, "{a} vs {b}");
    }
}

/// The options of a run that goes to its end (`resume`: from the directory's checkpoint).
fn opts(resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        stop_after: None,
    }
}
