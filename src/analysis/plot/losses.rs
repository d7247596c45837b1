//! Figure (c): loss terms against step on a log axis, the total in black, phase starts as
//! dashed vertical lines with their names in a strip above the plot, reference levels as
//! labelled dashed horizontal lines.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, PALETTE, Polyline, Scale,
    chart_frame, no_data, padded_range, render, runs, strokes,
};
use crate::analysis::error::{AnalysisError, check_len};

/// Loss history for figure (c).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LossHistory {
    /// Optimiser step of each record.
    pub steps: Vec<f64>,
    /// Named loss terms, one value per step (the paper: pde, ic, wall, data, mass).
    pub terms: Vec<(String, Vec<f64>)>,
    /// The weighted total, if recorded (drawn thick and black).
    pub total: Option<Vec<f64>>,
    /// Phase starts as (step, name); a labelled vertical line is drawn at each.
    pub phases: Vec<(f64, String)>,
    /// The y axis's name ("loss" for a run's loss terms).
    pub y_label: String,
    /// Horizontal reference lines as (value, label), e.g. an accuracy bound: dashed, labelled
    /// at the plot's right end, and always inside the y range.
    pub levels: Vec<(f64, String)>,
    /// Each term's own x values, when the terms are not sampled at `steps` (runs scored at
    /// their own wall seconds); empty: every term at `steps`.
    pub term_x: Vec<Vec<f64>>,
    /// The x axis's name (empty: "step").
    pub x_label: String,
    /// Terms drawn in shared colours (several runs of one variant), with one legend entry a
    /// group; none: every term its own colour and entry.
    pub groups: Option<ColourGroups>,
}

/// Which colour, and legend entry, each term of a [`LossHistory`] takes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ColourGroups {
    /// Each term's group: an index into `names`.
    pub of_term: Vec<usize>,
    /// The groups' legend labels, in colour order.
    pub names: Vec<String>,
}

impl LossHistory {
    /// The colour of term `i`.
    fn colour(&self, i: usize) -> RGBColor {
        palette(self.groups.as_ref().map_or(i, |g| g.of_term[i]))
    }
}

/// The `k`-th categorical colour, repeating past the palette's end.
fn palette(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// Figure (c): each loss term against step on a log axis; non-positive or non-finite values
/// are left out (the line breaks there), phase starts are labelled vertical lines.
pub fn plot_losses(
    stem: &Path,
    figure: &Figure,
    data: &LossHistory,
) -> Result<FigureFiles, AnalysisError> {
    let n = data.steps.len();
    if !data.term_x.is_empty() && data.term_x.len() != data.terms.len() {
        return Err(AnalysisError::PlotInput {
            figure: "losses",
            message: format!(
                "{} x series for {} terms",
                data.term_x.len(),
                data.terms.len()
            ),
        });
    }
    if let Some(g) = &data.groups {
        if g.of_term.len() != data.terms.len() || g.of_term.iter().any(|&k| k >= g.names.len()) {
            return Err(AnalysisError::PlotInput {
                figure: "losses",
                message: format!(
                    "{} colour groups of {} names for {} terms",
                    g.of_term.len(),
                    g.names.len(),
                    data.terms.len()
                ),
            });
        }
    }
    for (i, (name, v)) in data.terms.iter().enumerate() {
        let n = data.term_x.get(i).map_or(n, Vec::len);
        if v.len() != n {
            return Err(AnalysisError::PlotInput {
                figure: "losses",
                message: format!("term {name}: {} values for {n} steps", v.len()),
            });
        }
    }
    if let Some(v) = &data.total {
        check_len("total loss", n, v.len())?;
    }
    let positive: Vec<f64> = data
        .terms
        .iter()
        .map(|(_, v)| v)
        .chain(data.total.as_ref())
        .flatten()
        .copied()
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if positive.is_empty() {
        return Err(no_data("losses"));
    }
    // Levels widen the range (a bound the data has not reached stays visible), but a figure
    // of levels alone has no data.
    let levels = data
        .levels
        .iter()
        .map(|l| l.0)
        .filter(|v| v.is_finite() && *v > 0.0);
    let extent: Vec<f64> = positive.into_iter().chain(levels).collect();
    let lo = extent.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = extent.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // Pad by a fraction of a decade so the extreme curves do not sit on the frame.
    let y_range = lo / 10f64.powf(0.15)..hi * 10f64.powf(0.15);
    let steps: Vec<f64> = data
        .steps
        .iter()
        .copied()
        .chain(data.term_x.iter().flatten().copied())
        .chain(data.phases.iter().map(|p| p.0))
        .collect();
    let s_range = padded_range(&steps, 0.01).ok_or_else(|| no_data("losses"))?;
    render(
        stem,
        figure,
        &Losses {
            data,
            s_range,
            y_range,
        },
    )
}

struct Losses<'a> {
    data: &'a LossHistory,
    s_range: Range<f64>,
    y_range: Range<f64>,
}

impl Draw for Losses<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let line = |label: &String, color| LegendEntry {
            label: label.clone(),
            glyph: Glyph::Line {
                color,
                width: 2.0,
                dashed: false,
            },
        };
        let mut v: Vec<LegendEntry> = match &self.data.groups {
            Some(g) => (g.names.iter().enumerate())
                .map(|(k, name)| line(name, palette(k)))
                .collect(),
            None => (self.data.terms.iter().enumerate())
                .map(|(i, (name, _))| line(name, self.data.colour(i)))
                .collect(),
        };
        if self.data.total.is_some() {
            v.push(LegendEntry {
                label: "total".into(),
                glyph: Glyph::Line {
                    color: BLACK,
                    width: 3.0,
                    dashed: false,
                },
            });
        }
        v
    }

    fn chart<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        k: &Scale,
    ) -> DrawResult<DB> {
        let (m, xl, yl) = chart_frame(k);
        let d = self.data;

        // Phase names go in a strip above the plot, each centred on its line; the plot's
        // horizontal extent does not depend on the top margin, so the names can be placed
        // before the chart is built and the strip sized to the rows they need.
        let style = k
            .font(16.0)
            .color(&RGBColor(60, 60, 60))
            .pos(Pos::new(HPos::Left, VPos::Top));
        let (w, _) = area.dim_in_pixel();
        let (px0, px1) = ((m + yl) as f64, w.saturating_sub(m) as f64);
        let (s0, s1) = (self.s_range.start, self.s_range.end);
        let (placed, rows) = self.place_phase_names(area, k, &style, px0..px1)?;
        let row_h = k.px(22.0);
        let strip = row_h * rows as u32;

        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .margin_top(m + strip)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(self.s_range.clone(), self.y_range.clone().log_scale())?;
        chart
            .configure_mesh()
            .x_desc(if d.x_label.is_empty() {
                "step"
            } else {
                &d.x_label
            })
            .y_desc(d.y_label.clone())
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;

        let (y_lo, y_hi) = (self.y_range.start, self.y_range.end);
        let phase_style = RGBColor(120, 120, 120).stroke_width(k.px(1.5));
        for (step, _) in &d.phases {
            if *step > s0 && *step < s1 {
                chart.draw_series(DashedLineSeries::new(
                    [(*step, y_lo), (*step, y_hi)],
                    k.px(6.0),
                    k.px(5.0),
                    phase_style,
                ))?;
            }
        }

        let level_style = RGBColor(90, 90, 90).stroke_width(k.px(1.5));
        let level_text = k
            .font(16.0)
            .color(&RGBColor(60, 60, 60))
            .pos(Pos::new(HPos::Right, VPos::Bottom));
        for (v, label) in &d.levels {
            chart.draw_series(DashedLineSeries::new(
                [(s0, *v), (s1, *v)],
                k.px(8.0),
                k.px(6.0),
                level_style,
            ))?;
            let nudge = (-(k.px(6.0) as i32), -(k.px(3.0) as i32));
            chart.draw_series(std::iter::once(
                EmptyElement::at((s1, *v)) + Text::new(label.clone(), nudge, level_text.clone()),
            ))?;
        }

        let series = |xs: &[f64], v: &[f64]| -> Vec<Polyline> {
            runs(v.len(), |i| {
                v[i].is_finite() && v[i] > 0.0 && xs[i].is_finite()
            })
            .into_iter()
            .map(|r| r.map(|i| (xs[i], v[i])).collect())
            .collect()
        };
        for (i, (_, v)) in d.terms.iter().enumerate() {
            let xs = d.term_x.get(i).unwrap_or(&d.steps);
            for l in strokes(series(xs, v), |p| chart.backend_coord(p)) {
                chart.draw_series(LineSeries::new(l, d.colour(i).stroke_width(k.px(2.0))))?;
            }
        }
        if let Some(v) = &d.total {
            for l in strokes(series(&d.steps, v), |p| chart.backend_coord(p)) {
                chart.draw_series(LineSeries::new(l, BLACK.stroke_width(k.px(3.0))))?;
            }
        }

        // Row 0 sits right on top of the plot, further rows above it.
        let plot_top = (m + strip) as i32;
        for (x, row, name) in placed {
            let y = plot_top - (row as i32 + 1) * row_h as i32 + k.px(3.0) as i32;
            area.draw(&Text::new(name.to_string(), (x, y), style.clone()))?;
        }
        Ok(())
    }
}

/// Phase names placed in the strip: (x pixel, row, name) each, and the number of rows.
type PlacedNames<'a> = (Vec<(i32, usize, &'a str)>, usize);

impl<'a> Losses<'a> {
    /// Where each phase name goes in the strip above the plot: (x pixel, row, name), and the
    /// number of rows. A name is centred on its line (shifted inwards at the figure's edges);
    /// one that would run into a name already placed moves up a row, so names never overlap
    /// each other or the data. `plot_px` is the plot's horizontal extent in pixels.
    fn place_phase_names<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        k: &Scale,
        style: &TextStyle,
        plot_px: Range<f64>,
    ) -> Result<PlacedNames<'a>, DrawingAreaErrorKind<DB::ErrorType>> {
        let (w, _) = area.dim_in_pixel();
        let (px0, px1) = (plot_px.start, plot_px.end);
        let (s0, s1) = (self.s_range.start, self.s_range.end);
        let gap = k.px(8.0) as i32;
        let mut placed = Vec::new();
        let mut row_ends: Vec<i32> = Vec::new();
        for (step, name) in &self.data.phases {
            if !(*step >= s0 && *step <= s1) {
                continue;
            }
            let tw = area.estimate_text_size(name, style)?.0 as i32;
            let line_x = px0 + (step - s0) / (s1 - s0) * (px1 - px0);
            let x = (line_x as i32 - tw / 2).min(w as i32 - tw - 2).max(2);
            let row = match row_ends.iter().position(|&end| x > end + gap) {
                Some(r) => r,
                None => {
                    row_ends.push(i32::MIN);
                    row_ends.len() - 1
                }
            };
            row_ends[row] = x + tw;
            placed.push((x, row, name.as_str()));
        }
        Ok((placed, row_ends.len()))
    }
}
