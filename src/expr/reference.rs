//! The language reference of the built-ins, as `talus builtins` prints it: each function with
//! its doc and its partial derivatives, built from the table's own kernels and printed, so the
//! reference cannot drift from what the compiler and the engine compute.

use std::fmt::Write;

use super::builtins::{BUILTINS, FORMS};
use super::graph::Graph;
use super::print::plain;

/// The reference text: functions (with partials), then the other forms.
pub fn builtins_reference() -> String {
    let mut out = String::from("Built-in functions (arguments a, b):\n");
    for b in BUILTINS {
        let mut g = Graph::new(vec!["a".into(), "b".into()], vec![]);
        let (a, bb) = (g.coord(0), g.coord(1));
        let args = [a, bb];
        let this = g.call(b.fun, &args[..b.arity]);
        let call = plain(&g, this);
        let _ = writeln!(out, "  {call:<16} {}", b.doc);
        for (k, name) in ["a", "b"].iter().enumerate().take(b.arity) {
            let p = b.fun.partial(&mut g, k, a, bb, this);
            let _ = writeln!(out, "  {:<16}   d/d{name} = {}", "", plain(&g, p));
        }
    }
    out.push_str("\nOther built-in forms:\n");
    for f in FORMS {
        let _ = writeln!(out, "  {:<22} {}", f.usage, f.doc);
    }
    out
}
