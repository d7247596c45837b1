//! Trainable constants (`param`): the loss's gradient by each param against central finite
//! differences of the loss in f64, on a spec where the params enter nonlinearly through an
//! equation, a function, a boundary term, an integral and a rows term, on one and on two
//! threads (fused and lone passes alike); a param in a weight has no gradient through it.

mod common;

use faer::Par;
use talus::compile::{Program, net_config};
use talus::exec::Net;
use talus::lang::Model;
use talus::train::phases::step::LossRunner;
use talus::train::record::rng::TrainRng;

const SPEC: &str = r#"
domain x in [0, 2], time t in [0, 1]
param kappa = 0.3 in [0.01, 1]
param a = 20 deg in [5 deg, 60 deg]
network (x, t) -> (u): mlp(hidden = [6, 5], activation = tanh, init = xavier)
source(x) = sin(a) * cos(kappa * x)
equation heat: dt(u) = exp(kappa) * d(u, x, 2) + source(x) * u^2
data obs = csv("../tests/specs/tiny_obs.csv", columns = [t, x_obs, u_obs])
loss pde on interior(60), weight 1 + t: heat^2
loss left on x = 0 (20): (u - tan(a))^2
loss mass on times(3) x grid(16): (integral(u, x) - kappa^2)^2
loss data on rows(obs), weight 3: (u(x_obs, t) - u_obs * kappa)^2
"#;

/// Every term's points drawn once, the network at seed 4.
fn setup(m: &Model, par: Par) -> (Net<f64>, LossRunner<f64>, Vec<usize>) {
    let net: Net<f64> = Net::new(net_config(m), 4).unwrap();
    let mut runner = LossRunner::<f64>::new(m, &Program::from_model(m).unwrap(), par);
    let active: Vec<usize> = (0..m.losses.len()).collect();
    let mut rng = TrainRng::from_seed(9);
    runner
        .sample(m, &active, 1.0, 1.0, &mut || rng.uniform())
        .unwrap();
    (net, runner, active)
}

fn params_gradient_matches_finite_differences(par: Par) {
    let m = common::model(SPEC);
    assert_eq!(m.params.len(), 2);
    let (net, mut runner, active) = setup(&m, par);
    let p0 = [0.37, 0.41];
    let n = net.n_params();
    let mut grad = vec![0.0; n + 2];
    let value = runner.evaluate(&net, &p0, &active, 1.0, Some(&mut grad));
    assert!(value.is_finite() && value > 0.0);
    for k in 0..2 {
        let h = 1e-6;
        let at = |d: f64, runner: &mut LossRunner<f64>| {
            let mut p = p0;
            p[k] += d;
            runner.evaluate(&net, &p, &active, 1.0, None)
        };
        let fd = (at(h, &mut runner) - at(-h, &mut runner)) / (2.0 * h);
        let got = grad[n + k];
        assert!(
            (got - fd).abs() <= 1e-6 * fd.abs().max(1e-3),
            "param {k}: tape {got}, finite difference {fd}"
        );
        assert!(fd.abs() > 1e-4, "param {k} must matter: {fd}");
    }
    // The weights' gradient does not change with the params' presence: a spec without
    // them, the params written as their values, gives the same gradient.
    let fixed = SPEC
        .replace("param kappa = 0.3 in [0.01, 1]\n", "const kappa = 0.37\n")
        .replace("param a = 20 deg in [5 deg, 60 deg]\n", "const a = 0.41\n");
    let m2 = common::model(&fixed);
    let (net2, mut runner2, _) = setup(&m2, par);
    let mut grad2 = vec![0.0; n];
    let value2 = runner2.evaluate(&net2, &[], &active, 1.0, Some(&mut grad2));
    assert!((value - value2).abs() <= 1e-12 * value.abs());
    for (a, b) in grad[..n].iter().zip(&grad2) {
        assert!((a - b).abs() <= 1e-10 * a.abs().max(1e-6), "{a} vs {b}");
    }
}

#[test]
fn params_gradient_matches_finite_differences_on_one_thread() {
    params_gradient_matches_finite_differences(Par::Seq);
}

#[test]
fn params_gradient_matches_finite_differences_on_two_threads() {
    params_gradient_matches_finite_differences(Par::rayon(2));
}

#[test]
fn a_param_in_a_weight_is_not_trained_through_it() {
    let m = common::model(
        "domain x in [0, 1], time t in [0, 1]\n\
         param w = 2 in [1, 3]\n\
         network (x, t) -> (u): mlp(hidden = [4], activation = tanh, init = xavier)\n\
         loss fit on interior(30), weight w: (u - x)^2\n",
    );
    let (net, mut runner, active) = setup(&m, Par::Seq);
    let n = net.n_params();
    let mut grad = vec![0.0; n + 1];
    let v2 = runner.evaluate(&net, &[2.0], &active, 1.0, Some(&mut grad));
    let v3 = runner.evaluate(&net, &[3.0], &active, 1.0, None);
    // The weight's value is used...
    assert!((v3 / v2 - 1.5).abs() < 1e-12, "{v2} {v3}");
    // ...but the loss is not differentiated through it.
    assert_eq!(grad[n], 0.0);
}

/// The samples of `data/heat_samples.csv`: u = sin(πx) exp(−0.1 π² t) on a 20 × 10 grid of
/// cell centres of [0, 1] × [0, 0.5], plus Gaussian noise of standard deviation 0.01
/// (SplitMix64 uniforms from seed 0x5EED, Box–Muller), six decimals.
fn heat_samples() -> String {
    let pi = std::f64::consts::PI;
    common::noisy_samples(
        |x, t| (pi * x).sin() * (-0.1 * pi.powi(2) * t).exp(),
        (20, (0.0, 1.0)),
        (10, (0.0, 0.5)),
        0.01,
        0x5EED,
        "# SYNTHETIC samples of u = sin(pi x) exp(-0.1 pi^2 t) with Gaussian noise, sigma 0.01\n\
         # made by heat_samples() in tests/params.rs (which checks this file)\n",
    )
}

#[test]
fn the_heat_samples_file_is_what_its_generator_makes() {
    let path = "data/heat_samples.csv";
    if std::env::var_os("TALUS_WRITE_DATA").is_some() {
        std::fs::write(path, heat_samples()).unwrap();
    }
    assert_eq!(std::fs::read_to_string(path).unwrap(), heat_samples());
}

/// The diffusivity from noisy samples, 3x off at the start: within 3 % for seeds 0-4; and the
/// run says what it learned (summary, history, `talus eval`).
#[test]
fn kappa_is_recovered_from_noisy_samples_over_five_seeds() {
    for seed in 0..5 {
        let dir = common::train("specs/examples/heat_inverse.pinn", "kappa", seed, &[]);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let kappa = summary["params"]["kappa"].as_f64().unwrap();
        assert!(
            (kappa - 0.1).abs() <= 0.03 * 0.1,
            "seed {seed}: kappa {kappa}, not within 3 % of 0.1"
        );
        let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
        let header: Vec<&str> = history.lines().next().unwrap().split(',').collect();
        let col = header.iter().position(|c| *c == "param_kappa").unwrap();
        let first: f64 = history
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .nth(col)
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (first - 0.3).abs() < 1e-6,
            "the first row shows the initial value: {first}"
        );
        if seed == 0 {
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_talus"))
                .arg("eval")
                .arg(&dir)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(out.status.success(), "{text}");
            assert!(text.contains("params (trained)\n  kappa "), "{text}");
            let eval: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap())
                    .unwrap();
            assert_eq!(eval["params"]["kappa"].as_f64(), Some(kappa));
            // predict evaluates with the learned value.
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_talus"))
                .arg("predict")
                .arg(&dir)
                .args(["--grid", "x=0.5:0.5:1,t=0.25:0.25:1", "--fields", "kappa"])
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let predicted: f64 = text
                .lines()
                .nth(1)
                .unwrap()
                .split(',')
                .nth(2)
                .unwrap()
                .parse()
                .unwrap();
            assert!(
                (predicted - kappa).abs() <= 1e-6 * kappa,
                "{predicted} vs {kappa}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

fn run_kappa(
    s: &talus::train::run::Settings,
    out: &std::path::Path,
    options: talus::train::run::TrainOptions,
) -> Result<talus::train::run::Summary, talus::train::error::TrainError> {
    let spec = if options.resume {
        out.join("spec.pinn")
    } else {
        std::path::PathBuf::from(&s.spec)
    };
    let (m, _, _) = talus::load::load_with_base(&spec, &s.spec_dir, &s.overrides())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&spec).unwrap();
    talus::train::run::train::<f64>(&m, s, &text, out, options)
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("talus-params-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A run with a param stopped in its Adam phase and resumed ends bit for bit where the
/// whole run does (the param's number and Adam's moments for it are in the checkpoint),
/// through an L-BFGS polish that moves the param too.
#[test]
fn a_resumed_run_with_a_param_is_bit_identical() {
    use talus::train::run::TrainOptions;
    let s = common::tiny_settings("heat_kappa.pinn", 2, &[]);
    let (full, stopped) = (tmp("full"), tmp("stopped"));
    let whole = run_kappa(
        &s,
        &full,
        TrainOptions {
            resume: false,
            stop_after: None,
        },
    )
    .unwrap();
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(70),
    };
    assert!(run_kappa(&s, &stopped, stop).is_err());
    let resumed = run_kappa(
        &s,
        &stopped,
        TrainOptions {
            resume: true,
            stop_after: None,
        },
    )
    .unwrap();
    common::assert_same_run_files(&full, &stopped);
    assert_eq!(resumed.params, whole.params);
    let kappa = whole.params["kappa"];
    assert!(kappa != 0.3 && kappa > 0.01 && kappa < 1.0, "{kappa}");
    // The polish moved it: its last history row differs from the Adam phase's last.
    let h = std::fs::read_to_string(full.join("history.csv")).unwrap();
    let last_of = |phase: &str| {
        h.lines()
            .filter(|l| l.split(',').nth(1) == Some(phase))
            .last()
            .unwrap()
            .rsplit(',')
            .next()
            .unwrap()
            .to_string()
    };
    assert_ne!(last_of("fit"), last_of("polish"));
}

/// `params = frozen` keeps a param at its initial value through Adam and L-BFGS alike;
/// `param_lr` moves it faster than the weights' rate would.
#[test]
fn frozen_params_stay_and_their_own_rate_moves_them() {
    use talus::train::run::TrainOptions;
    let fresh = TrainOptions {
        resume: false,
        stop_after: None,
    };
    let frozen = common::tiny_settings(
        "heat_kappa.pinn",
        2,
        &[("fit.params", "frozen"), ("polish.params", "frozen")],
    );
    let out = tmp("frozen");
    let s = run_kappa(&frozen, &out, fresh).unwrap();
    assert!((s.params["kappa"] - 0.3).abs() < 1e-6, "{:?}", s.params);
    let base = run_kappa(
        &common::tiny_settings("heat_kappa.pinn", 2, &[("polish.params", "frozen")]),
        &tmp("base"),
        fresh,
    )
    .unwrap();
    let fast = run_kappa(
        &common::tiny_settings(
            "heat_kappa.pinn",
            2,
            &[("fit.param_lr", "3e-2"), ("polish.params", "frozen")],
        ),
        &tmp("fast"),
        fresh,
    )
    .unwrap();
    let moved = |k: f64| (k - 0.3).abs();
    assert!(
        moved(fast.params["kappa"]) > 2.0 * moved(base.params["kappa"]),
        "base {:?}, fast {:?}",
        base.params,
        fast.params
    );
}
