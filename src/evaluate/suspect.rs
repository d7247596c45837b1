//! What makes a scored run suspect: numbers were measured, but the run is probably not the
//! fit they seem to describe. A profile split into several wet stretches (the outermost
//! points are scored, so a spurious patch far from the pile moves an edge), a front at the
//! domain's end (the wet region reaches the boundary: a film over the bed, or flow leaving),
//! and a loss term that ended far above where it started. `talus eval` reports such a run
//! as `suspect`, and `talus sweep` counts it as missed.

use crate::analysis::Edges;
use crate::analysis::format::sig4;
use crate::analysis::report::Report;

/// A term whose last logged value is this many times its first is suspect.
const LOSS_GROWTH: f64 = 10.0;

/// Every suspicion about a scored run: its report so far, the last point of the edge grid,
/// and its `history.csv` text.
pub(super) fn suspicions(report: &Report, x_end: Option<f64>, history: &str) -> Vec<String> {
    let mut model_edges: Vec<(f64, &Edges)> = vec![];
    if let Some(e) = &report.edges {
        model_edges.extend(e.rows.iter().map(|r| (r.observed.t, &r.predicted)));
    }
    if let Some(c) = &report.comparison {
        model_edges.extend(c.rows.iter().map(|r| (r.t, &r.model)));
    }
    model_edges.sort_by(|a, b| a.0.total_cmp(&b.0));
    model_edges.dedup_by(|a, b| a.0 == b.0);
    let times = |pick: &dyn Fn(&Edges) -> bool| -> Vec<String> {
        (model_edges.iter())
            .filter(|(_, e)| pick(e))
            .map(|(t, _)| sig4(*t))
            .collect()
    };
    let mut out = vec![];
    let split = times(&|e| e.segment_count() > 1);
    if !split.is_empty() {
        out.push(format!(
            "the edge field is split into several wet stretches at t = {}",
            split.join(", ")
        ));
    }
    if let Some(end) = x_end {
        let at_end = times(&|e| e.outermost().is_some_and(|(_, f)| f >= end));
        if !at_end.is_empty() {
            out.push(format!(
                "the front is at the domain's end (x = {}) at t = {}",
                sig4(end),
                at_end.join(", ")
            ));
        }
    }
    out.extend(grown_terms(history));
    out
}

/// The loss terms of a history whose last value is more than `LOSS_GROWTH` times the run's
/// first total loss. (Against its own first value a term can grow harmlessly: the wall term
/// starts near 0 while u is still 0.) A term is logged as 0 while its phase does not train it.
fn grown_terms(history: &str) -> Vec<String> {
    let mut lines = history.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let Some(total) = header.iter().position(|h| *h == "total") else {
        return vec![];
    };
    let Some(start) = (rows.iter())
        .filter_map(|r| r.get(total).copied())
        .find(|v| v.is_finite() && *v > 0.0)
    else {
        return vec![];
    };
    let mut out = vec![];
    // The term columns sit between `window` and `total`.
    for (c, name) in header.iter().enumerate().take(total).skip(3) {
        let last = (rows.iter().rev()).find_map(|r| r.get(c).copied().filter(|v| *v != 0.0));
        match last {
            Some(last) if !last.is_finite() || last > LOSS_GROWTH * start => {
                out.push(format!(
                    "loss term `{name}` ended at {}, above {LOSS_GROWTH}x the run's first total loss {}",
                    sig4(last),
                    sig4(start)
                ));
            }
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_term_far_above_the_starting_loss_is_suspect() {
        let h = "step,phase,window,pde,ic,total,lr\n\
                 0,a,0,0e0,5e0,5e0,1e-3\n\
                 1,b,1,2e-9,1e0,3e0,1e-3\n\
                 2,b,1,6e1,1e-2,6e1,1e-3\n";
        let s = grown_terms(h);
        assert_eq!(s.len(), 1, "{s:?}");
        assert!(s[0].starts_with("loss term `pde` ended at 60"), "{s:?}");
        // From 2e-9 to 40 is 2e10 times its own start, but below 10x the first total.
        assert!(grown_terms(&h.replace("6e1,1e-2,6e1", "4e1,1e-2,4e1")).is_empty());
        assert!(grown_terms(&h.replace("6e1,1e-2,6e1", "NaN,1e-2,NaN")).len() == 1);
        assert!(grown_terms("").is_empty());
    }
}
