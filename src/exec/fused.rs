//! One fused pass of the network over several batches at once: for every chunk of a few
//! hundred points, forward through all layers, then the caller's loss on that chunk's output
//! jets (which turns them into their adjoint), then backward through all layers.
//!
//! Against [`Net::forward`] + [`Net::backward`] over whole batches this saves two things,
//! both measured on the paper's step: the activations of a chunk never leave the core's L2
//! cache (the batched path writes every layer's jets to memory in forward and reads them
//! back in backward), and all batches of a step (PDE, initial and wall points) share one
//! parallel region, so the threads meet once per step instead of twice per batch.
//!
//! A pointwise loss is a sum over points, so a chunk's output adjoint depends only on that
//! chunk, once the normalisation (1 / number of points) is known. That number is known only
//! after every chunk, so each batch keeps its own gradient accumulator and the caller scales
//! them at the end ([`FusedPass::add_gradient`]). Terms that couple points (an integral over
//! a grid) cannot be fused and run through the batched path.
//!
//! Threads: thread t takes points [t·n/T, (t+1)·n/T) of every batch, so the work is balanced
//! and the result is deterministic for a given thread count and chunk size. The threads are
//! the process's [`Team`](super::team::Team) (the caller and T − 1 spinning helpers, shared
//! with the batched path), not rayon's pool: see [`super::team`] for what a rayon region cost
//! per pass.

use super::Float;
use super::jets::JetPlan;
use super::net::{Mode, Net};
use super::team::with_team;
use super::workspace::{LayerBuffers, LayerSizes, chunks};
use crate::compile::JetSet;
use faer::Par;

/// Default number of stacked rows (points × jet components) per chunk of a fused pass: all
/// of a chunk's stored activations (rows × widest layer × hidden layers) must stay in L2
/// (384 rows of the paper's 6 × 128 net: 1.2 MB). Measured on the paper's step: 256, 384, 512
/// and 768 rows gave 97, 94, 95 and 100 ms.
pub const FUSED_CHUNK_ROWS: usize = 384;

/// One batch of a fused pass: its points (one column of physical coordinates per network
/// input, all of one length) and the jets its loss reads.
#[derive(Clone, Debug)]
pub struct FusedBatch<'a, F> {
    /// Input columns.
    pub inputs: Vec<&'a [F]>,
    /// Jet components the loss reads (value first).
    pub jets: &'a JetSet,
}

/// One chunk handed to the caller's loss.
#[derive(Debug)]
pub struct Chunk<'a, F> {
    /// Index of the batch in the slice given to [`FusedPass::run`].
    pub batch: usize,
    /// First point of the chunk (index into the batch) and number of points.
    pub start: usize,
    /// Number of points.
    pub len: usize,
    /// Propagated jet components (≥ the requested ones; the extra ones come last).
    pub comps: usize,
    /// The chunk's output jets, column-major (comps·len) × n_out: output j's component k at
    /// `[j·comps·len + k·len, … + len)`, in the order of the batch's jet set. The loss
    /// overwrites it with their adjoint (every entry, 0 where it reads nothing).
    pub out: &'a mut [F],
}

/// Buffers and threads of fused passes; reused between steps, so a training loop allocates
/// nothing here after its first step.
#[derive(Debug)]
pub struct FusedPass<F: Float> {
    par: Par,
    chunk_rows: usize,
    plans: Vec<(JetSet, JetPlan)>,
    threads: Vec<ThreadBuffers<F>>,
}

/// One thread's buffers, sized for one chunk, and its gradient per batch.
#[derive(Debug, Default)]
struct ThreadBuffers<F> {
    bufs: LayerBuffers<F>,
    grads: Vec<Vec<F>>,
}

impl<F: Float> FusedPass<F> {
    /// Fused passes on as many threads as `par` names (`Par::Seq`: the caller alone;
    /// `Par::rayon(n)`: n threads of the process's team), in chunks of
    /// [`FUSED_CHUNK_ROWS`] stacked rows.
    pub fn new(par: Par) -> Self {
        FusedPass {
            par,
            chunk_rows: FUSED_CHUNK_ROWS,
            plans: vec![],
            threads: vec![],
        }
    }

    /// Sets the chunk size in stacked rows (points × propagated jet components).
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.chunk_rows = rows.max(1);
        self
    }

    /// Number of threads a pass runs on: the caller gives [`FusedPass::run`] one loss state
    /// per thread.
    pub fn threads(&self) -> usize {
        self.par.degree().max(1)
    }

    /// Points per chunk for `comps` propagated components.
    fn chunk_points(&self, comps: usize) -> usize {
        (self.chunk_rows / comps).max(1)
    }

    /// Jet plans of `batches` (cached), sized buffers, zeroed gradients.
    fn prepare(&mut self, net: &Net<F>, batches: &[FusedBatch<'_, F>]) {
        if self.plans.len() != batches.len()
            || self
                .plans
                .iter()
                .zip(batches)
                .any(|((j, _), b)| j != b.jets)
        {
            self.plans = batches
                .iter()
                .map(|b| (b.jets.clone(), JetPlan::new(b.jets)))
                .collect();
        }
        // The largest chunk of any batch, in points and in stacked rows: a thread keeps one
        // chunk through the layers.
        let (mut points, mut rows) = (0, 0);
        for (_, p) in &self.plans {
            let cp = self.chunk_points(p.len());
            points = points.max(cp);
            rows = rows.max(cp * p.len());
        }
        let sz = LayerSizes {
            points,
            rows,
            chunk_points: points,
            chunk_rows: rows,
            store_z: net.config().activation.needs_z(),
        };
        let threads = self.threads();
        self.threads.resize_with(threads, ThreadBuffers::default);
        for t in &mut self.threads {
            t.bufs.size(sz, net.config());
            t.grads.resize_with(batches.len(), Vec::new);
            for g in &mut t.grads {
                g.clear();
                g.resize(net.n_params(), <F as Float>::zero());
            }
        }
    }

    /// Runs every batch through the network chunk by chunk. For each chunk, `loss` gets the
    /// thread's state (`states[t]`, one per [`FusedPass::threads`]) and the chunk's output
    /// jets; if it returns true, the adjoint it left in [`Chunk::out`] is taken back through
    /// the network into the batch's gradient (collect it with [`FusedPass::add_gradient`]).
    ///
    /// Panics if `states` has fewer entries than there are threads, or a batch's columns
    /// do not match the network (the loss layer builds both).
    pub fn run<S: Send>(
        &mut self,
        net: &Net<F>,
        batches: &[FusedBatch<'_, F>],
        states: &mut [S],
        loss: impl Fn(&mut S, Chunk<'_, F>) -> bool + Sync,
    ) {
        self.run_mode(net, batches, Some((states, &loss)), Mode::Full);
    }

    /// The GEMMs alone of [`FusedPass::run`] on the same batches, exactly as it runs them
    /// (the floor of a fused step); the gradients it leaves are meaningless.
    pub fn run_gemm_only(&mut self, net: &Net<F>, batches: &[FusedBatch<'_, F>]) {
        type NoLoss<F> = fn(&mut (), Chunk<'_, F>) -> bool;
        self.run_mode::<(), NoLoss<F>>(net, batches, None, Mode::GemmOnly);
    }

    fn run_mode<S: Send, L: Fn(&mut S, Chunk<'_, F>) -> bool + Sync>(
        &mut self,
        net: &Net<F>,
        batches: &[FusedBatch<'_, F>],
        states: Option<(&mut [S], &L)>,
        mode: Mode,
    ) {
        let n_in = net.config().n_in;
        for b in batches {
            assert_eq!(b.inputs.len(), n_in, "one input column per network input");
            let n = b.inputs.first().map_or(0, |c| c.len());
            assert!(
                b.inputs.iter().all(|c| c.len() == n),
                "input columns differ"
            );
        }
        self.prepare(net, batches);
        let n_threads = self.threads.len();
        let chunk_points: Vec<usize> = (self.plans.iter())
            .map(|(_, p)| self.chunk_points(p.len()))
            .collect();
        let plans = &self.plans;
        let work = |t: usize, tb: &mut ThreadBuffers<F>, mut state: Option<(&mut S, &L)>| {
            for (bi, batch) in batches.iter().enumerate() {
                let plan = &plans[bi].1;
                let n = batch.inputs.first().map_or(0, |c| c.len());
                let (p0, p1) = (t * n / n_threads, (t + 1) * n / n_threads);
                for (start, len) in chunks(p1 - p0, chunk_points[bi]) {
                    let start = p0 + start;
                    let ThreadBuffers { bufs, grads } = &mut *tb;
                    if mode == Mode::Full {
                        net.normalise(&batch.inputs, start, len, &mut bufs.xhat[..n_in * len]);
                    }
                    let (xhat, c) = bufs.forward_parts();
                    net.chunk_forward(plan, xhat, len, 0, len, c, mode);
                    let backprop = match state.as_mut() {
                        Some((st, loss)) => {
                            let rows = plan.len() * len * net.config().n_out;
                            loss(
                                st,
                                Chunk {
                                    batch: bi,
                                    start,
                                    len,
                                    comps: plan.len(),
                                    out: &mut bufs.o[..rows],
                                },
                            )
                        }
                        None => true,
                    };
                    if backprop {
                        let (xhat, c) = bufs.adjoint_parts();
                        net.chunk_backward(plan, xhat, len, 0, len, c, &mut grads[bi], mode);
                    }
                }
            }
        };
        let threads = &mut self.threads;
        with_team(n_threads, |team| match states {
            Some((states, loss)) => {
                assert!(states.len() >= n_threads, "one loss state per thread");
                team.run_with(threads, states, |t, tb, st| work(t, tb, Some((st, loss))));
            }
            None => team.run_each(threads, |t, tb| work(t, tb, None)),
        });
    }

    /// After [`FusedPass::run`], ADDS Σ_b `scales[b]` · (gradient of batch b) to `grad`.
    pub fn add_gradient(&self, scales: &[F], grad: &mut [F]) {
        for (b, &sc) in scales.iter().enumerate() {
            if sc == <F as Float>::zero() {
                continue;
            }
            for t in &self.threads {
                for (g, &v) in grad.iter_mut().zip(&t.grads[b]) {
                    *g += sc * v;
                }
            }
        }
    }
}
