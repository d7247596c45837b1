//! The study's figure: a metric (track_err by default) per seed per variant, on a log axis,
//! grouped by table, coloured by outcome, with the success bound drawn across.

use std::path::Path;

use super::collect::Outcome;
use super::metric::Metric;
use super::tables::Tables;
use crate::analysis::AnalysisError;
use crate::analysis::plot::{Figure, FigureFiles, Strip, StripPoint, plot_strip};

/// Outcomes drawn, with their colours: green fits, orange misses, red collapses, grey errors.
const CLASSES: [(Outcome, (u8, u8, u8)); 4] = [
    (Outcome::Success, (44, 160, 44)),
    (Outcome::Missed, (255, 127, 14)),
    (Outcome::Collapsed, (214, 39, 40)),
    (Outcome::Failed, (127, 127, 127)),
];

/// Draws `metric` of every finished run of every table row into `<stem>.png/.svg`.
pub fn plot(
    stem: &Path,
    t: &Tables,
    metric: Metric,
    bound: Option<f64>,
) -> Result<FigureFiles, AnalysisError> {
    let mut data = Strip {
        columns: vec![],
        groups: vec![],
        points: vec![],
        classes: CLASSES
            .iter()
            .map(|(c, rgb)| (c.word().to_string(), *rgb))
            .collect(),
        y_label: format!("{} (log)", metric.heading()),
        line: bound.map(|b| (b, format!("success: {} ≤ {b}", metric.name()))),
    };
    for table in &t.tables {
        data.groups.push((data.columns.len(), table.label.clone()));
        for row in &table.rows {
            let column = data.columns.len();
            data.columns.push(row.variant.clone());
            for r in t.runs.iter().filter(|r| r.variant == row.runs_of) {
                let Some(class) = CLASSES.iter().position(|c| c.0 == r.outcome) else {
                    continue; // pending: nothing to show yet
                };
                data.points.push(StripPoint {
                    column,
                    value: r.value(&metric),
                    class,
                });
            }
        }
    }
    let caption = format!(
        "study `{}`: one point per seed ({} seeds), budget {}, points {}; success: {}{}",
        t.study,
        t.seeds.len(),
        t.budget,
        t.points,
        t.success,
        if t.data_note
            .as_deref()
            .is_some_and(|n| n.contains("SYNTHETIC"))
        {
            "; SYNTHETIC twin data"
        } else {
            ""
        }
    );
    // Wide enough for every column and for the caption line (~11 px a character at its size).
    let width = (110 * data.columns.len() as u32 + 520)
        .max(11 * caption.chars().count() as u32 + 80)
        .max(1200);
    let fig = Figure::new(format!("{} per seed and variant", metric.heading()))
        .with_caption(caption)
        .with_size(width, 800);
    plot_strip(stem, &fig, &data)
}
