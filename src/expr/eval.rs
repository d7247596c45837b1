//! A fast pointwise evaluator for expressions without network leaves: initial states,
//! bed angles, weights, gates. The reachable nodes are put in topological order once; each
//! evaluation is then one pass over a flat list with a reused scratch buffer.

use super::graph::{Graph, Id, Node};
use super::scalar::pow;

/// What an evaluated point provides.
#[derive(Clone, Copy, Debug, Default)]
pub struct Point<'a> {
    /// Coordinate values, by coordinate index.
    pub coords: &'a [f64],
    /// The curriculum window.
    pub window: f64,
    /// Per-point inputs (data columns), by input index.
    pub inputs: &'a [f64],
    /// Values of the trainable constants, by param index.
    pub params: &'a [f64],
}

/// A compiled pointwise evaluator for a few roots.
#[derive(Clone, Debug)]
pub struct PointEval {
    order: Vec<(Id, Node)>,
    slot_of: Vec<u32>,
    roots: Vec<u32>,
    scratch: Vec<f64>,
}

/// An expression reached a network leaf or an integral, which need the batched engine.
#[derive(Clone, Debug, PartialEq)]
pub struct NotPointwise;

impl PointEval {
    /// Prepares evaluation of `roots`; fails if they depend on network outputs or integrals.
    pub fn new(g: &Graph, roots: &[Id]) -> Result<PointEval, NotPointwise> {
        let ids = g.reachable(roots);
        let mut slot_of = vec![u32::MAX; g.len()];
        let mut order = Vec::with_capacity(ids.len());
        for (k, &id) in ids.iter().enumerate() {
            let n = g.node(id);
            if matches!(n, Node::Leaf(_) | Node::Integral(..)) {
                return Err(NotPointwise);
            }
            slot_of[id.index()] = k as u32;
            order.push((id, n));
        }
        let roots = roots.iter().map(|r| slot_of[r.index()]).collect();
        let scratch = vec![0.0; order.len()];
        Ok(PointEval {
            order,
            slot_of,
            roots,
            scratch,
        })
    }

    /// Evaluates every root at one point; results in root order.
    pub fn eval(&mut self, p: Point<'_>) -> Vec<f64> {
        self.run(p);
        self.roots
            .iter()
            .map(|&r| self.scratch[r as usize])
            .collect()
    }

    /// Evaluates the first root at one point.
    pub fn eval1(&mut self, p: Point<'_>) -> f64 {
        self.run(p);
        self.scratch[self.roots[0] as usize]
    }

    fn run(&mut self, p: Point<'_>) {
        let s = &mut self.scratch;
        let slot = |id: Id| self.slot_of[id.index()] as usize;
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        for k in 0..self.order.len() {
            let v = match self.order[k].1 {
                Node::Const(bits) => f64::from_bits(bits),
                Node::Coord(c) => p.coords[c as usize],
                Node::Window => p.window,
                Node::Param(k) => p.params[k as usize],
                Node::Input(i) => p.inputs[i as usize],
                Node::Leaf(_) | Node::Integral(..) => unreachable!("rejected in new"),
                Node::Neg(a) => -s[slot(a)],
                Node::Add(a, c) => s[slot(a)] + s[slot(c)],
                Node::Sub(a, c) => s[slot(a)] - s[slot(c)],
                Node::Mul(a, c) => s[slot(a)] * s[slot(c)],
                Node::Div(a, c) => s[slot(a)] / s[slot(c)],
                Node::Pow(a, c) => pow(s[slot(a)], s[slot(c)]),
                Node::Call1(f, a) => f.eval(&[s[slot(a)]]),
                Node::Call2(f, a, c) => f.eval(&[s[slot(a)], s[slot(c)]]),
                Node::Cmp(op, a, c) => b(op.apply(s[slot(a)], s[slot(c)])),
                Node::And(a, c) => b(s[slot(a)] != 0.0 && s[slot(c)] != 0.0),
                Node::Or(a, c) => b(s[slot(a)] != 0.0 || s[slot(c)] != 0.0),
                Node::Not(a) => b(s[slot(a)] == 0.0),
            };
            s[k] = v;
        }
    }
}

/// Evaluates one expression at one point (convenience for tests and one-off values).
pub fn eval_at(g: &Graph, id: Id, p: Point<'_>) -> Result<f64, NotPointwise> {
    Ok(PointEval::new(g, &[id])?.eval1(p))
}
