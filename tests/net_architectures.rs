//! The network architectures of the spec (`features = fourier(...)`, `connections = residual |
//! modified`) as a user meets them: counted in `check`, trained from the CLI to the heat
//! equation's exact solution, and read back from the run with the Fourier matrix as it was
//! drawn. (Their jets and gradients against finite differences: tests/net_jets.rs.)

mod common;

use std::path::{Path, PathBuf};

use talus::compile::net_config;
use talus::exec::Net;
use talus::trained::TrainedRun;

const HEAT: &str = "specs/examples/heat.pinn";

/// The `--set` arguments of an 8 × 2 heat network with the given features and connections.
fn sets(features: Option<&str>, connections: &str) -> Vec<String> {
    let mut v = vec![
        format!("network.connections={connections}"),
        "network.hidden=[8; 2]".to_string(),
        "fit.steps=3000".to_string(),
    ];
    v.extend(features.map(|f| format!("network.features={f}")));
    v.into_iter()
        .flat_map(|s| ["--set".to_string(), s])
        .collect()
}

#[test]
fn check_counts_the_encoders_and_not_the_fixed_frequencies() {
    let mut args = vec!["check".to_string(), HEAT.to_string()];
    args.extend(sets(Some("fourier(4, 1)"), "modified"));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = common::talus_ok(&args);
    // 8 features -> 8 -> 8 -> 1: 9·8 + 9·8 + 9 = 153; the encoders U and V, 8 -> 8 each:
    // 2 · 9 · 8 = 144; the 4 × 2 Fourier matrix is fixed and not counted.
    assert!(
        out.contains(
            "mlp [8, 8], tanh, fourier(4, 1), modified connections, xavier; 297 parameters"
        ),
        "{out}"
    );
}

/// Trains heat with the architecture, returns the run directory and its worst relative L2
/// against the exact solution.
fn train(name: &str, features: Option<&str>, connections: &str) -> (PathBuf, f64) {
    let args = sets(features, connections);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let dir = common::train(HEAT, &format!("arch-{name}"), 0, &args);
    common::talus_ok(&["eval", dir.to_str().unwrap()]);
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    let worst = eval["truth"]["summary"]["worst_rel_l2"].as_f64().unwrap();
    (dir, worst)
}

/// The run's network, and a fresh one of the same configuration and seed (0).
fn trained_and_initial(dir: &Path) -> (Net<f64>, Net<f64>) {
    let run = TrainedRun::load(dir).unwrap();
    let initial = Net::<f32>::new(net_config(&run.model), 0).unwrap().cast();
    (run.net, initial)
}

#[test]
fn every_architecture_learns_heat_and_keeps_its_fourier_matrix() {
    // An untrained network is off by ~100 %; 3000 steps of each architecture fit the exact
    // solution to ~1 % (measured 0.004-0.020 on seed 0), so 5 % fails only if its gradient is
    // wrong or it does not train.
    for (name, features, connections) in [
        ("plain", None, "plain"),
        ("fourier", Some("fourier(4, 1)"), "plain"),
        ("residual", None, "residual"),
        ("modified", None, "modified"),
        ("fourier-modified", Some("fourier(4, 1)"), "modified"),
    ] {
        let (dir, worst) = train(name, features, connections);
        assert!(worst <= 0.05, "{name}: worst rel L2 {worst}");
        let (trained, initial) = trained_and_initial(&dir);
        let n = trained.config().n_trained();
        assert_eq!(trained.n_params(), initial.n_params());
        let moved = (trained.params()[..n].iter().zip(&initial.params()[..n]))
            .filter(|(a, b)| a != b)
            .count();
        assert!(moved > n / 2, "{name}: only {moved} of {n} weights trained");
        assert_eq!(
            trained.params()[n..],
            initial.params()[n..],
            "{name}: the fixed Fourier matrix changed"
        );
        assert_eq!(
            trained.params().len() - n,
            if features.is_some() { 8 } else { 0 }
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn features_plain_switches_a_spec_s_fourier_features_off() {
    use talus::lang::model::Features;
    use talus::lang::overrides::Override;
    let path = Path::new("specs/examples/convex_chute.pinn");
    let (written, _, _) = talus::load::load(path).unwrap();
    assert!(
        matches!(written.network.features, Features::Fourier { count: 32, scale } if scale == 5.0),
        "{:?}",
        written.network.features
    );
    let plain = Override::parse("network.features=plain").unwrap();
    let (off, _, _) = talus::load::load_with(path, &[plain]).unwrap();
    assert_eq!(off.network.features, Features::Plain);
    // Only the features change: the same widths, activation and connections as written.
    let mut same = written.network.clone();
    same.features = Features::Plain;
    assert_eq!(off.network, same);
}
