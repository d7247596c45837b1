//! The text of `talus compile`: every field, residual and loss term fully expanded in network
//! outputs and their derivatives, with the jets each needs. Snapshot-tested, so the format
//! is deliberate: plain math or LaTeX with six significant digits, one item per block; or,
//! for a user's own snapshot tests that must see any change of a number, plain math with
//! every constant in full ([`Format::Exact`]) or the same as JSON ([`Format::Json`]).

use std::fmt::Write;

use super::jets::jets_read;
use crate::expr::print::{component_name, fmt_num, jets_text, latex, plain, plain_exact};
use crate::expr::{Graph, Id, Node};
use crate::lang::Model;

/// Output flavour of the report.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Format {
    /// Plain math.
    Plain,
    /// LaTeX (each expression in `$...$`).
    Latex,
    /// Plain math, every constant in full (the shortest text that reads back exactly).
    Exact,
    /// [`Format::Exact`]'s content as one JSON object.
    Json,
}

fn show(g: &Graph, id: Id, f: Format) -> String {
    match f {
        Format::Plain => plain(g, id),
        Format::Latex => format!("${}$", latex(g, id)),
        Format::Exact | Format::Json => plain_exact(g, id),
    }
}

/// A site's coordinates: plain math in every format but the exact ones.
fn show_coord(g: &Graph, id: Id, f: Format) -> String {
    match f {
        Format::Exact | Format::Json => plain_exact(g, id),
        Format::Plain | Format::Latex => plain(g, id),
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
    if f == Format::Json {
        return compile_json(m);
    }
    let g = &m.graph;
    let mut out = String::new();
    if !m.params.is_empty() {
        // Trained values: a residual names them, their numbers are here.
        let _ = writeln!(out, "params (trained; values in the graph's units)");
        for p in &m.params {
            let (init, lo, hi) = match f {
                Format::Exact | Format::Json => {
                    let n = |v: f64| v.to_string();
                    (n(p.init), n(p.lo), n(p.hi))
                }
                Format::Plain | Format::Latex => (fmt_num(p.init), fmt_num(p.lo), fmt_num(p.hi)),
            };
            let _ = writeln!(out, "  {} = {init} in ({lo}, {hi})", p.name);
        }
        out.push('\n');
    }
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
        if let Some(r) = t.adaptive {
            let _ = writeln!(
                out,
                "    points {} every {} steps from {} uniform candidates, p ~ eps^{} / mean(eps^{}) + {}, eps = |weight * body{}|",
                r.add.map_or("redrawn".to_string(), |a| format!(
                    "{a} added (to n uniform)"
                )),
                r.every,
                r.pool,
                fmt_num(r.k),
                fmt_num(r.k),
                fmt_num(r.c),
                if t.gate.is_some() { " * gate" } else { "" }
            );
        }
        let roots = [t.body];
        for s in sites_of(g, &roots) {
            if s == 0 {
                continue;
            }
            let coords: Vec<String> = (g.sites[s].coords.iter())
                .map(|&c| show_coord(g, c, f))
                .collect();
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

/// One named expression of the JSON report.
#[derive(serde::Serialize)]
struct Named {
    name: String,
    expr: String,
    jets: String,
}

/// One loss term of the JSON report.
#[derive(serde::Serialize)]
struct TermJson {
    name: String,
    points: String,
    gate: Option<String>,
    weight: String,
    body: String,
    sites: Vec<Vec<String>>,
    jets: String,
}

/// The JSON report.
#[derive(serde::Serialize)]
struct ReportJson {
    /// The trainable constants: name, initial value and bounds in the graph's units.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    params: Vec<ParamJson>,
    fields: Vec<Named>,
    equations: Vec<Named>,
    losses: Vec<TermJson>,
    /// Per network output, the jet components it must compute (or why it cannot).
    jet_set: JetSet,
}

#[derive(serde::Serialize)]
struct ParamJson {
    name: String,
    init: String,
    lo: String,
    hi: String,
}

/// Per network output, the jet components it must compute, or why there is no such set
/// (serialised as `{"Ok": [...]}` / `{"Err": "..."}`).
#[derive(serde::Serialize)]
enum JetSet {
    /// (output, component names).
    #[serde(rename = "Ok")]
    Components(Vec<(String, Vec<String>)>),
    /// Why the jets cannot be read off the terms.
    #[serde(rename = "Err")]
    Unavailable(String),
}

/// [`Format::Json`]: what the text report says, constants in full, as one object whose
/// lists keep the spec's order (stable from run to run and across platforms).
fn compile_json(m: &Model) -> String {
    let g = &m.graph;
    let exact = |id| plain_exact(g, id);
    let named = |name: &str, id: Id| Named {
        name: name.to_string(),
        expr: exact(id),
        jets: jets_text(g, &[id]),
    };
    let losses = m
        .losses
        .iter()
        .map(|t| TermJson {
            name: t.name.clone(),
            points: t.points.describe(m),
            gate: t.gate.map(exact),
            weight: exact(t.weight),
            body: exact(t.body),
            sites: (sites_of(g, &[t.body]).into_iter())
                .filter(|&s| s != 0)
                .map(|s| g.sites[s].coords.iter().map(|&c| exact(c)).collect())
                .collect(),
            jets: jets_text(g, &[t.body]),
        })
        .collect();
    let all: Vec<Id> = m.losses.iter().map(|t| t.body).collect();
    let jet_set = match jets_read(g, &all) {
        Ok(jets) => JetSet::Components(
            (jets.iter())
                .map(|(o, js)| {
                    let comps = js.comps().iter().map(|&d| component_name(g, d)).collect();
                    (g.output_names[*o].clone(), comps)
                })
                .collect(),
        ),
        Err(e) => JetSet::Unavailable(e.to_string()),
    };
    let num = |v: f64| v.to_string();
    let params = (m.params.iter())
        .map(|p| ParamJson {
            name: p.name.clone(),
            init: num(p.init),
            lo: num(p.lo),
            hi: num(p.hi),
        })
        .collect();
    let report = ReportJson {
        params,
        fields: m.fields.iter().map(|(n, id)| named(n, *id)).collect(),
        equations: m
            .equations
            .iter()
            .map(|e| named(&e.name, e.residual))
            .collect(),
        losses,
        jet_set,
    };
    let mut text = serde_json::to_string_pretty(&report).expect("strings and lists serialise");
    text.push('\n');
    text
}
