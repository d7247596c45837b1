//! The jet rules of the connections between hidden layers (see [`crate::compile::Connections`]),
//! forward and adjoint, on one chunk's stacked jet rows (K·len rows per unit, component k of
//! the chunk's points in rows [k·len, (k+1)·len); component 0 is the value).
//!
//! Residual: a_h = s_h + a_{h-1} is linear, so its jets add and its adjoint copies.
//! Modified: a = V + s ⊙ D with D = U - V is a product, whose jets are Leibniz's rule:
//!   a = V + s D,  a_i = V_i + s_i D + s D_i,
//!   a_ij = V_ij + s_ij D + s_i D_j + s_j D_i + s D_ij,
//! and whose adjoint, from ā, is V̄ += ā and, for the two factors (D̄ the same with s and D
//! swapped):
//!   s̄ = Σ_k ā_k D_k (over every component, the value included),
//!   s̄_i = ā_i D + Σ_j ā_ij D_j (over the second-order components containing i),
//!   s̄_ij = ā_ij D;
//! then Ū += D̄ and V̄ -= D̄. A component ij with i = j lists i twice, which gives the 2 of
//! a_ii = … + 2 s_i D_i.

use crate::exec::Float;
use crate::exec::jets::JetPlan;
use crate::exec::simd::Kernel;

/// `out = a + prev` over whole blocks (the residual connection's jets).
pub(super) struct AddInto<'a, F> {
    pub(super) a: &'a [F],
    pub(super) prev: &'a [F],
    pub(super) out: &'a mut [F],
}
impl<F: Float> Kernel for AddInto<'_, F> {
    #[inline(always)]
    fn run(self) {
        for ((o, &a), &p) in self.out.iter_mut().zip(self.a).zip(self.prev) {
            *o = a + p;
        }
    }
}

/// `d = u - v` over whole blocks.
pub(super) struct Difference<'a, F> {
    pub(super) u: &'a [F],
    pub(super) v: &'a [F],
    pub(super) d: &'a mut [F],
}
impl<F: Float> Kernel for Difference<'_, F> {
    #[inline(always)]
    fn run(self) {
        for ((d, &u), &v) in self.d.iter_mut().zip(self.u).zip(self.v) {
            *d = u - v;
        }
    }
}

/// The modified connection's jets: `out = v + s ⊙ d` by Leibniz's rule, all `(K·len) ×
/// units` column-major (`out` may have more columns; only the first `units` are written).
pub(super) struct GateForward<'a, F> {
    pub(super) plan: &'a JetPlan,
    pub(super) len: usize,
    pub(super) s: &'a [F],
    pub(super) v: &'a [F],
    pub(super) d: &'a [F],
    pub(super) out: &'a mut [F],
}
impl<'a, F: Float> Kernel for GateForward<'a, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let units = self.s.len() / rows;
        let comp = |x: &'a [F], u: usize, k: usize| -> &'a [F] { &x[u * rows + k * len..][..len] };
        for u in 0..units {
            let (s0, d0) = (comp(self.s, u, 0), comp(self.d, u, 0));
            let col = &mut self.out[u * rows..(u + 1) * rows];
            for k in 0..self.plan.len() {
                let (sk, dk, vk) = (comp(self.s, u, k), comp(self.d, u, k), comp(self.v, u, k));
                let ok = &mut col[k * len..(k + 1) * len];
                for p in 0..len {
                    ok[p] = vk[p] + s0[p] * dk[p];
                }
                if k > 0 {
                    for p in 0..len {
                        ok[p] += sk[p] * d0[p];
                    }
                }
            }
            for &(k, i, j) in &self.plan.second {
                let (si, sj) = (comp(self.s, u, i), comp(self.s, u, j));
                let (di, dj) = (comp(self.d, u, i), comp(self.d, u, j));
                let ok = &mut col[k * len..(k + 1) * len];
                for p in 0..len {
                    ok[p] += si[p] * dj[p] + sj[p] * di[p];
                }
            }
        }
    }
}

/// The adjoint of [`GateForward`]: from `g` = ā, writes s̄ to `sbar` and adds V̄ to `vbar`
/// and Ū to `ubar` (all `(K·len) × units` column-major).
pub(super) struct GateBackward<'a, F> {
    pub(super) plan: &'a JetPlan,
    pub(super) len: usize,
    pub(super) g: &'a [F],
    pub(super) s: &'a [F],
    pub(super) d: &'a [F],
    pub(super) sbar: &'a mut [F],
    pub(super) ubar: &'a mut [F],
    pub(super) vbar: &'a mut [F],
}
impl<F: Float> Kernel for GateBackward<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let units = self.s.len() / rows;
        let at = |u: usize, k: usize| u * rows + k * len;
        for u in 0..units {
            let (s0, d0) = (&self.s[at(u, 0)..][..len], &self.d[at(u, 0)..][..len]);
            // V̄ += ā everywhere; the value rows of s̄ and D̄ start from ā D and ā s.
            for k in 0..self.plan.len() {
                let r = at(u, k)..at(u, k) + len;
                let (gk, sk, dk) = (&self.g[r.clone()], &self.s[r.clone()], &self.d[r.clone()]);
                for p in 0..len {
                    self.vbar[r.start + p] += gk[p];
                }
                let (sv, uv) = (at(u, 0), at(u, 0));
                for p in 0..len {
                    let (ds, dd) = (gk[p] * dk[p], gk[p] * sk[p]);
                    if k == 0 {
                        self.sbar[sv + p] = ds;
                    } else {
                        self.sbar[sv + p] += ds;
                        // A tangent row of s̄ and D̄ starts from ā_k D and ā_k s.
                        self.sbar[r.start + p] = gk[p] * d0[p];
                        let t = gk[p] * s0[p];
                        self.ubar[r.start + p] += t;
                        self.vbar[r.start + p] -= t;
                    }
                    self.ubar[uv + p] += dd;
                    self.vbar[uv + p] -= dd;
                }
            }
            for &(k, i, j) in &self.plan.second {
                for (a, b) in [(i, j), (j, i)] {
                    for p in 0..len {
                        let gk = self.g[at(u, k) + p];
                        self.sbar[at(u, a) + p] += gk * self.d[at(u, b) + p];
                        let t = gk * self.s[at(u, b) + p];
                        self.ubar[at(u, a) + p] += t;
                        self.vbar[at(u, a) + p] -= t;
                    }
                }
            }
        }
    }
}
