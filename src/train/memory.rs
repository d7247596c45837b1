//! What a program will allocate, estimated before anything is: a hidden width of 1e9 or a
//! billion points should be refused with a number and the limit, not end in the allocator's
//! abort. The estimate counts the buffers that grow with the sizes a spec names (the points'
//! coordinates, network parameters and optimiser state, the chunks of layer jets each thread
//! keeps, the monitors' grids) and ignores the constant rest (the program, the graph, ~20
//! MiB), so it is a lower bound that is close for large runs (`tests/train_memory.rs`
//! compares it with a measured peak).

use crate::compile::{Connections, Program};
use crate::exec::fused::FUSED_CHUNK_ROWS;
use crate::lang::Model;
use crate::lang::model::{Optimiser, PointSet};

/// The estimate, by part.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryEstimate {
    /// (what, bytes), largest parts first.
    pub parts: Vec<(String, f64)>,
    /// The loss term whose points take the most (its index), if any.
    pub largest_term: Option<usize>,
}

impl MemoryEstimate {
    /// Bytes in all.
    pub fn total(&self) -> f64 {
        self.parts.iter().map(|(_, b)| b).sum()
    }

    /// `about 37.2 GiB (network passes 35.1 GiB, tapes 2.1 GiB)`.
    pub fn describe(&self) -> String {
        let parts: Vec<String> = (self.parts.iter())
            .filter(|(_, b)| *b >= 0.05 * self.total())
            .map(|(what, b)| format!("{what} {}", bytes_text(*b)))
            .collect();
        format!("about {} ({})", bytes_text(self.total()), parts.join(", "))
    }
}

/// `1.5 GiB`, `320 MiB`, `12 KiB`.
pub fn bytes_text(b: f64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v >= 100.0 {
        format!("{v:.0} {}", UNITS[u])
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// Points a term draws per step at point scale `points` (data terms: their rows, at most).
fn term_points(m: &Model, points: &PointSet, scale: f64) -> f64 {
    let scaled = |n: usize| crate::train::phases::sample::scaled(n, scale) as f64;
    let rows = |sel: &crate::lang::model::RowSelect| {
        (m.datasets[sel.dataset].table.as_ref()).map_or(0.0, |t| t.rows.len() as f64)
    };
    match points {
        PointSet::Interior { n } | PointSet::Slice { n, .. } => scaled(*n),
        PointSet::Slices { times, grid, .. } => scaled(*times) * *grid as f64,
        PointSet::Rows(sel) => rows(sel),
        PointSet::RowsGrid { sel, grid, .. } => rows(sel) * *grid as f64,
    }
}

/// The memory a run of `p` (the program of `m`) takes at point scale `points`, with floats
/// of `float_bytes` bytes on `threads` threads, following how the engine holds a step: the
/// network runs chunk by chunk, so per point only the sampled coordinates and data inputs
/// are kept, while every thread keeps a chunk of jets through the layers and a gradient
/// per term. Sizes are f64 so no product overflows.
pub fn estimate(
    m: &Model,
    p: &Program,
    points: f64,
    float_bytes: usize,
    threads: usize,
) -> MemoryEstimate {
    let fb = float_bytes as f64;
    let threads = threads.max(1) as f64;
    let dims: Vec<f64> = p.net.dims().iter().map(|&d| d as f64).collect();
    let n_params = p.net.n_params() as f64;
    // Per hidden layer its activation's columns, and its output's when the connections join
    // layers; the features' columns; the encoders' and their difference's.
    let joined = if p.net.connections == Connections::Plain {
        1.0
    } else {
        2.0
    };
    let columns: f64 = p
        .net
        .hidden
        .iter()
        .map(|&w| joined * (w as f64 + 1.0))
        .sum::<f64>()
        + if p.net.n_fixed() > 0 {
            dims[0] + 1.0
        } else {
            0.0
        }
        + 3.0 * p.net.n_encoders() as f64 * p.net.hidden[0] as f64;
    let history = (m.phases.iter())
        .filter_map(|ph| match ph.optimiser {
            Optimiser::Lbfgs { history, .. } => Some(history as f64),
            _ => None,
        })
        .fold(0.0, f64::max);
    let terms = m.losses.len() as f64;
    // Parameters, gradient, Adam's two moments and a copy; a gradient per term and thread;
    // L-BFGS's pairs and a few vectors, in f64.
    let optimiser = n_params * (fb * (5.0 + terms * threads) + 8.0 * (2.0 * history + 4.0));
    // A chunk of every layer's activation jets (and pre-activations where the activation
    // needs them) per thread, with the adjoint scratch.
    let z = if p.net.activation.needs_z() { 2.0 } else { 1.0 };
    let widest = dims.iter().copied().fold(0.0, f64::max);
    let chunks = threads * FUSED_CHUNK_ROWS as f64 * (z * columns + 3.0 * widest) * fb;
    let inputs = m.graph.input_names.len() as f64;
    let mut per_point = 0.0;
    let mut largest: Option<(usize, f64)> = None;
    for (k, t) in m.losses.iter().enumerate() {
        // The coordinates of every site, and a data term's inputs.
        let sites = p.terms[k].sites.len() as f64;
        let n = term_points(m, &t.points, points) + added_points(m, t, points);
        let data = match t.points {
            PointSet::Rows(_) | PointSet::RowsGrid { .. } => inputs,
            _ => 0.0,
        };
        let bytes = n * (sites * p.net.n_in as f64 + data) * fb;
        if largest.is_none_or(|(_, b)| bytes > b) {
            largest = Some((k, bytes));
        }
        per_point += bytes;
    }
    let pools = adaptive_pools(m, p, points, fb, z * columns + 3.0 * widest);
    let monitors: f64 = (m.monitors.iter())
        .map(|mon| mon.times as f64 * mon.grid as f64 * (p.net.n_in + p.net.n_out) as f64 * fb)
        .sum();
    let mut parts = vec![
        ("points".to_string(), per_point),
        ("layer chunks".to_string(), chunks),
        ("parameters and optimiser".to_string(), optimiser),
        ("monitors".to_string(), monitors),
    ];
    if pools > 0.0 {
        parts.push(("adaptive pools".to_string(), pools));
    }
    parts.sort_by(|a, b| b.1.total_cmp(&a.1));
    MemoryEstimate {
        parts,
        largest_term: largest.map(|(k, _)| k),
    }
}

/// The most points a RAR-D term (`adaptive(..., add = m)`) adds to its n: m at every redraw,
/// at most one per `every` Adam steps and one at the start of each phase.
fn added_points(m: &Model, t: &crate::lang::model::LossTerm, points: f64) -> f64 {
    let Some(add) = t.adaptive.and_then(|r| r.add.map(|a| (a, r.every))) else {
        return 0.0;
    };
    let steps: u64 = (m.phases.iter())
        .map(|ph| match ph.optimiser {
            Optimiser::Adam { steps, .. } => steps,
            _ => 0,
        })
        .sum();
    let redraws = (steps / add.1) as f64 + m.phases.len() as f64;
    redraws * crate::train::phases::sample::scaled(add.0, points) as f64
}

/// The candidates of the terms redrawn by their residual: the largest pool (one buffer
/// serves every term), each candidate's coordinates, integrand, density and cumulative sum;
/// and each such term's own engine, kept through one chunk of candidates (`layer` floats
/// per jet and point, and the tape's slots).
fn adaptive_pools(m: &Model, p: &Program, points: f64, fb: f64, layer: f64) -> f64 {
    use crate::train::phases::adaptive::POOL_CHUNK;
    let (mut largest, mut engines) = (0.0f64, 0.0);
    for (k, t) in m.losses.iter().enumerate() {
        let Some(rad) = t.adaptive else { continue };
        let pool = crate::train::phases::sample::scaled(rad.pool, points) as f64;
        largest = largest.max(pool * (m.coords.len() as f64 * fb + 3.0 * 8.0));
        let term = &p.terms[k];
        let jets: f64 = term.sites.iter().map(|s| s.jets.len() as f64).sum();
        engines += POOL_CHUNK as f64 * (jets * layer + term.tape.instrs.len() as f64) * fb;
    }
    largest + engines
}

/// The memory a run may take: `TALUS_MAX_MEMORY` (bytes, or with a K/M/G/T suffix) if set,
/// else this machine's physical memory (`MemTotal` of /proc/meminfo); `None` where neither
/// is known (then nothing is refused). With where the number came from, for messages.
pub fn memory_limit() -> Option<(f64, String)> {
    if let Ok(v) = std::env::var("TALUS_MAX_MEMORY") {
        return parse_bytes(&v).map(|b| (b, "TALUS_MAX_MEMORY".to_string()));
    }
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some((kib * 1024.0, "this machine's memory".to_string()))
}

/// `2G`, `512M`, `1.5T`, `1000000` (bytes).
pub fn parse_bytes(text: &str) -> Option<f64> {
    let t = text.trim();
    let (num, scale) = match t.char_indices().last()? {
        (i, 'K' | 'k') => (&t[..i], 1024.0),
        (i, 'M' | 'm') => (&t[..i], 1024.0 * 1024.0),
        (i, 'G' | 'g') => (&t[..i], 1024.0 * 1024.0 * 1024.0),
        (i, 'T' | 't') => (&t[..i], 1024.0f64.powi(4)),
        _ => (t, 1.0),
    };
    let v: f64 = num.trim().parse().ok()?;
    (v.is_finite() && v > 0.0).then_some(v * scale)
}

/// An estimate past the limit, in words; `None` when it fits.
pub fn refusal(est: &MemoryEstimate) -> Option<String> {
    let (limit, source) = memory_limit()?;
    (est.total() > limit).then(|| {
        format!(
            "the run would need {}, more than {} ({source}); reduce the points (--points), the network or the grids, or set TALUS_MAX_MEMORY",
            est.describe(),
            bytes_text(limit)
        )
    })
}
