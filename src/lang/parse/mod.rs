//! Text → [`SpecFile`]: the pest grammar in `grammar/pinn.pest`, a Pratt parser for operator
//! precedence, and syntax errors turned into diagnostics that say "expected …" in words.
//!
//! Pest pairs to syntax tree here; pest errors to diagnostics in words in [`syntax_error`].

use std::sync::LazyLock;

use pest::Parser;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};

use super::ast::*;
use super::diag::Diagnostic;

#[allow(missing_docs)]
mod grammar {
    /// The pest parser generated from `grammar/pinn.pest`.
    #[derive(pest_derive::Parser)]
    #[grammar = "../grammar/pinn.pest"]
    pub struct PinnParser;
}
use grammar::{PinnParser, Rule};

pub(crate) mod syntax_error;
use syntax_error::syntax_error;

static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::op_or, Assoc::Left))
        .op(Op::infix(Rule::op_and, Assoc::Left))
        .op(Op::prefix(Rule::op_not))
        .op(Op::infix(Rule::op_lt, Assoc::Left)
            | Op::infix(Rule::op_le, Assoc::Left)
            | Op::infix(Rule::op_gt, Assoc::Left)
            | Op::infix(Rule::op_ge, Assoc::Left)
            | Op::infix(Rule::op_eq, Assoc::Left)
            | Op::infix(Rule::op_ne, Assoc::Left))
        .op(Op::infix(Rule::op_add, Assoc::Left) | Op::infix(Rule::op_sub, Assoc::Left))
        .op(Op::infix(Rule::op_mul, Assoc::Left) | Op::infix(Rule::op_div, Assoc::Left))
        // Unary minus binds looser than `^`, so -x^2 = -(x^2) as in mathematics.
        .op(Op::prefix(Rule::op_neg))
        .op(Op::infix(Rule::op_pow, Assoc::Right))
        .op(Op::postfix(Rule::unit))
});

/// Parses a whole file. On a syntax error returns that one diagnostic (pest stops at the
/// first error; everything after it is unreliable anyway).
pub fn parse(text: &str) -> Result<SpecFile, Diagnostic> {
    pest::set_error_detail(true);
    check_nesting(text)?;
    let mut pairs = PinnParser::parse(Rule::file, text).map_err(|e| syntax_error(text, e))?;
    let file = pairs.next().expect("file rule yields one pair");
    check_depth(&file)?;
    let items = file
        .into_inner()
        .filter(|p| p.as_rule() != Rule::EOI)
        .map(item)
        .collect();
    Ok(SpecFile { items })
}

/// Parses a settings value (for `--set` overrides of lists and objects).
pub fn parse_svalue(text: &str) -> Result<SValue, Diagnostic> {
    pest::set_error_detail(true);
    check_nesting(text)?;
    let mut pairs =
        PinnParser::parse(Rule::svalue_only, text).map_err(|e| syntax_error(text, e))?;
    let top = pairs.next().expect("svalue_only yields one pair");
    check_depth(&top)?;
    let v = top
        .into_inner()
        .next()
        .expect("svalue_only holds an svalue");
    Ok(svalue(v))
}

/// Parses one expression (a field asked for on the command line, `dx(u)`), with the same
/// nesting limits as a file.
pub fn parse_expr(text: &str) -> Result<Expr, Diagnostic> {
    pest::set_error_detail(true);
    check_nesting(text)?;
    let mut pairs = PinnParser::parse(Rule::expr_only, text).map_err(|e| syntax_error(text, e))?;
    let top = pairs.next().expect("expr_only yields one pair");
    check_depth(&top)?;
    Ok(expr(
        top.into_inner().next().expect("expr_only holds an expr"),
    ))
}

// ---------------------------------------------------------------- nesting limits ------------
//
// The parser, the syntax tree and the checker are recursive, so a pathological input (ten
// thousand `(` or `-`, a sum of fifty thousand terms) would overflow the stack: a crash, not
// an error. Both limits are far beyond any expression a person writes and keep the recursion
// within a small thread stack (2 MiB, the default for spawned threads).

/// Most brackets open at once.
pub const MAX_BRACKETS: usize = 64;
/// Most levels of operators and brackets in one expression.
pub const MAX_EXPR_DEPTH: usize = 256;

/// The characters of `text` that are code: comments (`#` to end of line) and string
/// bodies are skipped, so brackets inside them do not count.
fn code_chars(text: &str) -> impl Iterator<Item = (usize, char)> + '_ {
    let mut chars = text.char_indices();
    std::iter::from_fn(move || {
        loop {
            let (i, c) = chars.next()?;
            let end: fn(char) -> bool = match c {
                '#' => |c| c == '\n',
                '"' => |c| c == '"' || c == '\n',
                _ => return Some((i, c)),
            };
            for (_, c) in chars.by_ref() {
                if end(c) {
                    break;
                }
            }
        }
    })
}

fn check_nesting(text: &str) -> Result<(), Diagnostic> {
    let mut depth = 0usize;
    for (i, c) in code_chars(text) {
        match c {
            '(' | '[' | '{' => {
                depth += 1;
                if depth > MAX_BRACKETS {
                    return Err(Diagnostic::error(
                        Span {
                            start: i,
                            end: i + 1,
                        },
                        format!("brackets nested more than {MAX_BRACKETS} deep"),
                    )
                    .label("too deep")
                    .help("split the expression into named definitions (`name = ...`)"));
                }
            }
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

/// An upper bound on the depth of the syntax tree below `p`: each operator of an expression
/// may add a level (a left-associated sum of n terms is n deep).
/// The grammar's infix operators (comparisons, `and`/`or`, arithmetic, `^`).
fn is_binary_op(r: Rule) -> bool {
    matches!(
        r,
        Rule::op_or
            | Rule::op_and
            | Rule::op_le
            | Rule::op_ge
            | Rule::op_ne
            | Rule::op_eq
            | Rule::op_lt
            | Rule::op_gt
            | Rule::op_add
            | Rule::op_sub
            | Rule::op_mul
            | Rule::op_div
            | Rule::op_pow
    )
}

fn expr_depth(p: &Pair<Rule>) -> (usize, Span) {
    let mut deepest = (0, span(p));
    let mut ops = 0;
    for c in p.clone().into_inner() {
        let r = c.as_rule();
        if is_binary_op(r) || matches!(r, Rule::op_neg | Rule::op_not | Rule::unit) {
            ops += 1;
        } else {
            let d = expr_depth(&c);
            if d.0 > deepest.0 {
                deepest = d;
            }
        }
    }
    if p.as_rule() == Rule::expr {
        let d = ops + 1 + deepest.0;
        // Point at the outermost expression that is too deep.
        (
            d,
            if d > MAX_EXPR_DEPTH {
                span(p)
            } else {
                deepest.1
            },
        )
    } else {
        deepest
    }
}

fn check_depth(p: &Pair<Rule>) -> Result<(), Diagnostic> {
    // Recursion over the pest tree is bounded by the bracket limit checked before parsing.
    let mut worst: Option<Span> = None;
    for c in p.clone().into_inner() {
        let (d, sp) = expr_depth(&c);
        if d > MAX_EXPR_DEPTH {
            worst = Some(sp);
            break;
        }
    }
    match worst {
        None => Ok(()),
        Some(sp) => Err(Diagnostic::error(
            Span {
                start: sp.start,
                end: sp.start + 1,
            },
            format!("expression more than {MAX_EXPR_DEPTH} operators deep"),
        )
        .label("this expression has too many operators in a row or nested")
        .help("split it into named definitions (`name = ...`); a chain such as `a + b + c` counts one level per operator, as it reads ((a + b) + c)")),
    }
}

fn span(p: &Pair<Rule>) -> Span {
    let s = p.as_span();
    Span {
        start: s.start(),
        end: s.end(),
    }
}

fn is_keyword(r: Rule) -> bool {
    matches!(
        r,
        Rule::kw_domain
            | Rule::kw_const
            | Rule::kw_param
            | Rule::kw_network
            | Rule::kw_equation
            | Rule::kw_loss
            | Rule::kw_data
            | Rule::kw_train
            | Rule::kw_evaluate
            | Rule::kw_phase
            | Rule::kw_on
            | Rule::kw_where
            | Rule::kw_weight
            | Rule::kw_in
            | Rule::kw_times
            | Rule::kw_grid
            | Rule::kw_monitor
            | Rule::kw_guard
    )
}

/// The meaningful children of a pair (keywords dropped).
fn kids(p: Pair<Rule>) -> Vec<Pair<Rule>> {
    p.into_inner()
        .filter(|c| !is_keyword(c.as_rule()))
        .collect()
}

fn name(p: Pair<Rule>) -> Name {
    Name {
        text: p.as_str().to_string(),
        span: span(&p),
    }
}

fn names(p: Pair<Rule>) -> Vec<Name> {
    p.into_inner().map(name).collect()
}

/// One top-level item from its parse pair; the grammar guarantees the children's shape.
fn item(p: Pair<Rule>) -> Item {
    let sp = span(&p);
    let rule = p.as_rule();
    let mut k = kids(p).into_iter();
    let mut next = || k.next().expect("grammar guarantees the child");
    match rule {
        Rule::domain => Item::Domain {
            coords: k.map(coord_decl).collect(),
            span: sp,
        },
        Rule::constant => Item::Const {
            name: name(next()),
            value: expr(next()),
        },
        Rule::param => Item::Param {
            name: name(next()),
            init: expr(next()),
            lo: expr(next()),
            hi: expr(next()),
            span: sp,
        },
        Rule::network => Item::Network {
            inputs: names(next()),
            outputs: names(next()),
            arch: object(next()),
            span: sp,
        },
        Rule::definition => definition(k),
        Rule::equation => Item::Equation {
            name: name(next()),
            lhs: expr(next()),
            rhs: expr(next()),
        },
        Rule::data_decl => Item::Data {
            name: name(next()),
            source: object(next()),
        },
        Rule::loss => loss(k, sp),
        Rule::monitor => Item::Monitor {
            name: name(next()),
            reduce: name(next()),
            body: expr(next()),
            points: points(next()),
            span: sp,
        },
        Rule::train => train(k, sp),
        Rule::evaluate => Item::Evaluate {
            settings: k.map(arg).collect(),
            span: sp,
        },
        r => unreachable!("not an item rule: {r:?}"),
    }
}

/// `[time] x in [lo, hi]`.
fn coord_decl(c: Pair<Rule>) -> CoordDecl {
    let mut is_time = false;
    let mut parts = Vec::new();
    for q in kids(c) {
        if q.as_rule() == Rule::kw_time {
            is_time = true;
        } else {
            parts.push(q);
        }
    }
    let mut parts = parts.into_iter();
    CoordDecl {
        is_time,
        name: name(parts.next().expect("coordinate name")),
        lo: expr(parts.next().expect("lower bound")),
        hi: expr(parts.next().expect("upper bound")),
    }
}

/// `name = body` or `name(a, b) = body`.
fn definition<'i>(mut k: impl Iterator<Item = Pair<'i, Rule>>) -> Item {
    let mut next = || k.next().expect("grammar guarantees the child");
    let n = name(next());
    let second = next();
    let (params, body) = if second.as_rule() == Rule::params {
        let ps = second.into_inner().next().map(names).unwrap_or_default();
        (Some(ps), expr(next()))
    } else {
        (None, expr(second))
    };
    Item::Def {
        name: n,
        params,
        body,
    }
}

/// `loss name on points [where gate] [, weight w] [, option(...)]: body`.
fn loss<'i>(mut k: impl Iterator<Item = Pair<'i, Rule>>, sp: Span) -> Item {
    let n = name(k.next().expect("loss name"));
    let pts = points(k.next().expect("loss points"));
    let mut gate = None;
    let mut weight = None;
    let mut options = vec![];
    let mut body = None;
    for q in k {
        match q.as_rule() {
            Rule::gate => gate = Some(expr(kids(q).remove(0))),
            Rule::weight => weight = Some(expr(kids(q).remove(0))),
            Rule::loss_opt => options.push(object(kids(q).remove(0))),
            _ => body = Some(expr(q)),
        }
    }
    Item::Loss {
        name: n,
        points: pts,
        gate,
        weight,
        options,
        body: body.expect("loss body"),
        span: sp,
    }
}

/// `train { guard ...  phase ... }`.
fn train<'i>(k: impl Iterator<Item = Pair<'i, Rule>>, sp: Span) -> Item {
    let mut phases = vec![];
    let mut guards = vec![];
    for q in k {
        let qsp = span(&q);
        let is_guard = q.as_rule() == Rule::guard;
        let mut it = kids(q).into_iter();
        if is_guard {
            let condition = expr(it.next().expect("guard condition"));
            guards.push(Guard {
                condition,
                settings: it.map(arg).collect(),
                span: qsp,
            });
        } else {
            let n = name(it.next().expect("phase name"));
            phases.push(Phase {
                name: n,
                entries: it.map(arg).collect(),
                span: qsp,
            });
        }
    }
    Item::Train {
        phases,
        guards,
        span: sp,
    }
}

fn points(p: Pair<Rule>) -> Points {
    let inner = p.into_inner().next().expect("points has one child");
    let sp = span(&inner);
    match inner.as_rule() {
        Rule::sobject => Points::Object(object(inner)),
        Rule::slice_pts => {
            let mut k = kids(inner).into_iter();
            let coord = name(k.next().expect("coordinate"));
            let at_pair = k.next().expect("slice value");
            let at_span = span(&at_pair);
            let mut neg = false;
            let mut at = None;
            for q in at_pair.into_inner() {
                match q.as_rule() {
                    Rule::op_neg => neg = true,
                    Rule::number => {
                        at = Some(Expr {
                            kind: number(&q),
                            span: span(&q),
                        })
                    }
                    _ => {
                        at = Some(Expr {
                            kind: ExprKind::Name(name(q.clone())),
                            span: span(&q),
                        })
                    }
                }
            }
            let mut at = at.expect("slice value");
            if neg {
                at = Expr {
                    kind: ExprKind::Neg(Box::new(at)),
                    span: at_span,
                };
            }
            let count = expr(k.next().expect("count"));
            Points::Slice {
                coord,
                at,
                count,
                span: sp,
            }
        }
        Rule::rows_grid => {
            let mut k = kids(inner).into_iter();
            let rows = object(k.next().expect("rows"));
            let grid = expr(k.next().expect("grid"));
            Points::RowsGrid {
                rows,
                grid,
                span: sp,
            }
        }
        Rule::slices => {
            let mut k = kids(inner).into_iter();
            let times = expr(k.next().expect("times"));
            let mut rest: Vec<Pair<Rule>> = k.collect();
            let grid = expr(rest.pop().expect("grid"));
            let draw = rest.pop().map(name);
            Points::Slices {
                times,
                draw,
                grid,
                span: sp,
            }
        }
        r => unreachable!("not a points rule: {r:?}"),
    }
}

fn arg(p: Pair<Rule>) -> Arg {
    match p.as_rule() {
        Rule::setting => {
            let mut k = p.into_inner();
            let key = name(k.next().expect("key"));
            let value = svalue(k.next().expect("value"));
            Arg {
                key: Some(key),
                value,
            }
        }
        Rule::svalue => Arg {
            key: None,
            value: svalue(p),
        },
        Rule::sobject => Arg {
            key: None,
            value: SValue::Object(object(p)),
        },
        r => unreachable!("not an argument rule: {r:?}"),
    }
}

fn object(p: Pair<Rule>) -> Object {
    let sp = span(&p);
    let mut k = p.into_inner();
    let n = name(k.next().expect("object name"));
    let args = k.map(arg).collect();
    Object {
        name: n,
        args,
        span: sp,
    }
}

fn svalue(p: Pair<Rule>) -> SValue {
    let inner = p.into_inner().next().expect("svalue has one child");
    let sp = span(&inner);
    match inner.as_rule() {
        Rule::string => {
            let body = inner.into_inner().next().map(|b| b.as_str().to_string());
            SValue::Str(body.unwrap_or_default(), sp)
        }
        Rule::slist => SValue::List(inner.into_inner().map(svalue).collect(), sp),
        Rule::srepeat => {
            let mut k = inner.into_inner();
            let v = svalue(k.next().expect("repeated value"));
            let n = expr(k.next().expect("repeat count"));
            SValue::Repeat(Box::new(v), n, sp)
        }
        Rule::sobject => SValue::Object(object(inner)),
        Rule::expr => SValue::Expr(expr(inner)),
        r => unreachable!("not a value rule: {r:?}"),
    }
}

fn number(p: &Pair<Rule>) -> ExprKind {
    // The grammar admits only well-formed decimal literals; overflow gives inf, which the
    // checker reports as a non-finite constant.
    ExprKind::Num(p.as_str().parse::<f64>().unwrap_or(f64::INFINITY))
}

fn expr(p: Pair<Rule>) -> Expr {
    PRATT
        .map_primary(primary)
        .map_prefix(|op, rhs| {
            let sp = span(&op).to(rhs.span);
            let kind = match op.as_rule() {
                Rule::op_neg => ExprKind::Neg(Box::new(rhs)),
                _ => ExprKind::Not(Box::new(rhs)),
            };
            Expr { kind, span: sp }
        })
        .map_postfix(|lhs, op| {
            let usp = span(&op);
            let unit = if op.as_str() == "deg" {
                Unit::Deg
            } else {
                Unit::Rad
            };
            let sp = lhs.span.to(usp);
            Expr {
                kind: ExprKind::Unit(Box::new(lhs), unit, usp),
                span: sp,
            }
        })
        .map_infix(|lhs, op, rhs| {
            let bop = match op.as_rule() {
                Rule::op_add => BinOp::Add,
                Rule::op_sub => BinOp::Sub,
                Rule::op_mul => BinOp::Mul,
                Rule::op_div => BinOp::Div,
                Rule::op_pow => BinOp::Pow,
                Rule::op_lt => BinOp::Lt,
                Rule::op_le => BinOp::Le,
                Rule::op_gt => BinOp::Gt,
                Rule::op_ge => BinOp::Ge,
                Rule::op_eq => BinOp::Eq,
                Rule::op_ne => BinOp::Ne,
                Rule::op_and => BinOp::And,
                Rule::op_or => BinOp::Or,
                r => unreachable!("not an infix operator: {r:?}"),
            };
            let sp = lhs.span.to(rhs.span);
            Expr {
                kind: ExprKind::Bin(bop, Box::new(lhs), Box::new(rhs)),
                span: sp,
            }
        })
        .parse(p.into_inner())
}

fn primary(p: Pair<Rule>) -> Expr {
    let sp = span(&p);
    let kind = match p.as_rule() {
        Rule::number => number(&p),
        Rule::ident => ExprKind::Name(name(p)),
        Rule::call => {
            let mut k = p.into_inner();
            let f = name(k.next().expect("callee"));
            ExprKind::Call(f, k.map(expr).collect())
        }
        Rule::paren => return expr(p.into_inner().next().expect("parenthesised expr")),
        Rule::indicator => {
            ExprKind::Indicator(Box::new(expr(p.into_inner().next().expect("condition"))))
        }
        r => unreachable!("not a primary: {r:?}"),
    };
    Expr { kind, span: sp }
}
