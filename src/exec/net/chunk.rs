//! One chunk of points through every layer, forward and adjoint: per layer one GEMM over the
//! chunk's stacked jet rows and the activation's jet rules on the result, with the blocks
//! stored in the layout [`block`] gives (see the module docs of [`super`]).

use super::gate::{AddInto, Difference, GateBackward, GateForward};
use super::kernels::{FEW_OUTPUTS, FewOutputsAdjoint, FirstLayer, InputJets, Normalise};
use super::{Mode, Net};
use crate::compile::{Activation, Connections};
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
    /// weight and bias gradients are one GEMM, [W̄ | b̄] += z̄ᵀ·[A | 1]. With connections
    /// other than plain, the layer's output goes to `c.r[h]` in the same layout (and the
    /// next layer reads it there). Its pre-activation jets go to `c.z[h]` at offset
    /// K·start·w when the activation's adjoint needs them, else to scratch; the output jets,
    /// bias included, to `c.o` ((K·len) × n_out, column-major). Fourier features and the
    /// encoders are stored the same way, in `c.e` and `c.enc_*`.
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
        let ChunkBuffers {
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            zs,
            o,
            s,
        } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.config.hidden.len();
        let act = self.config.activation;
        let input = Input {
            plan,
            xhat,
            np,
            start,
            len,
        };
        self.features_forward(&input, e, zs, s, full);
        let e = &*e;
        for enc in 0..enc_a.len() {
            let w = self.config.hidden[0];
            let zh = stored_or_scratch(&mut enc_z[enc], zs, block(k, start, len, w), rows * w);
            self.input_layer(self.encoder(enc), &input, e, zh, full);
            let ah = &mut enc_a[enc][block(k, start, len, w)];
            if full {
                activation::forward_chunk(act, plan, len, self.bias(self.encoder(enc)), zh, ah, s);
            }
        }
        if full && !enc_a.is_empty() {
            let w = self.config.hidden[0];
            let range = block(k, start, len, w);
            run_best(Difference {
                u: &enc_a[0][range.clone()],
                v: &enc_a[1][range.clone()],
                d: &mut d[range],
            });
        }
        for h in 0..n_hidden {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let zh = stored_or_scratch(&mut z[h], zs, block(k, start, len, w), rows * w);
            if h == 0 {
                self.input_layer(0, &input, e, zh, full);
            } else {
                let ap = &layer_output(a, r, h - 1)[block(k, start, len, wi + 1)];
                self.gemm_weight(
                    MatMut::from_column_major_slice_mut(zh, rows, w),
                    MatRef::from_column_major_slice(&ap[..rows * wi], rows, wi),
                    h,
                    Accum::Replace,
                    true,
                );
            }
            let (ah, ones) = a[h][block(k, start, len, w + 1)].split_at_mut(rows * w);
            if full {
                activation::forward_chunk(act, plan, len, self.bias(h), zh, ah, s);
                set_ones(ones, len);
                let joins = Joins { a, r, enc_a, d };
                self.join_forward(joins, plan, h, start, len);
            }
        }
        let l = n_hidden;
        let (wi, n_out) = (self.layers[l].fan_in, self.layers[l].fan_out);
        let ap = &layer_output(a, r, l - 1)[block(k, start, len, wi + 1)];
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

    /// The Fourier features' jets of one chunk, [sin(B x̂), cos(B x̂)] with the ones column,
    /// into their block of `e` (nothing without features): B x̂ is a fixed first layer (its
    /// jets are constant like any first layer's), written twice, and the cosines are sines
    /// shifted by π/2.
    fn features_forward(
        &self,
        input: &Input<'_, F>,
        e: &mut [F],
        zs: &mut [F],
        s: &mut [F],
        full: bool,
    ) {
        let (Some((_, phase)), Some(b), true) = (&self.fourier, self.fourier_matrix(), full) else {
            return;
        };
        let Input {
            plan, len, start, ..
        } = *input;
        let (k, m2) = (plan.len(), phase.len());
        let rows = k * len;
        let zf = &mut zs[..rows * m2];
        for half in zf.chunks_exact_mut(rows * m2 / 2) {
            run_best(FirstLayer {
                plan,
                len,
                w: b,
                scale: &self.scale,
                xhat: input.xhat,
                np: input.np,
                start,
                z: half,
            });
        }
        let eb = &mut e[block(k, start, len, m2 + 1)];
        let (features, ones) = eb.split_at_mut(rows * m2);
        activation::forward_chunk(Activation::Sin, plan, len, phase, zf, features, s);
        set_ones(ones, len);
    }

    /// Pre-activation jets (bias not yet added) of layer `l`, which reads the network's input:
    /// the first hidden layer or an encoder. Elementwise on the coordinates, or a GEMM on the
    /// Fourier features' block of `e`.
    fn input_layer(&self, l: usize, input: &Input<'_, F>, e: &[F], zh: &mut [F], full: bool) {
        let lay = self.layers[l];
        let Input {
            plan, len, start, ..
        } = *input;
        let (k, w) = (plan.len(), lay.fan_out);
        let rows = k * len;
        if self.fourier.is_some() {
            let m2 = lay.fan_in;
            let eb = &e[block(k, start, len, m2 + 1)];
            self.gemm_weight(
                MatMut::from_column_major_slice_mut(&mut zh[..rows * w], rows, w),
                MatRef::from_column_major_slice(&eb[..rows * m2], rows, m2),
                l,
                Accum::Replace,
                true,
            );
        } else if full {
            run_best(FirstLayer {
                plan,
                len,
                w: &self.params[lay.weight..lay.bias],
                scale: &self.scale,
                xhat: input.xhat,
                np: input.np,
                start,
                z: &mut zh[..rows * w],
            });
        }
    }

    /// Hidden layer `h`'s output from its activation jets (in `j.a[h]`), for connections
    /// other than plain: into `j.r[h]`, with the ones column.
    fn join_forward(&self, j: Joins<'_, F>, plan: &JetPlan, h: usize, start: usize, len: usize) {
        let Joins { a, r, enc_a, d } = j;
        if r.is_empty() {
            return;
        }
        let (k, w) = (plan.len(), self.config.hidden[h]);
        let rows = k * len;
        let range = block(k, start, len, w + 1);
        let (before, after) = r.split_at_mut(h);
        let (rh, ones) = after[0][range.clone()].split_at_mut(rows * w);
        let s = &a[h][range.clone()][..rows * w];
        match self.config.connections {
            Connections::Residual if h > 0 => run_best(AddInto {
                a: s,
                prev: &before[h - 1][range][..rows * w],
                out: rh,
            }),
            Connections::Residual => rh.copy_from_slice(s),
            _ => {
                let er = block(k, start, len, w);
                run_best(GateForward {
                    plan,
                    len,
                    s,
                    v: &enc_a[1][er.clone()],
                    d: &d[er],
                    out: rh,
                });
            }
        }
        set_ones(ones, len);
    }

    /// Adjoint of [`Net::chunk_forward`] for the same chunk: `c.o` holds the output adjoint
    /// ((K·len) × n_out, column-major; components a loss does not read are 0), `c.z`/`c.a`
    /// (and the connections' and features' blocks) what forward stored; ADDS the chunk's
    /// ∂L/∂parameters to `grad` (the Fourier matrix's entries get nothing: it is fixed).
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
        let AdjointBuffers {
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            o,
            g1,
            g2,
            jm,
            ubar,
            vbar,
            s,
        } = c;
        let full = mode == Mode::Full;
        let k = plan.len();
        let rows = k * len;
        let n_hidden = self.config.hidden.len();
        let act = self.config.activation;
        let residual = self.config.connections == Connections::Residual;
        let l = n_hidden;
        let lay = self.layers[l];
        let (wi, n_out) = (lay.fan_in, lay.fan_out);
        if full {
            run_best(FlushNegligible {
                x: &mut o[..rows * n_out],
            });
        }
        let ap = &layer_output(a, r, l - 1)[block(k, start, len, wi + 1)];
        self.output_backward(ap, &o[..rows * n_out], rows, grad, &mut g1[..rows * wi]);
        let gated = !enc_a.is_empty();
        if gated {
            ubar[..rows * wi].fill(<F as Float>::zero());
            vbar[..rows * wi].fill(<F as Float>::zero());
        }
        let input = Input {
            plan,
            xhat,
            np,
            start,
            len,
        };
        let jets = self.input_jets(&input, e, jm, full);
        let (mut cur, mut other) = (g1, g2);
        for h in (0..n_hidden).rev() {
            let lay = self.layers[h];
            let (wi, w) = (lay.fan_in, lay.fan_out);
            let range = block(k, start, len, w);
            if full && residual && h > 0 {
                // a_h = s_h + a_{h-1}: a_{h-1} gets ā_h too, added to z̄ W below.
                other[..rows * w].copy_from_slice(&cur[..rows * w]);
            }
            if gated {
                if full {
                    run_best(GateBackward {
                        plan,
                        len,
                        g: &cur[..rows * w],
                        s: &a[h][block(k, start, len, w + 1)][..rows * w],
                        d: &d[range.clone()],
                        sbar: &mut other[..rows * w],
                        ubar: &mut ubar[..rows * w],
                        vbar: &mut vbar[..rows * w],
                    });
                }
                std::mem::swap(&mut cur, &mut other);
            }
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
                self.input_gradient(0, jets, g, rows, grad, full);
                break;
            }
            let ap = &layer_output(a, r, h - 1)[block(k, start, len, wi + 1)];
            let gm = MatRef::from_column_major_slice(&*g, rows, w);
            // [W̄ | b̄] += z̄ᵀ·[A | 1], as for the output layer.
            self.gemm(
                MatMut::from_column_major_slice_mut(&mut grad[lay.weight..lay.bias + w], w, wi + 1),
                Accum::Add,
                gm.transpose(),
                MatRef::from_column_major_slice(ap, rows, wi + 1),
            );
            let accum = if full && residual {
                Accum::Add
            } else {
                Accum::Replace
            };
            self.gemm_weight(
                MatMut::from_column_major_slice_mut(&mut other[..rows * wi], rows, wi),
                gm,
                h,
                accum,
                false,
            );
            std::mem::swap(&mut cur, &mut other);
        }
        if gated {
            let encoders = Encoders {
                z: enc_z,
                a: enc_a,
                ubar,
                vbar,
            };
            self.encoders_backward(encoders, &input, jets, grad, s, full);
        }
    }

    /// The encoders' part of [`Net::chunk_backward`] (modified connections): from the
    /// adjoints Ū and V̄ the gates gathered, their activations' adjoints and ADDS their
    /// weights' gradients to `grad`.
    fn encoders_backward(
        &self,
        e: Encoders<'_, F>,
        input: &Input<'_, F>,
        jets: &[F],
        grad: &mut [F],
        s: &mut [F],
        full: bool,
    ) {
        let Input {
            plan, start, len, ..
        } = *input;
        let w = self.config.hidden[0];
        let rows = plan.len() * len;
        let range = block(plan.len(), start, len, w);
        for (enc, g) in [e.ubar, e.vbar].into_iter().enumerate() {
            let g = &mut g[..rows * w];
            if full {
                let zr = e.z[enc].get(range.clone()).unwrap_or(&[]);
                let act = self.config.activation;
                activation::backward_chunk(act, plan, len, zr, &e.a[enc][range.clone()], g, s);
            }
            self.input_gradient(self.encoder(enc), jets, g, rows, grad, full);
        }
    }

    /// The jets of what the first layer and the encoders read, with the ones column, as a
    /// (K·len) × (inputs + 1) column-major matrix: the features' stored block, or the
    /// coordinates' (constant) jets built in `jm`. Not built in GEMM-only mode.
    fn input_jets<'b>(
        &self,
        input: &Input<'_, F>,
        e: &'b [F],
        jm: &'b mut [F],
        full: bool,
    ) -> &'b [F] {
        let Input {
            plan, len, start, ..
        } = *input;
        let k = plan.len();
        if self.fourier.is_some() {
            return &e[block(k, start, len, self.config.embedded() + 1)];
        }
        let n_in = self.config.n_in;
        let jm = &mut jm[..k * len * (n_in + 1)];
        if full {
            run_best(InputJets {
                plan,
                len,
                scale: &self.scale,
                xhat: input.xhat,
                np: input.np,
                start,
                out: &mut *jm,
            });
        }
        jm
    }

    /// [W̄ | b̄] += z̄ᵀ·J for layer `l`, which reads the network's input, whose jets `jets`
    /// carry the ones column: one GEMM instead of a reduction per unit and input. Raw
    /// coordinates are a GEMM only in full mode (elsewhere they are elementwise).
    fn input_gradient(
        &self,
        l: usize,
        jets: &[F],
        g: &[F],
        rows: usize,
        grad: &mut [F],
        full: bool,
    ) {
        let lay = self.layers[l];
        let (n, w) = (lay.fan_in, lay.fan_out);
        if !full && self.fourier.is_none() {
            return;
        }
        self.gemm(
            MatMut::from_column_major_slice_mut(&mut grad[lay.weight..lay.bias + w], w, n + 1),
            Accum::Add,
            MatRef::from_column_major_slice(g, rows, w).transpose(),
            MatRef::from_column_major_slice(jets, rows, n + 1),
        );
    }

    /// The output layer's part of [`Net::chunk_backward`]: ADDS `[W̄ | b̄] += ōᵀ·[A | 1]` to
    /// `grad` (the stored activations `ap` carry the ones column; in GEMM-only mode it is never
    /// written, and what this adds is not read) and writes the last hidden layer's adjoint
    /// `ā = ō·W` to `out`.
    fn output_backward(&self, ap: &[F], oc: &[F], rows: usize, grad: &mut [F], out: &mut [F]) {
        let l = self.config.hidden.len();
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
/// when not needed), activation jets and (connections other than plain) output jets; the
/// Fourier features' and the encoders' jets; pre-activation scratch, the output chunk, and the
/// activation kernels' scratch.
pub(crate) struct ChunkBuffers<'a, F> {
    pub z: &'a mut [Vec<F>],
    pub a: &'a mut [Vec<F>],
    pub r: &'a mut [Vec<F>],
    pub e: &'a mut [F],
    pub enc_z: &'a mut [Vec<F>],
    pub enc_a: &'a mut [Vec<F>],
    pub d: &'a mut [F],
    pub zs: &'a mut [F],
    pub o: &'a mut [F],
    pub s: &'a mut [F],
}

/// What [`Net::chunk_backward`] reads and uses: forward's stored jets, the output adjoint
/// (its negligible entries are zeroed in place), two adjoint buffers, the input jets' and the
/// encoders' adjoints' scratch, and the activation kernels' scratch.
pub(crate) struct AdjointBuffers<'a, F> {
    pub z: &'a [Vec<F>],
    pub a: &'a [Vec<F>],
    pub r: &'a [Vec<F>],
    pub e: &'a [F],
    pub enc_z: &'a [Vec<F>],
    pub enc_a: &'a [Vec<F>],
    pub d: &'a [F],
    pub o: &'a mut [F],
    pub g1: &'a mut [F],
    pub g2: &'a mut [F],
    pub jm: &'a mut [F],
    pub ubar: &'a mut [F],
    pub vbar: &'a mut [F],
    pub s: &'a mut [F],
}

/// A chunk's place in its range of points, with the range's normalised inputs.
struct Input<'a, F> {
    plan: &'a JetPlan,
    xhat: &'a [F],
    np: usize,
    start: usize,
    len: usize,
}

/// What [`Net::encoders_backward`] reads and uses: the encoders' stored jets and the
/// adjoints the gates gathered for them.
struct Encoders<'a, F> {
    z: &'a [Vec<F>],
    a: &'a [Vec<F>],
    ubar: &'a mut [F],
    vbar: &'a mut [F],
}

/// What [`Net::join_forward`] reads and writes.
struct Joins<'a, F> {
    a: &'a [Vec<F>],
    r: &'a mut [Vec<F>],
    enc_a: &'a [Vec<F>],
    d: &'a [F],
}

impl<F> LayerBuffers<F> {
    /// The normalised inputs, and what [`Net::chunk_forward`] writes.
    pub(crate) fn forward_parts(&mut self) -> (&[F], ChunkBuffers<'_, F>) {
        let LayerBuffers {
            xhat,
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            zs,
            o,
            s,
            ..
        } = self;
        let c = ChunkBuffers {
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            zs,
            o,
            s,
        };
        (xhat, c)
    }

    /// The normalised inputs, and what [`Net::chunk_backward`] reads and uses.
    pub(crate) fn adjoint_parts(&mut self) -> (&[F], AdjointBuffers<'_, F>) {
        let LayerBuffers {
            xhat,
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            zs: _,
            o,
            g1,
            g2,
            jm,
            ubar,
            vbar,
            s,
        } = self;
        let c = AdjointBuffers {
            z,
            a,
            r,
            e,
            enc_z,
            enc_a,
            d,
            o,
            g1,
            g2,
            jm,
            ubar,
            vbar,
            s,
        };
        (xhat, c)
    }
}

/// Layer `h`'s stored output: its activation's jets, or (connections other than plain) the
/// joined jets.
fn layer_output<'b, F>(a: &'b [Vec<F>], r: &'b [Vec<F>], h: usize) -> &'b [F] {
    if r.is_empty() { &a[h] } else { &r[h] }
}

/// Where a layer's pre-activation jets go: their block of the stored `z` if the adjoint needs
/// them (non-empty), else the first `n` entries of the scratch.
fn stored_or_scratch<'b, F>(
    z: &'b mut [F],
    scratch: &'b mut [F],
    range: std::ops::Range<usize>,
    n: usize,
) -> &'b mut [F] {
    if z.is_empty() {
        &mut scratch[..n]
    } else {
        &mut z[range]
    }
}

/// The ones column of a stored block: 1 on the `len` value rows, 0 on the tangent rows.
fn set_ones<F: Float>(col: &mut [F], len: usize) {
    let (value, tangents) = col.split_at_mut(len);
    value.fill(<F as Float>::one());
    tangents.fill(<F as Float>::zero());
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
    fn gemm_weight(
        &self,
        dst: MatMut<'_, F>,
        lhs: MatRef<'_, F>,
        l: usize,
        accum: Accum,
        transposed: bool,
    ) {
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
        self.gemm_reusing(dst, accum, lhs, rhs, Some(reuse));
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
