//! The buffers one forward pass of the network stores for its backward pass, kept between
//! training steps so the hot loop does not allocate.
//!
//! The batch is split into one contiguous range of points per thread, and each thread's range
//! into chunks of a few hundred points. A thread owns everything about its points (normalised
//! inputs, every layer's pre-activation and activation jets, its share of the output, its own
//! gradient accumulator, and chunk-sized scratch), so the threads share nothing mutable and
//! each chunk's GEMM output is still in cache when its activation loop runs. Within a thread
//! buffer, the chunk starting at point `s` with `len` points of a layer with `w` units is the
//! column-major (K·len) × w matrix at offset K·s·w (K = propagated jet components).

use super::Float;
use super::jets::JetPlan;
use crate::compile::{Connections, Features, JetSet, NetConfig};
use faer::{MatRef, Par};

/// Default number of stacked rows (points × jet components) per chunk; see
/// [`Workspace::with_chunk_rows`].
pub const DEFAULT_CHUNK_ROWS: usize = 768;

/// Reusable buffers for [`Net::forward`](super::Net::forward) /
/// [`Net::backward`](super::Net::backward), and the threads to run them on.
///
/// Sized on first use for a batch size, jet set and network shape; later calls with the same
/// sizes allocate nothing. Holds one batch: use one workspace per batch kind (e.g. PDE points
/// and initial-condition points).
#[derive(Debug)]
pub struct Workspace<F: Float> {
    pub(crate) par: Par,
    pub(crate) chunk_rows: usize,
    pub(crate) shape: Option<Shape>,
    pub(crate) plan: Option<JetPlan>,
    pub(crate) jets: Option<JetSet>,
    pub(crate) threads: Vec<ThreadState<F>>,
    /// (K_requested·N) × n_out, column-major.
    pub(crate) out: Vec<F>,
    /// A forward pass has filled the buffers (backward may run).
    pub(crate) ready: bool,
}

/// What the buffers are sized for, apart from the layer sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Sizes {
    pub n: usize,
    pub comps: usize,
    pub requested: usize,
    pub n_params: usize,
    pub threads: usize,
    pub chunk: usize,
    /// Pre-activation jets are stored for the adjoint (else they live in chunk scratch).
    pub store_z: bool,
}

/// What the buffers are sized for.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Shape {
    pub sizes: Sizes,
    /// The network's configuration.
    pub config: NetConfig,
}

/// One thread's points and buffers.
#[derive(Debug, Default)]
pub(crate) struct ThreadState<F> {
    /// First point (global index) and number of points.
    pub p0: usize,
    pub np: usize,
    /// Its layers' jets for all `np` points (kept for the adjoint), and chunk scratch.
    pub bufs: LayerBuffers<F>,
    /// This thread's share of the output: output o, component k at [(o·K_req + k)·np, …+np).
    pub out: Vec<F>,
    /// Gradient accumulator (n_params).
    pub grad: Vec<F>,
}

/// What one thread takes through the layers, in both passes: the batched path keeps a whole
/// range of points in it (every layer's jets, for the adjoint), the fused pass one chunk.
#[derive(Debug, Default)]
pub(crate) struct LayerBuffers<F> {
    /// Normalised inputs, input i at [i·points, (i+1)·points).
    pub xhat: Vec<F>,
    /// Per hidden layer: pre-activation jets (bias included; empty unless the activation's
    /// adjoint needs them) and activation jets.
    pub z: Vec<Vec<F>>,
    pub a: Vec<Vec<F>>,
    /// Per hidden layer, with connections other than plain: the layer's output jets (its
    /// activation's are in `a`). Empty otherwise.
    pub r: Vec<Vec<F>>,
    /// The Fourier features' jets (K·points × (2·count + 1), the last column the bias's
    /// ones), empty without features.
    pub e: Vec<F>,
    /// The encoders U and V of modified connections: pre-activation jets (as `z`),
    /// activation jets, and D = U - V. Empty otherwise.
    pub enc_z: Vec<Vec<F>>,
    pub enc_a: Vec<Vec<F>>,
    pub d: Vec<F>,
    /// Chunk scratch: pre-activation jets when not stored (and the features'), two adjoint
    /// buffers (each K·chunk × widest layer), the input jets (K·chunk × (n_in + 1)), the
    /// encoders' adjoints (K·chunk × width each, modified connections only), the output
    /// chunk (K·chunk × n_out), and activation derivatives (3·chunk).
    pub zs: Vec<F>,
    pub g1: Vec<F>,
    pub g2: Vec<F>,
    pub jm: Vec<F>,
    pub ubar: Vec<F>,
    pub vbar: Vec<F>,
    pub o: Vec<F>,
    pub s: Vec<F>,
}

/// How much a [`LayerBuffers`] holds: `points` points (`rows` stacked jet rows) kept
/// through the layers, and scratch for chunks of at most `chunk_points` (`chunk_rows`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LayerSizes {
    pub points: usize,
    pub rows: usize,
    pub chunk_points: usize,
    pub chunk_rows: usize,
    pub store_z: bool,
}

impl<F: Float> LayerBuffers<F> {
    /// Sizes every buffer for `sz` and the network `config`, reusing capacity.
    pub(crate) fn size(&mut self, sz: LayerSizes, config: &NetConfig) {
        let zero = <F as Float>::zero();
        let (n_in, n_out, hidden) = (config.n_in, config.n_out, &config.hidden);
        let widest = hidden.iter().copied().max().unwrap_or(0);
        let (rows, chunk_rows) = (sz.rows, sz.chunk_rows);
        let stored = |cols: usize| if sz.store_z { rows * cols } else { 0 };
        self.xhat.resize(n_in * sz.points, zero);
        self.z.resize_with(hidden.len(), Vec::new);
        self.a.resize_with(hidden.len(), Vec::new);
        let joined = config.connections != Connections::Plain;
        self.r
            .resize_with(if joined { hidden.len() } else { 0 }, Vec::new);
        for (h, &w) in hidden.iter().enumerate() {
            self.z[h].resize(stored(w), zero);
            // One more column than units: see `Net::chunk_forward`.
            self.a[h].resize(rows * (w + 1), zero);
            if joined {
                self.r[h].resize(rows * (w + 1), zero);
            }
        }
        let features = match config.features {
            Features::Plain => 0,
            Features::Fourier { count, .. } => 2 * count,
        };
        self.e.resize(
            if features > 0 {
                rows * (features + 1)
            } else {
                0
            },
            zero,
        );
        let n_enc = config.n_encoders();
        let width = if n_enc > 0 { hidden[0] } else { 0 };
        self.enc_z.resize_with(n_enc, Vec::new);
        self.enc_a.resize_with(n_enc, Vec::new);
        for e in 0..n_enc {
            self.enc_z[e].resize(stored(width), zero);
            self.enc_a[e].resize(rows * width, zero);
        }
        self.d.resize(rows * width, zero);
        let scratch = if sz.store_z { 0 } else { widest };
        self.zs.resize(chunk_rows * scratch.max(features), zero);
        self.g1.resize(chunk_rows * widest, zero);
        self.g2.resize(chunk_rows * widest, zero);
        self.jm.resize(chunk_rows * (n_in + 1), zero);
        self.ubar.resize(chunk_rows * width, zero);
        self.vbar.resize(chunk_rows * width, zero);
        self.o.resize(chunk_rows * n_out, zero);
        self.s.resize(3 * sz.chunk_points, zero);
    }
}

impl<F: Float> Workspace<F> {
    /// An empty workspace that runs on `par` (faer's `Par::Seq` or `Par::rayon(n)`: the batch
    /// is split over that many threads of the process's team, `exec::team`).
    pub fn new(par: Par) -> Self {
        Workspace {
            par,
            chunk_rows: DEFAULT_CHUNK_ROWS,
            shape: None,
            plan: None,
            jets: None,
            threads: Vec::new(),
            out: Vec::new(),
            ready: false,
        }
    }

    /// Sets the chunk size in stacked rows (points × jet components). Chunks should fit in
    /// L2 cache together with a layer's weights; a few hundred to a thousand rows is right
    /// for 128-wide layers.
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.chunk_rows = rows.max(1);
        self.shape = None;
        self
    }

    /// The threading the workspace runs on.
    pub fn par(&self) -> Par {
        self.par
    }

    /// Number of points of the last forward pass.
    pub fn n_points(&self) -> usize {
        self.shape.as_ref().map_or(0, |s| s.sizes.n)
    }

    /// The jet set of the last forward pass.
    pub fn jets(&self) -> Option<&JetSet> {
        self.jets.as_ref()
    }

    /// The output of the last forward pass: (K·N) × n_out, column-major; output j's jet
    /// component k (in jet-set order) is rows [k·N, (k+1)·N) of column j.
    pub fn output(&self) -> MatRef<'_, F> {
        let (rows, cols) = match &self.shape {
            Some(s) => (s.sizes.requested * s.sizes.n, s.config.n_out),
            None => (0, 0),
        };
        MatRef::from_column_major_slice(&self.out[..rows * cols], rows, cols)
    }

    /// Output `j`'s jet component `k` from the last forward pass: N contiguous values.
    pub fn output_jet(&self, j: usize, k: usize) -> &[F] {
        let s = self.shape.as_ref().expect("forward has run");
        let (n, rows) = (s.sizes.n, s.sizes.requested * s.sizes.n);
        &self.out[j * rows + k * n..j * rows + (k + 1) * n]
    }

    /// Sizes every buffer for `sizes` and the network `config`, reusing capacity; does
    /// nothing (and allocates nothing) if already sized so.
    pub(crate) fn prepare(&mut self, sizes: Sizes, config: &NetConfig) {
        self.ready = false;
        if self
            .shape
            .as_ref()
            .is_some_and(|s| s.sizes == sizes && s.config == *config)
        {
            return;
        }
        let Sizes {
            n,
            comps,
            requested,
            n_params,
            threads,
            chunk,
            store_z,
        } = sizes;
        let n_out = config.n_out;
        self.threads.resize_with(threads, ThreadState::default);
        for (t, ts) in self.threads.iter_mut().enumerate() {
            ts.p0 = t * n / threads;
            ts.np = (t + 1) * n / threads - ts.p0;
            let sz = LayerSizes {
                points: ts.np,
                rows: comps * ts.np,
                chunk_points: chunk,
                chunk_rows: comps * chunk,
                store_z,
            };
            ts.bufs.size(sz, config);
            ts.out
                .resize(requested * ts.np * n_out, <F as Float>::zero());
            ts.grad.resize(n_params, <F as Float>::zero());
        }
        self.out.resize(requested * n * n_out, <F as Float>::zero());
        self.shape = Some(Shape {
            sizes,
            config: config.clone(),
        });
    }
}

/// The chunks of a thread's `np` points: (first point within the thread, number of points).
/// They end early once a stop is [`requested`](crate::interrupt::requested): what the pass
/// then returns is partial, and its caller must drop it (the trainer does).
pub(crate) fn chunks(np: usize, chunk: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..np)
        .step_by(chunk.max(1))
        .map(move |s| (s, chunk.min(np - s)))
        .take_while(|_| crate::interrupt::requested().is_none())
}
