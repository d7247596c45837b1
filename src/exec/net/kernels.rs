//! The elementwise loops of the network's edges, each a [`Kernel`] so it runs with the
//! widest instruction set: the input map, the first layer (whose inputs are coordinates, not
//! a GEMM) with its constant input jets, and the adjoint of an output layer too narrow for a
//! GEMM.

use crate::exec::Float;
use crate::exec::jets::JetPlan;
use crate::exec::simd::Kernel;

/// x̂ = (x - lo)·scale - 1.
pub(super) struct Normalise<'a, F> {
    pub(super) x: &'a [F],
    pub(super) lo: F,
    pub(super) scale: F,
    pub(super) out: &'a mut [F],
}
impl<F: Float> Kernel for Normalise<'_, F> {
    #[inline(always)]
    fn run(self) {
        for (o, &x) in self.out.iter_mut().zip(self.x) {
            *o = (x - self.lo) * self.scale - <F as Float>::one();
        }
    }
}

/// Pre-activation jets of the first layer for one chunk: z = W x̂ (bias is added by the
/// activation kernel), z_i = W[:, i]·scale_i (constant), z_ij = 0.
pub(super) struct FirstLayer<'a, F> {
    pub(super) plan: &'a JetPlan,
    pub(super) len: usize,
    /// W, units × n_in column-major.
    pub(super) w: &'a [F],
    pub(super) scale: &'a [F],
    pub(super) xhat: &'a [F],
    pub(super) np: usize,
    pub(super) start: usize,
    pub(super) z: &'a mut [F],
}
impl<F: Float> Kernel for FirstLayer<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let n_in = self.scale.len();
        let units = self.w.len() / n_in;
        let x = |i: usize| &self.xhat[i * self.np + self.start..][..len];
        for u in 0..units {
            let col = &mut self.z[u * rows..(u + 1) * rows];
            let zv = &mut col[..len];
            let w0 = self.w[u];
            for (v, &x0) in zv.iter_mut().zip(x(0)) {
                *v = w0 * x0;
            }
            for i in 1..n_in {
                let wu = self.w[i * units + u];
                for (v, &xi) in zv.iter_mut().zip(x(i)) {
                    *v += wu * xi;
                }
            }
            for &(kk, i) in &self.plan.first {
                col[kk * len..(kk + 1) * len].fill(self.w[i * units + u] * self.scale[i]);
            }
            for &(kk, _, _) in &self.plan.second {
                col[kk * len..(kk + 1) * len].fill(<F as Float>::zero());
            }
        }
    }
}

/// The first layer's input jets of a chunk as a (K·len) × (n_in + 1) column-major matrix:
/// column i holds input i's normalised value on the value rows, its derivative (the
/// normalisation's scale) on the rows of ∂/∂input i, and 0 on every other row (the
/// normalised inputs are linear in the coordinates, so their second derivatives vanish);
/// the last column is 1 on the value rows (the bias) and 0 elsewhere.
pub(super) struct InputJets<'a, F> {
    pub(super) plan: &'a JetPlan,
    pub(super) len: usize,
    pub(super) scale: &'a [F],
    pub(super) xhat: &'a [F],
    pub(super) np: usize,
    pub(super) start: usize,
    pub(super) out: &'a mut [F],
}
impl<F: Float> Kernel for InputJets<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let n_in = self.scale.len();
        let zero = <F as Float>::zero();
        for (i, col) in self.out.chunks_exact_mut(rows).take(n_in + 1).enumerate() {
            let (value, tangents) = col.split_at_mut(len);
            if i < n_in {
                value.copy_from_slice(&self.xhat[i * self.np + self.start..][..len]);
            } else {
                value.fill(<F as Float>::one());
            }
            tangents.fill(zero);
            for &(kk, ii) in &self.plan.first {
                if ii == i {
                    col[kk * len..(kk + 1) * len].fill(self.scale[i]);
                }
            }
        }
    }
}

/// `out = o · W` for an output layer with few outputs: o is (rows × n_out), W (n_out ×
/// fan_in), both column-major; out is (rows × fan_in).
pub(super) struct FewOutputsAdjoint<'a, F> {
    pub(super) o: &'a [F],
    pub(super) w: &'a [F],
    pub(super) n_out: usize,
    pub(super) out: &'a mut [F],
}
impl<F: Float> Kernel for FewOutputsAdjoint<'_, F> {
    #[inline(always)]
    fn run(self) {
        let rows = self.o.len() / self.n_out;
        for (k, col) in self.out.chunks_exact_mut(rows).enumerate() {
            let w = &self.w[k * self.n_out..(k + 1) * self.n_out];
            let o0 = &self.o[..rows];
            for (d, &x) in col.iter_mut().zip(o0) {
                *d = x * w[0];
            }
            for (j, &wj) in w.iter().enumerate().skip(1) {
                let oj = &self.o[j * rows..(j + 1) * rows];
                for (d, &x) in col.iter_mut().zip(oj) {
                    *d += x * wj;
                }
            }
        }
    }
}

/// Output counts up to which the output layer's weight gradient runs as one GEMV per output
/// and its input adjoint as axpys ([`FewOutputsAdjoint`]).
pub(super) const FEW_OUTPUTS: usize = 4;
