//! A field over space and time as a heat map: one coloured cell per sample, time upwards, on
//! the perceptual ramp; the legend gives the colours' values.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, Scale, chart_frame, no_data,
    ramp, render,
};
use crate::analysis::error::{AnalysisError, check_grid, check_len};

/// Colours the legend lists.
const LEGEND_STEPS: usize = 6;

/// Values on a tensor grid of space and time.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMap {
    /// The space coordinate's name and grid.
    pub x_name: String,
    /// See `x_name`.
    pub x: Vec<f64>,
    /// The time coordinate's name and grid.
    pub t_name: String,
    /// See `t_name`.
    pub t: Vec<f64>,
    /// `values[i][j]` at time `t[i]` and `x[j]`.
    pub values: Vec<Vec<f64>>,
}

/// The heat map; non-finite values are left white.
pub fn plot_heat_map(
    stem: &Path,
    figure: &Figure,
    data: &HeatMap,
) -> Result<FigureFiles, AnalysisError> {
    check_grid(&data.x)?;
    check_grid(&data.t)?;
    check_len("heat-map rows", data.t.len(), data.values.len())?;
    for row in &data.values {
        check_len("heat-map values", data.x.len(), row.len())?;
    }
    let finite = || {
        data.values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
    };
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(no_data("heat map"));
    }
    render(
        stem,
        figure,
        &Map {
            data,
            range: lo..hi,
        },
    )
}

struct Map<'a> {
    data: &'a HeatMap,
    range: Range<f64>,
}

impl Map<'_> {
    fn color(&self, v: f64) -> RGBColor {
        let (lo, hi) = (self.range.start, self.range.end);
        ramp(if hi > lo { (v - lo) / (hi - lo) } else { 0.0 })
    }
}

/// Cell edges around grid points: midpoints between neighbours, the ends at the ends.
fn edges(v: &[f64]) -> Vec<f64> {
    let mut e = vec![v[0]];
    e.extend(v.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(v[v.len() - 1]);
    e
}

impl Draw for Map<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let (lo, hi) = (self.range.start, self.range.end);
        (0..LEGEND_STEPS)
            .rev()
            .map(|i| {
                let v = lo + (hi - lo) * i as f64 / (LEGEND_STEPS - 1) as f64;
                LegendEntry {
                    label: format!("{v:.3}"),
                    glyph: Glyph::Swatch {
                        color: self.color(v),
                    },
                }
            })
            .collect()
    }

    fn chart<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        k: &Scale,
    ) -> DrawResult<DB> {
        let (m, xl, yl) = chart_frame(k);
        let d = self.data;
        let (xe, te) = (edges(&d.x), edges(&d.t));
        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(xe[0]..xe[xe.len() - 1], te[0]..te[te.len() - 1])?;
        chart
            .configure_mesh()
            .x_desc(d.x_name.clone())
            .y_desc(d.t_name.clone())
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;
        let (xe, te) = (&xe, &te);
        let cells = (0..d.t.len()).flat_map(|i| {
            (0..d.x.len()).filter_map(move |j| {
                let v = d.values[i][j];
                v.is_finite().then(|| {
                    Rectangle::new(
                        [(xe[j], te[i]), (xe[j + 1], te[i + 1])],
                        self.color(v).filled(),
                    )
                })
            })
        });
        chart.draw_series(cells)?;
        Ok(())
    }
}
