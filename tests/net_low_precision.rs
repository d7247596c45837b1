//! The network's parameter gradient with its hidden GEMMs in bfloat16 (and the 3-product
//! split) against the float64 path, layer by layer: the accuracy that decides whether the
//! tiles' speed counts. Without AMX the low-precision modes must fall back to float32
//! exactly.

use faer::{Mat, Par};
use talus::compile::{Activation, Connections, Features, JetSet, NetConfig};
use talus::exec::bf16::{self, LowPrecision};
use talus::exec::{Net, Workspace};
use talus::expr::Deriv;

/// Unit roundoff of bfloat16 (8 significant bits).
const U_BF16: f64 = 1.0 / 256.0;

/// 2 → 64 → 64 → 64 → 2: two hidden GEMMs of tile size.
fn config() -> NetConfig {
    config_with(vec![64, 64, 64])
}

/// The chute's inputs (x in [0, 22], t in [0, 14]) with hidden layers `hidden`.
fn config_with(hidden: Vec<usize>) -> NetConfig {
    NetConfig {
        n_in: 2,
        n_out: 2,
        hidden,
        activation: Activation::Tanh,
        input_lo: vec![0.0, 0.0],
        input_hi: vec![22.0, 14.0],
        features: Features::Plain,
        connections: Connections::Plain,
    }
}

/// Per layer ‖g − g64‖ / ‖g64‖ of the gradient of Σ c ⊙ outputs, the net run in `mode`.
fn layer_errors(config: &NetConfig, mode: Option<LowPrecision>) -> Vec<f64> {
    let n = 300;
    let x: Vec<f64> = (0..n)
        .map(|p| 22.0 * ((p as f64 * 0.618_034) % 1.0))
        .collect();
    let t: Vec<f64> = (0..n)
        .map(|p| 14.0 * ((p as f64 * 0.414_214 + 0.1) % 1.0))
        .collect();
    let jets = JetSet::new([Deriv::VALUE, Deriv::d1(0), Deriv::d1(1)]).unwrap();
    let mut n32: Net<f32> = Net::new(config.clone(), 3).unwrap();
    let n64: Net<f64> = n32.cast();
    n32.set_low_precision(mode);
    let rows = jets.len() * n;
    let c64 = Mat::<f64>::from_fn(rows, 2, |r, j| ((r * 7 + j) as f64 * 0.11).sin());
    let c32 = Mat::<f32>::from_fn(rows, 2, |r, j| c64[(r, j)] as f32);
    let (x32, t32): (Vec<f32>, Vec<f32>) = (
        x.iter().map(|&v| v as f32).collect(),
        t.iter().map(|&v| v as f32).collect(),
    );
    let mut w32 = Workspace::<f32>::new(Par::Seq);
    let mut w64 = Workspace::<f64>::new(Par::Seq);
    n32.forward(&mut w32, &[&x32, &t32], &jets).unwrap();
    n64.forward(&mut w64, &[&x, &t], &jets).unwrap();
    let mut g32 = vec![0.0f32; n32.n_params()];
    let mut g64 = vec![0.0f64; n64.n_params()];
    n32.backward(&mut w32, c32.as_ref(), &mut g32).unwrap();
    n64.backward(&mut w64, c64.as_ref(), &mut g64).unwrap();
    n64.layers()
        .iter()
        .map(|l| {
            let range = l.weight..l.bias + l.fan_out;
            let (mut num, mut den) = (0.0, 0.0);
            for i in range {
                num += (g32[i] as f64 - g64[i]).powi(2);
                den += g64[i] * g64[i];
            }
            (num / den).sqrt()
        })
        .collect()
}

#[test]
fn low_precision_gradients_against_float64() {
    // A small net, and the paper's 6 × 128 (five hidden GEMMs per pass).
    for config in [config(), config_with(vec![128; 6])] {
        gradients_against_float64(&config);
    }
}

fn gradients_against_float64(config: &NetConfig) {
    let f32_err = layer_errors(config, None);
    let bf16 = layer_errors(config, Some(LowPrecision::Bf16));
    let x3 = layer_errors(config, Some(LowPrecision::Bf16x3));
    eprintln!(
        "hidden {:?}\nlayer  f32        bf16x3     bf16",
        config.hidden
    );
    for l in 0..f32_err.len() {
        eprintln!(
            "{l:>5}  {:.2e}   {:.2e}   {:.2e}",
            f32_err[l], x3[l], bf16[l]
        );
    }
    for l in 0..f32_err.len() {
        assert!(f32_err[l] < 1e-5, "layer {l}: f32 {:.2e}", f32_err[l]);
        if !bf16::available() {
            // The fallback is float32 itself, bit for bit.
            assert_eq!((bf16[l], x3[l]), (f32_err[l], f32_err[l]), "layer {l}");
            continue;
        }
        // bfloat16 operands: errors of the order of its unit roundoff u = 2⁻⁸ (each of the
        // up to ten bf16 products a gradient passes through adds its share), above
        // float32's (so the tiles did run), far below a wrong gradient's O(1).
        assert!(bf16[l] < 10.0 * U_BF16, "layer {l}: bf16 {:.2e}", bf16[l]);
        assert!(
            bf16[l] > 10.0 * f32_err[l],
            "layer {l}: bf16 {:.2e}",
            bf16[l]
        );
        // The 3-product split: of the order of u², what it leaves out.
        assert!(
            x3[l] < 10.0 * U_BF16 * U_BF16,
            "layer {l}: bf16x3 {:.2e}",
            x3[l]
        );
    }
}

/// The AMX path keeps each thread's packed weights between chunks and passes; a change of
/// the parameters must reach the next pass all the same (the net with its weights changed
/// in place gives exactly what a fresh net holding those weights gives).
#[test]
fn changed_weights_reach_the_next_low_precision_pass() {
    let n = 100;
    let x: Vec<f32> = (0..n).map(|p| 22.0 * ((p as f32 * 0.618) % 1.0)).collect();
    let t: Vec<f32> = (0..n).map(|p| 14.0 * ((p as f32 * 0.414) % 1.0)).collect();
    let jets = JetSet::new([Deriv::VALUE, Deriv::d1(0)]).unwrap();
    let mut ws = Workspace::<f32>::new(Par::Seq);
    let mut net: Net<f32> = Net::new(config(), 5).unwrap();
    net.set_low_precision(Some(LowPrecision::Bf16));
    let before = net.forward(&mut ws, &[&x, &t], &jets).unwrap().to_owned();
    for p in net.params_mut() {
        *p *= -0.5;
    }
    let after = net.forward(&mut ws, &[&x, &t], &jets).unwrap().to_owned();
    let mut fresh: Net<f32> = Net::new(config(), 5).unwrap();
    fresh.set_params(net.params()).unwrap();
    fresh.set_low_precision(Some(LowPrecision::Bf16));
    let mut ws2 = Workspace::<f32>::new(Par::Seq);
    let want = fresh
        .forward(&mut ws2, &[&x, &t], &jets)
        .unwrap()
        .to_owned();
    assert_eq!(after, want);
    assert_ne!(before, after);
}
