//! The points that terms redrawn by their residual (`adaptive(...)`) hold between redraws,
//! as a checkpoint label: they were chosen with the network at the redraw, which a resumed
//! run no longer has, so they are saved exactly (in the run's float type) to resume bit
//! for bit.

use serde::{Deserialize, Serialize};

use crate::exec::{Float, exact};
use crate::lang::Model;
use crate::lang::model::PointSet;
use crate::train::phases::adaptive::Drawn;
use crate::train::phases::sample::scaled;
use crate::train::phases::step::LossRunner;

/// One term's held points.
#[derive(Serialize, Deserialize)]
#[serde(bound = "F: Float")]
struct Held<F> {
    /// The term's index.
    term: usize,
    drawn: Drawn,
    /// One column per coordinate.
    #[serde(with = "exact::vecs")]
    coords: Vec<Vec<F>>,
}

/// The label's text: every held set of `runner` (`None` if no term of `m` is adaptive).
pub fn label<F: Float>(m: &Model, runner: &LossRunner<F>) -> Option<String> {
    m.losses.iter().any(|t| t.adaptive.is_some()).then(|| {
        let held: Vec<Held<F>> = (0..m.losses.len())
            .filter_map(|term| {
                let (drawn, coords) = runner.held(term)?;
                Some(Held {
                    term,
                    drawn,
                    coords: coords.to_vec(),
                })
            })
            .collect();
        serde_json::to_string(&held).expect("plain data")
    })
}

/// Gives `runner` the held sets of a label's `text`, checked against `m` at point scale
/// `points` (an adaptive term, a column per coordinate, the term's count of points each, or
/// for RAR-D that count and a whole number of redraws' additions).
pub fn restore<F: Float>(
    m: &Model,
    runner: &mut LossRunner<F>,
    text: &str,
    points: f64,
) -> Result<(), String> {
    let held: Vec<Held<F>> = serde_json::from_str(text).map_err(|e| format!(": {e}"))?;
    for h in held {
        let (n, add) = match m.losses.get(h.term) {
            Some(t) if t.adaptive.is_some() => match t.points {
                PointSet::Interior { n } => (
                    scaled(n, points),
                    t.adaptive.and_then(|r| r.add).map(|a| scaled(a, points)),
                ),
                _ => unreachable!("checked: adaptive terms draw interior points"),
            },
            _ => return Err(format!(": term {} is not redrawn by residual", h.term)),
        };
        // RAD holds n points; RAR-D n and some redraws' `add` more.
        let len = h.coords.first().map_or(0, Vec::len);
        let count_fits = match add {
            None => len == n,
            Some(a) => len >= n && (len - n).is_multiple_of(a.max(1)),
        };
        let fits = count_fits
            && h.coords.len() == m.coords.len()
            && h.coords.iter().all(|c| c.len() == len);
        if !fits {
            return Err(format!(": term {} holds points of another shape", h.term));
        }
        runner.hold(h.term, h.drawn, h.coords);
    }
    Ok(())
}
