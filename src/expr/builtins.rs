//! The one table of built-in functions: name, arity, value and derivative rule.
//!
//! The spec checker reads arity from here, the evaluator and the tape read values from here,
//! and [`super::diff`] reads derivative rules from here, so adding a function is one entry.

use super::graph::{CmpOp, Graph, Id};

/// A built-in function of the spec language.
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub enum Fun {
    /// sin(a)
    Sin,
    /// cos(a)
    Cos,
    /// tan(a)
    Tan,
    /// e^a
    Exp,
    /// natural log
    Log,
    /// square root
    Sqrt,
    /// |a|
    Abs,
    /// hyperbolic tangent
    Tanh,
    /// logistic 1 / (1 + e^-a)
    Sigmoid,
    /// softplus(z, β) = ln(1 + e^{βz}) / β
    Softplus,
    /// max(a, b)
    Max,
    /// min(a, b)
    Min,
}

/// One row of the table.
pub struct Builtin {
    /// The function.
    pub fun: Fun,
    /// Its name in a spec.
    pub name: &'static str,
    /// Number of arguments.
    pub arity: usize,
    /// The derivative rule in words (for `talus check --builtins` and the docs).
    pub rule: &'static str,
}

/// Every built-in, in the order the docs list them.
pub const BUILTINS: &[Builtin] = &[
    Builtin {
        fun: Fun::Sin,
        name: "sin",
        arity: 1,
        rule: "d sin(a) = cos(a) da",
    },
    Builtin {
        fun: Fun::Cos,
        name: "cos",
        arity: 1,
        rule: "d cos(a) = -sin(a) da",
    },
    Builtin {
        fun: Fun::Tan,
        name: "tan",
        arity: 1,
        rule: "d tan(a) = (1 + tan(a)^2) da",
    },
    Builtin {
        fun: Fun::Exp,
        name: "exp",
        arity: 1,
        rule: "d exp(a) = exp(a) da",
    },
    Builtin {
        fun: Fun::Log,
        name: "log",
        arity: 1,
        rule: "d log(a) = da / a",
    },
    Builtin {
        fun: Fun::Sqrt,
        name: "sqrt",
        arity: 1,
        rule: "d sqrt(a) = da / (2 sqrt(a))",
    },
    Builtin {
        fun: Fun::Abs,
        name: "abs",
        arity: 1,
        rule: "d abs(a) = ([a > 0] - [a < 0]) da",
    },
    Builtin {
        fun: Fun::Tanh,
        name: "tanh",
        arity: 1,
        rule: "d tanh(a) = (1 - tanh(a)^2) da",
    },
    Builtin {
        fun: Fun::Sigmoid,
        name: "sigmoid",
        arity: 1,
        rule: "d sigmoid(a) = sigmoid(a) (1 - sigmoid(a)) da",
    },
    Builtin {
        fun: Fun::Softplus,
        name: "softplus",
        arity: 2,
        rule: "d softplus(z, b) = sigmoid(b z) dz + (z sigmoid(b z) - softplus(z, b)) / b db",
    },
    Builtin {
        fun: Fun::Max,
        name: "max",
        arity: 2,
        rule: "d max(a, b) = [a >= b] da + [a < b] db",
    },
    Builtin {
        fun: Fun::Min,
        name: "min",
        arity: 2,
        rule: "d min(a, b) = [a <= b] da + [a > b] db",
    },
];

/// Logistic function, computed without overflow for large |a|.
pub fn sigmoid(a: f64) -> f64 {
    if a >= 0.0 {
        1.0 / (1.0 + (-a).exp())
    } else {
        let e = a.exp();
        e / (1.0 + e)
    }
}

/// softplus_β(z) = ln(1 + e^{βz}) / β, computed without overflow.
pub fn softplus(z: f64, beta: f64) -> f64 {
    let bz = beta * z;
    let lse = if bz > 0.0 {
        bz + (-bz).exp().ln_1p()
    } else {
        bz.exp().ln_1p()
    };
    lse / beta
}

impl Fun {
    /// Looks a built-in up by its spec name.
    pub fn by_name(name: &str) -> Option<&'static Builtin> {
        BUILTINS.iter().find(|b| b.name == name)
    }

    /// This function's table row.
    pub fn info(self) -> &'static Builtin {
        BUILTINS
            .iter()
            .find(|b| b.fun == self)
            .expect("every Fun has a table row")
    }

    /// Spec name.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Number of arguments.
    pub fn arity(self) -> usize {
        self.info().arity
    }

    /// Value at the given arguments.
    pub fn eval(self, a: &[f64]) -> f64 {
        match self {
            Fun::Sin => a[0].sin(),
            Fun::Cos => a[0].cos(),
            Fun::Tan => a[0].tan(),
            Fun::Exp => a[0].exp(),
            Fun::Log => a[0].ln(),
            Fun::Sqrt => a[0].sqrt(),
            Fun::Abs => a[0].abs(),
            Fun::Tanh => a[0].tanh(),
            Fun::Sigmoid => sigmoid(a[0]),
            Fun::Softplus => softplus(a[0], a[1]),
            Fun::Max => a[0].max(a[1]),
            Fun::Min => a[0].min(a[1]),
        }
    }

    /// The derivative of `self(args)` given the derivatives `dargs` of its arguments, built
    /// as graph nodes (chain rule). `this` is the node of the call itself, reused where the
    /// rule mentions the function's own value (exp, tanh, sigmoid, tan).
    pub fn derivative(self, g: &mut Graph, this: Id, args: &[Id], dargs: &[Id]) -> Id {
        let one = g.constant(1.0);
        match self {
            Fun::Sin => {
                let c = g.call(Fun::Cos, &[args[0]]);
                g.mul(c, dargs[0])
            }
            Fun::Cos => {
                let s = g.call(Fun::Sin, &[args[0]]);
                let p = g.mul(s, dargs[0]);
                g.neg(p)
            }
            Fun::Tan => {
                let two = g.constant(2.0);
                let t2 = g.pow(this, two);
                let f = g.add(one, t2);
                g.mul(f, dargs[0])
            }
            Fun::Exp => g.mul(this, dargs[0]),
            Fun::Log => g.div(dargs[0], args[0]),
            Fun::Sqrt => {
                let two = g.constant(2.0);
                let den = g.mul(two, this);
                g.div(dargs[0], den)
            }
            Fun::Abs => {
                let zero = g.constant(0.0);
                let pos = g.cmp(CmpOp::Gt, args[0], zero);
                let neg = g.cmp(CmpOp::Lt, args[0], zero);
                let sign = g.sub(pos, neg);
                g.mul(sign, dargs[0])
            }
            Fun::Tanh => {
                let two = g.constant(2.0);
                let t2 = g.pow(this, two);
                let f = g.sub(one, t2);
                g.mul(f, dargs[0])
            }
            Fun::Sigmoid => {
                let c = g.sub(one, this);
                let f = g.mul(this, c);
                g.mul(f, dargs[0])
            }
            Fun::Softplus => {
                let (z, b) = (args[0], args[1]);
                let bz = g.mul(b, z);
                let s = g.call(Fun::Sigmoid, &[bz]);
                let dz = g.mul(s, dargs[0]);
                if g.as_const(dargs[1]) == Some(0.0) {
                    return dz;
                }
                let zs = g.mul(z, s);
                let num = g.sub(zs, this);
                let q = g.div(num, b);
                let db = g.mul(q, dargs[1]);
                g.add(dz, db)
            }
            Fun::Max | Fun::Min => {
                let (op_a, op_b) = if self == Fun::Max {
                    (CmpOp::Ge, CmpOp::Lt)
                } else {
                    (CmpOp::Le, CmpOp::Gt)
                };
                let ia = g.cmp(op_a, args[0], args[1]);
                let ib = g.cmp(op_b, args[0], args[1]);
                let ta = g.mul(ia, dargs[0]);
                let tb = g.mul(ib, dargs[1]);
                g.add(ta, tb)
            }
        }
    }
}
