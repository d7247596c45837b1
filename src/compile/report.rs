//! The text of `talus compile`: every field, residual and loss term fully expanded in network
//! outputs and their derivatives, with the jets each needs. Snapshot-tested, so the format
//! is deliberate: plain math or LaTeX, six significant digits, one item per block.

use std::fmt::Write;

use super::jets::jets_read;
use crate::expr::print::{component_name, jets_text, latex, plain};
use crate::expr::{Graph, Id, Node};
use crate::spec::Model;

/// Output flavour of the report.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Format {
    /// Plain math.
    Plain,
    /// LaTeX (each expression in `$...$`).
    Latex,
}

fn show(g: &Graph, id: Id, f: Format) -> String {
    match f {
        Format::Plain => plain(g, id),
        Format::Latex => format!("${}$", latex(g, id)),
    }
}

fn sites_of(g: &Graph, roots: &[Id]) -> Vec<usize> {
    let mut s: Vec<usize> = g.leaves(roots).iter().map(|l| l.site as usize).collect();
    s.sort();
    s.dedup();
    s
}

/// The compiled form of a model.
pub fn compile_report(m: &Model, f: Format) -> String {
    let g = &m.graph;
    let mut out = String::new();
    let _ = writeln!(out, "fields");
    for (name, id) in &m.fields {
        let _ = writeln!(out, "  {name} = {}", show(g, *id, f));
    }
    let _ = writeln!(out, "\nequations (residual = lhs - rhs)");
    for e in &m.equations {
        let _ = writeln!(out, "  {}:", e.name);
        let _ = writeln!(out, "    residual = {}", show(g, e.residual, f));
        let _ = writeln!(out, "    jets: {}", jets_text(g, &[e.residual]));
    }
    let _ = writeln!(
        out,
        "\nloss terms (value = mean over points of weight * body)"
    );
    for t in &m.losses {
        let _ = writeln!(out, "  {} on {}:", t.name, t.points.describe(m));
        if let Some(gate) = t.gate {
            let _ = writeln!(out, "    gate   = {}", show(g, gate, f));
        }
        let _ = writeln!(out, "    weight = {}", show(g, t.weight, f));
        let _ = writeln!(out, "    body   = {}", show(g, t.body, f));
        let roots = [t.body];
        for s in sites_of(g, &roots) {
            if s == 0 {
                continue;
            }
            let coords: Vec<String> = g.sites[s].coords.iter().map(|&c| plain(g, c)).collect();
            let _ = writeln!(
                out,
                "    site {s}: network evaluated at ({})",
                coords.join(", ")
            );
        }
        let integrals = g
            .reachable(&roots)
            .into_iter()
            .filter(|&id| matches!(g.node(id), Node::Integral(..)))
            .count();
        if integrals > 0 {
            let _ = writeln!(
                out,
                "    integrals: {integrals} (trapezoid over the grid at each sampled time)"
            );
        }
        let _ = writeln!(out, "    jets: {}", jets_text(g, &roots));
    }
    let all: Vec<Id> = m.losses.iter().map(|t| t.body).collect();
    let _ = writeln!(out, "\njet set (what the network must compute)");
    match jets_read(g, &all) {
        Ok(jets) => {
            for (o, js) in &jets {
                let comps: Vec<String> = js.comps().iter().map(|&d| component_name(g, d)).collect();
                let _ = writeln!(out, "  {}: {}", g.output_names[*o], comps.join(", "));
            }
            let order = jets.values().map(|js| js.max_order()).max().unwrap_or(0);
            let _ = writeln!(out, "  highest derivative order: {order}");
        }
        Err(e) => {
            let _ = writeln!(out, "  not computable: {e}");
        }
    }
    let _ = writeln!(out, "  graph: {} nodes", g.len());
    out
}
