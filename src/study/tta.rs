//! The sweep's time-to-accuracy figure (`score_every` in a study): each run's held-out
//! track_err against its training seconds, from its `scores.csv`, one line per run (coloured
//! by seed in a one-variant study, by variant otherwise), with the success bound on track_err
//! drawn across.

use std::path::Path;

use super::tables::Tables;
use crate::analysis::AnalysisError;
use crate::analysis::plot::{ColourGroups, Figure, FigureFiles, LossHistory, plot_losses};
use crate::train::record::run_dir::RunDir;

/// (training seconds, track_err) of every row of a run's `scores.csv`; none without one.
fn curve(scores: &Path) -> Option<(Vec<f64>, Vec<f64>)> {
    let (header, rows) = crate::train::phases::score::scores_table(scores)?;
    let col = |n: &str| header.iter().position(|h| h == n);
    let (s, e) = (col("train_seconds")?, col("track_err")?);
    let cell = |r: &Vec<f64>, k: usize| r.get(k).copied().unwrap_or(f64::NAN);
    Some(rows.iter().map(|r| (cell(r, s), cell(r, e))).unzip())
}

/// Puts the next term in its variant's colour group (a new group for a new variant): with
/// many runs a colour a run repeats and reads as noise, a colour a variant compares them.
fn colour_by_variant(data: &mut LossHistory, variant: &str) {
    let g = data.groups.get_or_insert_with(ColourGroups::default);
    let k = match g.names.iter().position(|n| n == variant) {
        Some(k) => k,
        None => {
            g.names.push(variant.to_string());
            g.names.len() - 1
        }
    };
    g.of_term.push(k);
}

/// Draws every run that has a `scores.csv` into `<stem>.png/.svg`; `None` if none has.
pub fn plot(
    stem: &Path,
    t: &Tables,
    bound: Option<f64>,
) -> Result<Option<FigureFiles>, AnalysisError> {
    let one_variant = t.runs.iter().all(|r| r.variant == t.runs[0].variant);
    let mut data = LossHistory {
        y_label: "held-out track_err (log)".into(),
        x_label: "training seconds".into(),
        levels: bound
            .map(|b| (b, format!("success: ≤ {b}")))
            .into_iter()
            .collect(),
        ..LossHistory::default()
    };
    for r in &t.runs {
        let Some((xs, ys)) = r
            .dir
            .as_ref()
            .and_then(|d| curve(&RunDir::existing(Path::new(d)).scores()))
        else {
            continue;
        };
        let name = match one_variant {
            true => format!("seed {}", r.seed),
            false => {
                colour_by_variant(&mut data, &r.variant);
                format!("{} seed {}", r.variant, r.seed)
            }
        };
        data.terms.push((name, ys));
        data.term_x.push(xs);
    }
    if data.terms.is_empty() {
        return Ok(None);
    }
    let fig = Figure::new(format!("Time to accuracy: study `{}`", t.study)).with_caption(format!(
        "held-out track_err while training (scores.csv) against training seconds, scoring left out; budget {}, {} thread(s) a run",
        t.budget, t.threads
    ));
    plot_losses(stem, &fig, &data).map(Some)
}
