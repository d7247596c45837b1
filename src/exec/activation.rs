//! Activation functions and their Taylor-jet rules, forward and adjoint, on one chunk of
//! stacked jet rows.
//!
//! A chunk holds `len` points and K jet components of a layer: a column-major matrix of
//! K·len rows (component k of the chunk's points in rows [k·len, (k+1)·len)) and one column per
//! unit. Forward, from the pre-activation jets z:
//!   a = σ(z),  a_i = σ'(z) z_i,  a_ij = σ''(z) z_i z_j + σ'(z) z_ij.
//! Adjoint (z̄ from ā), including the dependence of σ', σ'' on z:
//!   z̄_i = σ' ā_i + Σ_j σ'' z_j ā_ij (over the second-order components containing i),
//!   z̄_ij = σ' ā_ij,
//!   z̄ = σ' ā + Σ_i σ'' z_i ā_i + Σ_ij (σ''' z_i z_j + σ'' z_ij) ā_ij.
//! Each rule is one streaming loop over the points of a column, so the loops vectorise; they
//! run through `simd::run_best` to get the widest instruction set.

use super::Float;
use super::flush::{FlushNegligible, negligible};
use super::jets::JetPlan;
use super::simd::{Kernel, run_best};
use crate::compile::Activation;
use std::marker::PhantomData;

impl Activation {
    /// Whether the adjoint needs the pre-activation jets z (else it works from the activation
    /// jets a alone, and forward need not store z: for tanh, σ' = 1 - a², σ'' z_i = -2a a_i and
    /// σ''' z_i z_j + σ'' z_ij = -2(a_i a_j + a a_ij)).
    pub(crate) fn needs_z(self) -> bool {
        !matches!(self, Activation::Tanh)
    }

    /// σ(z), scalar (for references and tests; the network uses the chunk kernels).
    pub fn eval<F: Float>(self, z: F) -> F {
        match self {
            Activation::Tanh => Tanh::eval(z).0,
            Activation::Sin => Sin::eval(z).0,
            Activation::Softplus => Softplus::eval(z).0,
            Activation::Swish => Swish::eval(z).0,
            Activation::Gelu => Gelu::eval(z).0,
        }
    }
}

/// σ and its derivatives at a point.
trait Act<F: Float> {
    /// (σ(z), σ'(z), σ''(z)).
    fn eval(z: F) -> (F, F, F);
    /// (σ', σ'', σ''') at z, given also a = σ(z) (whichever is cheaper to use).
    fn derivs(z: F, a: F) -> (F, F, F);
}

struct Tanh;
impl<F: Float> Act<F> for Tanh {
    #[inline(always)]
    fn eval(z: F) -> (F, F, F) {
        let a = z.tanh_fast();
        let d1 = <F as Float>::one() - a * a;
        (a, d1, F::from_f64(-2.0) * a * d1)
    }
    #[inline(always)]
    fn derivs(_z: F, a: F) -> (F, F, F) {
        let two = F::from_f64(2.0);
        let d1 = <F as Float>::one() - a * a;
        let d2 = -two * a * d1;
        (d1, d2, -two * d1 * (d1 - two * a * a))
    }
}

struct Sin;
impl<F: Float> Act<F> for Sin {
    #[inline(always)]
    fn eval(z: F) -> (F, F, F) {
        let a = z.sin();
        (a, z.cos(), -a)
    }
    #[inline(always)]
    fn derivs(z: F, a: F) -> (F, F, F) {
        let c = z.cos();
        (c, -a, -c)
    }
}

struct Softplus;
impl<F: Float> Act<F> for Softplus {
    #[inline(always)]
    fn eval(z: F) -> (F, F, F) {
        let s = <F as Float>::one() / (<F as Float>::one() + (-z).exp_fast());
        (z.ln_1p_exp(), s, s * (<F as Float>::one() - s))
    }
    #[inline(always)]
    fn derivs(z: F, _a: F) -> (F, F, F) {
        let one = <F as Float>::one();
        let s = one / (one + (-z).exp_fast());
        let d2 = s * (one - s);
        (s, d2, d2 * (one - F::from_f64(2.0) * s))
    }
}

/// swish(z) = z s with s = 1/(1 + e^-z): σ' = s (1 + z (1 - s)), σ'' = p (2 + z (1 - 2s)) and
/// σ''' = p ((1 - 2s)(3 + z (1 - 2s)) - 2 z p), where p = s (1 - s).
struct Swish;
impl<F: Float> Act<F> for Swish {
    #[inline(always)]
    fn eval(z: F) -> (F, F, F) {
        let (one, two) = (<F as Float>::one(), F::from_f64(2.0));
        let s = one / (one + (-z).exp_fast());
        let p = s * (one - s);
        (
            z * s,
            s * (one + z * (one - s)),
            p * (two + z * (one - two * s)),
        )
    }
    #[inline(always)]
    fn derivs(z: F, _a: F) -> (F, F, F) {
        let (one, two) = (<F as Float>::one(), F::from_f64(2.0));
        let s = one / (one + (-z).exp_fast());
        let p = s * (one - s);
        let m = one - two * s;
        let d1 = s * (one + z * (one - s));
        let d2 = p * (two + z * m);
        let d3 = p * (m * (F::from_f64(3.0) + z * m) - two * z * p);
        (d1, d2, d3)
    }
}

/// GELU in its tanh form: σ = z (1 + t) / 2 with t = tanh(v), v = c (z + k z³), c = √(2/π),
/// k = 0.044715. With T1 = (1 - t²) v', T2 = (1 - t²)(v'' - 2 t v'²) and
/// T3 = (1 - t²)(v''' - 6 t v' v'' + (6t² - 2) v'³) the derivatives of t:
/// σ' = (1 + t)/2 + z T1 / 2, σ'' = T1 + z T2 / 2, σ''' = 3 T2 / 2 + z T3 / 2.
struct Gelu;
impl Gelu {
    const C: f64 = 0.797_884_560_802_865_4; // √(2/π)
    const K: f64 = 0.044_715;

    /// (t, T1, T2, T3) at z.
    #[inline(always)]
    fn tanh_jets<F: Float>(z: F) -> (F, F, F, F) {
        let (one, two) = (<F as Float>::one(), F::from_f64(2.0));
        let (c, ck) = (F::from_f64(Self::C), F::from_f64(Self::C * Self::K));
        let z2 = z * z;
        let t = (c * z + ck * z2 * z).tanh_fast();
        let (v1, v2, v3) = (
            c + F::from_f64(3.0) * ck * z2,
            F::from_f64(6.0) * ck * z,
            F::from_f64(6.0) * ck,
        );
        let sech2 = one - t * t;
        let t1 = sech2 * v1;
        let t2 = sech2 * (v2 - two * t * v1 * v1);
        let t3 = sech2
            * (v3 - F::from_f64(6.0) * t * v1 * v2
                + (F::from_f64(6.0) * t * t - two) * v1 * v1 * v1);
        (t, t1, t2, t3)
    }
}
impl<F: Float> Act<F> for Gelu {
    #[inline(always)]
    fn eval(z: F) -> (F, F, F) {
        let half = F::from_f64(0.5);
        let (t, t1, t2, _) = Gelu::tanh_jets(z);
        let one = <F as Float>::one();
        (
            half * z * (one + t),
            half * (one + t) + half * z * t1,
            t1 + half * z * t2,
        )
    }
    #[inline(always)]
    fn derivs(z: F, _a: F) -> (F, F, F) {
        let half = F::from_f64(0.5);
        let (t, t1, t2, t3) = Gelu::tanh_jets(z);
        let one = <F as Float>::one();
        let d1 = half * (one + t) + half * z * t1;
        let d2 = t1 + half * z * t2;
        let d3 = F::from_f64(1.5) * t2 + half * z * t3;
        (d1, d2, d3)
    }
}

/// Forward through the activation for one chunk: writes the activation jets of z + bias
/// (bias on the value rows) to `a`. If the adjoint needs z ([`Activation::needs_z`]), the
/// bias is also added into `z`'s value rows, so `z` holds the full pre-activation jets.
/// `z`, `a`: (K·len) × units column-major; `scratch`: at least 2·len.
pub(crate) fn forward_chunk<F: Float>(
    act: Activation,
    plan: &JetPlan,
    len: usize,
    bias: &[F],
    z: &mut [F],
    a: &mut [F],
    scratch: &mut [F],
) {
    // First-order jets of up to 3 inputs (the common case) take one fused pass per unit.
    let nf = plan.first.len();
    let fused = plan.second.is_empty() && nf <= 3;
    macro_rules! go {
        ($t:ty) => {
            match (fused, nf) {
                (true, _) if act.needs_z() => {
                    run_best(ForwardFirst::<F, $t, true>::new(nf, len, bias, z, a))
                }
                (true, _) => run_best(ForwardFirst::<F, $t, false>::new(nf, len, bias, z, a)),

                _ => run_best(Forward::<F, $t> {
                    plan,
                    len,
                    bias,
                    z,
                    a,
                    scratch,
                    act: PhantomData,
                }),
            }
        };
    }
    match act {
        Activation::Tanh => go!(Tanh),
        Activation::Sin => go!(Sin),
        Activation::Softplus => go!(Softplus),
        Activation::Swish => go!(Swish),
        Activation::Gelu => go!(Gelu),
    }
}

/// Adjoint of [`forward_chunk`] for one chunk: `g` holds ā on entry and z̄ on exit (same
/// layout), with entries below [`negligible`] set to 0 (see [`super::Net`]'s backward);
/// `z`, `a` are what forward stored (`z` is not read, and may be empty, if
/// `!act.needs_z()`). `scratch`: at least 3·len.
pub(crate) fn backward_chunk<F: Float>(
    act: Activation,
    plan: &JetPlan,
    len: usize,
    z: &[F],
    a: &[F],
    g: &mut [F],
    scratch: &mut [F],
) {
    macro_rules! go {
        ($t:ty) => {
            run_best(Backward::<F, $t> {
                plan,
                len,
                z,
                a,
                g: &mut *g,
                scratch,
                act: PhantomData,
            })
        };
    }
    let nf = plan.first.len();
    let fused = plan.second.is_empty() && nf <= 3;
    match act {
        // Flushes negligible entries as it stores them.
        Activation::Tanh if fused => return run_best(TanhBackwardFirst { nf, len, a, g }),
        Activation::Tanh => run_best(TanhBackward {
            plan,
            len,
            a,
            g: &mut *g,
            scratch,
        }),
        Activation::Sin => go!(Sin),
        Activation::Softplus => go!(Softplus),
        Activation::Swish => go!(Swish),
        Activation::Gelu => go!(Gelu),
    }
    run_best(FlushNegligible { x: g });
}

struct Forward<'a, F, A> {
    plan: &'a JetPlan,
    len: usize,
    bias: &'a [F],
    z: &'a mut [F],
    a: &'a mut [F],
    scratch: &'a mut [F],
    act: PhantomData<A>,
}

impl<F: Float, A: Act<F>> Kernel for Forward<'_, F, A> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let (d1, rest) = self.scratch.split_at_mut(len);
        let d2 = &mut rest[..len];
        let jets = rows > len;
        for (u, &b) in self.bias.iter().enumerate() {
            let zc = &mut self.z[u * rows..(u + 1) * rows];
            let ac = &mut self.a[u * rows..(u + 1) * rows];
            let (zv, av) = (&mut zc[..len], &mut ac[..len]);
            if jets {
                for q in 0..len {
                    let zz = zv[q] + b;
                    zv[q] = zz;
                    let (s0, s1, s2) = A::eval(zz);
                    av[q] = s0;
                    d1[q] = s1;
                    d2[q] = s2;
                }
            } else {
                for q in 0..len {
                    let zz = zv[q] + b;
                    zv[q] = zz;
                    av[q] = A::eval(zz).0;
                }
                continue;
            }
            let zc = &*zc;
            for &(k, _) in &self.plan.first {
                let zk = &zc[k * len..(k + 1) * len];
                let ak = &mut ac[k * len..(k + 1) * len];
                for q in 0..len {
                    ak[q] = d1[q] * zk[q];
                }
            }
            for &(k, i, j) in &self.plan.second {
                let zk = &zc[k * len..(k + 1) * len];
                let zi = &zc[i * len..(i + 1) * len];
                let zj = &zc[j * len..(j + 1) * len];
                let ak = &mut ac[k * len..(k + 1) * len];
                for q in 0..len {
                    ak[q] = d2[q] * zi[q] * zj[q] + d1[q] * zk[q];
                }
            }
        }
    }
}

struct Backward<'a, F, A> {
    plan: &'a JetPlan,
    len: usize,
    z: &'a [F],
    a: &'a [F],
    g: &'a mut [F],
    scratch: &'a mut [F],
    act: PhantomData<A>,
}

impl<F: Float, A: Act<F>> Kernel for Backward<'_, F, A> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let units = self.z.len() / rows;
        let (d1, rest) = self.scratch.split_at_mut(len);
        let (d2, d3) = rest.split_at_mut(len);
        let d3 = &mut d3[..len];
        let r = |k: usize| k * len..(k + 1) * len;
        for u in 0..units {
            let zc = &self.z[u * rows..(u + 1) * rows];
            let ac = &self.a[u * rows..(u + 1) * rows];
            let gc = &mut self.g[u * rows..(u + 1) * rows];
            let (zv, av) = (&zc[..len], &ac[..len]);
            {
                let gv = &mut gc[..len];
                for q in 0..len {
                    let (s1, s2, s3) = A::derivs(zv[q], av[q]);
                    gv[q] *= s1;
                    d1[q] = s1;
                    d2[q] = s2;
                    d3[q] = s3;
                }
            }
            for &(k, _) in &self.plan.first {
                let zk = &zc[r(k)];
                let [gv, gk] = gc.get_disjoint_mut([r(0), r(k)]).expect("distinct");
                for q in 0..len {
                    let t = gk[q];
                    gk[q] = t * d1[q];
                    gv[q] += t * d2[q] * zk[q];
                }
            }
            for &(k, i, j) in &self.plan.second {
                let (zk, zi, zj) = (&zc[r(k)], &zc[r(i)], &zc[r(j)]);
                if i == j {
                    let [gv, gk, gi] = gc.get_disjoint_mut([r(0), r(k), r(i)]).expect("distinct");
                    for q in 0..len {
                        let t = gk[q];
                        gk[q] = t * d1[q];
                        gi[q] += (t + t) * d2[q] * zi[q];
                        gv[q] += t * (d3[q] * zi[q] * zi[q] + d2[q] * zk[q]);
                    }
                } else {
                    let [gv, gk, gi, gj] = gc
                        .get_disjoint_mut([r(0), r(k), r(i), r(j)])
                        .expect("distinct");
                    for q in 0..len {
                        let t = gk[q];
                        gk[q] = t * d1[q];
                        gi[q] += t * d2[q] * zj[q];
                        gj[q] += t * d2[q] * zi[q];
                        gv[q] += t * (d3[q] * zi[q] * zj[q] + d2[q] * zk[q]);
                    }
                }
            }
        }
    }
}

/// The tanh adjoint from the activation jets alone (see [`Activation::needs_z`]):
///   z̄ = σ' ā - 2a Σ_i a_i ā_i - 2 Σ_ij (a_i a_j + a a_ij) ā_ij,
///   z̄_i = σ' ā_i - 2a Σ_j a_j ā_ij,  z̄_ij = σ' ā_ij.
struct TanhBackward<'a, F> {
    plan: &'a JetPlan,
    len: usize,
    a: &'a [F],
    g: &'a mut [F],
    scratch: &'a mut [F],
}

impl<F: Float> Kernel for TanhBackward<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = self.plan.len() * len;
        let units = self.a.len() / rows;
        let (d1, rest) = self.scratch.split_at_mut(len);
        let m2a = &mut rest[..len];
        let r = |k: usize| k * len..(k + 1) * len;
        let two = F::from_f64(2.0);
        for u in 0..units {
            let ac = &self.a[u * rows..(u + 1) * rows];
            let gc = &mut self.g[u * rows..(u + 1) * rows];
            {
                let (av, gv) = (&ac[..len], &mut gc[..len]);
                for q in 0..len {
                    let a = av[q];
                    let s1 = <F as Float>::one() - a * a;
                    gv[q] *= s1;
                    d1[q] = s1;
                    m2a[q] = -two * a;
                }
            }
            for &(k, _) in &self.plan.first {
                let ak = &ac[r(k)];
                let [gv, gk] = gc.get_disjoint_mut([r(0), r(k)]).expect("distinct");
                for q in 0..len {
                    let t = gk[q];
                    gk[q] = t * d1[q];
                    gv[q] += m2a[q] * t * ak[q];
                }
            }
            for &(k, i, j) in &self.plan.second {
                let (ak, ai, aj) = (&ac[r(k)], &ac[r(i)], &ac[r(j)]);
                if i == j {
                    let [gv, gk, gi] = gc.get_disjoint_mut([r(0), r(k), r(i)]).expect("distinct");
                    for q in 0..len {
                        let t = gk[q];
                        gk[q] = t * d1[q];
                        gi[q] += (t + t) * m2a[q] * ai[q];
                        gv[q] += t * (m2a[q] * ak[q] - two * ai[q] * ai[q]);
                    }
                } else {
                    let [gv, gk, gi, gj] = gc
                        .get_disjoint_mut([r(0), r(k), r(i), r(j)])
                        .expect("distinct");
                    for q in 0..len {
                        let t = gk[q];
                        gk[q] = t * d1[q];
                        gi[q] += t * m2a[q] * aj[q];
                        gj[q] += t * m2a[q] * ai[q];
                        gv[q] += t * (m2a[q] * ak[q] - two * ai[q] * aj[q]);
                    }
                }
            }
        }
    }
}

/// [`Forward`] for value + up to 3 first-order components (plan without second order),
/// fused into one pass per unit; writes the biased z back only if `KEEP_Z` (the adjoint
/// reads it).
struct ForwardFirst<'a, F, A, const KEEP_Z: bool> {
    nf: usize,
    len: usize,
    bias: &'a [F],
    z: &'a mut [F],
    a: &'a mut [F],
    act: PhantomData<A>,
}

impl<'a, F, A, const KEEP_Z: bool> ForwardFirst<'a, F, A, KEEP_Z> {
    fn new(nf: usize, len: usize, bias: &'a [F], z: &'a mut [F], a: &'a mut [F]) -> Self {
        ForwardFirst {
            nf,
            len,
            bias,
            z,
            a,
            act: PhantomData,
        }
    }
}

impl<F: Float, A: Act<F>, const KEEP_Z: bool> Kernel for ForwardFirst<'_, F, A, KEEP_Z> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = (1 + self.nf) * len;
        for (u, &b) in self.bias.iter().enumerate() {
            let (zv, zr) = self.z[u * rows..(u + 1) * rows].split_at_mut(len);
            let (av, ar) = self.a[u * rows..(u + 1) * rows].split_at_mut(len);
            match self.nf {
                0 => fwd0::<F, A, KEEP_Z>(b, zv, av),
                1 => fwd1::<F, A, KEEP_Z>(b, zv, av, zr, ar),
                2 => {
                    let ((z1, z2), (a1, a2)) = (zr.split_at(len), ar.split_at_mut(len));
                    fwd2::<F, A, KEEP_Z>(b, zv, av, z1, a1, z2, a2)
                }
                _ => {
                    let ((z1, z23), (a1, a23)) = (zr.split_at(len), ar.split_at_mut(len));
                    let ((z2, z3), (a2, a3)) = (z23.split_at(len), a23.split_at_mut(len));
                    fwd3::<F, A, KEEP_Z>(b, zv, av, z1, a1, z2, a2, z3, a3)
                }
            }
        }
    }
}

// One function per jet count, each block a separate `&mut` parameter: Rust marks parameters
// noalias, which survives inlining, so the fused loop vectorises without runtime alias checks
// (with the blocks as slices of one local array it did not).
macro_rules! fused_forward {
    ($name:ident $(, $z:ident $a:ident)*) => {
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $name<F: Float, A: Act<F>, const KEEP_Z: bool>(b: F, zv: &mut [F], av: &mut [F] $(, $z: &[F], $a: &mut [F])*) {
            let n = zv.len();
            let av = &mut av[..n];
            $(let ($z, $a) = (&$z[..n], &mut $a[..n]);)*
            for q in 0..n {
                let zz = zv[q] + b;
                if KEEP_Z {
                    zv[q] = zz;
                }
                let (s0, _s1, _) = A::eval(zz);
                av[q] = s0;
                $($a[q] = _s1 * $z[q];)*
            }
        }
    };
}
fused_forward!(fwd0);
fused_forward!(fwd1, z1 a1);
fused_forward!(fwd2, z1 a1, z2 a2);
fused_forward!(fwd3, z1 a1, z2 a2, z3 a3);

/// [`TanhBackward`] for value + up to 3 first-order components, fused into one pass per unit.
struct TanhBackwardFirst<'a, F> {
    nf: usize,
    len: usize,
    a: &'a [F],
    g: &'a mut [F],
}

impl<F: Float> Kernel for TanhBackwardFirst<'_, F> {
    #[inline(always)]
    fn run(self) {
        let len = self.len;
        let rows = (1 + self.nf) * len;
        for u in 0..self.a.len() / rows {
            let (av, ar) = self.a[u * rows..(u + 1) * rows].split_at(len);
            let (gv, gr) = self.g[u * rows..(u + 1) * rows].split_at_mut(len);
            match self.nf {
                0 => bwd0(av, gv),
                1 => bwd1(av, gv, ar, gr),
                2 => {
                    let ((a1, a2), (g1, g2)) = (ar.split_at(len), gr.split_at_mut(len));
                    bwd2(av, gv, a1, g1, a2, g2)
                }
                _ => {
                    let ((a1, a23), (g1, g23)) = (ar.split_at(len), gr.split_at_mut(len));
                    let ((a2, a3), (g2, g3)) = (a23.split_at(len), g23.split_at_mut(len));
                    bwd3(av, gv, a1, g1, a2, g2, a3, g3)
                }
            }
        }
    }
}

macro_rules! fused_tanh_backward {
    ($name:ident $(, $a:ident $g:ident)*) => {
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $name<F: Float>(av: &[F], gv: &mut [F] $(, $a: &[F], $g: &mut [F])*) {
            let n = gv.len();
            let av = &av[..n];
            $(let ($a, $g) = (&$a[..n], &mut $g[..n]);)*
            let _m2 = F::from_f64(-2.0);
            let tiny = negligible::<F>();
            let flush = |v: F| if v.abs() < tiny { <F as Float>::zero() } else { v };
            for q in 0..n {
                let a = av[q];
                let s1 = <F as Float>::one() - a * a;
                let _m2a = _m2 * a;
                #[allow(unused_mut)]
                let mut acc = gv[q] * s1;
                $(
                    let t = $g[q];
                    $g[q] = flush(t * s1);
                    acc += _m2a * t * $a[q];
                )*
                gv[q] = flush(acc);
            }
        }
    };
}
fused_tanh_backward!(bwd0);
fused_tanh_backward!(bwd1, a1 g1);
fused_tanh_backward!(bwd2, a1 g1, a2 g2);
fused_tanh_backward!(bwd3, a1 g1, a2 g2, a3 g3);

#[cfg(test)]
mod tests {
    use super::*;

    /// (σ, σ', σ'') of `eval` and (σ', σ'', σ''') of `derivs` against central finite
    /// differences of σ, σ' and σ'' in f64, for every activation.
    fn check<A: Act<f64>>(name: &str) {
        let h = 1e-4;
        for &z in &[-4.0, -1.7, -0.3, 0.0, 0.2, 0.9, 2.5, 5.0] {
            let (a, d1, d2) = A::eval(z);
            let (e1, e2, e3) = A::derivs(z, a);
            let fd = |f: &dyn Fn(f64) -> f64| (f(z + h) - f(z - h)) / (2.0 * h);
            let want = [
                ("σ'", d1, fd(&|y| A::eval(y).0)),
                ("σ''", d2, fd(&|y| A::eval(y).1)),
                ("σ''' ", e3, fd(&|y| A::eval(y).2)),
            ];
            for (what, got, want) in want {
                assert!(
                    (got - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "{name} {what} at {z}: {got} against {want}"
                );
            }
            assert!(
                (e1 - d1).abs() <= 1e-14 * d1.abs().max(1.0),
                "{name} σ' at {z}"
            );
            assert!(
                (e2 - d2).abs() <= 1e-14 * d2.abs().max(1.0),
                "{name} σ'' at {z}"
            );
        }
    }

    #[test]
    fn every_activation_s_derivatives_match_finite_differences() {
        check::<Tanh>("tanh");
        check::<Sin>("sin");
        check::<Softplus>("softplus");
        check::<Swish>("swish");
        check::<Gelu>("gelu");
    }

    #[test]
    fn swish_and_gelu_are_what_they_say() {
        for &z in &[-3.0f64, -0.5, 0.0, 1.0, 4.0] {
            let swish = z / (1.0 + (-z).exp());
            assert!((Activation::Swish.eval(z) - swish).abs() < 1e-12);
            let c = (2.0 / std::f64::consts::PI).sqrt();
            let gelu = 0.5 * z * (1.0 + (c * (z + 0.044715 * z * z * z)).tanh());
            assert!((Activation::Gelu.eval(z) - gelu).abs() < 1e-12);
        }
    }
}
