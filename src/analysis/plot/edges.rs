//! Figure (a): edge trajectories. The model's front and rear against t as solid lines, an
//! optional reference solver dashed, training rows as filled circles and held-out rows as
//! stars, each marker in its edge's colour.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, Polyline, Scale, chart_frame,
    no_data, padded_range, render, runs, star, star_points, strokes,
};
use crate::analysis::edges::Edges;
use crate::analysis::error::AnalysisError;
use crate::analysis::metrics::Observation;

/// Edge trajectories for figure (a). Times where a run is dry or not finite leave a gap.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeTrajectories {
    /// The model's edges on a time grid (drawn as solid lines).
    pub model: Vec<(f64, Edges)>,
    /// Legend name of the model, e.g. "PINN".
    pub model_label: String,
    /// Rows the model was trained on (filled circles).
    pub training: Vec<Observation>,
    /// Rows held out from training (stars).
    pub held_out: Vec<Observation>,
    /// Optional reference-solver edges (dashed lines) and their legend name.
    pub reference: Option<(String, Vec<(f64, Edges)>)>,
}

/// Figure (a): front and rear against t (`x` on the vertical axis).
pub fn plot_edge_trajectories(
    stem: &Path,
    figure: &Figure,
    data: &EdgeTrajectories,
) -> Result<FigureFiles, AnalysisError> {
    let mut ts = Vec::new();
    let mut xs = Vec::new();
    let mut add_edges = |list: &[(f64, Edges)]| {
        for (t, e) in list {
            if let Some((r, f)) = e.outermost() {
                ts.push(*t);
                xs.extend([r, f]);
            }
        }
    };
    add_edges(&data.model);
    if let Some((_, r)) = &data.reference {
        add_edges(r);
    }
    for o in data.training.iter().chain(&data.held_out) {
        ts.push(o.t);
        xs.extend([o.front, o.rear]);
    }
    let t_range = padded_range(&ts, 0.02).ok_or_else(|| no_data("edge trajectories"))?;
    let x_range = padded_range(&xs, 0.05).ok_or_else(|| no_data("edge trajectories"))?;
    render(
        stem,
        figure,
        &Trajectories {
            data,
            t_range,
            x_range,
        },
    )
}

const FRONT: RGBColor = RGBColor(31, 90, 180);
const REAR: RGBColor = RGBColor(214, 96, 20);
const MARKER_KEY: RGBColor = RGBColor(80, 80, 80);

struct Trajectories<'a> {
    data: &'a EdgeTrajectories,
    t_range: Range<f64>,
    x_range: Range<f64>,
}

/// The front and rear polylines of a run, broken where it has no edges.
fn edge_lines(list: &[(f64, Edges)]) -> (Vec<Polyline>, Vec<Polyline>) {
    let parts = runs(list.len(), |i| {
        list[i].1.outermost().is_some() && list[i].0.is_finite()
    });
    let pick = |front: bool| -> Vec<Polyline> {
        parts
            .iter()
            .map(|r| {
                list[r.clone()]
                    .iter()
                    .filter_map(|(t, e)| {
                        e.outermost()
                            .map(|(re, fr)| (*t, if front { fr } else { re }))
                    })
                    .collect()
            })
            .collect()
    };
    (pick(true), pick(false))
}

impl Draw for Trajectories<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let d = self.data;
        let line = |label: String, color, dashed| LegendEntry {
            label,
            glyph: Glyph::Line {
                color,
                width: 2.5,
                dashed,
            },
        };
        let mut v = vec![
            line(format!("{} front", d.model_label), FRONT, false),
            line(format!("{} rear", d.model_label), REAR, false),
        ];
        if let Some((name, _)) = &d.reference {
            v.push(line(format!("{name} front"), FRONT, true));
            v.push(line(format!("{name} rear"), REAR, true));
        }
        if !d.training.is_empty() {
            v.push(LegendEntry {
                label: "training rows".into(),
                glyph: Glyph::Circle { color: MARKER_KEY },
            });
        }
        if !d.held_out.is_empty() {
            v.push(LegendEntry {
                label: "held-out rows".into(),
                glyph: Glyph::Star { color: MARKER_KEY },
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
        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(self.t_range.clone(), self.x_range.clone())?;
        chart
            .configure_mesh()
            .x_desc("t")
            .y_desc("x")
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;

        let d = self.data;
        let width = k.px(2.5);
        if let Some((_, reference)) = &d.reference {
            let (front, rear) = edge_lines(reference);
            for (lines, color) in [(front, FRONT), (rear, REAR)] {
                for l in strokes(lines, |p| chart.backend_coord(p)) {
                    let dash = k.px(10.0);
                    chart.draw_series(DashedLineSeries::new(
                        l,
                        dash,
                        k.px(7.0),
                        color.stroke_width(width),
                    ))?;
                }
            }
        }
        let (front, rear) = edge_lines(&d.model);
        for (lines, color) in [(front, FRONT), (rear, REAR)] {
            for l in strokes(lines, |p| chart.backend_coord(p)) {
                chart.draw_series(LineSeries::new(l, color.stroke_width(width)))?;
            }
        }
        let r = k.px(6.0);
        for o in &d.training {
            for (x, color) in [(o.front, FRONT), (o.rear, REAR)] {
                chart.draw_series(std::iter::once(Circle::new((o.t, x), r, color.filled())))?;
                chart.draw_series(std::iter::once(Circle::new(
                    (o.t, x),
                    r,
                    BLACK.stroke_width(1),
                )))?;
            }
        }
        // Stars are drawn in pixels on the plotting area: plotters has no star marker.
        let rs = k.px(11.0) as f64;
        let plot = chart.plotting_area().strip_coord_spec();
        let (px, py) = plot.get_base_pixel();
        for o in &d.held_out {
            for (x, color) in [(o.front, FRONT), (o.rear, REAR)] {
                let c = chart.backend_coord(&(o.t, x));
                let local = (c.0 - px, c.1 - py);
                plot.draw(&star(local, rs, color.filled()))?;
                let mut outline = star_points(local, rs);
                outline.push(outline[0]);
                plot.draw(&PathElement::new(outline, BLACK.stroke_width(1)))?;
            }
        }
        Ok(())
    }
}
