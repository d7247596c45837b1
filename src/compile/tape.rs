//! Lowering a loss term's graph to a flat SSA tape of batched operations.
//!
//! Each instruction produces one slot: a scalar (constants, `window` and param arithmetic,
//! computed once per run), a column over the term's points, or — in `times(n) x grid(m)` terms — a
//! column over the sampled times ("groups"), produced from point columns by `Integral`.
//! Instructions come in dependency order, so forward is one loop and reverse the same loop
//! backwards. Hash-consing already shared every common sub-expression; the tape keeps that
//! sharing (one slot per graph node and level).

use std::collections::HashMap;

use crate::expr::{CmpOp, Fun, Graph, Id, Leaf, Node};

/// What a slot holds.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Level {
    /// One value for the whole batch.
    Scalar,
    /// One value per point.
    Point,
    /// One value per sampled time (after an integral over the grid).
    Group,
}

/// An operation; operands are earlier slot indices.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Op {
    /// A constant.
    Const(f64),
    /// The curriculum window.
    Window,
    /// Trainable constant `k`: a scalar that carries a gradient.
    Param(u16),
    /// Coordinate column (at the slot's level: points, or the groups' times).
    Coord(u8),
    /// Data column.
    Input(u32),
    /// Network leaf column: index into [`Tape::leaves`].
    Leaf(u32),
    /// `-a`
    Neg(u32),
    /// `a + b`
    Add(u32, u32),
    /// `a - b`
    Sub(u32, u32),
    /// `a * b`
    Mul(u32, u32),
    /// `a / b`
    Div(u32, u32),
    /// `a ^ c` for a constant exponent.
    PowConst(u32, f64),
    /// `a ^ b`
    Pow(u32, u32),
    /// Built-in of one argument.
    Call1(Fun, u32),
    /// Built-in of two arguments.
    Call2(Fun, u32, u32),
    /// Indicator.
    Cmp(CmpOp, u32, u32),
    /// Indicator `and`.
    And(u32, u32),
    /// Indicator `or`.
    Or(u32, u32),
    /// Indicator `not`.
    Not(u32),
    /// Trapezoid integral of a point column over each group's grid.
    Integral(u32),
}

/// One tape instruction.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Instr {
    /// The operation.
    pub op: Op,
    /// What the result holds.
    pub level: Level,
    /// Whether the result depends on a network leaf or a param (only those slots get
    /// adjoints).
    pub grad: bool,
}

/// A lowered loss term: the body, weight and optional gate share one tape.
#[derive(Clone, Debug)]
pub struct Tape {
    /// Instructions in dependency order.
    pub instrs: Vec<Instr>,
    /// The network leaves read, in the order `Op::Leaf` indexes them.
    pub leaves: Vec<Leaf>,
    /// Slot of the body.
    pub body: u32,
    /// Slot of the weight.
    pub weight: u32,
    /// Slot of the gate (indicator), if any.
    pub gate: Option<u32>,
    /// The level at which the term's mean is taken (points, or groups for integral terms).
    pub level: Level,
}

struct Lowerer<'g> {
    g: &'g Graph,
    instrs: Vec<Instr>,
    leaves: Vec<Leaf>,
    memo: HashMap<(Id, Level), u32>,
}

impl Lowerer<'_> {
    fn push(&mut self, op: Op, level: Level, grad: bool) -> u32 {
        self.instrs.push(Instr { op, level, grad });
        (self.instrs.len() - 1) as u32
    }

    fn lvl(&self, s: u32) -> Level {
        self.instrs[s as usize].level
    }

    fn grad(&self, s: u32) -> bool {
        self.instrs[s as usize].grad
    }

    fn join(&self, a: u32, b: u32) -> Level {
        match (self.lvl(a), self.lvl(b)) {
            (Level::Scalar, l) | (l, Level::Scalar) => l,
            (l, _) => l,
        }
    }

    /// Lowers `id` at `ctx` (Point, or Group outside integrals of an integral term).
    fn lower(&mut self, id: Id, ctx: Level) -> u32 {
        if let Some(&s) = self.memo.get(&(id, ctx)) {
            return s;
        }
        let s = match self.g.node(id) {
            Node::Const(bits) => self.push(Op::Const(f64::from_bits(bits)), Level::Scalar, false),
            Node::Window => self.push(Op::Window, Level::Scalar, false),
            Node::Param(k) => self.push(Op::Param(k), Level::Scalar, true),
            Node::Coord(c) => self.push(Op::Coord(c), ctx, false),
            Node::Input(k) => self.push(Op::Input(k), ctx, false),
            Node::Leaf(l) => {
                let k = match self.leaves.iter().position(|x| *x == l) {
                    Some(k) => k,
                    None => {
                        self.leaves.push(l);
                        self.leaves.len() - 1
                    }
                };
                let k = u32::try_from(k).expect("fewer than 2^32 leaves");
                self.push(Op::Leaf(k), ctx, true)
            }
            Node::Neg(a) => {
                let a = self.lower(a, ctx);
                self.push(Op::Neg(a), self.lvl(a), self.grad(a))
            }
            Node::Add(a, b) => self.binary(a, b, ctx, Op::Add),
            Node::Sub(a, b) => self.binary(a, b, ctx, Op::Sub),
            Node::Mul(a, b) => self.binary(a, b, ctx, Op::Mul),
            Node::Div(a, b) => self.binary(a, b, ctx, Op::Div),
            Node::Pow(a, b) => match self.g.as_const(b) {
                Some(c) => {
                    let a = self.lower(a, ctx);
                    self.push(Op::PowConst(a, c), self.lvl(a), self.grad(a))
                }
                None => self.binary(a, b, ctx, Op::Pow),
            },
            Node::Call1(f, a) => {
                let a = self.lower(a, ctx);
                self.push(Op::Call1(f, a), self.lvl(a), self.grad(a))
            }
            Node::Call2(f, a, b) => self.binary(a, b, ctx, |x, y| Op::Call2(f, x, y)),
            Node::Cmp(op, a, b) => {
                let (a, b) = (self.lower(a, ctx), self.lower(b, ctx));
                self.push(Op::Cmp(op, a, b), self.join(a, b), false)
            }
            Node::And(a, b) => {
                let (a, b) = (self.lower(a, ctx), self.lower(b, ctx));
                self.push(Op::And(a, b), self.join(a, b), false)
            }
            Node::Or(a, b) => {
                let (a, b) = (self.lower(a, ctx), self.lower(b, ctx));
                self.push(Op::Or(a, b), self.join(a, b), false)
            }
            Node::Not(a) => {
                let a = self.lower(a, ctx);
                self.push(Op::Not(a), self.lvl(a), false)
            }
            Node::Integral(body, _) => {
                let b = self.lower(body, Level::Point);
                // A coordinate-only integrand still yields one value per group.
                self.push(Op::Integral(b), Level::Group, self.grad(b))
            }
        };
        self.memo.insert((id, ctx), s);
        s
    }

    fn binary(&mut self, a: Id, b: Id, ctx: Level, op: impl Fn(u32, u32) -> Op) -> u32 {
        let (a, b) = (self.lower(a, ctx), self.lower(b, ctx));
        let level = self.join(a, b);
        let grad = self.grad(a) || self.grad(b);
        self.push(op(a, b), level, grad)
    }
}

/// Lowers one loss term. `integral_term` is true for `times(n) x grid(m)` terms, whose
/// mean is over groups.
pub fn lower_term(g: &Graph, body: Id, weight: Id, gate: Option<Id>, integral_term: bool) -> Tape {
    let ctx = if integral_term {
        Level::Group
    } else {
        Level::Point
    };
    let mut l = Lowerer {
        g,
        instrs: vec![],
        leaves: vec![],
        memo: HashMap::new(),
    };
    let body = l.lower(body, ctx);
    let weight = l.lower(weight, ctx);
    let gate = gate.map(|id| l.lower(id, ctx));
    Tape {
        instrs: l.instrs,
        leaves: l.leaves,
        body,
        weight,
        gate,
        level: ctx,
    }
}
