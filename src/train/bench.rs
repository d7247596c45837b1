//! `talus bench`: the time of one training step (sample, loss + gradient, Adam update) of a
//! spec, against the time of the bare GEMMs the same step performs, in one process.
//!
//! Timings are medians over repeated steps after warm-up; the GEMM floor is measured in the
//! same process right after, so the ratio is meaningful on a noisy shared machine even when
//! absolute numbers are not.

use std::time::Instant;

use faer::Par;

use super::adam::{Adam, AdamConfig};
use super::sample::SampleError;
use super::step::LossRunner;
use crate::exec::gemm_floor::{gemm_floor, gemm_floor_whole_layer, gemm_flops};
use crate::exec::loss::{net_config, net_deriv};
use crate::exec::workspace::DEFAULT_CHUNK_ROWS;
use crate::exec::{Float, JetSet, Net};
use crate::spec::Model;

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
    /// Seconds of the same GEMMs run exactly as the network runs them (per-thread chunks of
    /// stacked rows): the floor of this implementation.
    pub chunked_floor: f64,
    /// GEMM FLOPs per step.
    pub gemm_flops: f64,
    /// Peak resident set size of the process during the timed steps, bytes (from /proc; 0
    /// where unavailable).
    pub peak_rss: u64,
    /// Network passes per step: (term, points, jet components).
    pub passes: Vec<(String, usize, usize)>,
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

/// Runs the benchmark on `m` in float type `F`.
pub fn bench<F: Float>(m: &Model, cfg: &BenchConfig) -> Result<BenchResult, SampleError> {
    let mut net: Net<F> = Net::new(net_config(m), 0).map_err(|e| SampleError(e.to_string()))?;
    let mut runner = LossRunner::<F>::new(m, cfg.par);
    let mut adam =
        Adam::new(net.n_params(), AdamConfig::default()).map_err(|e| SampleError(e.to_string()))?;
    let mut grad = vec![<F as Float>::zero(); net.n_params()];
    let window = m.time.map_or(0.0, |t| m.coords[t].hi);
    // The bench draws its points with a fixed simple generator: timing does not depend on it.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut ts, mut tl, mut tsa, mut ta) = (vec![], vec![], vec![], vec![]);
    for i in 0..cfg.warmup + cfg.steps {
        let t0 = Instant::now();
        runner.sample(m, &cfg.terms, window, cfg.points, &mut uniform)?;
        let t1 = Instant::now();
        runner.evaluate(&net, &cfg.terms, window, Some(&mut grad));
        let t2 = Instant::now();
        adam.step(net.params_mut(), &grad, 1e-3);
        let t3 = Instant::now();
        if i >= cfg.warmup {
            tsa.push((t1 - t0).as_secs_f64());
            tl.push((t2 - t1).as_secs_f64());
            ta.push((t3 - t2).as_secs_f64());
            ts.push((t3 - t0).as_secs_f64());
        }
    }
    // Before the floor measurement, whose whole-layer buffers would inflate it.
    let rss = peak_rss();
    // The floor: the same network passes, GEMMs only, on all stacked rows at once.
    let config = net_config(m);
    let mut floor = 0.0;
    let mut chunked = 0.0;
    let mut flops = 0.0;
    let mut passes = vec![];
    for &k in &cfg.terms {
        let tape = &runner.engine(k).tape;
        let mut sites: Vec<u8> = tape.leaves.iter().map(|l| l.site).collect();
        sites.sort();
        sites.dedup();
        for s in sites {
            let mut comps: Vec<_> = tape
                .leaves
                .iter()
                .filter(|l| l.site == s)
                .map(|l| l.deriv)
                .collect();
            comps.push(crate::expr::Deriv::VALUE);
            comps.sort();
            comps.dedup();
            let jets = JetSet::new(comps.into_iter().map(net_deriv)).expect("valid jets");
            let n = runner.batch_len(k);
            floor += gemm_floor_whole_layer::<F>(&config, n, &jets, cfg.par, cfg.steps.max(3))
                .map_err(|e| SampleError(e.to_string()))?;
            chunked += gemm_floor::<F>(
                &config,
                n,
                &jets,
                cfg.par,
                DEFAULT_CHUNK_ROWS,
                cfg.steps.max(3),
            )
            .map_err(|e| SampleError(e.to_string()))?;
            flops += gemm_flops(&config, n, &jets);
            passes.push((m.losses[k].name.clone(), n, jets.len()));
        }
    }
    Ok(BenchResult {
        step: median(ts),
        loss_grad: median(tl),
        sample: median(tsa),
        adam: median(ta),
        gemm_floor: floor,
        chunked_floor: chunked,
        gemm_flops: flops,
        peak_rss: rss,
        passes,
    })
}

impl BenchResult {
    /// The table `talus bench` prints.
    pub fn table(&self, label: &str) -> String {
        let ms = |s: f64| s * 1e3;
        let passes: Vec<String> = self
            .passes
            .iter()
            .map(|(t, n, k)| format!("{t} {n}x{k}"))
            .collect();
        format!(
            "{label}\n  network passes     {}\n  step (median)      {:9.3} ms   (sample {:.3}, loss+grad {:.3}, adam {:.3})\n  bare GEMM floor    {:9.3} ms   ({:.2} GFLOP, {:.0} GFLOP/s; one faer GEMM per layer and role)\n  step / bare floor  {:9.2}\n  chunked floor      {:9.3} ms   ({:.0} GFLOP/s; the same GEMMs as the network runs them)\n  step / chunked     {:9.2}\n  peak RSS           {:9.1} MiB\n",
            passes.join(", "),
            ms(self.step),
            ms(self.sample),
            ms(self.loss_grad),
            ms(self.adam),
            ms(self.gemm_floor),
            self.gemm_flops / 1e9,
            self.gemm_flops / self.gemm_floor / 1e9,
            self.step / self.gemm_floor,
            ms(self.chunked_floor),
            self.gemm_flops / self.chunked_floor / 1e9,
            self.step / self.chunked_floor,
            self.peak_rss as f64 / (1024.0 * 1024.0),
        )
    }
}
