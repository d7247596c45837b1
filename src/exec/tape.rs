//! Running a [`Tape`] on column buffers: forward stores every slot, reverse walks the same
//! instructions backwards and accumulates adjoints, ending in the adjoint of each network
//! leaf column and of each param (a scalar: the adjoints its uses leave, summed). Buffers are sized on the first run for a batch size and reused afterwards,
//! so a training loop allocates nothing here.
//!
//! The term value is `Σ_i gate_i · weight_i · body_i / count`, where `count` is the number
//! of points passing the gate (all points without a gate); a term whose gate passes nothing
//! is 0 with zero gradient. Indicators and weights carry no gradient by construction.

use super::simd::{Kernel, run_best};
use crate::compile::tape::{Level, Op, Tape};
use crate::exec::Float;
use crate::exec::float::Vectorised;
use crate::expr::Fun;
use crate::expr::builtins::{Numbers, each_fun};

/// What a run of a tape reads.
#[derive(Clone, Copy, Debug)]
pub struct TapeInputs<'a, F> {
    /// Number of points.
    pub n_points: usize,
    /// Point-level coordinate columns, by coordinate index (each `n_points` long).
    pub coords: &'a [&'a [F]],
    /// Data columns, by graph input index (each `n_points` long).
    pub inputs: &'a [&'a [F]],
    /// Network leaf columns, in [`Tape::leaves`] order (each `n_points` long).
    pub leaves: &'a [&'a [F]],
    /// The curriculum window.
    pub window: F,
    /// Values of the trainable constants, by param index.
    pub params: &'a [F],
    /// Integral terms: the time of each group, and the trapezoid weights of the grid
    /// (points are laid out group-major: point `g * m + k` is grid node `k` at time `g`).
    pub groups: Option<Groups<'a, F>>,
}

/// The group structure of an integral term.
#[derive(Clone, Copy, Debug)]
pub struct Groups<'a, F> {
    /// Coordinate columns at group level (by coordinate index; only the time coordinate is
    /// read), each `n_groups` long.
    pub coords: &'a [&'a [F]],
    /// Trapezoid weights of the grid (length m).
    pub weights: &'a [F],
}

/// Reusable buffers for running one tape.
#[derive(Clone, Debug)]
pub struct TapeRun<F> {
    /// Slot buffers, each at least as long as its level holds (they only grow, so chunks of
    /// varying length reuse them).
    vals: Vec<Vec<F>>,
    adj: Vec<Vec<F>>,
    /// Level of each slot.
    levels: Vec<Level>,
    count: F,
    /// Points and groups of the current run, and the length scalar slots are splatted to.
    n_points: usize,
    n_groups: usize,
    width: usize,
}

// Built-ins run through their table kernels (`expr::builtins`) with the engine's elementary
// functions ([`Vectorised`]: branch-free exp, tanh and ln(1 + e^x)), inlined into loops whose
// function is fixed by `each_fun!`, so the tape's loops vectorise like the network's.

#[inline(always)]
fn pow<F: Float>(a: F, p: f64) -> F {
    if p.fract() == 0.0 && p.abs() <= 64.0 {
        a.powi(p as i32)
    } else {
        a.powf(F::from_f64(p))
    }
}

#[inline(always)]
fn ind<F: Float>(b: bool) -> F {
    if b {
        <F as Float>::one()
    } else {
        <F as Float>::zero()
    }
}

/// `f(a, b)` in the engine's float (`b` is ignored by one-argument functions).
#[inline(always)]
fn call<F: Float>(f: Fun, a: F, b: F) -> F {
    f.value::<Vectorised<F>>(a, b)
}

/// ∂f/∂(argument `k`) given the arguments and the stored value out = f(a, b).
#[inline(always)]
fn dcall<F: Float>(f: Fun, k: usize, a: F, b: F, out: F) -> F {
    f.partial(&mut Numbers::<Vectorised<F>>::default(), k, a, b, out)
}

/// Element `i` of a slot that is either a scalar or a column.
#[inline(always)]
fn at<F: Float>(v: &[F], i: usize) -> F {
    if v.len() == 1 { v[0] } else { v[i] }
}

impl<F: Float> Default for TapeRun<F> {
    fn default() -> Self {
        TapeRun {
            vals: vec![],
            adj: vec![],
            levels: vec![],
            count: <F as Float>::zero(),
            n_points: 0,
            n_groups: 0,
            width: 1,
        }
    }
}

impl<F: Float> TapeRun<F> {
    /// Length of a slot of `level` in the current run.
    fn len(&self, level: Level) -> usize {
        match level {
            Level::Scalar => 1,
            Level::Point => self.n_points,
            Level::Group => self.n_groups,
        }
    }

    fn size(&mut self, tape: &Tape, n_points: usize, n_groups: usize) {
        self.n_points = n_points;
        self.n_groups = n_groups;
        if self.vals.len() != tape.instrs.len() {
            self.vals = vec![vec![]; tape.instrs.len()];
            self.adj = vec![vec![]; tape.instrs.len()];
        }
        self.levels.clear();
        self.levels.extend(tape.instrs.iter().map(|i| i.level));
        // Scalar slots are splatted to the longest level after they are computed, so an op
        // reads every operand as a column of its own length: no per-element "scalar or
        // column" test, and the loops vectorise.
        let width = n_points.max(n_groups).max(1);
        self.width = width;
        for (k, ins) in tape.instrs.iter().enumerate() {
            let n = match ins.level {
                Level::Scalar => width,
                l => self.len(l),
            };
            if self.vals[k].len() < n {
                self.vals[k].resize(n, <F as Float>::zero());
            }
            if ins.grad && self.adj[k].len() < n {
                self.adj[k].resize(n, <F as Float>::zero());
            }
        }
    }

    /// Values of a slot after `forward` (a scalar slot has length 1).
    pub fn slot(&self, s: u32) -> &[F] {
        &self.vals[s as usize][..self.len(self.levels[s as usize])]
    }

    /// Runs the tape forward and returns the term value.
    pub fn forward(&mut self, tape: &Tape, inp: &TapeInputs<'_, F>) -> F {
        let (total, count) = self.forward_sums(tape, inp);
        if count == <F as Float>::zero() {
            <F as Float>::zero()
        } else {
            total / count
        }
    }

    /// Runs the tape forward and returns the unnormalised sums (Σ gate·weight·body, Σ gate)
    /// over the points (or groups): the term value of a batch split into chunks is the
    /// ratio of the chunks' summed sums.
    pub fn forward_sums(&mut self, tape: &Tape, inp: &TapeInputs<'_, F>) -> (F, F) {
        let mut sums = (<F as Float>::zero(), <F as Float>::zero());
        run_best(ForwardKernel {
            run: self,
            tape,
            inp,
            sums: &mut sums,
        });
        sums
    }

    #[inline(always)]
    fn forward_body(&mut self, tape: &Tape, inp: &TapeInputs<'_, F>) -> (F, F) {
        let n_groups = match (&inp.groups, tape.level) {
            (Some(g), _) => inp.n_points / g.weights.len(),
            (None, Level::Group) => panic!("an integral term needs its group structure"),
            (None, _) => 0,
        };
        self.size(tape, inp.n_points, n_groups);
        let width = inp.n_points.max(n_groups).max(1);
        for (k, ins) in tape.instrs.iter().enumerate() {
            let mut buf = std::mem::take(&mut self.vals[k]);
            let n = self.len(ins.level);
            let out = &mut buf[..n];
            let v = &self.vals;
            // Operands of a pointwise op are of its level or scalars (splatted), so each
            // has at least n entries.
            let s = |x: u32| -> &[F] { &v[x as usize][..n] };
            macro_rules! un {
                ($a:expr, |$x:ident| $e:expr) => {{
                    for (o, &$x) in out.iter_mut().zip(s($a)) {
                        *o = $e;
                    }
                }};
            }
            macro_rules! bin {
                ($a:expr, $b:expr, |$x:ident, $y:ident| $e:expr) => {{
                    for ((o, &$x), &$y) in out.iter_mut().zip(s($a)).zip(s($b)) {
                        *o = $e;
                    }
                }};
            }
            match ins.op {
                Op::Const(c) => out[0] = F::from_f64(c),
                Op::Window => out[0] = inp.window,
                Op::Param(p) => out[0] = inp.params[p as usize],
                Op::Coord(c) => match ins.level {
                    Level::Group => {
                        out.copy_from_slice(inp.groups.expect("groups").coords[c as usize])
                    }
                    _ => out.copy_from_slice(inp.coords[c as usize]),
                },
                Op::Input(c) => out.copy_from_slice(inp.inputs[c as usize]),
                Op::Leaf(l) => out.copy_from_slice(inp.leaves[l as usize]),
                Op::Neg(a) => un!(a, |x| -x),
                Op::Add(a, b) => bin!(a, b, |x, y| x + y),
                Op::Sub(a, b) => bin!(a, b, |x, y| x - y),
                Op::Mul(a, b) => bin!(a, b, |x, y| x * y),
                Op::Div(a, b) => bin!(a, b, |x, y| x / y),
                Op::PowConst(a, p) => {
                    if p == 2.0 {
                        un!(a, |x| x * x)
                    } else {
                        un!(a, |x| pow(x, p))
                    }
                }
                Op::Pow(a, b) => bin!(a, b, |x, y| x.powf(y)),
                Op::Call1(f, a) => each_fun!(f, g => un!(a, |x| call(g, x, x))),
                Op::Call2(f, a, b) => each_fun!(f, g => bin!(a, b, |x, y| call(g, x, y))),
                Op::Cmp(op, a, b) => bin!(a, b, |x, y| ind(op.apply(x, y))),
                Op::And(a, b) => bin!(a, b, |x, y| ind(
                    x != <F as Float>::zero() && y != <F as Float>::zero()
                )),
                Op::Or(a, b) => bin!(a, b, |x, y| ind(
                    x != <F as Float>::zero() || y != <F as Float>::zero()
                )),
                Op::Not(a) => un!(a, |x| ind(x == <F as Float>::zero())),
                Op::Integral(a) => {
                    let w = inp.groups.expect("groups").weights;
                    let col = &v[a as usize][..inp.n_points];
                    for (o, c) in out.iter_mut().zip(col.chunks_exact(w.len())) {
                        let mut acc = <F as Float>::zero();
                        for (&wk, &ck) in w.iter().zip(c) {
                            acc += wk * ck;
                        }
                        *o = acc;
                    }
                }
            }
            if ins.level == Level::Scalar {
                let x = buf[0];
                buf[1..width].fill(x);
            }
            self.vals[k] = buf;
        }
        let n = match tape.level {
            Level::Group => n_groups,
            _ => inp.n_points,
        };
        let body = self.slot(tape.body);
        let weight = self.slot(tape.weight);
        let mut total = <F as Float>::zero();
        let mut count = <F as Float>::zero();
        match tape.gate {
            Some(gs) => {
                let gate = self.slot(gs);
                for i in 0..n {
                    let g = at(gate, i);
                    if g != <F as Float>::zero() {
                        total += at(weight, i) * at(body, i);
                        count += <F as Float>::one();
                    }
                }
            }
            None => {
                for i in 0..n {
                    total += at(weight, i) * at(body, i);
                }
                count = F::from_f64(n as f64);
            }
        }
        self.count = count;
        (total, count)
    }

    /// After `forward`, accumulates d(term value)/d(leaf column) into `leaf_adj` (one
    /// column per tape leaf, each `n_points` long) and d(term value)/d(param) into
    /// `param_adj` (one entry per param of the problem); both are added to, not overwritten.
    pub fn reverse(
        &mut self,
        tape: &Tape,
        inp: &TapeInputs<'_, F>,
        leaf_adj: &mut [&mut [F]],
        param_adj: &mut [F],
    ) {
        self.reverse_weighted(tape, inp, leaf_adj, param_adj, <F as Float>::one());
    }

    /// As [`TapeRun::reverse`], for `factor` times the term value.
    pub fn reverse_weighted(
        &mut self,
        tape: &Tape,
        inp: &TapeInputs<'_, F>,
        leaf_adj: &mut [&mut [F]],
        param_adj: &mut [F],
        factor: F,
    ) {
        if self.count == <F as Float>::zero() {
            return;
        }
        let inv = factor / self.count;
        self.reverse_scaled(tape, inp, leaf_adj, param_adj, inv);
    }

    /// After `forward_sums`, accumulates d(`scale` · Σ gate·weight·body)/d(leaf column) into
    /// `leaf_adj` and d(the same)/d(param) into `param_adj` (added to, not overwritten).
    pub fn reverse_scaled(
        &mut self,
        tape: &Tape,
        inp: &TapeInputs<'_, F>,
        leaf_adj: &mut [&mut [F]],
        param_adj: &mut [F],
        scale: F,
    ) {
        run_best(ReverseKernel {
            run: self,
            tape,
            inp,
            leaf_adj,
            param_adj,
            scale,
        });
    }

    /// Zeroes every adjoint and seeds the body's with gate · weight · `inv`; false when the
    /// body carries no gradient (nothing to propagate).
    #[inline(always)]
    fn seed_adjoints(&mut self, tape: &Tape, inv: F) -> bool {
        for (k, ins) in tape.instrs.iter().enumerate() {
            if ins.grad {
                // A scalar slot's adjoint is collected over the splatted width: each use adds
                // at the indices of its own level, and the sum is taken where it is reached.
                let n = match ins.level {
                    Level::Scalar => self.width,
                    l => self.len(l),
                };
                self.adj[k][..n].fill(<F as Float>::zero());
            }
        }
        if !tape.instrs[tape.body as usize].grad {
            return false;
        }
        {
            // A body that is one scalar for every point (a term on params alone) is seeded
            // at each of the term's points; the scalar's reduction sums them.
            let nb = match tape.instrs[tape.body as usize].level {
                Level::Scalar => self.len(tape.level),
                l => self.len(l),
            };
            let (vals, n) = (&self.vals, |x: u32| self.len(tape.instrs[x as usize].level));
            let weight = &vals[tape.weight as usize][..n(tape.weight)];
            let gate = tape.gate.map(|g| &vals[g as usize][..n(g)]);
            let seed = &mut self.adj[tape.body as usize][..nb];
            for (i, s) in seed.iter_mut().enumerate() {
                let g = gate.map_or(<F as Float>::one(), |g| at(g, i));
                *s = if g != <F as Float>::zero() {
                    at(weight, i) * inv
                } else {
                    <F as Float>::zero()
                };
            }
        }
        true
    }

    #[inline(always)]
    fn reverse_body(
        &mut self,
        tape: &Tape,
        inp: &TapeInputs<'_, F>,
        leaf_adj: &mut [&mut [F]],
        param_adj: &mut [F],
        inv: F,
    ) {
        if !self.seed_adjoints(tape, inv) {
            return;
        }
        for k in (0..tape.instrs.len()).rev() {
            let ins = tape.instrs[k];
            if !ins.grad {
                continue;
            }
            let mut akbuf = std::mem::take(&mut self.adj[k]);
            if ins.level == Level::Scalar {
                // Every use is below this slot, so its adjoint is complete: collect it.
                let total = akbuf[..self.width]
                    .iter()
                    .fold(<F as Float>::zero(), |a, &b| a + b);
                akbuf[0] = total;
            }
            let n = self.len(ins.level);
            let ak = &akbuf[..n];
            // Operand values as columns of this op's length (scalars are splatted).
            let v = |x: u32| -> &[F] { &self.vals[x as usize][..n] };
            let out = v(k as u32);
            let adj = &mut self.adj;
            // Accumulate into operand slot `x` (skipped when it carries no gradient). An
            // operand that carries a gradient is of this op's level, or a scalar (a param's
            // arithmetic) whose adjoint buffer spans the splatted width: either way it has n
            // entries; every slice in `$e` has n entries too, which lets the compiler drop
            // the bounds checks and vectorise.
            macro_rules! acc {
                ($x:expr, |$i:ident| $e:expr) => {{
                    let x = $x as usize;
                    if tape.instrs[x].grad {
                        let dst = &mut adj[x][..n];
                        for ($i, d) in dst.iter_mut().enumerate() {
                            *d += $e;
                        }
                    }
                }};
            }
            match ins.op {
                Op::Const(_) | Op::Window | Op::Coord(_) | Op::Input(_) => {}
                Op::Param(p) => param_adj[p as usize] += ak[0],
                Op::Cmp(..) | Op::And(..) | Op::Or(..) | Op::Not(_) => {}
                Op::Leaf(l) => {
                    for (d, &a) in leaf_adj[l as usize].iter_mut().zip(ak) {
                        *d += a;
                    }
                }
                Op::Neg(a) => acc!(a, |i| -ak[i]),
                Op::Add(a, b) => {
                    acc!(a, |i| ak[i]);
                    acc!(b, |i| ak[i]);
                }
                Op::Sub(a, b) => {
                    acc!(a, |i| ak[i]);
                    acc!(b, |i| -ak[i]);
                }
                Op::Mul(a, b) => {
                    let (va, vb) = (v(a), v(b));
                    acc!(a, |i| ak[i] * vb[i]);
                    acc!(b, |i| ak[i] * va[i]);
                }
                Op::Div(a, b) => {
                    let vb = v(b);
                    acc!(a, |i| ak[i] / vb[i]);
                    acc!(b, |i| -ak[i] * out[i] / vb[i]);
                }
                Op::PowConst(a, p) => {
                    let va = v(a);
                    let c = F::from_f64(p);
                    if p == 2.0 {
                        acc!(a, |i| ak[i] * c * va[i]);
                    } else {
                        acc!(a, |i| ak[i] * c * pow(va[i], p - 1.0));
                    }
                }
                Op::Pow(a, b) => {
                    let (va, vb) = (v(a), v(b));
                    acc!(a, |i| ak[i]
                        * vb[i]
                        * va[i].powf(vb[i] - <F as Float>::one()));
                    acc!(b, |i| ak[i] * out[i] * va[i].ln());
                }
                Op::Call1(f, a) => {
                    let va = v(a);
                    each_fun!(f, g => acc!(a, |i| ak[i] * dcall(g, 0, va[i], va[i], out[i])));
                }
                Op::Call2(f, a, b) => {
                    let (va, vb) = (v(a), v(b));
                    each_fun!(f, g => {
                        acc!(a, |i| ak[i] * dcall(g, 0, va[i], vb[i], out[i]));
                        acc!(b, |i| ak[i] * dcall(g, 1, va[i], vb[i], out[i]));
                    });
                }
                Op::Integral(a) => {
                    // Point-level operand of a group-level op: each group's adjoint spread
                    // over its grid points with the quadrature weights.
                    let w = inp.groups.expect("groups").weights;
                    let x = a as usize;
                    if tape.instrs[x].grad {
                        let dst = &mut adj[x][..self.n_points];
                        for (d, &g) in dst.chunks_exact_mut(w.len()).zip(ak) {
                            for (dk, &wk) in d.iter_mut().zip(w) {
                                *dk += g * wk;
                            }
                        }
                    }
                }
            }
            self.adj[k] = akbuf;
        }
    }
}

/// [`TapeRun::forward_sums`] compiled for the CPU's widest vectors.
struct ForwardKernel<'r, 'i, F> {
    run: &'r mut TapeRun<F>,
    tape: &'r Tape,
    inp: &'r TapeInputs<'i, F>,
    sums: &'r mut (F, F),
}
impl<F: Float> Kernel for ForwardKernel<'_, '_, F> {
    #[inline(always)]
    fn run(self) {
        *self.sums = self.run.forward_body(self.tape, self.inp);
    }
}

/// [`TapeRun::reverse_scaled`] compiled for the CPU's widest vectors.
struct ReverseKernel<'r, 'i, 'l, F> {
    run: &'r mut TapeRun<F>,
    tape: &'r Tape,
    inp: &'r TapeInputs<'i, F>,
    leaf_adj: &'r mut [&'l mut [F]],
    param_adj: &'r mut [F],
    scale: F,
}
impl<F: Float> Kernel for ReverseKernel<'_, '_, '_, F> {
    #[inline(always)]
    fn run(self) {
        let (leaves, params) = (self.leaf_adj, self.param_adj);
        (self.run).reverse_body(self.tape, self.inp, leaves, params, self.scale);
    }
}
