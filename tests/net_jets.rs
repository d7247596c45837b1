//! The network's Taylor jets and stacked adjoint against independent truth: central finite
//! differences of the network's own value (jets) and of a linear functional of its outputs
//! (parameter gradients), f32 against f64, and the initialiser's contract.

use faer::{Mat, MatRef, Par};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use talus::compile::{Activation, Connections, Features, JetSet, JetSetError, NetConfig};
use talus::exec::{Float, Net, NetError, Workspace};
use talus::expr::Deriv;

const ACTS: [Activation; 5] = [
    Activation::Tanh,
    Activation::Sin,
    Activation::Softplus,
    Activation::Swish,
    Activation::Gelu,
];

/// 2 → 5 → 4 → 2 on the box [-1, 3] × [0.5, 2.5]: two hidden layers, so one hidden GEMM.
fn config(act: Activation) -> NetConfig {
    config_of(Arch(act, Features::Plain, Connections::Plain))
}

/// An activation, input features and connections.
#[derive(Clone, Copy, Debug)]
struct Arch(Activation, Features, Connections);

const FOURIER: Features = Features::Fourier {
    count: 3,
    scale: 1.5,
};

/// Every activation with a plain net, then the embeddings and connections with an activation
/// whose adjoint reads the activation's jets (tanh) and one whose adjoint reads z (sin).
fn archs() -> Vec<Arch> {
    let mut v: Vec<Arch> = ACTS
        .iter()
        .map(|&a| Arch(a, Features::Plain, Connections::Plain))
        .collect();
    for act in [Activation::Tanh, Activation::Sin] {
        for (f, c) in [
            (FOURIER, Connections::Plain),
            (Features::Plain, Connections::Residual),
            (Features::Plain, Connections::Modified),
            (FOURIER, Connections::Residual),
            (FOURIER, Connections::Modified),
        ] {
            v.push(Arch(act, f, c));
        }
    }
    v
}

/// The plain net of [`config`], or 2 → 4 → 4 → 4 → 2 for joined layers (two joins).
fn config_of(Arch(act, features, connections): Arch) -> NetConfig {
    let hidden = match connections {
        Connections::Plain => vec![5, 4],
        _ => vec![4, 4, 4],
    };
    NetConfig {
        n_in: 2,
        n_out: 2,
        hidden,
        activation: act,
        input_lo: vec![-1.0, 0.5],
        input_hi: vec![3.0, 2.5],
        features,
        connections,
    }
}

/// A net whose biases are non-zero and weights O(1), so every term of the jet rules matters.
fn net(act: Activation, seed: u64) -> Net<f64> {
    net_of(Arch(act, Features::Plain, Connections::Plain), seed)
}

fn net_of(arch: Arch, seed: u64) -> Net<f64> {
    let mut net = Net::<f64>::new(config_of(arch), seed).unwrap();
    for (i, p) in net.params_mut().iter_mut().enumerate() {
        *p = 1.3 * *p + 0.3 * ((i as f64 * 0.77).sin());
    }
    net
}

/// n deterministic points inside the box (x, t).
fn points(n: usize) -> (Vec<f64>, Vec<f64>) {
    let x = (0..n)
        .map(|p| -1.0 + 4.0 * ((p as f64 * 0.618_034) % 1.0))
        .collect();
    let t = (0..n)
        .map(|p| 0.5 + 2.0 * ((p as f64 * 0.414_214 + 0.1) % 1.0))
        .collect();
    (x, t)
}

/// Several chunks per thread, the last one partial, two threads: the general path.
fn ws<F: Float>() -> Workspace<F> {
    Workspace::new(Par::rayon(2)).with_chunk_rows(20)
}

fn eval(net: &Net<f64>, x: &[f64], t: &[f64], jets: &JetSet) -> Mat<f64> {
    let mut w = ws();
    net.forward(&mut w, &[x, t], jets).unwrap().to_owned()
}

fn all_jets() -> JetSet {
    JetSet::new([
        Deriv::VALUE,
        Deriv::d1(0),
        Deriv::d1(1),
        Deriv::d2(0, 0),
        Deriv::d2(0, 1),
        Deriv::d2(1, 1),
    ])
    .unwrap()
}

/// |a - b| relative to |b|, floored at 1e-2 of the component's largest magnitude (so a jet
/// that happens to be ~0 at one point is judged on the component's scale).
fn assert_close(got: &[f64], want: &[f64], rel: f64, what: &str) {
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{what}: reference is identically zero");
    for (p, (&g, &w)) in got.iter().zip(want).enumerate() {
        let err = (g - w).abs() / w.abs().max(1e-2 * scale);
        assert!(
            err < rel,
            "{what} point {p}: got {g}, want {w}, rel err {err:e}"
        );
    }
}

fn comp(m: &Mat<f64>, n: usize, j: usize, k: usize) -> Vec<f64> {
    (0..n).map(|p| m[(k * n + p, j)]).collect()
}

#[test]
fn jets_match_finite_differences_of_the_value() {
    let n = 37;
    let (x, t) = points(n);
    let jets = all_jets();
    let first = JetSet::first_order(2);
    for arch in archs() {
        let net = net_of(arch, 3);
        let out = eval(&net, &x, &t, &jets);
        // Fourth-order central differences (steps h and 2h) with steps ~1e-5 of each input's
        // range: truncation ~h⁴, rounding ~ε/h, both ≪ 1e-6 even where Fourier features
        // make the higher derivatives large.
        let hs = [4e-5, 2e-5];
        let shifted = |i: usize, s: f64| {
            let mut c = [x.clone(), t.clone()];
            c[i].iter_mut().for_each(|v| *v += s * hs[i]);
            c
        };
        for (i, &h) in hs.iter().enumerate() {
            let at = |s: f64, set: &JetSet| {
                let [xs, ts] = shifted(i, s);
                eval(&net, &xs, &ts, set)
            };
            let fd = |set: &JetSet, row: usize, j: usize| -> Vec<f64> {
                let (p1, m1, p2, m2) = (at(1.0, set), at(-1.0, set), at(2.0, set), at(-2.0, set));
                (0..n)
                    .map(|p| {
                        let r = row * n + p;
                        (8.0 * (p1[(r, j)] - m1[(r, j)]) - (p2[(r, j)] - m2[(r, j)])) / (12.0 * h)
                    })
                    .collect()
            };
            for j in 0..2 {
                let k = jets.index_of(Deriv::d1(i)).unwrap();
                assert_close(
                    &comp(&out, n, j, k),
                    &fd(&JetSet::value(), 0, j),
                    1e-6,
                    &format!("{arch:?} out{j} d{i}"),
                );
                // ∂i of the first-order jets gives every second-order component ∂i∂m.
                for m in 0..2 {
                    let k = jets.index_of(Deriv::d2(i, m)).unwrap();
                    assert_close(
                        &comp(&out, n, j, k),
                        &fd(&first, 1 + m, j),
                        1e-6,
                        &format!("{arch:?} out{j} d{i}d{m}"),
                    );
                }
            }
        }
    }
}

#[test]
fn second_order_without_its_first_order_components() {
    // ∂x∂t and ∂x∂x requested alone: ∂x, ∂t are carried internally and not returned.
    let n = 23;
    let (x, t) = points(n);
    let net = net(Activation::Tanh, 5);
    let sparse = JetSet::new([Deriv::VALUE, Deriv::d2(1, 0), Deriv::d2(0, 0)]).unwrap();
    let full = all_jets();
    let a = eval(&net, &x, &t, &sparse);
    let b = eval(&net, &x, &t, &full);
    assert_eq!(a.nrows(), 3 * n);
    for j in 0..2 {
        for (ka, d) in sparse.comps().iter().enumerate() {
            let kb = full.index_of(*d).unwrap();
            assert_close(
                &comp(&a, n, j, ka),
                &comp(&b, n, j, kb),
                1e-12,
                &format!("{d}"),
            );
        }
    }
}

/// L(θ) = Σ c ⊙ output(θ), with c fixed pseudo-random.
fn functional(net: &Net<f64>, x: &[f64], t: &[f64], jets: &JetSet, c: MatRef<'_, f64>) -> f64 {
    let out = eval(net, x, t, jets);
    let mut s = 0.0;
    for j in 0..out.ncols() {
        for r in 0..out.nrows() {
            s += c[(r, j)] * out[(r, j)];
        }
    }
    s
}

#[test]
fn parameter_gradient_matches_finite_differences() {
    let n = 29;
    let (x, t) = points(n);
    // Second order (general kernels), and first order / value only (fused kernels).
    let sets = [
        all_jets(),
        JetSet::first_order(2),
        JetSet::new([Deriv::VALUE, Deriv::d1(1)]).unwrap(),
        JetSet::value(),
    ];
    for (arch, jets) in archs()
        .into_iter()
        .flat_map(|a| sets.iter().map(move |j| (a, j.clone())))
    {
        let net0 = net_of(arch, 11);
        // The Fourier matrix is fixed: compared with finite differences are the trained
        // parameters, and the fixed ones must get exactly nothing.
        let trained = net0.config().n_trained();
        let c = Mat::<f64>::from_fn(jets.len() * n, 2, |r, j| {
            ((r * 31 + j * 17) as f64 * 0.37).sin()
        });
        let mut w = ws();
        net0.forward(&mut w, &[&x, &t], &jets).unwrap();
        let mut grad = vec![0.0; net0.n_params()];
        net0.backward(&mut w, c.as_ref(), &mut grad).unwrap();
        let h = 1e-6;
        assert!(
            grad[trained..].iter().all(|&g| g == 0.0),
            "{arch:?}: the fixed Fourier matrix got a gradient"
        );
        let fd: Vec<f64> = (0..trained)
            .map(|i| {
                let mut p = net0.clone();
                p.params_mut()[i] += h;
                let lp = functional(&p, &x, &t, &jets, c.as_ref());
                p.params_mut()[i] -= 2.0 * h;
                let lm = functional(&p, &x, &t, &jets, c.as_ref());
                (lp - lm) / (2.0 * h)
            })
            .collect();
        assert_close(
            &grad[..trained],
            &fd,
            1e-5,
            &format!("{arch:?} K={} gradient", jets.len()),
        );
    }
}

#[test]
fn backward_accumulates() {
    let n = 31;
    let (x, t) = points(n);
    let net = net(Activation::Tanh, 2);
    let jets = all_jets();
    let c = Mat::<f64>::from_fn(jets.len() * n, 2, |r, j| ((r + 5 * j) as f64).cos());
    let mut w = ws();
    net.forward(&mut w, &[&x, &t], &jets).unwrap();
    let mut once = vec![0.0; net.n_params()];
    net.backward(&mut w, c.as_ref(), &mut once).unwrap();
    let mut twice = vec![0.0; net.n_params()];
    net.backward(&mut w, c.as_ref(), &mut twice).unwrap();
    net.backward(&mut w, c.as_ref(), &mut twice).unwrap();
    assert!(once.iter().any(|&g| g != 0.0));
    for (a, b) in once.iter().zip(&twice) {
        assert_eq!(2.0 * a, *b);
    }
    // A second batch (value only, its own workspace) adds its own gradient on top.
    let mut wv = ws();
    net.forward(&mut wv, &[&x, &t], &JetSet::value()).unwrap();
    let cv = Mat::<f64>::from_fn(n, 2, |r, j| (r * 3 + j) as f64 * 0.01);
    let mut only_v = vec![0.0; net.n_params()];
    net.backward(&mut wv, cv.as_ref(), &mut only_v).unwrap();
    let mut both = once.clone();
    net.backward(&mut wv, cv.as_ref(), &mut both).unwrap();
    for ((a, b), s) in once.iter().zip(&only_v).zip(&both) {
        assert!((a + b - s).abs() <= 1e-14 * (a.abs() + b.abs()));
    }
}

#[test]
fn f32_and_f64_agree_to_f32_precision() {
    let n = 41;
    let (x, t) = points(n);
    let (x32, t32): (Vec<f32>, Vec<f32>) = (
        x.iter().map(|&v| v as f32).collect(),
        t.iter().map(|&v| v as f32).collect(),
    );
    let jets = all_jets();
    for arch in archs() {
        // Parameters rounded to f32 first, so both nets hold the same numbers.
        let n32: Net<f32> = net_of(arch, 7).cast();
        let n64: Net<f64> = n32.cast();
        let mut w32 = ws::<f32>();
        let mut w64 = ws::<f64>();
        let o32 = n32
            .forward(&mut w32, &[&x32, &t32], &jets)
            .unwrap()
            .to_owned();
        let o64 = n64.forward(&mut w64, &[&x, &t], &jets).unwrap().to_owned();
        let scale = (0..o64.ncols())
            .flat_map(|j| o64.col(j).iter().map(|v| v.abs()).collect::<Vec<_>>())
            .fold(0.0, f64::max);
        for j in 0..2 {
            for r in 0..jets.len() * n {
                let err = (o32[(r, j)] as f64 - o64[(r, j)]).abs();
                assert!(
                    err < 1e-5 * scale,
                    "{arch:?} row {r} col {j}: {} vs {}",
                    o32[(r, j)],
                    o64[(r, j)]
                );
            }
        }
        let c64 = Mat::<f64>::from_fn(jets.len() * n, 2, |r, j| ((r * 7 + j) as f64 * 0.11).sin());
        let c32 = Mat::<f32>::from_fn(jets.len() * n, 2, |r, j| c64[(r, j)] as f32);
        let mut g32 = vec![0.0f32; n32.n_params()];
        let mut g64 = vec![0.0f64; n64.n_params()];
        n32.backward(&mut w32, c32.as_ref(), &mut g32).unwrap();
        n64.backward(&mut w64, c64.as_ref(), &mut g64).unwrap();
        let gs = g64.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in g32.iter().zip(&g64) {
            assert!(
                (*a as f64 - b).abs() < 1e-5 * gs,
                "{arch:?} grad {a} vs {b}"
            );
        }
    }
}

#[test]
fn fast_tanh_is_accurate() {
    let xs: Vec<f64> = (-4000..=4000)
        .map(|i| i as f64 * 0.00625)
        .chain((0..60).map(|e| 10f64.powi(-e / 2) * 0.731))
        .chain([0.0, 1e-300, 30.0, -700.0])
        .collect();
    for &x in &xs {
        let want = x.tanh();
        let got = x.tanh_fast();
        assert!(
            (got - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
            "f64 tanh({x}) = {got}, want {want}"
        );
        let x32 = x as f32;
        let want = (x32 as f64).tanh();
        let got = x32.tanh_fast() as f64;
        assert!(
            (got - want).abs() <= 4.0 * f32::EPSILON as f64 * want.abs(),
            "f32 tanh({x32}) = {got}, want {want}"
        );
    }
    assert!(f32::NAN.tanh_fast().is_nan() && f64::NAN.tanh_fast().is_nan());
}

/// ln(1 + e^z) by libm in f64, the reference for both float types.
fn softplus_ref(z: f64) -> f64 {
    if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

#[test]
fn fast_exp_and_softplus_are_accurate() {
    let xs: Vec<f64> = (-8000..=8000)
        .map(|i| i as f64 * 0.0137)
        .chain((0..80).flat_map(|e| {
            let v = 10f64.powi(-e / 4) * 0.731;
            [v, -v]
        }))
        .chain([0.0, 87.0, 88.7, -87.3, -100.0, 700.0, 709.7, -700.0, -744.0])
        .collect();
    for &x in &xs {
        let (want, got) = (x.exp(), x.exp_fast());
        if want > f64::MIN_POSITIVE && want.is_finite() {
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "f64 exp({x}) = {got}, want {want}"
            );
        }
        let x32 = x as f32;
        let (want, got) = ((x32 as f64).exp(), x32.exp_fast() as f64);
        if want > f32::MIN_POSITIVE as f64 && want < f32::MAX as f64 {
            assert!(
                (got - want).abs() <= 4.0 * f32::EPSILON as f64 * want,
                "f32 exp({x32}) = {got}, want {want}"
            );
        }
        let (want, got) = (softplus_ref(x), x.ln_1p_exp());
        if want > f64::MIN_POSITIVE {
            assert!(
                (got - want).abs() <= 6.0 * f64::EPSILON * want,
                "f64 softplus({x}) = {got}, want {want}"
            );
        }
        let (want, got) = (softplus_ref(x32 as f64), x32.ln_1p_exp() as f64);
        if want > f32::MIN_POSITIVE as f64 {
            assert!(
                (got - want).abs() <= 6.0 * f32::EPSILON as f64 * want,
                "f32 softplus({x32}) = {got}, want {want}"
            );
        }
    }
    // Overflow, underflow and NaN come out as libm's do.
    assert_eq!(89.0f32.exp_fast(), f32::INFINITY);
    assert_eq!(711.0f64.exp_fast(), f64::INFINITY);
    assert_eq!(f32::INFINITY.exp_fast(), f32::INFINITY);
    assert_eq!((-200.0f32).exp_fast(), 0.0);
    assert_eq!(f64::NEG_INFINITY.exp_fast(), 0.0);
    assert_eq!(f64::INFINITY.ln_1p_exp(), f64::INFINITY);
    assert_eq!(f32::NEG_INFINITY.ln_1p_exp(), 0.0);
    assert!(f32::NAN.exp_fast().is_nan() && f64::NAN.exp_fast().is_nan());
    assert!(f32::NAN.ln_1p_exp().is_nan() && f64::NAN.ln_1p_exp().is_nan());
    // Subnormal results are rounded, not wrapped to garbage.
    let tiny = (-745.0f64).exp_fast();
    assert!((0.0..=1e-323).contains(&tiny), "exp(-745) = {tiny}");
}

#[test]
fn xavier_init_bounds_and_seed_determinism() {
    let cfg = NetConfig {
        n_in: 2,
        n_out: 2,
        hidden: vec![128; 6],
        activation: Activation::Tanh,
        input_lo: vec![0.0, 0.0],
        input_hi: vec![22.0, 14.0],
        features: Features::Plain,
        connections: Connections::Plain,
    };
    let a = Net::<f64>::new(cfg.clone(), 42).unwrap();
    assert_eq!(a.n_params(), cfg.n_params());
    assert_eq!(a.n_params(), 3 * 128 + 5 * 129 * 128 + 129 * 2);
    for l in a.layers() {
        let bound = (6.0 / (l.fan_in + l.fan_out) as f64).sqrt();
        let w = &a.params()[l.weight..l.bias];
        assert!(w.iter().all(|v| v.abs() <= bound));
        // Uniform on [-a, a]: E|w| = a/2 and the extremes come close to ±a.
        let mean_abs = w.iter().map(|v| v.abs()).sum::<f64>() / w.len() as f64;
        assert!(
            (mean_abs / bound - 0.5).abs() < 0.05,
            "mean |w|/a = {}",
            mean_abs / bound
        );
        if w.len() > 1000 {
            assert!(w.iter().cloned().fold(f64::MIN, f64::max) > 0.99 * bound);
            assert!(w.iter().cloned().fold(f64::MAX, f64::min) < -0.99 * bound);
        }
        assert!(
            a.params()[l.bias..l.bias + l.fan_out]
                .iter()
                .all(|&b| b == 0.0)
        );
    }
    let b = Net::<f64>::new(cfg.clone(), 42).unwrap();
    assert_eq!(a.params(), b.params());
    let c = Net::<f64>::new(cfg.clone(), 43).unwrap();
    let same = a
        .params()
        .iter()
        .zip(c.params())
        .filter(|(x, y)| x == y && **x != 0.0)
        .count();
    assert_eq!(same, 0);
    // The f32 net of the same seed holds the same weights, rounded.
    let d = Net::<f32>::new(cfg, 42).unwrap();
    assert!(
        a.params()
            .iter()
            .zip(d.params())
            .all(|(x, y)| *y == *x as f32)
    );
}

#[test]
fn threads_and_chunks_do_not_change_results() {
    for arch in archs() {
        threads_and_chunks_agree(arch);
    }
}

fn threads_and_chunks_agree(arch: Arch) {
    let n = 53;
    let (x, t) = points(n);
    let net = net_of(arch, 9);
    let jets = all_jets();
    let c = Mat::<f64>::from_fn(jets.len() * n, 2, |r, j| ((r * 13 + j) as f64 * 0.3).cos());
    let run = |mut w: Workspace<f64>| {
        let out = net.forward(&mut w, &[&x, &t], &jets).unwrap().to_owned();
        let mut g = vec![0.0; net.n_params()];
        net.backward(&mut w, c.as_ref(), &mut g).unwrap();
        (out, g)
    };
    let (o1, g1) = run(Workspace::new(Par::Seq));
    let (o2, g2) = run(Workspace::new(Par::rayon(2)).with_chunk_rows(7));
    for j in 0..2 {
        let a = comp(&o1, n * jets.len(), j, 0);
        let b = comp(&o2, n * jets.len(), j, 0);
        assert_close(&b, &a, 1e-13, "output");
    }
    assert_close(&g2, &g1, 1e-12, "gradient");
}

#[test]
fn workspace_is_reused_across_sizes_and_jet_sets() {
    // One workspace, alternating batch sizes and jet sets, gives the same as fresh ones.
    let net = net(Activation::Tanh, 4);
    let mut w = ws::<f64>();
    for &(n, ref jets) in &[
        (17, all_jets()),
        (40, JetSet::value()),
        (17, all_jets()),
        (9, JetSet::first_order(2)),
    ] {
        let (x, t) = points(n);
        let got = net.forward(&mut w, &[&x, &t], jets).unwrap().to_owned();
        let want = eval(&net, &x, &t, jets);
        assert_eq!(got, want);
        assert_eq!(
            w.output_jet(1, jets.len() - 1),
            &comp(&want, n, 1, jets.len() - 1)[..]
        );
    }
}

#[test]
fn caller_errors_are_values() {
    assert_eq!(
        JetSet::new([Deriv::d1(0), Deriv::VALUE]),
        Err(JetSetError::ValueNotFirst)
    );
    assert_eq!(JetSet::new([]), Err(JetSetError::ValueNotFirst));
    assert_eq!(
        JetSet::new([Deriv::VALUE, Deriv::d2(1, 0), Deriv::d2(0, 1)]),
        Err(JetSetError::Duplicate(Deriv::d2(0, 1)))
    );
    let d3 = Deriv::d2(0, 1).bump(1);
    assert_eq!(
        JetSet::new([Deriv::VALUE, Deriv::d1(0), d3]),
        Err(JetSetError::OrderTooHigh(d3))
    );
    let mut bad = config(Activation::Tanh);
    bad.input_hi[1] = 0.5;
    assert!(matches!(
        Net::<f64>::new(bad, 0),
        Err(NetError::BadBounds { index: 1, .. })
    ));
    let mut bad = config(Activation::Tanh);
    bad.hidden.push(0);
    assert!(matches!(
        Net::<f64>::new(bad, 0),
        Err(NetError::BadShape(_))
    ));

    let net = net(Activation::Tanh, 1);
    let (x, t) = points(5);
    let mut w = ws::<f64>();
    let mut g = vec![0.0; net.n_params()];
    let adj = Mat::<f64>::zeros(5, 2);
    assert_eq!(
        net.backward(&mut w, adj.as_ref(), &mut g),
        Err(NetError::NoForward)
    );
    assert!(matches!(
        net.forward(&mut w, &[&x], &JetSet::value()),
        Err(NetError::InputCount {
            expected: 2,
            got: 1
        })
    ));
    assert!(matches!(
        net.forward(&mut w, &[&x, &t[..4]], &JetSet::value()),
        Err(NetError::InputLen { index: 1, .. })
    ));
    let j3 = JetSet::new([Deriv::VALUE, Deriv::d1(2)]).unwrap();
    assert!(matches!(
        net.forward(&mut w, &[&x, &t], &j3),
        Err(NetError::JetInput { input: 2, .. })
    ));
    net.forward(&mut w, &[&x, &t], &JetSet::first_order(2))
        .unwrap();
    assert!(matches!(
        net.backward(&mut w, adj.as_ref(), &mut g),
        Err(NetError::AdjointShape {
            expected_rows: 15,
            ..
        })
    ));
    assert!(matches!(
        net.backward(&mut w, Mat::<f64>::zeros(15, 2).as_ref(), &mut g[1..]),
        Err(NetError::ParamLen { .. })
    ));
    let mut p = net.clone();
    assert!(matches!(
        p.set_params(&g[1..]),
        Err(NetError::ParamLen { .. })
    ));
}

/// Counts heap allocations made by the current thread (the no-allocation test runs the
/// network sequentially, so every allocation of a pass happens on the test's thread).
struct CountingAlloc;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
fn count_alloc() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}
// SAFETY: forwards to the system allocator unchanged; the counter is a const-initialised
// thread-local, whose access does not allocate.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count_alloc();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count_alloc();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        count_alloc();
        unsafe { System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn passes_do_not_allocate_once_sized() {
    let net = net(Activation::Tanh, 6).cast::<f32>();
    let (x, t) = points(300);
    let (x, t): (Vec<f32>, Vec<f32>) = (
        x.iter().map(|&v| v as f32).collect(),
        t.iter().map(|&v| v as f32).collect(),
    );
    let (pde, val) = (JetSet::first_order(2), JetSet::value());
    let (ap, av) = (Mat::<f32>::zeros(3 * 300, 2), Mat::<f32>::zeros(300, 2));
    let mut grad = vec![0.0f32; net.n_params()];
    let (mut wp, mut wv) = (
        Workspace::new(Par::Seq).with_chunk_rows(64),
        Workspace::new(Par::Seq).with_chunk_rows(64),
    );
    let mut step = |grad: &mut [f32]| {
        net.forward(&mut wp, &[&x, &t], &pde).unwrap();
        net.backward(&mut wp, ap.as_ref(), grad).unwrap();
        net.forward(&mut wv, &[&x, &t], &val).unwrap();
        net.backward(&mut wv, av.as_ref(), grad).unwrap();
    };
    step(&mut grad);
    let before = ALLOCS.with(|c| c.get());
    for _ in 0..3 {
        step(&mut grad);
    }
    assert_eq!(ALLOCS.with(|c| c.get()), before);
}

#[test]
fn large_batches_match_small_ones() {
    // Stored activations of 2 × 64 units × 3 jets × 3000 points (f64) outgrow the cache, so
    // forward streams them past it; the same points in batches of 100 do not. Outputs must
    // agree, and the big batch's gradient must be the sum of the small batches' gradients.
    let mut cfg = config(Activation::Tanh);
    cfg.hidden = vec![64, 64];
    let net = Net::<f64>::new(cfg, 8).unwrap();
    let (n, b) = (3000, 100);
    let (x, t) = points(n);
    let jets = JetSet::first_order(2);
    let c = Mat::<f64>::from_fn(3 * n, 2, |r, j| ((r * 7 + j * 3) as f64 * 0.13).sin());
    let mut w = Workspace::new(Par::rayon(2));
    let big = net.forward(&mut w, &[&x, &t], &jets).unwrap().to_owned();
    let mut g_big = vec![0.0; net.n_params()];
    net.backward(&mut w, c.as_ref(), &mut g_big).unwrap();
    let mut g_small = vec![0.0; net.n_params()];
    let mut ws_small = Workspace::new(Par::rayon(2));
    for s in (0..n).step_by(b) {
        let small = net
            .forward(&mut ws_small, &[&x[s..s + b], &t[s..s + b]], &jets)
            .unwrap()
            .to_owned();
        let cs = Mat::<f64>::from_fn(3 * b, 2, |r, j| c[((r / b) * n + s + r % b, j)]);
        net.backward(&mut ws_small, cs.as_ref(), &mut g_small)
            .unwrap();
        for j in 0..2 {
            for k in 0..3 {
                for p in 0..b {
                    let (u, v) = (small[(k * b + p, j)], big[(k * n + s + p, j)]);
                    assert!(
                        (u - v).abs() <= 1e-13 * (1.0 + v.abs()),
                        "out {j} comp {k} point {}: {u} vs {v}",
                        s + p
                    );
                }
            }
        }
    }
    assert_close(&g_big, &g_small, 1e-11, "gradient");
}

/// Backward drops adjoint entries below MIN_POSITIVE / EPSILON (they would turn into
/// subnormals in the GEMMs, which run ~100× slower on x86): such entries change nothing,
/// bit for bit, while entries above it still count.
#[test]
fn negligible_adjoints_are_dropped_and_larger_ones_kept() {
    let net: Net<f32> = net(Activation::Tanh, 5).cast();
    let (x, t) = points(40);
    let (x, t): (Vec<f32>, Vec<f32>) = (
        x.iter().map(|&v| v as f32).collect(),
        t.iter().map(|&v| v as f32).collect(),
    );
    let jets = JetSet::first_order(2);
    let rows = jets.len() * x.len();
    let grad_of = |adj: &Mat<f32>| {
        let mut w = ws::<f32>();
        net.forward(&mut w, &[&x, &t], &jets).unwrap();
        let mut g = vec![0.0f32; net.n_params()];
        net.backward(&mut w, adj.as_ref(), &mut g).unwrap();
        g
    };
    let base = Mat::<f32>::from_fn(rows, 2, |i, j| ((i * 3 + j) % 7) as f32 * 0.1 - 0.3);
    let threshold = f32::MIN_POSITIVE / f32::EPSILON;
    let with = |v: f32| {
        let mut a = base.clone();
        for i in (0..rows).step_by(3) {
            a[(i, 1)] = v;
        }
        a
    };
    let zeroed = grad_of(&with(0.0));
    assert_eq!(grad_of(&with(0.5 * threshold)), zeroed);
    assert_eq!(grad_of(&with(-3e-38)), zeroed);
    assert_eq!(grad_of(&with(1e-44)), zeroed, "a subnormal adjoint");
    // Large enough to count: with every other adjoint zero, the gradient is not.
    let only = |v: f32| {
        let mut a = Mat::<f32>::zeros(rows, 2);
        a[(0, 0)] = v;
        grad_of(&a)
    };
    assert!(only(0.5 * threshold).iter().all(|&g| g == 0.0));
    assert!(only(1e3 * threshold).iter().any(|&g| g != 0.0));
    // Just above the threshold the output layer's gradient counts, but the adjoints it
    // sends back (times weights below 1 in magnitude, times tanh' ≤ 1) fall below it and
    // are dropped at the hidden layers too: every other parameter's gradient is exactly 0.
    // (Output weights scaled to at most 0.5 in magnitude for this.)
    let dims = net.config().dims();
    let last = (dims[dims.len() - 2] + 1) * dims[dims.len() - 1];
    let mut small = net.clone();
    let n = small.n_params();
    let weights = &mut small.params_mut()[n - last..n - dims[dims.len() - 1]];
    let wmax = weights.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    weights.iter_mut().for_each(|v| *v *= 0.5 / wmax);
    let mut adj = Mat::<f32>::zeros(rows, 2);
    adj[(0, 0)] = 1.01 * threshold;
    let mut w = ws::<f32>();
    small.forward(&mut w, &[&x, &t], &jets).unwrap();
    let mut g = vec![0.0f32; n];
    small.backward(&mut w, adj.as_ref(), &mut g).unwrap();
    let (inner, output) = g.split_at(n - last);
    assert!(output.iter().any(|&v| v != 0.0));
    assert!(
        inner.iter().all(|&v| v == 0.0),
        "hidden layers' adjoints not dropped"
    );
}
