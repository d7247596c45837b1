//! `talus bench`: the time of one training step (sample, loss + gradient, Adam update) of a
//! spec, against the time of the bare GEMMs the same step performs, in one process.
//!
//! Timings are medians over repeated steps after warm-up; the GEMM floor is measured in the
//! same process right after, so the ratio is meaningful on a noisy shared machine even when
//! absolute numbers are not.

use std::time::Instant;

use faer::Par;

use crate::compile::{JetSet, Program};
use crate::exec::bf16::LowPrecision;
use crate::exec::gemm_floor::{GemmFloor, WholeLayerFloor, gemm_flops};
use crate::exec::workspace::DEFAULT_CHUNK_ROWS;
use crate::exec::{Float, Net};
use crate::lang::Model;
use crate::train::optim::adam::{Adam, AdamConfig};
use crate::train::phases::sample::SampleError;
use crate::train::phases::step::LossRunner;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Loss terms in the step (indices).
    pub terms: Vec<usize>,
    /// Timed steps (after `warmup`).
    pub steps: usize,
    /// Untimed steps first.
    pub warmup: usize,
    /// Point-count scale.
    pub points: f64,
    /// faer/rayon parallelism.
    pub par: Par,
    /// The network's GEMM operand precision (`--precision bf16`), if below the float type's.
    pub low_precision: Option<LowPrecision>,
}

/// What was measured (seconds).
#[derive(Clone, Debug)]
pub struct BenchResult {
    /// Median seconds per whole step.
    pub step: f64,
    /// Median seconds of the loss + gradient part.
    pub loss_grad: f64,
    /// Median seconds of sampling.
    pub sample: f64,
    /// Median seconds of the Adam update.
    pub adam: f64,
    /// Seconds of the bare faer GEMMs of the same shapes and count (one GEMM per layer and
    /// role over all stacked rows).
    pub gemm_floor: f64,
    /// Seconds of the same GEMMs run exactly as the step runs them (the fused pass's chunks
    /// for the pointwise terms, per-thread chunks of stacked rows for the others): the floor
    /// of this implementation.
    pub chunked_floor: f64,
    /// Median over the timed steps of (step time / bare floor time of the same iteration).
    pub step_over_floor: f64,
    /// Median over the timed steps of (step time / chunked floor time of the same iteration).
    pub step_over_chunked: f64,
    /// With a low GEMM precision: the chunked floor's GEMMs at the float type's precision,
    /// and the median of (step / that floor), so both floors stand side by side.
    pub full_precision_floor: Option<(f64, f64)>,
    /// The float type's name (`f32`).
    pub float_name: &'static str,
    /// GEMM FLOPs per step.
    pub gemm_flops: f64,
    /// Peak resident set size of the process during the timed steps, bytes (from /proc; 0
    /// where unavailable).
    pub peak_rss: u64,
    /// Network passes per step: (term, points, jet components, whether it runs in the
    /// fused pass).
    pub passes: Vec<(String, usize, usize, bool)>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Peak RSS of this process in bytes (Linux `VmHWM`).
pub fn peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|k| k.parse::<u64>().ok())
            })
        })
        .map_or(0, |kb| kb * 1024)
}

/// The network passes of one step: which term, how many points, which jets, and whether it
/// runs in the fused pass.
fn passes<F: Float>(m: &Model, runner: &LossRunner<F>, terms: &[usize]) -> Vec<Pass> {
    let mut out = vec![];
    for &k in terms {
        for jets in runner.engine(k).site_jets() {
            out.push(Pass {
                term: m.losses[k].name.clone(),
                n: runner.batch_len(k),
                jets: jets.clone(),
                fused: runner.is_fused(k),
            });
        }
    }
    out
}

struct Pass {
    term: String,
    n: usize,
    jets: JetSet,
    fused: bool,
}

/// The uniform [0, 1) generator the bench draws its points with: fixed and simple, since
/// timing does not depend on it (a profiling loop can draw the same points).
pub fn bench_uniform() -> impl FnMut() -> f64 {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Runs the benchmark on `m` in float type `F`.
///
/// Each timed step is followed by one run of each floor, so step and floors see the same
/// machine state and the ratios are medians of paired ratios: on a shared machine whose
/// speed drifts by tens of percent between minutes, this is what stays comparable.
pub fn bench<F: Float>(m: &Model, cfg: &BenchConfig) -> Result<BenchResult, SampleError> {
    let err = |e: crate::exec::NetError| SampleError(e.to_string());
    let program = Program::from_model(m).map_err(|e| SampleError(e.to_string()))?;
    let mut net: Net<F> = Net::new(program.net.clone(), 0).map_err(err)?;
    net.set_low_precision(cfg.low_precision);
    let mut runner = LossRunner::<F>::new(m, &program, cfg.par);
    let mut adam =
        Adam::new(net.n_params(), AdamConfig::default()).map_err(|e| SampleError(e.to_string()))?;
    // The params are held at their initial values: the step of the network is measured.
    let params = crate::train::params::Params::<F>::new(m);
    let n_net = net.n_params();
    let mut grad = vec![<F as Float>::zero(); n_net + params.len()];
    let window = m.time.map_or(0.0, |t| m.coords[t].hi);
    let mut uniform = bench_uniform();
    let mut step =
        |net: &mut Net<F>, runner: &mut LossRunner<F>| -> Result<[f64; 4], SampleError> {
            let t0 = Instant::now();
            runner.sample(m, &cfg.terms, window, cfg.points, &mut uniform)?;
            let t1 = Instant::now();
            runner.evaluate(net, params.values(), &cfg.terms, window, Some(&mut grad));
            let t2 = Instant::now();
            adam.step(net.params_mut(), &grad[..n_net], 1e-3);
            let t3 = Instant::now();
            let s = |a: Instant, b: Instant| (b - a).as_secs_f64();
            Ok([s(t0, t3), s(t0, t1), s(t1, t2), s(t2, t3)])
        };
    for _ in 0..cfg.warmup {
        step(&mut net, &mut runner)?;
    }
    // The step's working set is reached in warm-up; measured before the floors' buffers
    // (the whole-layer floor holds every layer of every pass) exist.
    let rss = peak_rss();
    let config = program.net.clone();
    let passes = passes(m, &runner, &cfg.terms);
    let mut whole = vec![];
    let mut alone = vec![];
    let mut flops = 0.0;
    for p in &passes {
        whole.push(WholeLayerFloor::<F>::new(&config, p.n, &p.jets, cfg.par).map_err(err)?);
        if !p.fused {
            let f = GemmFloor::<F>::new(&config, p.n, &p.jets, cfg.par, DEFAULT_CHUNK_ROWS);
            alone.push(f.map_err(err)?);
        }
        flops += gemm_flops(&config, p.n, &p.jets);
    }
    let any_fused = passes.iter().any(|p| p.fused);
    let chunked_floor = |runner: &mut LossRunner<F>,
                         net: &Net<F>,
                         alone: &mut [GemmFloor<F>],
                         mode: Option<LowPrecision>| {
        alone.iter_mut().for_each(|f| f.set_low_precision(mode));
        let t = Instant::now();
        if any_fused {
            runner.run_fused_gemms(net, &cfg.terms);
        }
        alone.iter_mut().for_each(GemmFloor::run);
        t.elapsed().as_secs_f64()
    };
    let mut full = net.clone();
    full.set_low_precision(None);
    // One untimed run of each floor first (first-touch of their buffers).
    chunked_floor(&mut runner, &net, &mut alone, cfg.low_precision);
    whole.iter_mut().for_each(WholeLayerFloor::run);
    let (mut rows, mut ratio, mut ratio_whole) = (vec![], vec![], vec![]);
    let (mut full_floor, mut ratio_full) = (vec![], vec![]);
    for _ in 0..cfg.steps.max(1) {
        let r = step(&mut net, &mut runner)?;
        let c = chunked_floor(&mut runner, &net, &mut alone, cfg.low_precision);
        if cfg.low_precision.is_some() {
            full.set_params(net.params()).expect("same network");
            let f = chunked_floor(&mut runner, &full, &mut alone, None);
            full_floor.push(f);
            ratio_full.push(r[0] / f);
        }
        let t = Instant::now();
        whole.iter_mut().for_each(WholeLayerFloor::run);
        let w = t.elapsed().as_secs_f64();
        ratio.push(r[0] / c);
        ratio_whole.push(r[0] / w);
        rows.push([r[0], r[1], r[2], r[3], c, w]);
    }
    // Columns: step, sample, loss + gradient, Adam, chunked floor, bare floor.
    let col = |i: usize| median(rows.iter().map(|r| r[i]).collect());
    Ok(BenchResult {
        step: col(0),
        sample: col(1),
        loss_grad: col(2),
        adam: col(3),
        gemm_floor: col(5),
        chunked_floor: col(4),
        step_over_floor: median(ratio_whole),
        step_over_chunked: median(ratio),
        float_name: F::NAME,
        full_precision_floor: (!full_floor.is_empty())
            .then(|| (median(full_floor), median(ratio_full))),
        gemm_flops: flops,
        peak_rss: rss,
        passes: (passes.into_iter())
            .map(|p| (p.term, p.n, p.jets.len(), p.fused))
            .collect(),
    })
}

impl BenchResult {
    /// The table `talus bench` prints.
    pub fn table(&self, label: &str) -> String {
        let ms = |s: f64| s * 1e3;
        let passes: Vec<String> = self
            .passes
            .iter()
            .map(|(t, n, k, f)| format!("{t} {n}x{k}{}", if *f { " (fused)" } else { "" }))
            .collect();
        let full = match self.full_precision_floor {
            Some((f, r)) => format!(
                "  full-precision floor {:7.3} ms   ({:.0} GFLOP/s; the same GEMMs at {})\n  step / that floor  {:9.2}\n",
                ms(f),
                self.gemm_flops / f / 1e9,
                self.float_name,
                r
            ),
            None => String::new(),
        };
        format!(
            "{label}\n  network passes     {}\n  step (median)      {:9.3} ms   (sample {:.3}, loss+grad {:.3}, adam {:.3})\n  bare GEMM floor    {:9.3} ms   ({:.2} GFLOP, {:.0} GFLOP/s; one faer GEMM per layer and role)\n  step / bare floor  {:9.2}   (median of paired ratios)\n  chunked floor      {:9.3} ms   ({:.0} GFLOP/s; the same GEMMs as the step runs them)\n  step / chunked     {:9.2}   (median of paired ratios)\n{full}  peak RSS           {:9.1} MiB\n",
            passes.join(", "),
            ms(self.step),
            ms(self.sample),
            ms(self.loss_grad),
            ms(self.adam),
            ms(self.gemm_floor),
            self.gemm_flops / 1e9,
            self.gemm_flops / self.gemm_floor / 1e9,
            self.step_over_floor,
            ms(self.chunked_floor),
            self.gemm_flops / self.chunked_floor / 1e9,
            self.step_over_chunked,
            self.peak_rss as f64 / (1024.0 * 1024.0),
        )
    }
}
