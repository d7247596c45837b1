//! The one table of built-ins: every function the spec language knows, with its name, arity,
//! a one-line doc, its value kernel and its partial-derivative kernel, and the language's
//! other built-in forms (`d`, `integral`, `window`, `pi`).
//!
//! The kernels are written once and serve every evaluator:
//! - [`Fun::value`] is generic over a [`Real`], the elementary functions of one float type:
//!   [`Exact`] (f64, the standard library's functions) for constant folding and the pointwise
//!   evaluator, the engine's vectorisable versions for the tape;
//! - [`Fun::partial`] is generic over an [`Algebra`]: numbers (the tape's reverse pass) or
//!   graph nodes (the symbolic derivative of [`super::diff`]), so the derivative the compiler
//!   prints is the one the engine computes.
//!
//! A new built-in is one row of the `builtins!` list below plus one arm in each of the two
//! kernels; the compiler points at every match that misses it. `talus builtins` prints the
//! table, with each partial derivative built and printed from its kernel.

use std::marker::PhantomData;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::scalar::CmpOp;

/// One row of the function table.
#[derive(Debug)]
pub struct Builtin {
    /// The function.
    pub fun: Fun,
    /// Its name in a spec.
    pub name: &'static str,
    /// Number of arguments.
    pub arity: usize,
    /// What it computes, in one line.
    pub doc: &'static str,
}

/// Defines [`Fun`], [`BUILTINS`] and the `each_fun!` dispatch from one list. `$d` is a `$`
/// token, so the generated macro can have metavariables of its own.
macro_rules! builtins {
    ($d:tt $( $v:ident $name:literal $arity:literal $doc:literal ),* $(,)?) => {
        /// A built-in function of the spec language.
        #[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
        pub enum Fun {
            $( #[doc = $doc] $v, )*
        }

        /// Every built-in function, in the order the docs list them.
        pub const BUILTINS: &[Builtin] = &[
            $( Builtin { fun: Fun::$v, name: $name, arity: $arity, doc: $doc }, )*
        ];

        /// `$body` with `$g` bound to the built-in `$f` as a constant: one match arm per
        /// built-in, so a loop inside `$body` is compiled once per function (no dispatch per
        /// element).
        macro_rules! each_fun {
            ($d f:expr, $d g:ident => $d body:expr) => {
                match $d f {
                    $( $d crate::expr::Fun::$v => {
                        let $d g = $d crate::expr::Fun::$v;
                        $d body
                    } )*
                }
            };
        }
        pub(crate) use each_fun;
    };
}

builtins! { $
    Sin "sin" 1 "sine of a (radians)",
    Cos "cos" 1 "cosine of a (radians)",
    Tan "tan" 1 "tangent of a (radians)",
    Exp "exp" 1 "e to the power a",
    Log "log" 1 "natural logarithm of a",
    Sqrt "sqrt" 1 "square root of a",
    Abs "abs" 1 "absolute value of a",
    Tanh "tanh" 1 "hyperbolic tangent of a",
    Sigmoid "sigmoid" 1 "logistic function 1 / (1 + e^-a), without overflow",
    Softplus "softplus" 2 "softplus(a, b) = ln(1 + e^(b a)) / b, a smooth max(a, 0) of sharpness b",
    Max "max" 2 "the larger of a and b",
    Min "min" 2 "the smaller of a and b",
}

/// A language form that is not a function of numbers: derivatives, integrals, constants.
/// The checker gives each its meaning; the table names them so that no spec can redefine
/// them and the reference can list them.
#[derive(Debug)]
pub struct Form {
    /// The name a spec may not redefine (`d<coordinate>` stands for one per coordinate).
    pub name: &'static str,
    /// How it is written.
    pub usage: &'static str,
    /// What it means.
    pub doc: &'static str,
}

/// The language's built-in forms.
pub const FORMS: &[Form] = &[
    Form {
        name: "d",
        usage: "d(f, x) or d(f, x, n)",
        doc: "n-th partial derivative of f along coordinate x (n = 1 by default)",
    },
    Form {
        name: "d<coordinate>",
        usage: "dx(f), dt(f), ...",
        doc: "first derivative along a coordinate: dx(f) = d(f, x)",
    },
    Form {
        name: "integral",
        usage: "integral(f, x)",
        doc: "trapezoid integral of f over the grid of a `times(n) x grid(m)` term",
    },
    Form {
        name: "window",
        usage: "window",
        doc: "the curriculum's current time window (in loss bodies, weights and conditions)",
    },
    Form {
        name: "pi",
        usage: "pi",
        doc: "3.14159...",
    },
];

/// The elementary functions of one float type, the building blocks of the value kernels.
/// Arithmetic and comparison come from the type itself.
pub trait Real {
    /// The float type.
    type F: Copy
        + PartialOrd
        + Add<Output = Self::F>
        + Sub<Output = Self::F>
        + Mul<Output = Self::F>
        + Div<Output = Self::F>
        + Neg<Output = Self::F>;
    /// A constant.
    fn num(c: f64) -> Self::F;
    /// sin x
    fn sin(x: Self::F) -> Self::F;
    /// cos x
    fn cos(x: Self::F) -> Self::F;
    /// tan x
    fn tan(x: Self::F) -> Self::F;
    /// e^x
    fn exp(x: Self::F) -> Self::F;
    /// ln x
    fn ln(x: Self::F) -> Self::F;
    /// √x
    fn sqrt(x: Self::F) -> Self::F;
    /// |x|
    fn abs(x: Self::F) -> Self::F;
    /// tanh x
    fn tanh(x: Self::F) -> Self::F;
    /// ln(1 + e^x), without overflow.
    fn ln_1p_exp(x: Self::F) -> Self::F;
    /// The logistic function 1 / (1 + e^-x), without overflow. Elementary here rather than
    /// composed in the kernel, so each float type keeps the rounding it has always had.
    fn sigmoid(x: Self::F) -> Self::F;
    /// max(x, y)
    fn max(x: Self::F, y: Self::F) -> Self::F;
    /// min(x, y)
    fn min(x: Self::F, y: Self::F) -> Self::F;
}

/// f64 with the standard library's functions: constant folding and the pointwise evaluator
/// (initial states, bed angles, weights), where exactness matters more than speed.
pub struct Exact;

impl Real for Exact {
    type F = f64;
    fn num(c: f64) -> f64 {
        c
    }
    fn sin(x: f64) -> f64 {
        x.sin()
    }
    fn cos(x: f64) -> f64 {
        x.cos()
    }
    fn tan(x: f64) -> f64 {
        x.tan()
    }
    fn exp(x: f64) -> f64 {
        x.exp()
    }
    fn ln(x: f64) -> f64 {
        x.ln()
    }
    fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    fn abs(x: f64) -> f64 {
        x.abs()
    }
    fn tanh(x: f64) -> f64 {
        x.tanh()
    }
    fn ln_1p_exp(x: f64) -> f64 {
        x.max(0.0) + (-x.abs()).exp().ln_1p()
    }
    fn sigmoid(x: f64) -> f64 {
        // e^-|x| never overflows: σ(x) = 1/(1+e) for x >= 0, e/(1+e) below.
        let e = (-x.abs()).exp();
        if x >= 0.0 {
            1.0 / (1.0 + e)
        } else {
            e / (1.0 + e)
        }
    }
    fn max(x: f64, y: f64) -> f64 {
        x.max(y)
    }
    fn min(x: f64, y: f64) -> f64 {
        x.min(y)
    }
}

/// What a partial-derivative kernel computes with: numbers, or nodes of a graph.
pub trait Algebra {
    /// A value: a number, or a node id.
    type V: Copy;
    /// A constant.
    fn num(&mut self, c: f64) -> Self::V;
    /// a + b
    fn add(&mut self, a: Self::V, b: Self::V) -> Self::V;
    /// a - b
    fn sub(&mut self, a: Self::V, b: Self::V) -> Self::V;
    /// a · b
    fn mul(&mut self, a: Self::V, b: Self::V) -> Self::V;
    /// a / b
    fn div(&mut self, a: Self::V, b: Self::V) -> Self::V;
    /// -a
    fn neg(&mut self, a: Self::V) -> Self::V;
    /// The indicator [a op b]: 1 where it holds, else 0.
    fn ind(&mut self, op: CmpOp, a: Self::V, b: Self::V) -> Self::V;
    /// A built-in at these arguments (`b` is ignored by one-argument functions).
    fn call(&mut self, f: Fun, a: Self::V, b: Self::V) -> Self::V;
}

/// The numbers of a [`Real`] as an [`Algebra`].
pub struct Numbers<R>(PhantomData<R>);

impl<R> Default for Numbers<R> {
    fn default() -> Self {
        Numbers(PhantomData)
    }
}

impl<R: Real> Algebra for Numbers<R> {
    type V = R::F;
    #[inline(always)]
    fn num(&mut self, c: f64) -> R::F {
        R::num(c)
    }
    #[inline(always)]
    fn add(&mut self, a: R::F, b: R::F) -> R::F {
        a + b
    }
    #[inline(always)]
    fn sub(&mut self, a: R::F, b: R::F) -> R::F {
        a - b
    }
    #[inline(always)]
    fn mul(&mut self, a: R::F, b: R::F) -> R::F {
        a * b
    }
    #[inline(always)]
    fn div(&mut self, a: R::F, b: R::F) -> R::F {
        a / b
    }
    #[inline(always)]
    fn neg(&mut self, a: R::F) -> R::F {
        -a
    }
    #[inline(always)]
    fn ind(&mut self, op: CmpOp, a: R::F, b: R::F) -> R::F {
        R::num(if op.apply(a, b) { 1.0 } else { 0.0 })
    }
    #[inline(always)]
    fn call(&mut self, f: Fun, a: R::F, b: R::F) -> R::F {
        f.value::<R>(a, b)
    }
}

impl Fun {
    /// Looks a built-in up by its spec name.
    pub fn by_name(name: &str) -> Option<&'static Builtin> {
        BUILTINS.iter().find(|b| b.name == name)
    }

    /// This function's table row.
    pub fn info(self) -> &'static Builtin {
        // The table is generated with the enum, in the same order.
        &BUILTINS[self as usize]
    }

    /// Spec name.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Number of arguments.
    pub fn arity(self) -> usize {
        self.info().arity
    }

    /// The value kernel: `self(a, b)` (`b` is ignored by one-argument functions).
    #[inline(always)]
    pub fn value<R: Real>(self, a: R::F, b: R::F) -> R::F {
        match self {
            Fun::Sin => R::sin(a),
            Fun::Cos => R::cos(a),
            Fun::Tan => R::tan(a),
            Fun::Exp => R::exp(a),
            Fun::Log => R::ln(a),
            Fun::Sqrt => R::sqrt(a),
            Fun::Abs => R::abs(a),
            Fun::Tanh => R::tanh(a),
            Fun::Sigmoid => R::sigmoid(a),
            Fun::Softplus => R::ln_1p_exp(b * a) / b,
            Fun::Max => R::max(a, b),
            Fun::Min => R::min(a, b),
        }
    }

    /// The partial-derivative kernel: ∂ self(a, b) / ∂(argument `arg`), given the
    /// arguments and the call's own value `out` (reused where the derivative mentions it).
    /// Built from numbers it is the derivative's value; built from graph nodes, the
    /// symbolic derivative.
    #[inline(always)]
    pub fn partial<A: Algebra>(self, m: &mut A, arg: usize, a: A::V, b: A::V, out: A::V) -> A::V {
        match (self, arg) {
            (Fun::Sin, _) => m.call(Fun::Cos, a, a),
            (Fun::Cos, _) => {
                let s = m.call(Fun::Sin, a, a);
                m.neg(s)
            }
            (Fun::Tan, _) => {
                // 1 + tan², from the call's own value.
                let (one, sq) = (m.num(1.0), m.mul(out, out));
                m.add(one, sq)
            }
            (Fun::Exp, _) => out,
            (Fun::Log, _) => {
                let one = m.num(1.0);
                m.div(one, a)
            }
            (Fun::Sqrt, _) => {
                let (one, two) = (m.num(1.0), m.num(2.0));
                let den = m.mul(two, out);
                m.div(one, den)
            }
            (Fun::Abs, _) => {
                let zero = m.num(0.0);
                let pos = m.ind(CmpOp::Gt, a, zero);
                let neg = m.ind(CmpOp::Lt, a, zero);
                m.sub(pos, neg)
            }
            (Fun::Tanh, _) => {
                let (one, sq) = (m.num(1.0), m.mul(out, out));
                m.sub(one, sq)
            }
            (Fun::Sigmoid, _) => {
                let one = m.num(1.0);
                let c = m.sub(one, out);
                m.mul(out, c)
            }
            (Fun::Softplus, k) => {
                let bz = m.mul(b, a);
                let s = m.call(Fun::Sigmoid, bz, bz);
                if k == 0 {
                    return s;
                }
                // ∂/∂b = (a σ(b a) - softplus(a, b)) / b
                let zs = m.mul(a, s);
                let num = m.sub(zs, out);
                m.div(num, b)
            }
            (Fun::Max, 0) => m.ind(CmpOp::Ge, a, b),
            (Fun::Max, _) => m.ind(CmpOp::Lt, a, b),
            (Fun::Min, 0) => m.ind(CmpOp::Le, a, b),
            (Fun::Min, _) => m.ind(CmpOp::Gt, a, b),
        }
    }

    /// Value at the given arguments, in f64 with the standard library's functions.
    pub fn eval(self, args: &[f64]) -> f64 {
        let a = args[0];
        self.value::<Exact>(a, args.get(1).copied().unwrap_or(a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_follows_the_enum() {
        for (k, b) in BUILTINS.iter().enumerate() {
            assert_eq!(b.fun as usize, k, "{}", b.name);
            assert_eq!(Fun::by_name(b.name).map(|r| r.fun), Some(b.fun));
        }
    }

    /// Every partial kernel against a central difference of the value kernel.
    #[test]
    fn partials_match_finite_differences_of_values() {
        let points: &[(f64, f64)] = &[(0.3, 2.0), (-0.7, 3.0), (1.9, 0.5), (0.45, -1.2)];
        for b in BUILTINS {
            for &(x, y) in points {
                let (x, y) = if matches!(b.fun, Fun::Log | Fun::Sqrt) {
                    (x.abs() + 0.1, y)
                } else {
                    (x, y)
                };
                let out = b.fun.eval(&[x, y]);
                for arg in 0..b.arity {
                    let h = 1e-6;
                    let at = |d: f64| {
                        let (p, q) = if arg == 0 { (x + d, y) } else { (x, y + d) };
                        b.fun.eval(&[p, q])
                    };
                    let fd = (at(h) - at(-h)) / (2.0 * h);
                    let mut m = Numbers::<Exact>::default();
                    let p = b.fun.partial(&mut m, arg, x, y, out);
                    assert!(
                        (p - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
                        "d{}/d arg {arg} at ({x}, {y}): kernel {p}, difference {fd}",
                        b.name
                    );
                }
            }
        }
    }

    #[test]
    fn sigmoid_and_softplus_do_not_overflow() {
        assert_eq!(Fun::Sigmoid.eval(&[-1000.0]), 0.0);
        assert_eq!(Fun::Sigmoid.eval(&[1000.0]), 1.0);
        assert_eq!(Fun::Softplus.eval(&[1000.0, 1.0]), 1000.0);
        assert!(Fun::Softplus.eval(&[-1000.0, 1.0]) >= 0.0);
    }
}
