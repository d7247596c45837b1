//! Arena of hash-consed nodes with smart constructors.
//!
//! Every node is built through a `Graph` method, which (1) folds constants, (2) applies the
//! cheap identities (`x + 0`, `x * 1`, `x * 0`, `x ^ 1`, `--x`, ...) that keep chain-rule
//! expansions from ballooning, and (3) interns the node so equal sub-expressions get one `Id`.
//! Because nodes are immutable and children always exist before parents, `Id` order is a
//! topological order: a parent's id is larger than its children's.

use std::collections::HashMap;

use super::builtins::{Algebra, Fun};
pub use super::deriv::{Deriv, MAX_COORDS};
pub use super::scalar::CmpOp;
use super::scalar::pow;

/// Handle of a node in a [`Graph`].
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Id(pub u32);

impl Id {
    /// Position in the arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Most network outputs a problem may have: a [`Leaf`] holds the output's index in a byte.
pub const MAX_OUTPUTS: usize = u8::MAX as usize + 1;

/// Most trainable constants (`param`s) a problem may have: a [`Node::Param`] holds the index
/// in two bytes.
pub const MAX_PARAMS: usize = u16::MAX as usize + 1;

/// Most evaluation sites a problem may have (its own points count as one): a [`Leaf`] holds
/// the site's index in a byte.
pub const MAX_SITES: usize = u8::MAX as usize + 1;

/// A network output jet: output `output`, differentiated by `deriv`, evaluated at site
/// `site` (site 0 is the loss term's own points; other sites are explicit evaluations such as
/// `h(x_front, t)` at data coordinates).
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Leaf {
    /// Index of the network output.
    pub output: u8,
    /// Derivative multi-index.
    pub deriv: Deriv,
    /// Evaluation site.
    pub site: u8,
}

/// One node of the DAG. Children are `Id`s of earlier nodes.
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// A constant, stored as normalised f64 bits so it can be hashed.
    Const(u64),
    /// Coordinate `c` of the current point.
    Coord(u8),
    /// The training variable `window` (the current curriculum window).
    Window,
    /// Trainable constant `k` (a `param` of the spec): one value for every point, which the
    /// trainer changes and the loss is differentiated by.
    Param(u16),
    /// A per-point input that is not a coordinate: data column `k` of a rows term.
    Input(u32),
    /// A network output jet.
    Leaf(Leaf),
    /// `-a`
    Neg(Id),
    /// `a + b`
    Add(Id, Id),
    /// `a - b`
    Sub(Id, Id),
    /// `a * b`
    Mul(Id, Id),
    /// `a / b`
    Div(Id, Id),
    /// `a ^ b`
    Pow(Id, Id),
    /// A built-in of one argument.
    Call1(Fun, Id),
    /// A built-in of two arguments.
    Call2(Fun, Id, Id),
    /// Indicator `[a op b]` (0 or 1, no gradient).
    Cmp(CmpOp, Id, Id),
    /// Indicator `[a and b]`.
    And(Id, Id),
    /// Indicator `[a or b]`.
    Or(Id, Id),
    /// Indicator `[not a]`.
    Not(Id),
    /// Trapezoid integral of `body` over the grid of coordinate `coord` (a reduction: the
    /// result no longer depends on that coordinate).
    Integral(Id, u8),
}

/// Where a group of network leaves is evaluated: one coordinate expression per network
/// input. Site 0 is always the loss term's own points, `(x, t)`.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub struct Site {
    /// Coordinate value expressions, one per network input.
    pub coords: Vec<Id>,
}

/// The arena: nodes, the interning table and the names used for printing.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    interned: HashMap<Node, Id>,
    /// Coordinate names, by index (`x`, `t`).
    pub coord_names: Vec<String>,
    /// Network output names, by index (`zh`, `u`).
    pub output_names: Vec<String>,
    /// Per-point input names, by index (data columns).
    pub input_names: Vec<String>,
    /// Trainable constant names, by index (the spec's `param`s).
    pub param_names: Vec<String>,
    /// Evaluation sites; index 0 is the term's own points.
    pub sites: Vec<Site>,
}

fn normalise(v: f64) -> u64 {
    // -0.0 and 0.0 must intern to the same node; all NaNs to one.
    if v == 0.0 {
        0.0f64.to_bits()
    } else if v.is_nan() {
        f64::NAN.to_bits()
    } else {
        v.to_bits()
    }
}

impl Graph {
    /// An empty graph for the given coordinate and network-output names.
    pub fn new(coord_names: Vec<String>, output_names: Vec<String>) -> Graph {
        let n = coord_names.len();
        let mut g = Graph {
            coord_names,
            output_names,
            ..Graph::default()
        };
        let own: Vec<Id> = (0..n).map(|c| g.coord(c)).collect();
        g.sites.push(Site { coords: own });
        g
    }

    /// The node behind an id.
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.index()]
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the arena is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Interns a node as given, with no simplification.
    pub fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.interned.get(&node) {
            return id;
        }
        let id = Id(self.nodes.len() as u32);
        self.nodes.push(node);
        self.interned.insert(node, id);
        id
    }

    /// The constant value of a node, if it is a constant.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    fn is(&self, id: Id, v: f64) -> bool {
        self.as_const(id) == Some(v)
    }

    /// A constant.
    pub fn constant(&mut self, v: f64) -> Id {
        self.intern(Node::Const(normalise(v)))
    }

    /// Coordinate `c` at the term's own points.
    pub fn coord(&mut self, c: usize) -> Id {
        let c = u8::try_from(c).ok().filter(|&c| (c as usize) < MAX_COORDS);
        self.intern(Node::Coord(c.expect(
            "at most MAX_COORDS coordinates (the checker refuses more)",
        )))
    }

    /// The curriculum window.
    pub fn window(&mut self) -> Id {
        self.intern(Node::Window)
    }

    /// Trainable constant by name; registers the name on first use.
    pub fn param(&mut self, name: &str) -> Id {
        let k = match self.param_names.iter().position(|n| n == name) {
            Some(k) => k,
            None => {
                self.param_names.push(name.to_string());
                self.param_names.len() - 1
            }
        };
        self.intern(Node::Param(
            u16::try_from(k).expect("at most MAX_PARAMS params (the checker refuses more)"),
        ))
    }

    /// Per-point input (data column) by name; registers the name on first use.
    pub fn input(&mut self, name: &str) -> Id {
        let k = match self.input_names.iter().position(|n| n == name) {
            Some(k) => k,
            None => {
                self.input_names.push(name.to_string());
                self.input_names.len() - 1
            }
        };
        self.intern(Node::Input(
            u32::try_from(k).expect("fewer than 2^32 inputs"),
        ))
    }

    /// A network output jet.
    pub fn leaf(&mut self, output: usize, deriv: Deriv, site: usize) -> Id {
        // The checker refuses specs past these limits, with a diagnostic; a wrapped index
        // would silently read another output or site.
        let output = u8::try_from(output).expect("at most MAX_OUTPUTS network outputs");
        let site = u8::try_from(site).expect("at most MAX_SITES evaluation sites");
        self.intern(Node::Leaf(Leaf {
            output,
            deriv,
            site,
        }))
    }

    /// Interns an evaluation site and returns its index.
    pub fn site(&mut self, coords: Vec<Id>) -> usize {
        let s = Site { coords };
        match self.sites.iter().position(|x| *x == s) {
            Some(k) => k,
            None => {
                self.sites.push(s);
                self.sites.len() - 1
            }
        }
    }

    /// `-a`
    pub fn neg(&mut self, a: Id) -> Id {
        if let Some(v) = self.as_const(a) {
            return self.constant(-v);
        }
        match self.node(a) {
            Node::Neg(inner) => inner,
            Node::Sub(x, y) => self.sub(y, x),
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `a + b`
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x + y),
            (Some(x), None) if x == 0.0 => return b,
            (None, Some(y)) if y == 0.0 => return a,
            _ => {}
        }
        // a + (-b) = a - b keeps printed residuals readable and saves a node.
        if let Node::Neg(nb) = self.node(b) {
            return self.sub(a, nb);
        }
        if let Some((c, r)) = self.negative_scaled(b) {
            let m = self.mul(c, r);
            return self.sub(a, m);
        }
        if let Node::Neg(na) = self.node(a) {
            return self.sub(b, na);
        }
        self.intern(Node::Add(a, b))
    }

    /// `a - b`
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if a == b {
            return self.constant(0.0);
        }
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x - y),
            (Some(x), None) if x == 0.0 => return self.neg(b),
            (None, Some(y)) if y == 0.0 => return a,
            _ => {}
        }
        if let Node::Neg(nb) = self.node(b) {
            return self.add(a, nb);
        }
        if let Some((c, r)) = self.negative_scaled(b) {
            let m = self.mul(c, r);
            return self.add(a, m);
        }
        self.intern(Node::Sub(a, b))
    }

    /// For `c * r` with a negative constant `c`, the constant `-c` and `r`.
    fn negative_scaled(&mut self, id: Id) -> Option<(Id, Id)> {
        if let Node::Mul(l, r) = self.node(id)
            && let Some(c) = self.as_const(l)
            && c < 0.0
        {
            let pos = self.constant(-c);
            return Some((pos, r));
        }
        None
    }

    /// `a * b`
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x * y),
            (Some(x), _) if x == 0.0 => return a,
            (_, Some(y)) if y == 0.0 => return b,
            (Some(x), _) if x == 1.0 => return b,
            (_, Some(y)) if y == 1.0 => return a,
            (Some(x), _) if x == -1.0 => return self.neg(b),
            (_, Some(y)) if y == -1.0 => return self.neg(a),
            // Constants go to the left: `2 * x`, and `c1 * (c2 * x)` folds to `(c1 c2) * x`.
            (None, Some(_)) => return self.mul(b, a),
            (Some(x), None) => {
                if let Node::Mul(l, r) = self.node(b)
                    && let Some(y) = self.as_const(l)
                {
                    let c = self.constant(x * y);
                    return self.mul(c, r);
                }
                if let Node::Neg(inner) = self.node(b) {
                    let c = self.constant(-x);
                    return self.mul(c, inner);
                }
            }
            _ => {}
        }
        // Pull signs out so they cancel: (-a) * b = -(a * b).
        if let Node::Neg(na) = self.node(a) {
            let p = self.mul(na, b);
            return self.neg(p);
        }
        if let Node::Neg(nb) = self.node(b) {
            let p = self.mul(a, nb);
            return self.neg(p);
        }
        // The same for negatively scaled operands: a * (-c r) = -(a * (c r)).
        if self.as_const(a).is_none() {
            if let Some((c, r)) = self.negative_scaled(b) {
                let m = self.mul(c, r);
                let p = self.mul(a, m);
                return self.neg(p);
            }
            if let Some((c, r)) = self.negative_scaled(a) {
                let m = self.mul(c, r);
                let p = self.mul(m, b);
                return self.neg(p);
            }
        }
        if a == b {
            let two = self.constant(2.0);
            return self.pow(a, two);
        }
        self.intern(Node::Mul(a, b))
    }

    /// `a / b`
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x / y),
            (Some(x), _) if x == 0.0 => return a,
            (_, Some(y)) if y == 1.0 => return a,
            (None, Some(y)) => {
                let inv = self.constant(1.0 / y);
                return self.mul(inv, a);
            }
            _ => {}
        }
        if a == b {
            return self.constant(1.0);
        }
        self.intern(Node::Div(a, b))
    }

    /// `a ^ b`
    pub fn pow(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(pow(x, y)),
            (_, Some(y)) if y == 0.0 => return self.constant(1.0),
            (_, Some(y)) if y == 1.0 => return a,
            _ => {}
        }
        // (a^p)^q = a^(pq) for constant integer exponents (exact for any real a).
        if let (Node::Pow(base, p), Some(q)) = (self.node(a), self.as_const(b))
            && let Some(p) = self.as_const(p)
            && p.fract() == 0.0
            && q.fract() == 0.0
        {
            let e = self.constant(p * q);
            return self.pow(base, e);
        }
        self.intern(Node::Pow(a, b))
    }

    /// A built-in call; `args` must match the built-in's arity (the checker sees to it).
    pub fn call(&mut self, f: Fun, args: &[Id]) -> Id {
        assert_eq!(
            args.len(),
            f.arity(),
            "built-in {} called with {} arguments",
            f.name(),
            args.len()
        );
        let consts: Option<Vec<f64>> = args.iter().map(|&a| self.as_const(a)).collect();
        if let Some(vals) = consts {
            return self.constant(f.eval(&vals));
        }
        match args {
            [a] => self.intern(Node::Call1(f, *a)),
            [a, b] => self.intern(Node::Call2(f, *a, *b)),
            _ => unreachable!("every built-in takes one or two arguments"),
        }
    }

    /// Indicator `[a op b]`.
    pub fn cmp(&mut self, op: CmpOp, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(if op.apply(x, y) { 1.0 } else { 0.0 });
        }
        self.intern(Node::Cmp(op, a, b))
    }

    /// Indicator `[a and b]`.
    pub fn and(&mut self, a: Id, b: Id) -> Id {
        if self.is(a, 0.0) || self.is(b, 0.0) {
            return self.constant(0.0);
        }
        if self.is(a, 1.0) {
            return b;
        }
        if self.is(b, 1.0) {
            return a;
        }
        self.intern(Node::And(a, b))
    }

    /// Indicator `[a or b]`.
    pub fn or(&mut self, a: Id, b: Id) -> Id {
        if self.is(a, 1.0) || self.is(b, 1.0) {
            return self.constant(1.0);
        }
        if self.is(a, 0.0) {
            return b;
        }
        if self.is(b, 0.0) {
            return a;
        }
        self.intern(Node::Or(a, b))
    }

    /// Indicator `[not a]`.
    pub fn not(&mut self, a: Id) -> Id {
        if let Some(v) = self.as_const(a) {
            return self.constant(if v != 0.0 { 0.0 } else { 1.0 });
        }
        self.intern(Node::Not(a))
    }

    /// Trapezoid integral of `body` over coordinate `coord`.
    pub fn integral(&mut self, body: Id, coord: usize) -> Id {
        let coord = u8::try_from(coord).expect("at most MAX_COORDS coordinates");
        self.intern(Node::Integral(body, coord))
    }

    /// Children of a node, in order.
    pub fn children(&self, id: Id) -> Vec<Id> {
        match self.node(id) {
            Node::Const(_)
            | Node::Coord(_)
            | Node::Window
            | Node::Param(_)
            | Node::Input(_)
            | Node::Leaf(_) => vec![],
            Node::Neg(a) | Node::Call1(_, a) | Node::Not(a) | Node::Integral(a, _) => vec![a],
            Node::Add(a, b)
            | Node::Sub(a, b)
            | Node::Mul(a, b)
            | Node::Div(a, b)
            | Node::Pow(a, b)
            | Node::Call2(_, a, b)
            | Node::Cmp(_, a, b)
            | Node::And(a, b)
            | Node::Or(a, b) => vec![a, b],
        }
    }

    /// Every node reachable from `roots`, in topological (ascending id) order.
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.index()], true) {
                continue;
            }
            stack.extend(self.children(id));
        }
        (0..self.nodes.len())
            .filter(|&i| seen[i])
            .map(|i| Id(i as u32))
            .collect()
    }

    /// The distinct network leaves reachable from `roots`, sorted.
    pub fn leaves(&self, roots: &[Id]) -> Vec<Leaf> {
        let mut out: Vec<Leaf> = self
            .reachable(roots)
            .into_iter()
            .filter_map(|id| match self.node(id) {
                Node::Leaf(l) => Some(l),
                _ => None,
            })
            .collect();
        out.sort();
        out.dedup();
        out
    }

    /// Whether any node reachable from `root` satisfies `pred`.
    pub fn any(&self, root: Id, pred: impl Fn(&Node) -> bool) -> bool {
        self.reachable(&[root])
            .into_iter()
            .any(|id| pred(&self.node(id)))
    }

    /// Rebuilds `root` with every node passed through `map` first: where `map` returns
    /// `Some`, that replaces the node; otherwise the node is rebuilt from its mapped children
    /// through the smart constructors (so simplifications fire again).
    pub fn rewrite(&mut self, root: Id, map: &mut dyn FnMut(&mut Graph, Node) -> Option<Id>) -> Id {
        let order = self.reachable(&[root]);
        let mut memo: HashMap<Id, Id> = HashMap::with_capacity(order.len());
        for id in order {
            let node = self.node(id);
            let new = match map(self, node) {
                Some(r) => r,
                None => {
                    let m = |x: Id| memo[&x];
                    match node {
                        Node::Const(_)
                        | Node::Coord(_)
                        | Node::Window
                        | Node::Param(_)
                        | Node::Input(_)
                        | Node::Leaf(_) => id,
                        Node::Neg(a) => self.neg(m(a)),
                        Node::Add(a, b) => self.add(m(a), m(b)),
                        Node::Sub(a, b) => self.sub(m(a), m(b)),
                        Node::Mul(a, b) => self.mul(m(a), m(b)),
                        Node::Div(a, b) => self.div(m(a), m(b)),
                        Node::Pow(a, b) => self.pow(m(a), m(b)),
                        Node::Call1(f, a) => self.call(f, &[m(a)]),
                        Node::Call2(f, a, b) => self.call(f, &[m(a), m(b)]),
                        Node::Cmp(op, a, b) => self.cmp(op, m(a), m(b)),
                        Node::And(a, b) => self.and(m(a), m(b)),
                        Node::Or(a, b) => self.or(m(a), m(b)),
                        Node::Not(a) => self.not(m(a)),
                        Node::Integral(a, c) => self.integral(m(a), c as usize),
                    }
                }
            };
            memo.insert(id, new);
        }
        memo[&root]
    }

    /// `root` evaluated at a site: coordinates replaced by the site's coordinate expressions
    /// and every network leaf of site 0 moved to `site`.
    pub fn at_site(&mut self, root: Id, site: usize) -> Id {
        let coords = self.sites[site].coords.clone();
        self.rewrite(root, &mut |g, node| match node {
            Node::Coord(c) => Some(coords[c as usize]),
            Node::Leaf(l) if l.site == 0 => Some(g.leaf(l.output as usize, l.deriv, site)),
            _ => None,
        })
    }
}

/// Graph nodes as an [`Algebra`]: the built-ins' partial-derivative kernels build the
/// symbolic derivative through the same smart constructors as everything else.
impl Algebra for Graph {
    type V = Id;
    fn num(&mut self, c: f64) -> Id {
        self.constant(c)
    }
    fn add(&mut self, a: Id, b: Id) -> Id {
        Graph::add(self, a, b)
    }
    fn sub(&mut self, a: Id, b: Id) -> Id {
        Graph::sub(self, a, b)
    }
    fn mul(&mut self, a: Id, b: Id) -> Id {
        Graph::mul(self, a, b)
    }
    fn div(&mut self, a: Id, b: Id) -> Id {
        Graph::div(self, a, b)
    }
    fn neg(&mut self, a: Id) -> Id {
        Graph::neg(self, a)
    }
    fn ind(&mut self, op: CmpOp, a: Id, b: Id) -> Id {
        self.cmp(op, a, b)
    }
    fn call(&mut self, f: Fun, a: Id, b: Id) -> Id {
        let args = [a, b];
        Graph::call(self, f, &args[..f.arity()])
    }
}
