//! Times the network part of a training step against its GEMM floor, in one process.
//!
//! One step = forward + backward of the PDE batch (value, ∂x, ∂t) and of the value-only batch
//! (initial condition + wall), gradients accumulated into one vector: the paper's step minus
//! the residual tape and the optimiser.
//!
//! ```sh
//! cargo run --release --example net_bench -- [--threads 2] [--reps 20] [--chunk-rows 768] [--f64] [--net-only]
//! ```

use faer::{Mat, Par};
use std::time::Instant;
use talus::exec::gemm_floor::{gemm_floor, gemm_floor_whole_layer, gemm_flops};
use talus::exec::{Activation, Deriv, Float, JetSet, Net, NetConfig, Workspace};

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

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn run<F: Float>(threads: usize, reps: usize, chunk_rows: usize) {
    let par = if threads > 1 {
        Par::rayon(threads)
    } else {
        Par::Seq
    };
    let pde = JetSet::new([Deriv::Value, Deriv::D1(0), Deriv::D1(1)]).expect("valid");
    let val = JetSet::value();
    for c in &CASES {
        let cfg = NetConfig {
            n_in: 2,
            n_out: 2,
            hidden: vec![c.width; c.depth],
            activation: Activation::Tanh,
            input_lo: vec![0.0, 0.0],
            input_hi: vec![22.0, 14.0],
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
        let (ap, av) = (adj(3 * c.n_pde), adj(c.n_val));
        let mut wp = Workspace::<F>::new(par).with_chunk_rows(chunk_rows);
        let mut wv = Workspace::<F>::new(par).with_chunk_rows(chunk_rows);
        let mut grad = vec![F::from_f64(0.0); net.n_params()];
        let mut step = || {
            net.forward(&mut wp, &[&x, &t], &pde).expect("ok");
            net.backward(&mut wp, ap.as_ref(), &mut grad).expect("ok");
            net.forward(&mut wv, &[&xv, &tv], &val).expect("ok");
            net.backward(&mut wv, av.as_ref(), &mut grad).expect("ok");
        };
        step();
        let times: Vec<f64> = (0..reps)
            .map(|_| {
                let s = Instant::now();
                step();
                s.elapsed().as_secs_f64()
            })
            .collect();
        let t_net = median(times);
        if std::env::args().any(|a| a == "--net-only") {
            println!("{} {:5}: net {:.3} ms", F::NAME, c.name, t_net * 1e3);
            continue;
        }
        let floor = gemm_floor::<F>(&cfg, c.n_pde, &pde, par, chunk_rows, reps).expect("ok")
            + gemm_floor::<F>(&cfg, c.n_val, &val, par, chunk_rows, reps).expect("ok");
        let whole = gemm_floor_whole_layer::<F>(&cfg, c.n_pde, &pde, par, reps).expect("ok")
            + gemm_floor_whole_layer::<F>(&cfg, c.n_val, &val, par, reps).expect("ok");
        let flops = gemm_flops(&cfg, c.n_pde, &pde) + gemm_flops(&cfg, c.n_val, &val);
        println!(
            "{} {:5} threads={threads} chunk_rows={chunk_rows}: net {:.3} ms | chunked GEMM floor {:.3} ms (ratio {:.3}) | whole-layer GEMM floor {:.3} ms (ratio {:.3}) | {:.3} GFLOP, net at {:.0} GFLOP/s",
            F::NAME,
            c.name,
            t_net * 1e3,
            floor * 1e3,
            t_net / floor,
            whole * 1e3,
            t_net / whole,
            flops / 1e9,
            flops / t_net / 1e9
        );
    }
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
