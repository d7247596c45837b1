//! Times the network part of a training step against its GEMM floor, in one process.
//!
//! One step = forward + backward of the PDE batch (value, ∂x, ∂t) and of the value-only batch
//! (initial condition + wall), gradients accumulated into one vector: the paper's step minus
//! the residual tape and the optimiser.
//!
//! ```sh
//! cargo run --release --example net_bench -- [--threads 2] [--reps 20] [--chunk-rows 768] [--f64] [--second] [--case full|smoke]
//! ```

use faer::{Mat, Par};
use std::time::Instant;
use talus::compile::{Activation, Connections, Features, JetSet, NetConfig};
use talus::exec::gemm_floor::{GemmFloor, WholeLayerFloor, gemm_flops};
use talus::exec::{Float, Net, Workspace};
use talus::expr::Deriv;

struct Case {
    name: &'static str,
    depth: usize,
    width: usize,
    n_pde: usize,
    n_val: usize,
}

const CASES: [Case; 2] = [
    Case {
        name: "full",
        depth: 6,
        width: 128,
        n_pde: 12_000,
        n_val: 4_500,
    },
    Case {
        name: "smoke",
        depth: 3,
        width: 32,
        n_pde: 1_000,
        n_val: 375,
    },
];

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map_or(default, |v| v.parse().expect("integer argument"))
}

fn run<F: Float>(threads: usize, reps: usize, chunk_rows: usize) {
    let par = if threads > 1 {
        Par::rayon(threads)
    } else {
        Par::Seq
    };
    // `--second`: the PDE batch also needs ∂x∂x (a diffusion-type residual).
    let mut comps = vec![Deriv::VALUE, Deriv::d1(0), Deriv::d1(1)];
    if std::env::args().any(|a| a == "--second") {
        comps.push(Deriv::d2(0, 0));
    }
    let pde = JetSet::new(comps).expect("valid");
    let val = JetSet::value();
    let only: Option<String> = {
        let args: Vec<String> = std::env::args().collect();
        args.iter()
            .position(|a| a == "--case")
            .and_then(|i| args.get(i + 1).cloned())
    };
    for c in CASES
        .iter()
        .filter(|c| only.as_deref().is_none_or(|o| o == c.name))
    {
        let cfg = NetConfig {
            n_in: 2,
            n_out: 2,
            hidden: vec![c.width; c.depth],
            activation: Activation::Tanh,
            input_lo: vec![0.0, 0.0],
            input_hi: vec![22.0, 14.0],
            features: Features::Plain,
            connections: Connections::Plain,
        };
        let net = Net::<F>::new(cfg.clone(), 1).expect("valid config");
        let pts = |n: usize, k: f64| -> Vec<F> {
            (0..n)
                .map(|p| F::from_f64(k * ((p as f64 * 0.618_034) % 1.0)))
                .collect()
        };
        let (x, t) = (pts(c.n_pde, 22.0), pts(c.n_pde, 14.0));
        let (xv, tv) = (pts(c.n_val, 22.0), pts(c.n_val, 14.0));
        let adj = |rows: usize| {
            Mat::<F>::from_fn(rows, 2, |i, j| F::from_f64(((i + j) % 7) as f64 * 1e-3))
        };
        let (ap, av) = (adj(pde.len() * c.n_pde), adj(c.n_val));
        let mut wp = Workspace::<F>::new(par).with_chunk_rows(chunk_rows);
        let mut wv = Workspace::<F>::new(par).with_chunk_rows(chunk_rows);
        let mut grad = vec![F::from_f64(0.0); net.n_params()];
        let mut step = || {
            net.forward(&mut wp, &[&x, &t], &pde).expect("ok");
            net.backward(&mut wp, ap.as_ref(), &mut grad).expect("ok");
            net.forward(&mut wv, &[&xv, &tv], &val).expect("ok");
            net.backward(&mut wv, av.as_ref(), &mut grad).expect("ok");
        };
        let mut floor = [
            GemmFloor::<F>::new(&cfg, c.n_pde, &pde, par, chunk_rows).expect("ok"),
            GemmFloor::<F>::new(&cfg, c.n_val, &val, par, chunk_rows).expect("ok"),
        ];
        let mut whole = [
            WholeLayerFloor::<F>::new(&cfg, c.n_pde, &pde, par).expect("ok"),
            WholeLayerFloor::<F>::new(&cfg, c.n_val, &val, par).expect("ok"),
        ];
        let time = |f: &mut dyn FnMut()| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        };
        // Interleaved, so drifting load on a shared machine hits all three alike.
        let (mut t_net, mut t_floor, mut t_whole) = (vec![], vec![], vec![]);
        for r in 0..=reps {
            let tn = time(&mut step);
            let tf = time(&mut || floor.iter_mut().for_each(|f| f.run()));
            let tw = time(&mut || whole.iter_mut().for_each(|f| f.run()));
            if r > 0 {
                t_net.push(tn);
                t_floor.push(tf);
                t_whole.push(tw);
            }
        }
        let flops = gemm_flops(&cfg, c.n_pde, &pde) + gemm_flops(&cfg, c.n_val, &val);
        let (net_med, net_min) = stats(t_net);
        let (fl_med, fl_min) = stats(t_floor);
        let (wh_med, wh_min) = stats(t_whole);
        println!(
            "{} {:5} threads={threads} chunk_rows={chunk_rows} reps={reps}: median (min) ms: net {:.2} ({:.2}) | chunked GEMM floor {:.2} ({:.2}) ratio {:.3} ({:.3}) | whole-layer GEMM floor {:.2} ({:.2}) ratio {:.3} ({:.3}) | {:.3} GFLOP, net {:.0} GFLOP/s",
            F::NAME,
            c.name,
            net_med * 1e3,
            net_min * 1e3,
            fl_med * 1e3,
            fl_min * 1e3,
            net_med / fl_med,
            net_min / fl_min,
            wh_med * 1e3,
            wh_min * 1e3,
            net_med / wh_med,
            net_min / wh_min,
            flops / 1e9,
            flops / net_med / 1e9
        );
    }
}

/// (median, min).
fn stats(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

fn main() {
    let threads = arg("--threads", 2);
    let reps = arg("--reps", 20);
    let chunk_rows = arg("--chunk-rows", talus::exec::workspace::DEFAULT_CHUNK_ROWS);
    if std::env::args().any(|a| a == "--f64") {
        run::<f64>(threads, reps, chunk_rows);
    } else {
        run::<f32>(threads, reps, chunk_rows);
    }
}
