//! Helpers shared by integration tests: build small models from spec text.
#![allow(dead_code)]

pub mod promises;

use std::path::Path;

use talus::lang::{Model, Source};
use talus::load::check_source;

/// Checks spec text (data paths relative to `specs/`); panics with the rendered diagnostics
/// if it has errors, since a test fixture must be valid.
pub fn model(text: &str) -> Model {
    let src = Source::new("test.pinn", text);
    let (m, diags) = check_source(&src, Path::new("specs"));
    match m {
        Some(m) => m,
        None => panic!("{}", talus::lang::diag::render_all(&diags, &src)),
    }
}

/// The reference spec's text with its network shrunk to [8, 6] for fast engine tests;
/// panics if the spec's network line has changed, since a test would then silently run
/// the full-size network.
pub fn with_small_network(reference_text: &str) -> String {
    let small = reference_text.replace("hidden = [48; 6]", "hidden = [8, 6]");
    assert_ne!(small, reference_text, "the network edit no longer matches");
    small
}

/// A model with coordinates x in [0, 1], t in [0, 1], outputs zh and u, and the given
/// definitions (one per line).
pub fn model_with(defs: &str) -> Model {
    model(&format!(
        "domain x in [0, 1], time t in [0, 1]\n\
         network (x, t) -> (zh, u): mlp(hidden = [4], activation = tanh, init = xavier)\n\
         {defs}\n\
         loss l on interior(1): zh^2\n"
    ))
}

/// The paper's curved chute for the reference solver, built from the reference spec itself
/// (its evaluate block names ζ, h0, k(u_x), δ, ε), with the friction law chosen by the test.
pub fn chute(friction: talus::fv::FrictionLaw) -> talus::fv::Problem {
    let (m, _, _) = talus::load::load(Path::new("specs/savage_hutter_curved.pinn"))
        .map_err(|e| e.render())
        .expect("the reference spec checks");
    let (mut p, _) = talus::fv::from_spec::problem(&m).expect("the spec names the solver's roles");
    p.friction = friction;
    p
}

/// Settings of a small f64 training run of `spec` (a path under tests/specs/) with
/// `--set` overrides, one thread, full budget and points, a checkpoint every 25 steps.
pub fn tiny_settings(spec: &str, seed: u64, sets: &[(&str, &str)]) -> talus::train::run::Settings {
    talus::train::run::Settings {
        spec: format!("tests/specs/{spec}"),
        spec_dir: std::path::PathBuf::from("tests/specs"),
        overrides: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        seed,
        threads: 1,
        precision: talus::train::run::Precision::F64,
        budget: 1.0,
        points: 1.0,
        checkpoint_every: 25,
        diagnostics_every: None,
        keep_checkpoints: false,
        score_every: None,
    }
}

/// Trains `spec` with `talus train --threads 1 --seed SEED ARGS` into a fresh temporary
/// directory named after `tag`; panics with the command's stderr if it fails.
pub fn train(spec: &str, tag: &str, seed: u32, args: &[&str]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("talus-{tag}-{}-{seed}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    run_ok(
        std::process::Command::new(env!("CARGO_BIN_EXE_talus"))
            .args(["train", spec, "--threads", "1", "--seed"])
            .arg(seed.to_string())
            .args(args)
            .arg("--out")
            .arg(&dir)
            .env_remove("TALUS_MAX_MEMORY"),
    );
    dir
}

/// `talus predict` of `field` on `n` points of x in [lo, hi] at each of `times`: one row of
/// values per time.
pub fn predict_rows(
    dir: &Path,
    field: &str,
    (lo, hi, n): (f64, f64, usize),
    times: &[f64],
) -> Vec<Vec<f64>> {
    use talus::predict::{Axis, Points, predict};
    times
        .iter()
        .map(|&t| {
            let axis = |name: &str, lo, hi, n| Axis {
                name: name.into(),
                lo,
                hi,
                n,
            };
            let points = Points::Grid(vec![axis("x", lo, hi, n), axis("t", t, t, 1)]);
            let p = predict(dir, &points, &[field.into()]).unwrap();
            p.values.last().unwrap().clone()
        })
        .collect()
}

/// A fuzzer's proptest configuration: a fixed seed and case count, so CI runs the same inputs
/// every time; `TALUS_FUZZ_SCALE=k` runs k times as many, `TALUS_FUZZ_SEED=s` from another
/// seed (a longer hunt).
pub fn fuzz_config(cases: u32, seed: u64) -> proptest::test_runner::Config {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let scale = env("TALUS_FUZZ_SCALE").unwrap_or(1).max(1) as u32;
    proptest::test_runner::Config {
        cases: cases.saturating_mul(scale),
        // Failing inputs become regression tests, not files next to the fuzzer.
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(env("TALUS_FUZZ_SEED").unwrap_or(seed)),
        ..proptest::test_runner::Config::default()
    }
}

/// Noisy samples of `u(x, t)` for an inverse problem's data file: an `nx` × `nt` grid of cell
/// centres of `xs` × `ts` (t outer), each value plus Gaussian noise of standard deviation
/// `sigma` (SplitMix64 uniforms from `seed`, Box–Muller), six decimals, under `header`
/// (comment lines) and the column row `x,t,u_obs`.
pub fn noisy_samples(
    u: impl Fn(f64, f64) -> f64,
    (nx, xs): (usize, (f64, f64)),
    (nt, ts): (usize, (f64, f64)),
    sigma: f64,
    seed: u64,
    header: &str,
) -> String {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut uniform = || ((next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let mut out = format!("{header}x,t,u_obs\n");
    for j in 0..nt {
        for i in 0..nx {
            let x = xs.0 + (xs.1 - xs.0) * (i as f64 + 0.5) / nx as f64;
            let t = ts.0 + (ts.1 - ts.0) * (j as f64 + 0.5) / nt as f64;
            let (a, b) = (uniform(), uniform());
            let n = (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos();
            out.push_str(&format!("{x:.6},{t:.6},{:.6}\n", u(x, t) + sigma * n));
        }
    }
    out
}

/// A run stopped and resumed (`stopped`) wrote what the whole run (`full`) did: the history and
/// weights byte for byte, the checkpoint but for its wall seconds.
pub fn assert_same_run_files(full: &std::path::Path, stopped: &std::path::Path) {
    for f in ["history.csv", "weights.safetensors", "checkpoint.json"] {
        let (a, b) = (
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(stopped.join(f)).unwrap(),
        );
        if f == "checkpoint.json" {
            let strip = |v: &[u8]| {
                let mut j: serde_json::Value = serde_json::from_slice(v).unwrap();
                j["checkpoint"]["labels"]["wall_seconds"] = serde_json::Value::Null;
                j
            };
            assert_eq!(strip(&a), strip(&b), "{f} differs after resume");
        } else {
            assert_eq!(a, b, "{f} differs after resume");
        }
    }
}

/// Runs `talus ARGS`, panics with its stderr if it fails, returns its stdout.
pub fn talus_ok(args: &[&str]) -> String {
    run_ok(std::process::Command::new(env!("CARGO_BIN_EXE_talus")).args(args))
}

/// Runs `cmd`, panics with the command and its stderr if it fails, returns its stdout.
fn run_ok(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().expect("run talus");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
