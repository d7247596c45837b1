//! One chunk of points through every layer, forward and adjoint: per layer one GEMM over the
//! chunk's stacked jet rows and the activation's jet rules on the result, with the blocks
//! stored in the layout [`block`] gives (see the module docs of [`super`]).

use super::kernels::{FEW_OUTPUTS, FewOutputsAdjoint, FirstLayer, InputJets, Normalise};
use super::{Mode, Net};
use crate::exec::Float;
use crate::exec::activation;
use crate::exec::bf16::Reuse;
use crate::exec::flush::FlushNegligible;
use crate::exec::jets::JetPlan;
use crate::exec::simd::run_best;
use crate::exec::workspace::LayerBuffers;
use faer::linalg::matmul::matmul;
use faer::prelude::ReborrowMut;
use faer::{Accum, MatMut, MatRef, Par};

impl<F: Float> Net<F> {
    /// x̂ = (x - lo)·scale - 1 for points [p0, p0 + np) of `inputs`, input i at
    /// `xhat[i·np..(i+1)·np]`.
    pub(crate) fn normalise(&self, inputs: &[&[F]], p0: usize, np: usize, xhat: &mut [F]) {
        for (i, x) in inputs.iter().enumerate() {
            run_best(Normalise {
                x: &x[p0..p0 + np],
                lo: self.lo[i],
                scale: self.scale[i],
                out: &mut xhat[i * np..(i + 1) * np],
            });
        }
    }

    /// Forward through every layer for one chunk: the `len` points from `start` of a range
    /// whose normalised inputs are `xhat` (input i at [i·np, (i+1)·np)). Layer h's
    /// activation jets are written to `c.a[h]` at offset K·start·(w + 1), as a (K·len) ×
    /// (w + 1) column-major block whose last column is 1 on the value rows and 0 elsewhere:
    /// the next layer's bias is applied to the value rows only, so with that column its
    /// weight and bias gradients are one GEMM, [W̄ | b̄] += z̄ᵀ·[A | 1]. Its pre-activation jets
    /// go to `c.z[h]` at offset K·start·w when the activation's adjoint needs them, else to
    /// scratch; the output jets, bias included, to `c.o` ((K·len) × n_out, column-major).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn chunk_forward(
        &self,
        plan: &JetPlan,
        xhat: &[F],
        np: usize,
        start: usize,
        len: usize,
        c: ChunkBuffers<'_, F>,
        mode: Mode,
    ) {
        let ChunkBuffers { z, a, zs, o, s } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.layers.len() - 1;
        let act = self.config.activation;
        for h in 0..n_hidden {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let range = block(k, start, len, w);
            let zh = if z[h].is_empty() {
                &mut zs[..rows * w]
            } else {
                &mut z[h][range.clone()]
            };
            if h == 0 {
                if full {
                    run_best(FirstLayer {
                        plan,
                        len,
                        w: &self.params[lay.weight..lay.bias],
                        scale: &self.scale,
                        xhat,
                        np,
                        start,
                        z: zh,
                    });
                }
            } else {
                let ap = &a[h - 1][block(k, start, len, wi + 1)];
                self.gemm_weight(
                    MatMut::from_column_major_slice_mut(zh, rows, w),
                    MatRef::from_column_major_slice(&ap[..rows * wi], rows, wi),
                    h,
                    true,
                );
            }
            let (ah, ones) = a[h][block(k, start, len, w + 1)].split_at_mut(rows * w);
            if full {
                activation::forward_chunk(act, plan, len, self.bias(h), zh, ah, s);
                let (value, tangents) = ones.split_at_mut(len);
                value.fill(<F as Float>::one());
                tangents.fill(<F as Float>::zero());
            }
        }
        let l = n_hidden;
        let (wi, n_out) = (self.layers[l].fan_in, self.layers[l].fan_out);
        let ap = &a[l - 1][block(k, start, len, wi + 1)];
        let oc = &mut o[..rows * n_out];
        self.gemm(
            MatMut::from_column_major_slice_mut(oc, rows, n_out),
            Accum::Replace,
            MatRef::from_column_major_slice(&ap[..rows * wi], rows, wi),
            self.weight(l).transpose(),
        );
        if full {
            for (j, &b) in self.bias(l).iter().enumerate() {
                oc[j * rows..j * rows + len]
                    .iter_mut()
                    .for_each(|v| *v += b);
            }
        }
    }

    /// Adjoint of [`Net::chunk_forward`] for the same chunk: `c.o` holds the output adjoint
    /// ((K·len) × n_out, column-major; components a loss does not read are 0), `c.z`/`c.a`
    /// what forward stored; ADDS the chunk's ∂L/∂parameters to `grad`.
    ///
    /// Adjoint entries below [`negligible`](super::flush::negligible) are set to 0 before they enter a GEMM (the output
    /// adjoint here, each layer's z̄ in [`activation::backward_chunk`]). They arise where a
    /// loss reads a vanishing field (softplus of a very negative output: h ≈ 0 on dry ground,
    /// or everywhere after a collapse) and shrink from layer to layer into subnormals, which
    /// take x86's slow microcode path in every GEMM they touch: a collapsed paper run slowed
    /// from 0.1 s to 1-7 s per step.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn chunk_backward(
        &self,
        plan: &JetPlan,
        xhat: &[F],
        np: usize,
        start: usize,
        len: usize,
        c: AdjointBuffers<'_, F>,
        grad: &mut [F],
        mode: Mode,
    ) {
        let AdjointBuffers { z, a, o, g1, g2, s } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.layers.len() - 1;
        let act = self.config.activation;
        let l = n_hidden;
        let lay = self.layers[l];
        let (wi, n_out) = (lay.fan_in, lay.fan_out);
        if full {
            run_best(FlushNegligible {
                x: &mut o[..rows * n_out],
            });
        }
        let ap = &a[l - 1][block(k, start, len, wi + 1)];
        self.output_backward(ap, &o[..rows * n_out], rows, grad, &mut g1[..rows * wi]);
        let (mut cur, mut other) = (g1, g2);
        for h in (0..n_hidden).rev() {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let range = block(k, start, len, w);
            let g = &mut cur[..rows * w];
            if full {
                activation::backward_chunk(
                    act,
                    plan,
                    len,
                    z[h].get(range.clone()).unwrap_or(&[]),
                    &a[h][block(k, start, len, w + 1)][..rows * w],
                    g,
                    s,
                );
            }
            if h == 0 {
                if full {
                    // [W̄ | b̄] += z̄ᵀ · J, with J the chunk's input jets and a column of
                    // ones for the bias (built in the adjoint buffer no longer needed): one
                    // GEMM instead of a reduction per unit and input.
                    let n_in = self.config.n_in;
                    let jm = &mut other[..rows * (n_in + 1)];
                    run_best(InputJets {
                        plan,
                        len,
                        scale: &self.scale,
                        xhat,
                        np,
                        start,
                        out: &mut *jm,
                    });
                    self.gemm(
                        MatMut::from_column_major_slice_mut(
                            &mut grad[lay.weight..lay.bias + w],
                            w,
                            n_in + 1,
                        ),
                        Accum::Add,
                        MatRef::from_column_major_slice(&*g, rows, w).transpose(),
                        MatRef::from_column_major_slice(&*jm, rows, n_in + 1),
                    );
                }
                break;
            }
            let ap = &a[h - 1][block(k, start, len, wi + 1)];
            let gm = MatRef::from_column_major_slice(&*g, rows, w);
            // [W̄ | b̄] += z̄ᵀ·[A | 1], as for the output layer.
            self.gemm(
                MatMut::from_column_major_slice_mut(&mut grad[lay.weight..lay.bias + w], w, wi + 1),
                Accum::Add,
                gm.transpose(),
                MatRef::from_column_major_slice(ap, rows, wi + 1),
            );
            self.gemm_weight(
                MatMut::from_column_major_slice_mut(&mut other[..rows * wi], rows, wi),
                gm,
                h,
                false,
            );
            std::mem::swap(&mut cur, &mut other);
        }
    }

    /// The output layer's part of [`Net::chunk_backward`]: ADDS `[W̄ | b̄] += ōᵀ·[A | 1]` to
    /// `grad` (the stored activations `ap` carry the ones column; in GEMM-only mode it is never
    /// written, and what this adds is not read) and writes the last hidden layer's adjoint
    /// `ā = ō·W` to `out`.
    fn output_backward(&self, ap: &[F], oc: &[F], rows: usize, grad: &mut [F], out: &mut [F]) {
        let l = self.layers.len() - 1;
        let lay = self.layers[l];
        let (wi, n_out) = (lay.fan_in, lay.fan_out);
        let om = MatRef::from_column_major_slice(oc, rows, n_out);
        let am = MatRef::from_column_major_slice(ap, rows, wi + 1);
        let mut gwm = MatMut::from_column_major_slice_mut(
            &mut grad[lay.weight..lay.bias + n_out],
            n_out,
            wi + 1,
        );
        if n_out <= FEW_OUTPUTS {
            // With few rows: one GEMV per output is faster than faer's GEMM of that shape
            // (measured, 384 rows, 2 × 32: 1.9 µs for the two GEMVs vs 5.5 µs).
            for j in 0..n_out {
                self.gemm(
                    gwm.as_mut().row_mut(j).transpose_mut().as_mat_mut(),
                    Accum::Add,
                    am.transpose(),
                    om.col(j).as_mat(),
                );
            }
            // Ā = ō·W with an inner dimension of a few outputs: a rank-few update, faster
            // as axpys than through faer (1.8 µs per 384-row chunk of the smoke net).
            run_best(FewOutputsAdjoint {
                o: oc,
                w: &self.params[lay.weight..lay.bias],
                n_out,
                out,
            });
        } else {
            self.gemm(gwm, Accum::Add, om.transpose(), am);
            self.gemm(
                MatMut::from_column_major_slice_mut(out, rows, wi),
                Accum::Replace,
                om,
                self.weight(l),
            );
        }
    }
}

/// What [`Net::chunk_forward`] writes: per hidden layer the stored pre-activation jets (empty
/// when not needed) and activation jets, pre-activation scratch, the output chunk, and the
/// activation kernels' scratch.
pub(crate) struct ChunkBuffers<'a, F> {
    pub z: &'a mut [Vec<F>],
    pub a: &'a mut [Vec<F>],
    pub zs: &'a mut [F],
    pub o: &'a mut [F],
    pub s: &'a mut [F],
}

/// What [`Net::chunk_backward`] reads and uses: forward's stored jets, the output adjoint
/// (its negligible entries are zeroed in place), two adjoint buffers and the activation
/// kernels' scratch.
pub(crate) struct AdjointBuffers<'a, F> {
    pub z: &'a [Vec<F>],
    pub a: &'a [Vec<F>],
    pub o: &'a mut [F],
    pub g1: &'a mut [F],
    pub g2: &'a mut [F],
    pub s: &'a mut [F],
}

impl<F> LayerBuffers<F> {
    /// The normalised inputs, and what [`Net::chunk_forward`] writes.
    pub(crate) fn forward_parts(&mut self) -> (&[F], ChunkBuffers<'_, F>) {
        let LayerBuffers {
            xhat,
            z,
            a,
            zs,
            o,
            s,
            ..
        } = self;
        (xhat, ChunkBuffers { z, a, zs, o, s })
    }

    /// The normalised inputs, and what [`Net::chunk_backward`] reads and uses.
    pub(crate) fn adjoint_parts(&mut self) -> (&[F], AdjointBuffers<'_, F>) {
        let LayerBuffers {
            xhat,
            z,
            a,
            o,
            g1,
            g2,
            s,
            ..
        } = self;
        (xhat, AdjointBuffers { z, a, o, g1, g2, s })
    }
}

/// Where a chunk's block of a layer's stored jets lies: `len` points from `start`, K jet
/// components, `cols` columns, stored chunk after chunk ((K·len) × cols column-major each).
fn block(k: usize, start: usize, len: usize, cols: usize) -> std::ops::Range<usize> {
    k * start * cols..k * (start + len) * cols
}

impl<F: Float> Net<F> {
    /// `dst = lhs · rhs` or `dst += lhs · rhs`, sequential: every GEMM of the network runs
    /// on one chunk inside one thread's share of the batch. In a low-precision mode the
    /// products whose sides are all at least a tile (16) run on the bfloat16 tier (AMX tiles or AVX-512 BF16); the thin ones
    /// (a few outputs, a few inputs) stay in the float type, where tiles would be mostly
    /// padding.
    fn gemm(&self, dst: MatMut<'_, F>, accum: Accum, lhs: MatRef<'_, F>, rhs: MatRef<'_, F>) {
        self.gemm_reusing(dst, accum, lhs, rhs, None);
    }

    /// [`Net::gemm`] with layer `l`'s weights (`transposed`: Wᵀ) as `rhs`, which the AMX
    /// path packs once per parameter version and thread rather than once per chunk.
    fn gemm_weight(&self, dst: MatMut<'_, F>, lhs: MatRef<'_, F>, l: usize, transposed: bool) {
        let w = self.weight(l);
        let (rhs, slot) = if transposed {
            (w.transpose(), 2 * l + 1)
        } else {
            (w, 2 * l)
        };
        let reuse = Reuse {
            stamp: self.stamp,
            slot,
        };
        self.gemm_reusing(dst, Accum::Replace, lhs, rhs, Some(reuse));
    }

    fn gemm_reusing(
        &self,
        mut dst: MatMut<'_, F>,
        accum: Accum,
        lhs: MatRef<'_, F>,
        rhs: MatRef<'_, F>,
        reuse: Option<Reuse>,
    ) {
        const TILE_SIDE: usize = 16;
        if let Some(mode) = self.low_precision
            && dst.nrows().min(dst.ncols()).min(lhs.ncols()) >= TILE_SIDE
            && F::low_precision_gemm(dst.rb_mut(), accum, lhs, rhs, mode, reuse)
        {
            return;
        }
        matmul(dst, accum, lhs, rhs, <F as Float>::one(), Par::Seq);
    }
}
