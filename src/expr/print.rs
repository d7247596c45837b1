//! Printing expressions in plain math (for terminals and snapshots) and in LaTeX.
//!
//! Constants print with six significant digits so snapshots are stable across platforms;
//! parentheses appear only where precedence needs them.

use std::collections::HashMap;

use super::Fun;
use super::deriv::Deriv;
use super::graph::{Graph, Id, Leaf, Node};

/// Formats a number with six significant digits, trailing zeros removed (`%g`-like).
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    if v.fract() == 0.0 && v.abs() < 1e15 {
        return format!("{}", v as i64);
    }
    let exp = v.abs().log10().floor() as i32;
    if (-5..6).contains(&exp) {
        let decimals = (5 - exp).max(0) as usize;
        let s = format!("{:.*}", decimals, v);
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        // Rounding may have produced "-0"; keep the sign-free form.
        if s == "-0" { "0".into() } else { s }
    } else {
        let s = format!("{:.5e}", v);
        let (mant, e) = s.split_once('e').unwrap_or((&s, "0"));
        let mant = if mant.contains('.') {
            mant.trim_end_matches('0').trim_end_matches('.')
        } else {
            mant
        };
        format!("{mant}e{e}")
    }
}

const P_OR: u8 = 1;
const P_AND: u8 = 2;
const P_CMP: u8 = 3;
const P_ADD: u8 = 4;
const P_MUL: u8 = 5;
const P_NEG: u8 = 6;
const P_POW: u8 = 7;
const P_ATOM: u8 = 9;

/// Output flavour.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum Style {
    /// Plain text math.
    Plain,
    /// LaTeX math mode.
    Latex,
}

/// Prints `id` in plain math.
pub fn plain(g: &Graph, id: Id) -> String {
    render(g, id, Style::Plain, false)
}

/// Prints `id` in plain math with every constant in full (the shortest decimal that reads
/// back as the same f64), for snapshots that must see any change of a number.
pub fn plain_exact(g: &Graph, id: Id) -> String {
    render(g, id, Style::Plain, true)
}

/// `v` in full: Rust's shortest round-trip form, in scientific notation outside
/// [1e-4, 1e15) so no number prints as a long run of zeros.
pub fn fmt_exact(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Prints `id` in LaTeX (math mode, no delimiters).
pub fn latex(g: &Graph, id: Id) -> String {
    render(g, id, Style::Latex, false)
}

/// Expressions whose written-out tree would have more nodes than this print each shared
/// subexpression once, as a numbered binding: a graph of n nodes can stand for a tree of
/// 2^n (`f1 = f0 + f0, f2 = f1 + f1, ...`), whose text would never finish.
const MAX_TREE_NODES: u64 = 2000;

/// `id` written out as a tree, or — past [`MAX_TREE_NODES`] — as `#k where #1 = ...; ...`,
/// binding every compound node used more than once (bindings in topological order, so each
/// names only earlier ones).
fn render(g: &Graph, id: Id, style: Style, exact: bool) -> String {
    let reachable = g.reachable(&[id]);
    let mut size: HashMap<Id, u64> = HashMap::with_capacity(reachable.len());
    let mut uses: HashMap<Id, u32> = HashMap::with_capacity(reachable.len());
    for &n in &reachable {
        let children = g.children(n);
        let below = children
            .iter()
            .map(|c| size[c])
            .fold(1u64, u64::saturating_add);
        size.insert(n, below);
        for c in children {
            *uses.entry(c).or_default() += 1;
        }
    }
    let mut p = Printer {
        g,
        style,
        exact,
        bound: HashMap::new(),
    };
    if size[&id] <= MAX_TREE_NODES {
        return p.expr(id).0;
    }
    let mut bindings = Vec::new();
    for &n in &reachable {
        if n != id && uses.get(&n).copied().unwrap_or(0) > 1 && !g.children(n).is_empty() {
            let text = p.expr(n).0;
            let name = match style {
                Style::Plain => format!("#{}", bindings.len() + 1),
                Style::Latex => format!("\\#_{{{}}}", bindings.len() + 1),
            };
            bindings.push(format!("{name} = {text}"));
            p.bound.insert(n, name);
        }
    }
    let (sep, wh) = match style {
        Style::Plain => ("; ", " where "),
        Style::Latex => (", \\; ", " \\quad\\text{where } "),
    };
    format!("{}{wh}{}", p.expr(id).0, bindings.join(sep))
}

/// Name of a network leaf in plain form: `zh`, `zh_x`, `u_xt`, and `zh_x(x_front, t)` at a site.
pub fn leaf_name(g: &Graph, l: Leaf) -> String {
    Printer {
        g,
        style: Style::Plain,
        exact: false,
        bound: HashMap::new(),
    }
    .leaf(l)
}

struct Printer<'a> {
    g: &'a Graph,
    style: Style,
    /// Constants in full: the shortest text that reads back as the same f64.
    exact: bool,
    /// Shared subexpressions printed as their names (see [`render`]).
    bound: HashMap<Id, String>,
}

fn latex_name(name: &str) -> String {
    // x_front -> x_{\mathrm{front}}; multi-letter names upright.
    let (head, tail) = match name.split_once('_') {
        Some((h, t)) => (h, Some(t)),
        None => (name, None),
    };
    let head = if head.chars().count() > 1 {
        format!("\\mathrm{{{head}}}")
    } else {
        head.to_string()
    };
    match tail {
        Some(t) => format!("{head}_{{\\mathrm{{{}}}}}", t.replace('_', "\\_")),
        None => head,
    }
}

impl Printer<'_> {
    fn wrap(&self, (s, p): (String, u8), min: u8) -> String {
        if p < min {
            match self.style {
                Style::Plain => format!("({s})"),
                Style::Latex => format!("\\left({s}\\right)"),
            }
        } else {
            s
        }
    }

    fn coord_name(&self, c: usize) -> String {
        let n = &self.g.coord_names[c];
        match self.style {
            Style::Plain => n.clone(),
            Style::Latex => latex_name(n),
        }
    }

    fn leaf(&self, l: Leaf) -> String {
        let name = &self.g.output_names[l.output as usize];
        let single = self.g.coord_names.iter().all(|n| n.chars().count() == 1);
        let mut sub = Vec::new();
        for (c, &k) in l.deriv.0.iter().enumerate() {
            for _ in 0..k {
                sub.push(self.g.coord_names[c].clone());
            }
        }
        let sep = if single { "" } else { "," };
        let mut s = match self.style {
            Style::Plain if sub.is_empty() => name.clone(),
            Style::Plain => format!("{name}_{}", sub.join(sep)),
            Style::Latex if sub.is_empty() => latex_name(name),
            Style::Latex => format!("{}_{{{}}}", latex_name(name), sub.join(sep)),
        };
        if l.site != 0 {
            let args: Vec<String> = self.g.sites[l.site as usize]
                .coords
                .iter()
                .map(|&c| self.expr(c).0)
                .collect();
            s.push_str(&match self.style {
                Style::Plain => format!("({})", args.join(", ")),
                Style::Latex => format!("\\left({}\\right)", args.join(", ")),
            });
        }
        s
    }

    /// A condition inside an indicator, without its own brackets.
    fn cond(&self, id: Id) -> (String, u8) {
        if let Some(name) = self.bound.get(&id) {
            return (name.clone(), P_ATOM);
        }
        let g = self.g;
        let (and, or, not) = match self.style {
            Style::Plain => (" and ", " or ", "not "),
            Style::Latex => (" \\land ", " \\lor ", "\\lnot "),
        };
        match g.node(id) {
            Node::Cmp(op, a, b) => {
                let sym = match (self.style, op.symbol()) {
                    (Style::Latex, "<=") => "\\le",
                    (Style::Latex, ">=") => "\\ge",
                    (Style::Latex, "!=") => "\\ne",
                    (_, s) => s,
                };
                let l = self.wrap(self.expr(a), P_ADD);
                let r = self.wrap(self.expr(b), P_ADD);
                (format!("{l} {sym} {r}"), P_CMP)
            }
            Node::And(a, b) => {
                let l = self.wrap(self.cond(a), P_AND);
                let r = self.wrap(self.cond(b), P_AND + 1);
                (format!("{l}{and}{r}"), P_AND)
            }
            Node::Or(a, b) => {
                let l = self.wrap(self.cond(a), P_OR);
                let r = self.wrap(self.cond(b), P_OR + 1);
                (format!("{l}{or}{r}"), P_OR)
            }
            Node::Not(a) => (format!("{not}{}", self.wrap(self.cond(a), P_CMP)), P_NEG),
            _ => self.expr(id),
        }
    }

    fn expr(&self, id: Id) -> (String, u8) {
        if let Some(name) = self.bound.get(&id) {
            return (name.clone(), P_ATOM);
        }
        let g = self.g;
        let latex = self.style == Style::Latex;
        match g.node(id) {
            Node::Const(bits) => self.constant(f64::from_bits(bits)),
            Node::Coord(c) => (self.coord_name(c as usize), P_ATOM),
            Node::Window => (
                if latex {
                    "t_{\\mathrm{win}}".into()
                } else {
                    "window".into()
                },
                P_ATOM,
            ),
            Node::Param(k) => {
                let n = &g.param_names[k as usize];
                (if latex { latex_name(n) } else { n.clone() }, P_ATOM)
            }
            Node::Input(k) => {
                let n = &g.input_names[k as usize];
                (if latex { latex_name(n) } else { n.clone() }, P_ATOM)
            }
            Node::Leaf(l) => (self.leaf(l), P_ATOM),
            Node::Neg(a) => (format!("-{}", self.wrap(self.expr(a), P_NEG + 1)), P_NEG),
            Node::Add(a, b) => {
                let l = self.wrap(self.expr(a), P_ADD);
                let r = self.wrap(self.expr(b), P_ADD);
                (format!("{l} + {r}"), P_ADD)
            }
            Node::Sub(a, b) => {
                let l = self.wrap(self.expr(a), P_ADD);
                let r = self.wrap(self.expr(b), P_ADD + 1);
                (format!("{l} - {r}"), P_ADD)
            }
            Node::Mul(a, b) => {
                let l = self.wrap(self.expr(a), P_MUL);
                let r = self.wrap(self.expr(b), P_MUL + 1);
                let op = if latex { " \\, " } else { " * " };
                (format!("{l}{op}{r}"), P_MUL)
            }
            Node::Div(a, b) => {
                if latex {
                    let l = self.expr(a).0;
                    let r = self.expr(b).0;
                    (format!("\\frac{{{l}}}{{{r}}}"), P_ATOM)
                } else {
                    let l = self.wrap(self.expr(a), P_MUL);
                    let r = self.wrap(self.expr(b), P_MUL + 1);
                    (format!("{l} / {r}"), P_MUL)
                }
            }
            Node::Pow(a, b) => {
                let base = self.wrap(self.expr(a), P_POW + 1);
                if latex {
                    let e = self.expr(b).0;
                    (format!("{base}^{{{e}}}"), P_POW)
                } else {
                    let e = self.wrap(self.expr(b), P_POW);
                    (format!("{base}^{e}"), P_POW)
                }
            }
            Node::Call1(f, a) => (self.call1(f, a), P_ATOM),
            Node::Call2(f, a, b) => (self.call2(f, a, b), P_ATOM),
            Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(_) => {
                let inner = self.cond(id).0;
                let s = if latex {
                    format!("\\mathbb{{1}}\\left[{inner}\\right]")
                } else {
                    format!("[{inner}]")
                };
                (s, P_ATOM)
            }
            Node::Integral(body, c) => {
                let b = self.expr(body).0;
                let cn = self.coord_name(c as usize);
                let s = if latex {
                    format!("\\int {b} \\, \\mathrm{{d}}{cn}")
                } else {
                    format!("integral({b}, {cn})")
                };
                (s, P_ATOM)
            }
        }
    }

    /// A number, in exact or short form; LaTeX writes its exponent as `\cdot 10^{e}`.
    fn constant(&self, v: f64) -> (String, u8) {
        let s = if self.exact { fmt_exact(v) } else { fmt_num(v) };
        let s = if self.style == Style::Latex && s.contains('e') {
            let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
            format!("{m} \\cdot 10^{{{e}}}")
        } else {
            s
        };
        (s, if v < 0.0 { P_NEG } else { P_ATOM })
    }

    /// `f(a)`, with LaTeX's own notation for roots, absolute values and the named functions.
    fn call1(&self, f: Fun, a: Id) -> String {
        let arg = self.expr(a).0;
        if self.style != Style::Latex {
            return format!("{}({arg})", f.name());
        }
        match f {
            Fun::Sqrt => format!("\\sqrt{{{arg}}}"),
            Fun::Abs => format!("\\left|{arg}\\right|"),
            Fun::Sigmoid => format!("\\sigma\\left({arg}\\right)"),
            Fun::Log => format!("\\ln\\left({arg}\\right)"),
            _ => format!("\\{}\\left({arg}\\right)", f.name()),
        }
    }

    /// `f(a, b)`; LaTeX writes a softplus's constant sharpness as a subscript.
    fn call2(&self, f: Fun, a: Id, b: Id) -> String {
        let x = self.expr(a).0;
        let y = self.expr(b).0;
        if self.style != Style::Latex {
            return format!("{}({x}, {y})", f.name());
        }
        match f {
            Fun::Softplus if self.g.as_const(b).is_some() => {
                format!("\\operatorname{{softplus}}_{{{y}}}\\left({x}\\right)")
            }
            Fun::Max | Fun::Min => format!("\\{}\\left({x}, {y}\\right)", f.name()),
            _ => format!("\\operatorname{{{}}}\\left({x}, {y}\\right)", f.name()),
        }
    }
}

/// `value`, `dx`, `dt`, `dxx`, `dxt`, ... (coordinate names in order).
pub fn component_name(g: &Graph, d: Deriv) -> String {
    if d.order() == 0 {
        return "value".into();
    }
    let mut s = String::from("d");
    for c in d.indices() {
        s.push_str(&g.coord_names[c]);
    }
    s
}

/// The jets `roots` read, per network output in derivative order, the value always
/// included (the network computes values first): `zh: value, dx, dt; u: value, dx`.
pub fn jets_text(g: &Graph, roots: &[Id]) -> String {
    let mut per_output: std::collections::BTreeMap<u8, Vec<Deriv>> = Default::default();
    for l in g.leaves(roots) {
        per_output
            .entry(l.output)
            .or_insert_with(|| vec![Deriv::VALUE])
            .push(l.deriv);
    }
    (per_output.into_iter())
        .map(|(o, mut ds)| {
            ds.sort();
            ds.dedup();
            let comps: Vec<String> = ds.iter().map(|&d| component_name(g, d)).collect();
            format!("{}: {}", g.output_names[o as usize], comps.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `f1 = f0 + f0, f2 = f1 + f1, ...`: 60 levels stand for a tree of 2^61 nodes. The
    /// text binds each level once, in order, and small expressions print as before.
    #[test]
    fn a_doubling_chain_prints_each_level_once() {
        let mut g = Graph::new(vec!["x".into()], vec!["u".into()]);
        let x = g.coord(0);
        let c = g.call(Fun::Cos, &[x]);
        let mut f = c;
        for _ in 0..60 {
            f = g.add(f, f);
        }
        let text = plain(&g, f);
        let (root, bindings) = text.split_once(" where ").expect("bindings past the size");
        assert_eq!(root, "#60 + #60");
        let bindings: Vec<&str> = bindings.split("; ").collect();
        assert_eq!(bindings.len(), 60);
        assert_eq!(bindings[0], "#1 = cos(x)");
        for (k, b) in bindings.iter().enumerate().skip(1) {
            assert_eq!(*b, format!("#{} = #{k} + #{k}", k + 1));
        }
        let small = g.add(c, c);
        assert_eq!(plain(&g, small), "cos(x) + cos(x)");
        assert!(latex(&g, f).starts_with("\\#_{60} + \\#_{60} \\quad\\text{where } \\#_{1} = "));
    }
}
