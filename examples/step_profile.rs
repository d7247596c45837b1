//! Runs only the loss + gradient of a spec in a loop, for a profiler: `talus bench` follows
//! every step with GEMM-only floor runs, which a profile would mix in.
//!
//! ```sh
//! cargo build --release --example step_profile
//! perf record -g target/release/examples/step_profile SPEC SECONDS THREADS TERMS [NAME=VALUE ...]
//! # the paper's step (the reference spec has a quarter of its points), and the smoke step:
//! target/release/examples/step_profile specs/savage_hutter_curved.pinn 5 2 pde,ic,wall \
//!     pde.count=12000 ic.count=4000 wall.count=500
//! target/release/examples/step_profile specs/savage_hutter_curved.pinn 5 2 pde,ic,wall \
//!     'network.hidden=[32; 3]' pde.count=1000 ic.count=333 wall.count=42
//! ```
//! `STEP_PRECISION=bf16` runs the hidden layers' GEMMs on AMX tiles (as `--precision bf16`).
//! TERMS is a comma-separated list of loss-term names; the point counts are the spec's, after
//! the overrides.

use std::path::Path;
use std::time::Instant;
use talus::compile::Program;
use talus::exec::Net;
use talus::lang::overrides::Override;
use talus::load::load_with_base;
use talus::train::phases::step::LossRunner;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        eprintln!("usage: step_profile SPEC SECONDS THREADS TERMS [NAME=VALUE ...]");
        std::process::exit(2);
    }
    let spec = Path::new(&args[1]);
    let seconds: f64 = args[2].parse().expect("SECONDS is a number");
    let threads: usize = args[3].parse().expect("THREADS is an integer");
    let names: Vec<&str> = args[4].split(',').collect();
    let overrides: Vec<Override> = (args[5..].iter())
        .map(|s| Override::parse(s).expect("NAME=VALUE"))
        .collect();
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("rayon pool");
    let base = (spec.parent().expect("spec directory"))
        .canonicalize()
        .expect("spec directory");
    let Ok((m, _, _)) = load_with_base(spec, &base, &overrides) else {
        eprintln!("cannot load {} (run `talus check` on it)", spec.display());
        std::process::exit(1);
    };
    let terms: Vec<usize> = (0..m.losses.len())
        .filter(|&k| names.contains(&m.losses[k].name.as_str()))
        .collect();
    let par = if threads > 1 {
        faer::Par::rayon(threads)
    } else {
        faer::Par::Seq
    };
    let program = Program::from_model(&m).expect("the spec compiles");
    let mut net: Net<f32> = Net::new(program.net.clone(), 0).expect("network");
    // STEP_PRECISION=bf16 (or bf16x3): the hidden GEMMs on AMX tiles, as --precision does.
    net.set_low_precision(match std::env::var("STEP_PRECISION").as_deref() {
        Ok("bf16") => Some(talus::exec::bf16::LowPrecision::Bf16),
        Ok("bf16x3") => Some(talus::exec::bf16::LowPrecision::Bf16x3),
        _ => None,
    });
    let mut runner = LossRunner::<f32>::new(&m, &program, par);
    let mut grad = vec![0.0f32; net.n_params()];
    let window = m.time.map_or(0.0, |t| m.coords[t].hi);
    let mut uniform = talus::train::bench::bench_uniform();
    runner
        .sample(&m, &terms, window, 1.0, &mut uniform)
        .expect("sample points");
    let t0 = Instant::now();
    let mut n = 0;
    while t0.elapsed().as_secs_f64() < seconds {
        runner.evaluate(&net, &[], &terms, window, Some(&mut grad));
        n += 1;
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
    println!("{n} evaluations of {}, {ms:.4} ms each", names.join(","));
}
