//! Calls: derivatives (`d(e, x)`, `d(e, x, n)`, `dx(e)`), `integral(e, x)`, the built-in
//! functions, user functions (inlined at the call) and fields or network outputs evaluated at
//! explicit coordinates (`u(0, t)`).

use super::{Checker, Cx, Symbol};
use crate::expr::diff::derivative;
use crate::expr::{Fun, Id, Node};
use crate::lang::ast::{Expr, ExprKind, Name, Span};
use crate::lang::diag::{Diagnostic, suggest};

/// Highest derivative order written or reached by nesting. The engine's network jets stop at
/// order 2 (checked where a residual or loss uses them); this bound keeps symbolic
/// differentiation of everything else finite.
const MAX_DERIVATIVE_ORDER: u64 = 8;

impl<'a> Checker<'a> {
    fn arity(&mut self, f: &Name, span: Span, expected: &str, got: usize) {
        self.err(
            Diagnostic::error(
                span,
                format!(
                    "`{}` takes {expected}, but {got} {} given",
                    f.text,
                    if got == 1 { "was" } else { "were" }
                ),
            )
            .label("wrong number of arguments"),
        );
    }

    pub(super) fn coordinate_arg(&mut self, e: &Expr, what: &str) -> Option<usize> {
        let coords: Vec<String> = self.coords.iter().map(|c| c.name.clone()).collect();
        if let ExprKind::Name(n) = &e.kind
            && let Some(c) = coords.iter().position(|c| *c == n.text)
        {
            return Some(c);
        }
        let msg = match &e.kind {
            ExprKind::Name(n) => format!(
                "{what} with respect to `{}`, which is not a coordinate",
                n.text
            ),
            _ => format!("{what} with respect to an expression"),
        };
        let mut d = Diagnostic::error(e.span, msg)
            .label("expected a coordinate name")
            .help(format!("the coordinates are {}", coords.join(", ")));
        if let ExprKind::Name(n) = &e.kind
            && let Some(s) = suggest(&n.text, coords.iter().map(String::as_str))
        {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        None
    }

    /// A call `f(args)`: a derivative, `integral`, a built-in, a user function, or a field at
    /// explicit coordinates.
    pub(super) fn call(&mut self, f: &Name, args: &[Expr], span: Span, cx: &Cx) -> Id {
        let ncx = Cx {
            truth: false,
            ..cx.clone()
        };
        let name = f.text.as_str();
        if cx.locals.iter().any(|(p, _)| p == name) {
            self.err(
                Diagnostic::error(f.span, format!("`{name}` is a parameter, not a function"))
                    .label("cannot be called"),
            );
            return self.poison();
        }
        // Derivatives: d(e, x), d(e, x, n), and the shorthand dx(e) for each coordinate.
        let shorthand = name
            .strip_prefix('d')
            .and_then(|c| self.coords.iter().position(|k| k.name == c));
        if name == "d" || shorthand.is_some() {
            return self.derivative(f, args, span, shorthand, &ncx);
        }
        // `dy(e)` for a `y` that is not a coordinate, or `dxx(e)` for a second derivative:
        // say what the derivative operators are rather than "undefined name". Longer names
        // starting with `d` (`dist`, `drag`) are more likely undefined functions.
        if self.not_a_derivative(f) {
            return self.poison();
        }
        if name == "integral" {
            return self.integral(f, args, span, cx);
        }
        if let Some(b) = Fun::by_name(name) {
            if args.len() != b.arity {
                self.arity(
                    f,
                    span,
                    &format!(
                        "{} argument{}",
                        b.arity,
                        if b.arity == 1 { "" } else { "s" }
                    ),
                    args.len(),
                );
                return self.poison();
            }
            let ids: Vec<Id> = args.iter().map(|a| self.expr(a, &ncx)).collect();
            return self.g.call(b.fun, &ids);
        }
        let Some((sym, _)) = self.symbols.get(name).copied() else {
            self.undefined_call(f, cx, args.len());
            return self.poison();
        };
        match sym {
            Symbol::Function(params, body) => self.inline(f, params, body, args, span, &ncx),
            Symbol::Field(_) | Symbol::Output(_) | Symbol::Equation(..) => {
                self.field_at(f, sym, args, span, cx)
            }
            Symbol::Coord(_) | Symbol::Const(_) | Symbol::Param(_) => {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("`{name}` is {}, not a function", sym.kind()),
                    )
                    .label("cannot be called"),
                );
                self.poison()
            }
        }
    }

    /// `d(e, x)`, `d(e, x, n)`, or `dx(e)` when `shorthand` is the coordinate of `dx`.
    fn derivative(
        &mut self,
        f: &Name,
        args: &[Expr],
        span: Span,
        shorthand: Option<usize>,
        ncx: &Cx,
    ) -> Id {
        let (coord, order) = if let Some(c) = shorthand {
            if args.len() != 1 {
                self.arity(f, span, "1 argument", args.len());
                return self.poison();
            }
            (Some(c), 1)
        } else {
            if !(2..=3).contains(&args.len()) {
                self.arity(
                    f,
                    span,
                    "2 or 3 arguments (`d(e, x)` or `d(e, x, n)`)",
                    args.len(),
                );
                return self.poison();
            }
            let c = self.coordinate_arg(&args[1], "derivative");
            // `d(u, x, t)` reads like a mixed derivative; the third argument is an order.
            if let Some(Expr {
                kind: ExprKind::Name(n),
                span: at,
            }) = args.get(2)
                && self.coords.iter().any(|k| k.name == n.text)
            {
                let (first, second) = (&args[1], n.text.as_str());
                let first = match &first.kind {
                    ExprKind::Name(f) => f.text.as_str(),
                    _ => "x",
                };
                self.err(
                    Diagnostic::error(*at, "the third argument of `d` is the order, a number")
                        .label(format!("`{second}` is a coordinate"))
                        .help(format!(
                            "d(u, {first}, 2) is the second derivative along {first}; a mixed one nests: d(d(u, {first}), {second})"
                        )),
                );
                return self.poison();
            }
            let n = match args.get(2) {
                Some(a) => match self.setting_count(a, "a derivative order", false) {
                    Some(n) if n > MAX_DERIVATIVE_ORDER => {
                        self.err(
                            Diagnostic::error(a.span, format!("derivative order {n} is too high"))
                                .label(format!("at most {MAX_DERIVATIVE_ORDER}"))
                                .help("the engine computes network derivatives up to order 2"),
                        );
                        return self.poison();
                    }
                    Some(n) => n,
                    None => 1,
                },
                None => 1,
            };
            (c, n)
        };
        let mut id = self.expr(&args[0], ncx);
        let Some(c) = coord else {
            return self.poison();
        };
        for _ in 0..order {
            // Nested derivatives add up; bound them before the jet's per-coordinate order
            // (a small integer) could overflow.
            if self
                .g
                .leaves(&[id])
                .iter()
                .any(|l| l.deriv.order() >= MAX_DERIVATIVE_ORDER as u32)
            {
                self.err(
                    Diagnostic::error(
                        span,
                        format!("derivatives nested beyond order {MAX_DERIVATIVE_ORDER}"),
                    )
                    .label("too high an order")
                    .help("the engine computes network derivatives up to order 2"),
                );
                return self.poison();
            }
            match derivative(&mut self.g, id, c) {
                Ok(d) => id = d,
                Err(e) => {
                    self.err(
                        Diagnostic::error(span, "this expression cannot be differentiated")
                            .label(e.to_string())
                            .help("differentiate inside a field definition and evaluate that field at the data coordinates"),
                    );
                    return self.poison();
                }
            }
        }
        id
    }

    /// Reports `dy(e)` for a `y` that is not a coordinate, or `dxx(e)` for a second
    /// derivative, and says whether it did.
    fn not_a_derivative(&mut self, f: &Name) -> bool {
        let name = f.text.as_str();
        if let Some(rest) = name.strip_prefix('d')
            && !rest.is_empty()
            && !self.symbols.contains_key(name)
            && Fun::by_name(name).is_none()
        {
            let coords: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
            let ops = coords
                .iter()
                .map(|c| format!("`d{c}(...)`"))
                .collect::<Vec<_>>()
                .join(", ");
            let repeated = rest.chars().count() > 1
                && rest
                    .chars()
                    .all(|c| coords.contains(&c.to_string().as_str()));
            if repeated {
                let first = rest.chars().next().unwrap_or('x');
                let n = rest.chars().count();
                let nested = rest
                    .chars()
                    .fold("e".to_string(), |acc, c| format!("d{c}({acc})"));
                let help = if rest.chars().all(|c| c == first) {
                    format!("write `d(e, {first}, {n})`, or nest: `{nested}`")
                } else {
                    format!("nest the derivatives: `{nested}`")
                };
                self.err(
                    Diagnostic::error(f.span, format!("`{name}` is not a derivative operator"))
                        .label("only first derivatives have a shorthand")
                        .help(help),
                );
                return true;
            }
            if rest.chars().count() <= 2 {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("derivative with respect to `{rest}`, which is not a coordinate"),
                    )
                    .label(format!("`{name}` is not a derivative operator"))
                    .help(format!(
                        "the coordinates are {}: use {ops}, or `d(e, {})`",
                        coords.join(", "),
                        coords.first().copied().unwrap_or("x")
                    )),
                );
                return true;
            }
        }
        false
    }

    /// `integral(e, x)`, available only over the grid coordinate of a `times(n) x grid(m)` term.
    fn integral(&mut self, f: &Name, args: &[Expr], span: Span, cx: &Cx) -> Id {
        let ncx = Cx {
            truth: false,
            ..cx.clone()
        };
        if args.len() != 2 {
            self.arity(f, span, "2 arguments (`integral(e, x)`)", args.len());
            return self.poison();
        }
        let c = self.coordinate_arg(&args[1], "integral");
        let Some(c) = c else {
            return self.poison();
        };
        if cx.integral != Some(c) {
            self.err(
                Diagnostic::error(span, "`integral` is only available in a `times(n) x grid(m)` term, over its grid coordinate")
                    .label("no grid to integrate over here")
                    .help("integrate on a grid term, e.g. `loss mass on times(16) x grid(256): (integral(h, x) - 1)^2`"),
            );
            return self.poison();
        }
        let icx = Cx {
            integral: None,
            ..ncx.clone()
        };
        let body = self.expr(&args[0], &icx);
        self.g.integral(body, c)
    }

    /// A user function, inlined at the call with its arguments as locals.
    fn inline(
        &mut self,
        f: &Name,
        params: &[Name],
        body: &Expr,
        args: &[Expr],
        span: Span,
        ncx: &Cx,
    ) -> Id {
        let name = f.text.as_str();
        if args.len() != params.len() {
            self.arity(
                f,
                span,
                &format!(
                    "{} argument{}",
                    params.len(),
                    if params.len() == 1 { "" } else { "s" }
                ),
                args.len(),
            );
            return self.poison();
        }
        if self.stack.iter().any(|s| s == name) || self.oversized.contains(name) {
            // Recursion, reported once by `function_cycles`, or too large an expansion,
            // reported once by `function_sizes`.
            return self.poison();
        }
        let vals: Vec<(String, Id)> = params
            .iter()
            .zip(args)
            .map(|(p, a)| (p.text.clone(), self.expr(a, ncx)))
            .collect();
        let key = (name.to_string(), vals.iter().map(|(_, id)| *id).collect());
        if let Some(&id) = self.inlined.get(&key) {
            return id;
        }
        self.stack.push(name.to_string());
        // The body was checked on its own; errors found again while inlining are
        // duplicates, so they are dropped.
        let n_before = self.diags.len();
        let fcx = Cx::function(&vals);
        let id = self.expr(body, &fcx);
        self.diags.truncate(n_before);
        self.stack.pop();
        self.inlined.insert(key, id);
        id
    }

    /// A field, equation or network output evaluated at explicit coordinates (`u(0, t)`).
    fn field_at(&mut self, f: &Name, sym: Symbol, args: &[Expr], span: Span, cx: &Cx) -> Id {
        let ncx = Cx {
            truth: false,
            ..cx.clone()
        };
        if !cx.network_ok() {
            self.network_not_allowed(f, sym, cx);
            return self.poison();
        }
        if args.len() != self.coords.len() {
            let names: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
            self.arity(
                f,
                span,
                &format!("{} coordinates ({})", names.len(), names.join(", ")),
                args.len(),
            );
            return self.poison();
        }
        let coords: Vec<Id> = args.iter().map(|a| self.expr(a, &ncx)).collect();
        if coords
            .iter()
            .any(|&c| self.g.any(c, |n| matches!(n, Node::Leaf(_))))
        {
            self.err(
                Diagnostic::error(
                    span,
                    "the coordinates of a field evaluation must not depend on the network",
                )
                .label("evaluated at network-dependent coordinates"),
            );
            return self.poison();
        }
        if coords
            .iter()
            .any(|&c| self.g.any(c, |n| matches!(n, Node::Param(_))))
        {
            self.err(
                Diagnostic::error(
                    span,
                    "the coordinates of a field evaluation must not depend on a param",
                )
                .label("evaluated at param-dependent coordinates")
                .help("where the network is evaluated is fixed for a step; a param may enter the values there, not the place"),
            );
            return self.poison();
        }
        let Some(id) = self.network_symbol(f, sym) else {
            return self.poison();
        };
        let Some(site) = self.site(coords, span) else {
            return self.poison();
        };
        self.g.at_site(id, site)
    }
}
