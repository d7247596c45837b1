//! The Savage–Hutter loss evaluated by the engine (network jets + tape) against independent
//! truth: a scalar dual-number MLP and the paper's formulas written out here, and central
//! finite differences of the loss with respect to every parameter.

mod common;

use faer::Par;
use talus::compile::{TermProgram, net_config};
use talus::exec::loss::{TermBatch, TermEngine};
use talus::exec::{Float, Net};
use talus::lang::Model;

const T_MAX: f64 = 14.0;

/// The reference spec with a small network and a small test data file.
fn small_model() -> Model {
    small_model_edited(|text| text)
}

/// [`small_model`] with `edit` applied to the reference spec's text first.
fn small_model_edited(edit: impl Fn(String) -> String) -> Model {
    let text = edit(std::fs::read_to_string("specs/savage_hutter_curved.pinn").unwrap());
    let text = common::with_small_network(&text)
        .replace(
            "\"../data/exp73_twin.csv\"",
            "\"../tests/data/obs_small.csv\"",
        )
        .replace(
            "t = [0.9, 3.4, 4.2, 6.8, 7.6, 10.1, 11.0, 13.2]",
            "t = [0.9, 1.7, 3.4, 5.1]",
        )
        .replace("t = [1.7, 5.1, 8.5, 11.8]", "t = [1.7]");
    common::model(&text)
}

fn term(m: &Model, name: &str) -> usize {
    m.losses.iter().position(|t| t.name == name).unwrap()
}

/// A small deterministic generator for test points (independent of the crate's RNG).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// value, d/dx, d/dt of each output at (x, t), by forward-mode duals through the layers,
/// reading the documented flat layout (per layer: W column-major fan_out × fan_in, then b).
fn scalar_mlp(p: &[f64], dims: &[usize], x: f64, t: f64) -> Vec<[f64; 3]> {
    let (sx, st) = (2.0 / 22.0, 2.0 / T_MAX);
    let mut a: Vec<[f64; 3]> = vec![[sx * x - 1.0, sx, 0.0], [st * t - 1.0, 0.0, st]];
    let mut off = 0;
    for l in 0..dims.len() - 1 {
        let (fi, fo) = (dims[l], dims[l + 1]);
        let w = &p[off..off + fi * fo];
        let b = &p[off + fi * fo..off + fi * fo + fo];
        off += fi * fo + fo;
        let mut z = vec![[0.0; 3]; fo];
        for o in 0..fo {
            z[o][0] = b[o];
            for i in 0..fi {
                for c in 0..3 {
                    z[o][c] += w[i * fo + o] * a[i][c];
                }
            }
        }
        a = if l + 2 < dims.len() {
            z.iter()
                .map(|z| {
                    let v = z[0].tanh();
                    let d = 1.0 - v * v;
                    [v, d * z[1], d * z[2]]
                })
                .collect()
        } else {
            z
        };
    }
    a
}

fn softplus3(z: f64) -> f64 {
    (1.0 + (3.0 * z).exp()).ln() / 3.0
}
fn sig(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}
fn h0(x: f64) -> f64 {
    (1.0 - ((x - 1.25) / 1.25).powi(2)).max(0.0)
}

/// The paper's PDE term written out (method.md), for one point.
fn pde_point(o: &[[f64; 3]], x: f64, t: f64) -> f64 {
    let ([zh, zh_x, zh_t], [u, u_x, u_t]) = (o[0], o[1]);
    let sp = softplus3(zh);
    let h = sp * sp;
    let dh = 2.0 * sp * sig(3.0 * zh);
    let (h_x, h_t) = (dh * zh_x, dh * zh_t);
    let r_mass = h_t + h_x * u + h * u_x;
    let zeta = 60f64.to_radians() * (-0.1 * x).exp();
    let s = sig(5.0 * u_x);
    let k = s * 1.2988 + (1.0 - s) * 5.5867;
    let rhs = zeta.sin() - 29f64.to_radians().tan() * zeta.cos() - 0.1 * k * zeta.cos() * h_x;
    let r_mom = u_t + u * u_x - rhs;
    let mask = if h >= 0.01 { 1.0 } else { 0.0 };
    (1.0 + 9.0 * t / T_MAX) * (5.0 * r_mass * r_mass + 25.0 * r_mom * r_mom * mask)
}

struct Batches {
    pde: TermBatch<f64>,
    ic: TermBatch<f64>,
    wall: TermBatch<f64>,
    mass: TermBatch<f64>,
    data: TermBatch<f64>,
}

fn col(v: &[(f64, f64)], k: usize) -> Vec<f64> {
    v.iter().map(|p| if k == 0 { p.0 } else { p.1 }).collect()
}

/// Points chosen away from the kinks (mask edge h = 0.01, h0's support ends).
fn batches(m: &Model, net: &Net<f64>, window: f64) -> Batches {
    let dims = net.config().dims();
    let p = net.params();
    let mut rng = Lcg(7);
    let mut pde = vec![];
    while pde.len() < 40 {
        let (x, t) = (22.0 * rng.next(), window * rng.next());
        let o = scalar_mlp(p, &dims, x, t);
        let h = softplus3(o[0][0]).powi(2);
        if (h - 0.01).abs() > 2e-3 {
            pde.push((x, t));
        }
    }
    let mut ic = vec![];
    while ic.len() < 20 {
        let x = 22.0 * rng.next();
        if x.min((x - 2.5).abs()) > 0.05 {
            ic.push((x, 0.0));
        }
    }
    let wall: Vec<(f64, f64)> = (0..10).map(|_| (0.0, window * rng.next())).collect();
    let mk = |pts: &[(f64, f64)]| TermBatch {
        n: pts.len(),
        coords: vec![col(pts, 0), col(pts, 1)],
        ..TermBatch::default()
    };
    // Integral term: 3 times x 9 grid points, group-major.
    let (times, grid) = (vec![0.3 * window, 0.55 * window, 0.9 * window], 9usize);
    let dx = 22.0 / (grid - 1) as f64;
    let mut mass_pts = vec![];
    for &t in &times {
        for k in 0..grid {
            mass_pts.push((k as f64 * dx, t));
        }
    }
    let mut w = vec![dx; grid];
    w[0] = dx / 2.0;
    w[grid - 1] = dx / 2.0;
    let mass = TermBatch {
        group_coords: vec![vec![], times.clone()],
        grid_weights: w,
        ..mk(&mass_pts)
    };
    // Rows term: the fixture's selected rows, data columns by graph input index.
    let ds = &m.datasets[0];
    let table = ds.table.as_ref().unwrap();
    let mut inputs = vec![vec![]; m.graph.input_names.len()];
    for (k, name) in m.graph.input_names.iter().enumerate() {
        if let Some(c) = table.column(name) {
            inputs[k] = table.rows.iter().map(|r| r[c]).collect();
        }
    }
    let data = TermBatch {
        n: table.rows.len(),
        inputs,
        ..TermBatch::default()
    };
    Batches {
        pde: mk(&pde),
        ic: mk(&ic),
        wall: mk(&wall),
        mass,
        data,
    }
}

fn new_net<F: Float>(m: &Model) -> Net<F> {
    Net::new(net_config(m), 42).unwrap()
}

#[test]
fn term_values_match_a_scalar_implementation() {
    let m = small_model();
    let net = new_net::<f64>(&m);
    let window = 6.0;
    let b = batches(&m, &net, window);
    let (p, dims) = (net.params(), net.config().dims());
    let eng = |name: &str, batch: &TermBatch<f64>| {
        TermEngine::<f64>::new(
            &TermProgram::for_term(&m, term(&m, name)).unwrap(),
            Par::Seq,
        )
        .evaluate(&net, &[], batch, window, None)
    };
    let close = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-10 * b.abs().max(1e-12),
            "{what}: engine {a} vs scalar {b}"
        )
    };

    let pts: Vec<(f64, f64)> = b.pde.coords[0]
        .iter()
        .copied()
        .zip(b.pde.coords[1].iter().copied())
        .collect();
    let want: f64 = pts
        .iter()
        .map(|&(x, t)| pde_point(&scalar_mlp(p, &dims, x, t), x, t))
        .sum::<f64>()
        / pts.len() as f64;
    close(eng("pde", &b.pde), want, "pde");

    let ic_w = (1.0 - 0.7 * window / T_MAX).max(0.2);
    let want: f64 = b.ic.coords[0]
        .iter()
        .map(|&x| {
            let o = scalar_mlp(p, &dims, x, 0.0);
            let h = softplus3(o[0][0]).powi(2);
            ic_w * (100.0 * (h - h0(x)).powi(2) + 50.0 * o[1][0].powi(2))
        })
        .sum::<f64>()
        / b.ic.n as f64;
    close(eng("ic", &b.ic), want, "ic");

    let want: f64 = b.wall.coords[1]
        .iter()
        .map(|&t| {
            let o = scalar_mlp(p, &dims, 0.0, t);
            5.0 * (softplus3(o[0][0]).powi(2) * o[1][0]).powi(2)
        })
        .sum::<f64>()
        / b.wall.n as f64;
    close(eng("wall", &b.wall), want, "wall");

    // Mass: trapezoid over the grid at each time, mean over times.
    let grid = b.mass.grid_weights.len();
    let mut want = 0.0;
    for (g, &t) in b.mass.group_coords[1].iter().enumerate() {
        let (mut mh, mut m0) = (0.0, 0.0);
        for k in 0..grid {
            let x = b.mass.coords[0][g * grid + k];
            let h = softplus3(scalar_mlp(p, &dims, x, t)[0][0]).powi(2);
            mh += b.mass.grid_weights[k] * h;
            m0 += b.mass.grid_weights[k] * h0(x);
        }
        want += (mh - m0).powi(2) / 3.0;
    }
    close(eng("mass", &b.mass), want, "mass");

    // Data: rows with t <= window (gated), h at both edges against the edge level 0.025,
    // weight 20, mean over gated rows.
    let rows = [
        (0.9, 3.1, 0.4),
        (1.7, 4.6, 0.9),
        (3.4, 7.2, 1.6),
        (5.1, 9.0, 2.4),
    ];
    let gated: Vec<_> = rows.iter().filter(|r| r.0 <= window).collect();
    let hh = |x: f64, t: f64| softplus3(scalar_mlp(p, &dims, x, t)[0][0]).powi(2);
    let want: f64 = gated
        .iter()
        .map(|&&(t, f, r)| 20.0 * ((hh(f, t) - 0.025).powi(2) + (hh(r, t) - 0.025).powi(2)))
        .sum::<f64>()
        / gated.len() as f64;
    close(eng("data", &b.data), want, "data");
    // A window before every row: the term is exactly zero, with zero gradient.
    let mut g = vec![0.0; net.n_params()];
    let v = TermEngine::<f64>::new(
        &TermProgram::for_term(&m, term(&m, "data")).unwrap(),
        Par::Seq,
    )
    .evaluate(&net, &[], &b.data, 0.5, Some(&mut g));
    assert_eq!(v, 0.0);
    assert!(g.iter().all(|&x| x == 0.0));
}

fn total(m: &Model, net: &Net<f64>, b: &Batches, window: f64, grad: Option<&mut [f64]>) -> f64 {
    let names = ["pde", "ic", "wall", "mass", "data"];
    let batches = [&b.pde, &b.ic, &b.wall, &b.mass, &b.data];
    let mut g = grad;
    let mut sum = 0.0;
    for (n, batch) in names.iter().zip(batches) {
        let mut e =
            TermEngine::<f64>::new(&TermProgram::for_term(m, term(m, n)).unwrap(), Par::Seq);
        sum += e.evaluate(net, &[], batch, window, g.as_deref_mut());
    }
    sum
}

#[test]
fn gradient_matches_finite_differences_for_every_parameter() {
    let m = small_model();
    let mut net = new_net::<f64>(&m);
    let window = 6.0;
    let b = batches(&m, &net, window);
    let mut grad = vec![0.0; net.n_params()];
    let l0 = total(&m, &net, &b, window, Some(&mut grad));
    assert!(l0.is_finite() && l0 > 0.0);
    let gmax = grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
    let p0 = net.params().to_vec();
    let h = 1e-6;
    let mut worst = 0.0f64;
    for i in 0..p0.len() {
        let mut p = p0.clone();
        p[i] = p0[i] + h;
        net.set_params(&p).unwrap();
        let lp = total(&m, &net, &b, window, None);
        p[i] = p0[i] - h;
        net.set_params(&p).unwrap();
        let lm = total(&m, &net, &b, window, None);
        let fd = (lp - lm) / (2.0 * h);
        let scale = grad[i].abs().max(fd.abs()).max(1e-3 * gmax);
        let rel = (grad[i] - fd).abs() / scale;
        worst = worst.max(rel);
        assert!(
            rel <= 1e-5,
            "parameter {i}: engine {} vs finite difference {fd} (rel {rel:.2e})",
            grad[i]
        );
    }
    net.set_params(&p0).unwrap();
    eprintln!(
        "worst relative gradient error over {} parameters: {worst:.2e}",
        p0.len()
    );
}

#[test]
fn f32_and_f64_agree_to_f32_precision() {
    let m = small_model();
    let net64 = new_net::<f64>(&m);
    let net32: Net<f32> = net64.cast();
    let window = 6.0;
    let b = batches(&m, &net64, window);
    let to32 = |t: &TermBatch<f64>| TermBatch::<f32> {
        n: t.n,
        coords: t
            .coords
            .iter()
            .map(|c| c.iter().map(|&v| v as f32).collect())
            .collect(),
        inputs: t
            .inputs
            .iter()
            .map(|c| c.iter().map(|&v| v as f32).collect())
            .collect(),
        group_coords: t
            .group_coords
            .iter()
            .map(|c| c.iter().map(|&v| v as f32).collect())
            .collect(),
        grid_weights: t.grid_weights.iter().map(|&v| v as f32).collect(),
    };
    for (name, batch) in [
        ("pde", &b.pde),
        ("ic", &b.ic),
        ("wall", &b.wall),
        ("mass", &b.mass),
        ("data", &b.data),
    ] {
        let k = term(&m, name);
        let mut g64 = vec![0.0f64; net64.n_params()];
        let mut g32 = vec![0.0f32; net32.n_params()];
        let v64 = TermEngine::<f64>::new(&TermProgram::for_term(&m, k).unwrap(), Par::Seq)
            .evaluate(&net64, &[], batch, window, Some(&mut g64));
        let v32 = TermEngine::<f32>::new(&TermProgram::for_term(&m, k).unwrap(), Par::Seq)
            .evaluate(&net32, &[], &to32(batch), window as f32, Some(&mut g32));
        assert!(
            ((v32 as f64) - v64).abs() <= 1e-4 * v64.abs().max(1e-6),
            "{name}: f32 {v32} vs f64 {v64}"
        );
        let gmax = g64.iter().fold(0.0f64, |a, g| a.max(g.abs()));
        for (i, (&a, &b)) in g32.iter().zip(&g64).enumerate() {
            assert!(
                ((a as f64) - b).abs() <= 1e-3 * gmax.max(1e-9),
                "{name} grad {i}: f32 {a} vs f64 {b}"
            );
        }
    }
}

/// Scalar operands (constants, a constant integrand) in a group-level term: the tape spreads
/// them over the points. Adding `integral(0.25, x) - 0.25 · 22` (zero: the grid spans
/// [0, 22]) and multiplying by `2 / 2` must leave the mass term and its gradient unchanged.
#[test]
fn scalar_operands_broadcast_in_integral_terms() {
    let m = small_model();
    let original = "(integral(h, x) - integral(h0(x), x))^2";
    let m2 = small_model_edited(|text| {
        assert!(text.contains(original));
        text.replace(
            original,
            "(2 / 2) * (integral(h, x) - integral(h0(x), x) + integral(0.25, x) - 0.25 * 22)^2",
        )
    });
    let net = new_net::<f64>(&m);
    let window = 6.0;
    let b = batches(&m, &net, window);
    let run = |m: &Model| {
        let mut g = vec![0.0; net.n_params()];
        let v = TermEngine::<f64>::new(
            &TermProgram::for_term(m, term(m, "mass")).unwrap(),
            Par::Seq,
        )
        .evaluate(&net, &[], &b.mass, window, Some(&mut g));
        (v, g)
    };
    let ((v1, g1), (v2, g2)) = (run(&m), run(&m2));
    assert!(v1 > 0.0);
    assert!((v1 - v2).abs() <= 1e-10 * v1, "{v1} vs {v2}");
    let gmax = g1.iter().fold(0.0f64, |a, g| a.max(g.abs()));
    for (i, (a, b)) in g1.iter().zip(&g2).enumerate() {
        assert!((a - b).abs() <= 1e-9 * gmax, "parameter {i}: {a} vs {b}");
    }
}
