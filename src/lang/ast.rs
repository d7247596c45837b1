//! The syntax tree of a `.pinn` file: what was written, with byte spans, before any name is
//! resolved. Every node that a diagnostic may point at carries a [`Span`].

/// A byte range in the source text.
#[derive(Copy, Clone, PartialEq, Eq, Debug, Default, Hash)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

/// A name as written.
#[derive(Clone, PartialEq, Debug)]
pub struct Name {
    /// The identifier.
    pub text: String,
    /// Where it is.
    pub span: Span,
}

/// Angle units accepted after a number literal.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum Unit {
    /// Degrees: the literal is multiplied by π/180.
    Deg,
    /// Radians: the literal is taken as is.
    Rad,
}

/// Binary operators.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `^`
    Pow,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `and`
    And,
    /// `or`
    Or,
}

impl BinOp {
    /// Whether the operator yields a truth value.
    pub fn is_logical(self) -> bool {
        !matches!(
            self,
            BinOp::Add | BinOp::Sub | BinOp::Mul | BinOp::Div | BinOp::Pow
        )
    }
}

/// An expression.
#[derive(Clone, PartialEq, Debug)]
pub struct Expr {
    /// What kind.
    pub kind: ExprKind,
    /// Where.
    pub span: Span,
}

/// Expression kinds.
#[derive(Clone, PartialEq, Debug)]
pub enum ExprKind {
    /// A number literal.
    Num(f64),
    /// `e deg` / `e rad`: valid only directly after a number literal (checked later, so the
    /// message can say so instead of a bare syntax error).
    Unit(Box<Expr>, Unit, Span),
    /// A name.
    Name(Name),
    /// `f(a, b, ...)`
    Call(Name, Vec<Expr>),
    /// `-a`
    Neg(Box<Expr>),
    /// `not a`
    Not(Box<Expr>),
    /// `a op b`
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// `[cond]`: a 0/1 indicator.
    Indicator(Box<Expr>),
}

/// A settings value: the right-hand side of `key = value` in network, data, train and
/// evaluate entries.
#[derive(Clone, PartialEq, Debug)]
pub enum SValue {
    /// `"text"`
    Str(String, Span),
    /// `[a, b, c]`
    List(Vec<SValue>, Span),
    /// `[a; n]`: `a` repeated `n` times.
    Repeat(Box<SValue>, Expr, Span),
    /// `name(args)`
    Object(Object),
    /// Any expression (numbers, names, calls).
    Expr(Expr),
}

impl SValue {
    /// Where the value is.
    pub fn span(&self) -> Span {
        match self {
            SValue::Str(_, s) | SValue::List(_, s) | SValue::Repeat(_, _, s) => *s,
            SValue::Object(o) => o.span,
            SValue::Expr(e) => e.span,
        }
    }
}

/// `name(arg, key = value, ...)`
#[derive(Clone, PartialEq, Debug)]
pub struct Object {
    /// The object's kind (`mlp`, `adam`, `rows`, ...).
    pub name: Name,
    /// Positional and named arguments in order.
    pub args: Vec<Arg>,
    /// Where.
    pub span: Span,
}

impl Object {
    /// The object as a function call, when every argument is a positional expression (a
    /// setting `f(x, t)` parses as an object, but may be meant as a call of the spec's `f`).
    pub fn as_call(&self) -> Option<Expr> {
        let args = self
            .args
            .iter()
            .map(|a| match (&a.key, &a.value) {
                (None, SValue::Expr(e)) => Some(e.clone()),
                (None, SValue::Object(o)) => o.as_call(),
                _ => None,
            })
            .collect::<Option<Vec<Expr>>>()?;
        Some(Expr {
            kind: ExprKind::Call(self.name.clone(), args),
            span: self.span,
        })
    }
}

/// One argument of an object or one entry of a phase: `value` or `key = value`.
#[derive(Clone, PartialEq, Debug)]
pub struct Arg {
    /// The key, for `key = value`.
    pub key: Option<Name>,
    /// The value.
    pub value: SValue,
}

/// A coordinate of the domain.
#[derive(Clone, PartialEq, Debug)]
pub struct CoordDecl {
    /// Marked with `time`.
    pub is_time: bool,
    /// Its name.
    pub name: Name,
    /// Lower bound.
    pub lo: Expr,
    /// Upper bound.
    pub hi: Expr,
}

/// Where a loss term's points come from.
#[derive(Clone, PartialEq, Debug)]
pub enum Points {
    /// `interior(n)`, `rows(data, ...)`, ...
    Object(Object),
    /// `t = 0 (n)`: n points on the slice where a coordinate is fixed.
    Slice {
        /// The fixed coordinate.
        coord: Name,
        /// Its value.
        at: Expr,
        /// How many points.
        count: Expr,
        /// Where.
        span: Span,
    },
    /// `rows(obs, ...) x grid(m)`: a grid over space at each selected row's time.
    RowsGrid {
        /// The row selection (`rows(...)`).
        rows: Object,
        /// Grid points per row.
        grid: Expr,
        /// Where.
        span: Span,
    },
    /// `times(n) x grid(m)`: n sampled times, each with an m-point grid over space.
    Slices {
        /// Number of sampled times.
        times: Expr,
        /// How the times are drawn (`times(16, stratified)`); i.i.d. uniform without it.
        draw: Option<Name>,
        /// Grid points per time.
        grid: Expr,
        /// Where.
        span: Span,
    },
}

/// A top-level item.
#[derive(Clone, PartialEq, Debug)]
pub enum Item {
    /// `domain x in [a, b], t in [c, d]`
    Domain {
        /// The coordinates.
        coords: Vec<CoordDecl>,
        /// Where.
        span: Span,
    },
    /// `const name = expr`
    Const {
        /// Name.
        name: Name,
        /// Value.
        value: Expr,
    },
    /// `param name = initial in [low, high]`
    Param {
        /// Name.
        name: Name,
        /// Initial value.
        init: Expr,
        /// Lower bound.
        lo: Expr,
        /// Upper bound.
        hi: Expr,
        /// Where.
        span: Span,
    },
    /// `network (x, t) -> (zh, u): mlp(...)`
    Network {
        /// Input names.
        inputs: Vec<Name>,
        /// Raw output names.
        outputs: Vec<Name>,
        /// The architecture object.
        arch: Object,
        /// Where.
        span: Span,
    },
    /// `name = expr` (a field or named sub-expression) or `name(params) = expr` (a function).
    Def {
        /// Name.
        name: Name,
        /// Parameters, for a function.
        params: Option<Vec<Name>>,
        /// Body.
        body: Expr,
    },
    /// `equation name: lhs = rhs`
    Equation {
        /// Name.
        name: Name,
        /// Left side.
        lhs: Expr,
        /// Right side.
        rhs: Expr,
    },
    /// `data name = csv("path", ...)`
    Data {
        /// Name.
        name: Name,
        /// The source object.
        source: Object,
    },
    /// `loss name on points [where cond] [, weight w]: body`
    Loss {
        /// Name.
        name: Name,
        /// Points.
        points: Points,
        /// Row/point gate.
        gate: Option<Expr>,
        /// Weight.
        weight: Option<Expr>,
        /// Options after the weight, e.g. `causal(slabs = 16, eps = 1)`.
        options: Vec<Object>,
        /// Body.
        body: Expr,
        /// Where the whole item is.
        span: Span,
    },
    /// `monitor name = reduce(expr) on points`
    Monitor {
        /// Name.
        name: Name,
        /// The reduction (`max`, `min`, `mean`).
        reduce: Name,
        /// The expression reduced.
        body: Expr,
        /// Where it is evaluated.
        points: Points,
        /// Where the whole item is.
        span: Span,
    },
    /// `train { guard ... phase ... }`
    Train {
        /// The phases in order.
        phases: Vec<Phase>,
        /// The guards in order.
        guards: Vec<Guard>,
        /// Where.
        span: Span,
    },
    /// `evaluate { key = value ... }`
    Evaluate {
        /// The settings.
        settings: Vec<Arg>,
        /// Where.
        span: Span,
    },
}

/// `phase name: entry, entry, ...`
#[derive(Clone, PartialEq, Debug)]
pub struct Phase {
    /// Name.
    pub name: Name,
    /// Entries: an optimiser object and `key = value` settings.
    pub entries: Vec<Arg>,
    /// Where.
    pub span: Span,
}

/// `guard condition, key = value, ...`
#[derive(Clone, PartialEq, Debug)]
pub struct Guard {
    /// The condition that must hold.
    pub condition: Expr,
    /// Its settings (`every`, `retries`, ...).
    pub settings: Vec<Arg>,
    /// Where.
    pub span: Span,
}

/// A parsed file.
#[derive(Clone, PartialEq, Debug, Default)]
pub struct SpecFile {
    /// Items in source order.
    pub items: Vec<Item>,
}
