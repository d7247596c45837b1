//! ∂/∂coordinate by the chain rule.
//!
//! Definitions and output transforms are already inlined when an expression reaches the
//! graph, so differentiating is a single bottom-up pass over the reachable nodes: a network
//! leaf `(j, α)` becomes `(j, α + e_c)`, a coordinate becomes 0 or 1, and every other node
//! combines its children's derivatives through the smart constructors (which fold the zeros
//! away, so untouched branches cost nothing).

use std::collections::HashMap;
use std::fmt;

use super::builtins::Fun;
use super::graph::{Graph, Id, Node};

/// Why an expression cannot be differentiated along a coordinate.
#[derive(Clone, Debug, PartialEq)]
pub enum DiffError {
    /// A data column has no derivative along a coordinate.
    Input(String),
    /// A leaf evaluated at an explicit site (`h(x_front, t)`) does not vary with the term's
    /// own coordinates.
    Site,
}

impl fmt::Display for DiffError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DiffError::Input(name) => write!(f, "data column `{name}` has no derivative"),
            DiffError::Site => write!(
                f,
                "a field evaluated at explicit coordinates has no derivative along the term's coordinates"
            ),
        }
    }
}

/// ∂ root / ∂ coordinate `c`.
pub fn derivative(g: &mut Graph, root: Id, c: usize) -> Result<Id, DiffError> {
    let order = g.reachable(&[root]);
    let mut d: HashMap<Id, Id> = HashMap::with_capacity(order.len());
    let zero = g.constant(0.0);
    for id in order {
        let node = g.node(id);
        let dd = |x: Id| d[&x];
        let r = match node {
            Node::Const(_) | Node::Window | Node::Param(_) => zero,
            // An indicator is piecewise constant; by design a mask passes no gradient.
            Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(_) => zero,
            Node::Coord(k) => g.constant(if k as usize == c { 1.0 } else { 0.0 }),
            Node::Input(k) => return Err(DiffError::Input(g.input_names[k as usize].clone())),
            Node::Leaf(l) => {
                if l.site != 0 {
                    return Err(DiffError::Site);
                }
                g.leaf(l.output as usize, l.deriv.bump(c), 0)
            }
            Node::Neg(a) => g.neg(dd(a)),
            Node::Add(a, b) => g.add(dd(a), dd(b)),
            Node::Sub(a, b) => g.sub(dd(a), dd(b)),
            Node::Mul(a, b) => {
                let l = g.mul(dd(a), b);
                let r = g.mul(a, dd(b));
                g.add(l, r)
            }
            Node::Div(a, b) => {
                // (a/b)' = a'/b - a b' / b^2
                let l = g.div(dd(a), b);
                let two = g.constant(2.0);
                let b2 = g.pow(b, two);
                let ab = g.mul(a, dd(b));
                let r = g.div(ab, b2);
                g.sub(l, r)
            }
            Node::Pow(a, b) => pow_derivative(g, id, a, b, dd(a), dd(b)),
            Node::Call1(f, a) => chain(g, f, id, [a, a], &[dd(a)]),
            Node::Call2(f, a, b) => chain(g, f, id, [a, b], &[dd(a), dd(b)]),
            Node::Integral(body, k) => {
                if k as usize == c {
                    // The integral over coordinate c no longer depends on c.
                    zero
                } else {
                    g.integral(dd(body), k as usize)
                }
            }
        };
        d.insert(id, r);
    }
    Ok(d[&root])
}

/// The chain rule for a built-in call `this = f(args)`: Σ_k ∂f/∂arg_k · darg_k, with each
/// partial from the built-in's own kernel, and only for arguments that vary.
fn chain(g: &mut Graph, f: Fun, this: Id, args: [Id; 2], dargs: &[Id]) -> Id {
    let mut sum = g.constant(0.0);
    for (k, &da) in dargs.iter().enumerate() {
        if g.as_const(da) == Some(0.0) {
            continue;
        }
        let p = f.partial(g, k, args[0], args[1], this);
        // (1 / y) · da is written da / y.
        let term = match g.node(p) {
            Node::Div(one, y) if g.as_const(one) == Some(1.0) => g.div(da, y),
            _ => g.mul(p, da),
        };
        sum = g.add(sum, term);
    }
    sum
}

fn pow_derivative(g: &mut Graph, this: Id, a: Id, b: Id, da: Id, db: Id) -> Id {
    let zero_db = g.as_const(db) == Some(0.0);
    if zero_db {
        // (a^p)' = p a^(p-1) a'
        if g.as_const(da) == Some(0.0) {
            return g.constant(0.0);
        }
        let one = g.constant(1.0);
        let pm1 = g.sub(b, one);
        let ap = g.pow(a, pm1);
        let f = g.mul(b, ap);
        return g.mul(f, da);
    }
    // (a^b)' = a^b (b' ln a + b a' / a)
    let ln_a = g.call(Fun::Log, &[a]);
    let t1 = g.mul(db, ln_a);
    let bda = g.mul(b, da);
    let t2 = g.div(bda, a);
    let s = g.add(t1, t2);
    g.mul(this, s)
}
