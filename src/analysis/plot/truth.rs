//! A field against its exact solution in one space coordinate: the network's profile at each
//! snapshot time as a solid line and the exact one dashed in the same colour, so where they
//! part is where the error is.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, Scale, chart_frame, no_data,
    padded_range, render, strokes, time_color, trim_number,
};
use crate::analysis::error::{AnalysisError, check_grid, check_len};

/// One time's profiles.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthProfile {
    /// The time (none for a steady problem).
    pub t: Option<f64>,
    /// The network's values on the grid.
    pub predicted: Vec<f64>,
    /// The exact solution's values on the grid.
    pub exact: Vec<f64>,
}

/// A field's profiles against its exact solution.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthProfiles {
    /// The space coordinate's name (`x`).
    pub coord: String,
    /// The field's name (`u`).
    pub field: String,
    /// The grid.
    pub x: Vec<f64>,
    /// One entry per time.
    pub profiles: Vec<TruthProfile>,
    /// What the dashed lines are (`exact`, `true`), for the legend.
    pub truth_label: String,
}

/// The figure: network solid, exact dashed, one colour per time.
pub fn plot_truth_profiles(
    stem: &Path,
    figure: &Figure,
    data: &TruthProfiles,
) -> Result<FigureFiles, AnalysisError> {
    check_grid(&data.x)?;
    for p in &data.profiles {
        check_len("network samples", data.x.len(), p.predicted.len())?;
        check_len("exact samples", data.x.len(), p.exact.len())?;
    }
    let values: Vec<f64> = (data.profiles.iter())
        .flat_map(|p| p.predicted.iter().chain(&p.exact))
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let y_range = padded_range(&values, 0.05).ok_or_else(|| no_data("truth profiles"))?;
    let x_range = padded_range(&data.x, 0.0).ok_or_else(|| no_data("truth profiles"))?;
    render(
        stem,
        figure,
        &Profiles {
            data,
            x_range,
            y_range,
        },
    )
}

struct Profiles<'a> {
    data: &'a TruthProfiles,
    x_range: Range<f64>,
    y_range: Range<f64>,
}

impl Profiles<'_> {
    fn color(&self, i: usize) -> RGBColor {
        time_color(i, self.data.profiles.len())
    }
}

impl Draw for Profiles<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let grey = RGBColor(90, 90, 90);
        let mut v = vec![
            LegendEntry {
                label: "network".into(),
                glyph: Glyph::Line {
                    color: grey,
                    width: 2.5,
                    dashed: false,
                },
            },
            LegendEntry {
                label: self.data.truth_label.clone(),
                glyph: Glyph::Line {
                    color: grey,
                    width: 2.5,
                    dashed: true,
                },
            },
        ];
        for (i, p) in self.data.profiles.iter().enumerate() {
            if let Some(t) = p.t {
                v.push(LegendEntry {
                    label: format!("t = {}", trim_number(t)),
                    glyph: Glyph::Line {
                        color: self.color(i),
                        width: 2.5,
                        dashed: false,
                    },
                });
            }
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
        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(self.x_range.clone(), self.y_range.clone())?;
        chart
            .configure_mesh()
            .x_desc(d.coord.clone())
            .y_desc(d.field.clone())
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;
        let line = |v: &[f64]| -> Vec<(f64, f64)> {
            d.x.iter()
                .zip(v)
                .filter(|(_, y)| y.is_finite())
                .map(|(&x, &y)| (x, y))
                .collect()
        };
        for (i, p) in d.profiles.iter().enumerate() {
            let style = self.color(i).stroke_width(k.px(2.5));
            chart.draw_series(DashedLineSeries::new(
                line(&p.exact),
                k.px(9.0),
                k.px(6.0),
                style,
            ))?;
            for net in strokes([line(&p.predicted)], |q| chart.backend_coord(q)) {
                chart.draw_series(LineSeries::new(net, style))?;
            }
        }
        Ok(())
    }
}
