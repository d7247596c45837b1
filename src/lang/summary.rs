//! The one-screen summary `talus check` prints for a valid spec.

use std::fmt::Write;

use super::model::{
    Connections, Exhausted, Features, LrSchedule, Model, Optimiser, Phase, Windows,
};
use crate::expr::print::fmt_num;
use crate::expr::print::jets_text;

/// A short overview: domain, network, fields, equations, losses, data, schedule and jets.
pub fn summary(m: &Model) -> String {
    let mut out = String::new();
    write_declarations(&mut out, m);
    write_losses(&mut out, m);
    write_datasets(&mut out, m);
    write_truth(&mut out, m);
    write_schedule(&mut out, m);
    write_monitors(&mut out, m);
    if let Some(line) = guard_line(m) {
        let _ = writeln!(out, "{line}");
    }
    let all: Vec<_> = m.losses.iter().map(|t| t.body).collect();
    let _ = writeln!(out, "  jets       {}", jets_text(&m.graph, &all));
    out
}

/// Domain, constants, functions, network, fields and equations: what the spec declares.
fn write_declarations(out: &mut String, m: &Model) {
    let coords: Vec<String> = m
        .coords
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let t = if m.time == Some(i) { "time " } else { "" };
            format!("{t}{} in [{}, {}]", c.name, fmt_num(c.lo), fmt_num(c.hi))
        })
        .collect();
    let _ = writeln!(out, "  domain     {}", coords.join(", "));
    let consts: Vec<String> = m
        .constants
        .iter()
        .map(|(n, v)| format!("{n} = {}", fmt_num(*v)))
        .collect();
    let _ = writeln!(out, "  constants  {}", consts.join(", "));
    if !m.params.is_empty() {
        let params: Vec<String> = (m.params.iter())
            .map(|p| {
                let (u, s) = (p.unit, p.unit.suffix());
                format!(
                    "{} = {}{s} in ({}{s}, {}{s})",
                    p.name,
                    fmt_num(u.show(p.init)),
                    fmt_num(u.show(p.lo)),
                    fmt_num(u.show(p.hi))
                )
            })
            .collect();
        let _ = writeln!(out, "  params     {} (trained)", params.join(", "));
    }
    let funcs: Vec<String> = m
        .functions
        .iter()
        .map(|(n, ps)| format!("{n}({})", ps.join(", ")))
        .collect();
    if !funcs.is_empty() {
        let _ = writeln!(out, "  functions  {}", funcs.join(", "));
    }
    let net = &m.network;
    let ins: Vec<&str> = net
        .inputs
        .iter()
        .map(|&c| m.coords[c].name.as_str())
        .collect();
    let hidden: Vec<String> = net.hidden.iter().map(|h| h.to_string()).collect();
    let mut extras = String::new();
    if let Features::Fourier { count, scale } = net.features {
        let _ = write!(extras, ", fourier({count}, {})", fmt_num(scale));
    }
    if net.connections != Connections::Plain {
        let _ = write!(extras, ", {} connections", net.connections.word());
    }
    let _ = writeln!(
        out,
        "  network    ({}) -> ({}): mlp [{}], {}{extras}, xavier; {} parameters",
        ins.join(", "),
        net.outputs.join(", "),
        hidden.join(", "),
        net.activation.name(),
        net.n_params()
    );
    let fields: Vec<&str> = m.fields.iter().map(|(n, _)| n.as_str()).collect();
    if !fields.is_empty() {
        let _ = writeln!(out, "  fields     {}", fields.join(", "));
    }
    let eqs: Vec<&str> = m.equations.iter().map(|e| e.name.as_str()).collect();
    let _ = writeln!(out, "  equations  {}", eqs.join(", "));
}

/// One line a loss term: its points, gate, causal weights, residual-based redraws and the
/// jets it needs.
fn write_losses(out: &mut String, m: &Model) {
    for (i, t) in m.losses.iter().enumerate() {
        let head = if i == 0 {
            "  losses     "
        } else {
            "             "
        };
        let gate = if t.gate.is_some() { " (gated)" } else { "" };
        let causal = match t.causal {
            Some(c) => format!(
                ", causal weights over {} slabs, eps {}",
                c.slabs,
                fmt_num(c.eps)
            ),
            None => String::new(),
        };
        let rad = match t.adaptive {
            Some(r) => format!(
                ", {} by residual every {} steps from a pool of {} (k {}, c {})",
                r.add
                    .map_or("redrawn".to_string(), |a| format!("{a} added")),
                r.every,
                r.pool,
                fmt_num(r.k),
                fmt_num(r.c)
            ),
            None => String::new(),
        };
        let _ = writeln!(
            out,
            "{head}{:<6} on {}{gate}{causal}{rad}; jets {}",
            t.name,
            t.points.describe(m),
            jets_text(&m.graph, &[t.body])
        );
    }
}

/// One line a dataset: its file, columns and rows (or that it is missing).
fn write_datasets(out: &mut String, m: &Model) {
    for d in &m.datasets {
        let state = match &d.table {
            Some(t) => format!("{} rows", t.rows.len()),
            None => "missing".into(),
        };
        let _ = writeln!(
            out,
            "  data       {}: {} [{}] ({state})",
            d.name,
            d.path_text,
            d.columns.join(", ")
        );
    }
}

/// What the fields are scored against: exact solutions, or a table of true values.
fn write_truth(out: &mut String, m: &Model) {
    let ev = &m.evaluation;
    if let Some(t) = &ev.truth_table {
        let fields: Vec<&str> = t.fields.iter().map(|f| f.field.as_str()).collect();
        let _ = writeln!(
            out,
            "  truth      {} from {} ({} rows)",
            fields.join(", "),
            t.path_text,
            t.table.rows.len()
        );
    } else if !ev.truth.is_empty() {
        let fields: Vec<String> = (ev.truth.iter())
            .map(|t| {
                format!(
                    "{} = {}",
                    t.field,
                    crate::expr::print::plain(&m.graph, t.exact)
                )
            })
            .collect();
        let _ = writeln!(out, "  truth      exact: {}", fields.join("; "));
    }
}

/// The schedule's totals, then one line a phase.
fn write_schedule(out: &mut String, m: &Model) {
    let mut adam = 0u64;
    let mut lbfgs = 0u64;
    for p in &m.phases {
        match p.optimiser {
            Optimiser::Adam { steps, .. } => adam += steps,
            Optimiser::Lbfgs { max_iter, .. } => lbfgs += max_iter,
        }
    }
    let _ = writeln!(
        out,
        "  schedule   {} phase{}: {adam} Adam steps, up to {lbfgs} L-BFGS iterations",
        m.phases.len(),
        if m.phases.len() == 1 { "" } else { "s" }
    );
    for p in &m.phases {
        let win = match &p.windows {
            Windows::Fixed(w) => format!("window {}", fmt_num(*w)),
            Windows::Stages(s) => {
                let ws: Vec<String> = s.iter().map(|(w, _)| fmt_num(*w)).collect();
                format!("windows [{}]", ws.join(", "))
            }
        };
        let losses: Vec<&str> = p
            .losses
            .iter()
            .map(|&i| m.losses[i].name.as_str())
            .collect();
        let batch = if p.resample { "" } else { ", fixed batch" };
        let params = match p.param_rate {
            _ if m.params.is_empty() => String::new(),
            0.0 => "; params frozen".to_string(),
            1.0 => String::new(),
            r => format!("; params at {} x the rate", fmt_num(r)),
        };
        let _ = writeln!(
            out,
            "             {:<11} {}; {win}; terms {}{batch}{params}",
            p.name,
            optimiser_text(p),
            losses.join(", ")
        );
    }
}

/// A phase's optimiser with its settings, e.g. `adam 600 steps, lr 0.001, window ramp 400 steps`.
fn optimiser_text(p: &Phase) -> String {
    match &p.optimiser {
        Optimiser::Adam { steps, lr, clip } => {
            let lr = match lr {
                LrSchedule::Constant(v) => format!("lr {}", fmt_num(*v)),
                LrSchedule::Cosine { from, to } => {
                    format!("lr cosine {} -> {}", fmt_num(*from), fmt_num(*to))
                }
            };
            let clip = clip.map_or(String::new(), |c| format!(", clip {}", fmt_num(c)));
            let warmup = if p.warmup > 0 {
                format!(", warm-up {} steps per stage", p.warmup)
            } else {
                String::new()
            };
            let ramp = if p.ramp > 0 {
                format!(", window ramp {} steps", p.ramp)
            } else {
                String::new()
            };
            let until = p.until.map_or(String::new(), |u| {
                format!(
                    ", a stage ends when its {}-step mean loss falls < {} %",
                    u.every,
                    fmt_num(u.drop * 100.0)
                )
            });
            format!("adam {steps} steps, {lr}{clip}{warmup}{ramp}{until}")
        }
        Optimiser::Lbfgs {
            max_iter,
            history,
            strong_wolfe,
            ..
        } => {
            let ls = if *strong_wolfe {
                "strong Wolfe"
            } else {
                "no line search"
            };
            format!("lbfgs <= {max_iter} iterations, history {history}, {ls}")
        }
    }
}

/// One line a monitor.
fn write_monitors(out: &mut String, m: &Model) {
    for (i, mon) in m.monitors.iter().enumerate() {
        let _ = writeln!(
            out,
            "  {:<10} {} = {}({}) on times({}) x grid({}), times spread over the window",
            if i == 0 { "monitors" } else { "" },
            mon.name,
            mon.reduce.name(),
            crate::expr::print::plain(&m.graph, mon.field),
            mon.times,
            mon.grid
        );
    }
}

/// The guard's conditions, cadence, action and phases, if the spec has one.
fn guard_line(m: &Model) -> Option<String> {
    let gd = m.guard.as_ref()?;
    let conds: Vec<&str> = gd.conditions.iter().map(|c| c.text.as_str()).collect();
    let phases: Vec<&str> = gd
        .phases
        .iter()
        .map(|&i| m.phases[i].name.as_str())
        .collect();
    let stops = gd.exhausted == Exhausted::Stop;
    let action = if gd.retries == 0 && stops {
        "ends the run at its first failure (retries = 0), in its last good state".to_string()
    } else if gd.retries == 0 {
        "watches only (retries = 0)".to_string()
    } else {
        let confirm = match gd.confirm {
            0 => String::new(),
            n => format!(", back to states {n} more check(s) confirmed"),
        };
        let per = gd.per.word();
        let then = if stops {
            ", then ends the run in its last good state"
        } else {
            ""
        };
        format!(
            "up to {} rollbacks a {per}{confirm}, lr x {} for {} steps{then}",
            gd.retries,
            fmt_num(gd.backoff),
            gd.cooldown
        )
    };
    Some(format!(
        "  guard      {} every {} steps of a stage; {action}; phases {}",
        conds.join(" and "),
        gd.every,
        phases.join(", ")
    ))
}
