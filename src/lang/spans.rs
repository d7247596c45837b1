//! Every span of a syntax tree, visited in one walk: an override's tree is moved to where its
//! text was appended, and two trees are compared regardless of where they were written
//! ([`erase_positions`]: a study runs identical variants once).

use super::ast::*;

/// Calls `f` on every span of the file.
pub fn file(file: &mut SpecFile, f: &mut impl FnMut(&mut Span)) {
    for it in &mut file.items {
        item(it, f);
    }
}

/// Copies the file with every span set to 0..0, so that equal trees compare equal.
pub fn erase_positions(f: &SpecFile) -> SpecFile {
    let mut out = f.clone();
    file(&mut out, &mut |s| *s = Span::default());
    out
}

fn item(it: &mut Item, f: &mut impl FnMut(&mut Span)) {
    match it {
        Item::Domain { coords, span } => {
            f(span);
            for c in coords {
                name(&mut c.name, f);
                expr(&mut c.lo, f);
                expr(&mut c.hi, f);
            }
        }
        Item::Const { name: n, value } => {
            name(n, f);
            expr(value, f);
        }
        Item::Param {
            name: n,
            init,
            lo,
            hi,
            span,
        } => {
            f(span);
            name(n, f);
            expr(init, f);
            expr(lo, f);
            expr(hi, f);
        }
        Item::Network {
            inputs,
            outputs,
            arch,
            span,
        } => {
            f(span);
            inputs.iter_mut().chain(outputs).for_each(|n| name(n, f));
            object(arch, f);
        }
        Item::Def {
            name: n,
            params,
            body,
        } => {
            name(n, f);
            params.iter_mut().flatten().for_each(|p| name(p, f));
            expr(body, f);
        }
        Item::Equation { name: n, lhs, rhs } => {
            name(n, f);
            expr(lhs, f);
            expr(rhs, f);
        }
        Item::Data { name: n, source } => {
            name(n, f);
            object(source, f);
        }
        Item::Loss {
            name: n,
            points: p,
            gate,
            weight,
            options,
            body,
            span,
        } => {
            f(span);
            name(n, f);
            points(p, f);
            gate.iter_mut().chain(weight).for_each(|e| expr(e, f));
            options.iter_mut().for_each(|o| object(o, f));
            expr(body, f);
        }
        Item::Monitor {
            name: n,
            reduce,
            body,
            points: p,
            span,
        } => {
            f(span);
            name(n, f);
            name(reduce, f);
            expr(body, f);
            points(p, f);
        }
        Item::Train {
            phases,
            guards,
            span,
        } => {
            f(span);
            for p in phases {
                f(&mut p.span);
                name(&mut p.name, f);
                p.entries.iter_mut().for_each(|a| arg(a, f));
            }
            for g in guards {
                f(&mut g.span);
                expr(&mut g.condition, f);
                g.settings.iter_mut().for_each(|a| arg(a, f));
            }
        }
        Item::Evaluate { settings, span } => {
            f(span);
            settings.iter_mut().for_each(|a| arg(a, f));
        }
    }
}

fn points(p: &mut Points, f: &mut impl FnMut(&mut Span)) {
    match p {
        Points::Object(o) => object(o, f),
        Points::Slice {
            coord,
            at,
            count,
            span,
        } => {
            f(span);
            name(coord, f);
            expr(at, f);
            expr(count, f);
        }
        Points::RowsGrid { rows, grid, span } => {
            f(span);
            object(rows, f);
            expr(grid, f);
        }
        Points::Slices {
            times,
            draw,
            grid,
            span,
        } => {
            f(span);
            expr(times, f);
            draw.iter_mut().for_each(|d| name(d, f));
            expr(grid, f);
        }
    }
}

fn name(n: &mut Name, f: &mut impl FnMut(&mut Span)) {
    f(&mut n.span);
}

/// Calls `f` on every span of an expression.
pub fn expr(e: &mut Expr, f: &mut impl FnMut(&mut Span)) {
    f(&mut e.span);
    match &mut e.kind {
        ExprKind::Num(_) => {}
        ExprKind::Unit(a, _, s) => {
            f(s);
            expr(a, f);
        }
        ExprKind::Name(n) => name(n, f),
        ExprKind::Call(g, args) => {
            name(g, f);
            args.iter_mut().for_each(|a| expr(a, f));
        }
        ExprKind::Neg(a) | ExprKind::Not(a) | ExprKind::Indicator(a) => expr(a, f),
        ExprKind::Bin(_, a, b) => {
            expr(a, f);
            expr(b, f);
        }
    }
}

fn object(o: &mut Object, f: &mut impl FnMut(&mut Span)) {
    f(&mut o.span);
    name(&mut o.name, f);
    o.args.iter_mut().for_each(|a| arg(a, f));
}

fn arg(a: &mut Arg, f: &mut impl FnMut(&mut Span)) {
    if let Some(k) = &mut a.key {
        name(k, f);
    }
    svalue(&mut a.value, f);
}

/// Calls `f` on every span of a settings value.
pub fn svalue(v: &mut SValue, f: &mut impl FnMut(&mut Span)) {
    match v {
        SValue::Str(_, s) => f(s),
        SValue::List(items, s) => {
            f(s);
            items.iter_mut().for_each(|i| svalue(i, f));
        }
        SValue::Repeat(item, n, s) => {
            f(s);
            svalue(item, f);
            expr(n, f);
        }
        SValue::Object(o) => object(o, f),
        SValue::Expr(e) => expr(e, f),
    }
}
