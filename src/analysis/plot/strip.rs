//! A strip plot: one column per category (a study's variants), one point per member (a seed)
//! on a log axis, coloured by class (success, missed, ...). Members with no value (a collapsed
//! or failed run) are drawn as crosses in a band above the axis, so they are counted by eye
//! instead of vanishing. Columns are grouped (a study's tables) with the group names above.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, Scale, chart_frame, no_data,
    render,
};
use crate::analysis::error::AnalysisError;

/// One point of a strip plot.
#[derive(Clone, Debug, PartialEq)]
pub struct StripPoint {
    /// Column index.
    pub column: usize,
    /// The value, or none (drawn in the band above the axis).
    pub value: Option<f64>,
    /// Index into [`Strip::classes`].
    pub class: usize,
}

/// The data of a strip plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Strip {
    /// Column labels, left to right.
    pub columns: Vec<String>,
    /// Groups of consecutive columns as (first column, name).
    pub groups: Vec<(usize, String)>,
    /// The points.
    pub points: Vec<StripPoint>,
    /// Class names and their colours (RGB), in legend order.
    pub classes: Vec<(String, (u8, u8, u8))>,
    /// The y axis's name.
    pub y_label: String,
    /// A horizontal reference line (e.g. the success bound) and its legend label.
    pub line: Option<(f64, String)>,
}

impl Strip {
    /// Whether any point has no value to place on the axis (drawn as a cross in the band).
    fn has_blanks(&self) -> bool {
        self.points
            .iter()
            .any(|p| !p.value.is_some_and(|v| v.is_finite() && v > 0.0))
    }
}

/// Draws the strip plot into `<stem>.png` and `<stem>.svg`.
pub fn plot_strip(
    stem: &Path,
    figure: &Figure,
    data: &Strip,
) -> Result<FigureFiles, AnalysisError> {
    if data.columns.is_empty() {
        return Err(no_data("strip"));
    }
    if let Some(p) = data
        .points
        .iter()
        .find(|p| p.column >= data.columns.len() || p.class >= data.classes.len())
    {
        return Err(AnalysisError::PlotInput {
            figure: "strip",
            message: format!(
                "point in column {} of class {} is out of range",
                p.column, p.class
            ),
        });
    }
    let values: Vec<f64> = data
        .points
        .iter()
        .filter_map(|p| p.value)
        .chain(data.line.as_ref().map(|l| l.0))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.1, 10.0) };
    // Half a decade of room below, and above it the band for points without a value.
    let y_range = lo / 10f64.powf(0.5)..hi * 10f64.powf(1.0);
    let band = hi * 10f64.powf(0.6);
    render(
        stem,
        figure,
        &StripChart {
            data,
            y_range,
            band,
        },
    )
}

fn color((r, g, b): (u8, u8, u8)) -> RGBColor {
    RGBColor(r, g, b)
}

struct StripChart<'a> {
    data: &'a Strip,
    y_range: Range<f64>,
    band: f64,
}

impl Draw for StripChart<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let mut v: Vec<LegendEntry> = self
            .data
            .classes
            .iter()
            .map(|(c, rgb)| LegendEntry {
                label: c.clone(),
                glyph: Glyph::Circle { color: color(*rgb) },
            })
            .collect();
        if let Some((_, label)) = &self.data.line {
            v.push(LegendEntry {
                label: label.clone(),
                glyph: Glyph::Line {
                    color: RGBColor(90, 90, 90),
                    width: 1.5,
                    dashed: true,
                },
            });
        }
        if self.data.has_blanks() {
            v.push(LegendEntry {
                label: "× above the line: no value".into(),
                glyph: Glyph::Blank,
            });
        }
        v
    }

    fn chart<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        k: &Scale,
    ) -> DrawResult<DB> {
        let (m, _, yl) = chart_frame(k);
        let d = self.data;
        let n = d.columns.len();
        let x_range = -0.5..n as f64 - 0.5;
        // Column labels are long (variant names): drawn by hand, alternating two rows.
        let label_rows = if n > 6 { 2 } else { 1 };
        let xl = k.px(34.0) * label_rows + k.px(36.0);
        let group_strip = if d.groups.is_empty() { 0 } else { k.px(26.0) };
        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .margin_top(m + group_strip)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(x_range.clone(), self.y_range.clone().log_scale())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(d.y_label.clone())
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;
        let (y0, y1) = (self.y_range.start, self.y_range.end);
        let sep = RGBColor(150, 150, 150).stroke_width(k.px(1.0));
        for (first, _) in d.groups.iter().skip(1) {
            let x = *first as f64 - 0.5;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, y0), (x, y1)],
                sep,
            )))?;
        }
        // The band of runs without a value is fenced off only when it holds any: a line
        // there otherwise reads as a second bound.
        if d.has_blanks() {
            let band_line = RGBColor(200, 200, 200).stroke_width(k.px(1.0));
            let band_edge = self.band / 10f64.powf(0.25);
            chart.draw_series(DashedLineSeries::new(
                [(x_range.start, band_edge), (x_range.end, band_edge)],
                k.px(4.0),
                k.px(4.0),
                band_line,
            ))?;
        }
        if let Some((v, _)) = &d.line {
            chart.draw_series(DashedLineSeries::new(
                [(x_range.start, *v), (x_range.end, *v)],
                k.px(8.0),
                k.px(6.0),
                RGBColor(90, 90, 90).stroke_width(k.px(1.5)),
            ))?;
        }
        // Spread a column's points sideways in their order, so equal values stay visible.
        for c in 0..n {
            let pts: Vec<&StripPoint> = d.points.iter().filter(|p| p.column == c).collect();
            let w = 0.6f64.min(0.08 * pts.len() as f64);
            for (j, p) in pts.iter().enumerate() {
                let dx = if pts.len() > 1 {
                    -w / 2.0 + w * j as f64 / (pts.len() - 1) as f64
                } else {
                    0.0
                };
                let color = color(d.classes[p.class].1);
                let x = c as f64 + dx;
                match p.value.filter(|v| v.is_finite() && *v > 0.0) {
                    Some(v) => {
                        chart.draw_series(std::iter::once(Circle::new(
                            (x, v),
                            k.px(6.0),
                            color.filled(),
                        )))?;
                    }
                    None => {
                        chart.draw_series(std::iter::once(Cross::new(
                            (x, self.band),
                            k.px(6.0),
                            color.stroke_width(k.px(2.5)),
                        )))?;
                    }
                }
            }
        }
        // backend_coord is in the whole figure's pixels; `area` starts below the title band.
        let (bx, by) = area.get_base_pixel();
        let px = |x: f64, y: f64| {
            let (px, py) = chart.backend_coord(&(x, y));
            (px - bx, py - by)
        };
        self.draw_labels(area, k, label_rows, &px)?;
        Ok(())
    }
}

impl StripChart<'_> {
    /// The column labels below the plot (alternating two rows when `label_rows` is 2) and the
    /// group titles above it; `px` maps a data point to `area`'s pixels.
    fn draw_labels<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        k: &Scale,
        label_rows: u32,
        px: &dyn Fn(f64, f64) -> (i32, i32),
    ) -> DrawResult<DB> {
        let d = self.data;
        let n = d.columns.len();
        let (y0, y1) = (self.y_range.start, self.y_range.end);
        let plot_bottom = px(0.0, y0).1;
        let style = k.font(16.0).pos(Pos::new(HPos::Center, VPos::Top));
        for (c, label) in d.columns.iter().enumerate() {
            let (x, _) = px(c as f64, y0);
            let row = if label_rows == 2 { c % 2 } else { 0 } as i32;
            let y = plot_bottom + k.px(8.0) as i32 + row * k.px(24.0) as i32;
            area.draw(&Text::new(label.clone(), (x, y), style.clone()))?;
        }
        let gstyle = k.font(18.0).pos(Pos::new(HPos::Left, VPos::Bottom));
        let top = px(0.0, y1).1;
        for (i, (first, name)) in d.groups.iter().enumerate() {
            let (x, _) = px(*first as f64 - 0.45, y1);
            // A title as wide as its group at most (about 0.55 em a character), so the titles
            // of narrow groups do not run into each other.
            let end = d.groups.get(i + 1).map_or(n, |g| g.0) as f64 - 0.55;
            let (x_end, _) = px(end, y1);
            let fits = ((x_end - x).max(0) as f64 / (0.55 * k.px(18.0) as f64)) as usize;
            let shown = if name.chars().count() <= fits {
                name.clone()
            } else {
                let cut: String = name.chars().take(fits.saturating_sub(1)).collect();
                format!("{cut}…")
            };
            area.draw(&Text::new(
                shown,
                (x, top - k.px(4.0) as i32),
                gstyle.clone(),
            ))?;
        }
        Ok(())
    }
}
