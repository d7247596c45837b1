//! Figure (b): depth profiles h(x, t) over the curved bed, one colour per time on a
//! perceptual ramp, the bed in black, in true proportions.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::layout::{
    Draw, DrawResult, Figure, FigureFiles, GRID, Glyph, LegendEntry, Polyline, Scale, chart_frame,
    no_data, padded_range, render, runs, strokes, time_color, trim_number,
};
use crate::analysis::error::{AnalysisError, check_grid, check_len};
use crate::analysis::mass::Snapshot;

/// Depth profiles over the bed for figure (b).
///
/// `x` is the downslope arc length along the bed and `zeta[i]` the bed's inclination (radians,
/// positive when descending) at `x[i]`. The bed is drawn in true proportions from
/// X' = cos ζ, Z' = −sin ζ (trapezoid, starting at X = Z = 0), and each depth is drawn
/// *normal to the bed*, as the depth of a Savage–Hutter model is: the surface point is
/// (X + h sin ζ, Z + h cos ζ) (h times `depth_scale`). Only wet stretches (h > `wet_threshold`, plus one grid point
/// either side so the surface meets the bed) are drawn, so dry bed stays visible.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthProfiles {
    /// Arc-length grid.
    pub x: Vec<f64>,
    /// Bed inclination at each grid point, radians.
    pub zeta: Vec<f64>,
    /// Profiles h(x) at several times (the paper: t = 0, 0.5, 1, 2, 3, 5, 8, 11, 14).
    pub snapshots: Vec<Snapshot>,
    /// Depth at or below which a point counts as dry and is not drawn.
    pub wet_threshold: f64,
    /// Drawn depth = `depth_scale · h`: 1 keeps true proportions; a thin late-time flow may
    /// need a few-fold exaggeration to be seen, which the caption then states.
    pub depth_scale: f64,
    /// A second profile per snapshot (the reference solver's), drawn dashed in the same
    /// colour; empty for none, else one entry per snapshot (`None` where it has none).
    pub reference: Vec<Option<Vec<f64>>>,
}

/// Figure (b): h(x, t) drawn normal to the curved bed, one colour per time.
pub fn plot_depth_profiles(
    stem: &Path,
    figure: &Figure,
    data: &DepthProfiles,
) -> Result<FigureFiles, AnalysisError> {
    check_grid(&data.x)?;
    check_len("bed angles", data.x.len(), data.zeta.len())?;
    for s in &data.snapshots {
        check_len("profile depth samples", data.x.len(), s.h.len())?;
    }
    if data.snapshots.is_empty() {
        return Err(AnalysisError::Empty("depth profiles"));
    }
    if !(data.depth_scale.is_finite() && data.depth_scale > 0.0) {
        return Err(AnalysisError::PlotInput {
            figure: "depth profiles",
            message: format!(
                "depth_scale must be finite and > 0, found {}",
                data.depth_scale
            ),
        });
    }
    for r in data.reference.iter().flatten() {
        check_len("reference depth samples", data.x.len(), r.len())?;
    }
    if !data.reference.is_empty() {
        check_len(
            "reference profiles",
            data.snapshots.len(),
            data.reference.len(),
        )?;
    }
    let (bx, bz) = bed_curve(&data.x, &data.zeta);
    let surface = |h: &[f64]| -> Vec<Polyline> {
        wet_runs(h, data.wet_threshold)
            .into_iter()
            .map(|run| {
                run.map(|i| {
                    let (sn, cs) = data.zeta[i].sin_cos();
                    let d = data.depth_scale * h[i];
                    (bx[i] + d * sn, bz[i] + d * cs)
                })
                .collect()
            })
            .collect()
    };
    let surfaces: Vec<Vec<Polyline>> = data.snapshots.iter().map(|s| surface(&s.h)).collect();
    let references: Vec<Vec<Polyline>> = (data.reference.iter())
        .map(|r| r.as_deref().map(&surface).unwrap_or_default())
        .collect();
    let drawn = || surfaces.iter().chain(&references).flatten().flatten();
    let all_x: Vec<f64> = bx.iter().copied().chain(drawn().map(|p| p.0)).collect();
    let all_z: Vec<f64> = bz.iter().copied().chain(drawn().map(|p| p.1)).collect();
    let x_range = padded_range(&all_x, 0.02).ok_or_else(|| no_data("depth profiles"))?;
    let z_range = padded_range(&all_z, 0.04).ok_or_else(|| no_data("depth profiles"))?;
    let bed: Vec<(f64, f64)> = bx.into_iter().zip(bz).collect();
    // The exaggeration is said under the title, not as a legend entry without a line.
    let mut figure = figure.clone();
    if data.depth_scale != 1.0 {
        let note = format!("depths drawn × {}", trim_number(data.depth_scale));
        figure.caption = Some(match figure.caption.take() {
            Some(c) => format!("{c}; {note}"),
            None => note,
        });
    }
    render(
        stem,
        &figure,
        &Profiles {
            data,
            bed,
            surfaces,
            references,
            x_range,
            z_range,
        },
    )
}

/// Wet stretches of a profile, widened by one point either side so the surface meets the bed.
fn wet_runs(h: &[f64], threshold: f64) -> Vec<Range<usize>> {
    runs(h.len(), |i| h[i].is_finite() && h[i] > threshold)
        .into_iter()
        .map(|r| r.start.saturating_sub(1)..(r.end + 1).min(h.len()))
        .collect()
}

/// Bed curve (X, Z) from inclination along arc length: X' = cos ζ, Z' = −sin ζ.
fn bed_curve(s: &[f64], zeta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; s.len()];
    let mut z = vec![0.0; s.len()];
    for i in 1..s.len() {
        let ds = s[i] - s[i - 1];
        x[i] = x[i - 1] + 0.5 * ds * (zeta[i - 1].cos() + zeta[i].cos());
        z[i] = z[i - 1] - 0.5 * ds * (zeta[i - 1].sin() + zeta[i].sin());
    }
    (x, z)
}

struct Profiles<'a> {
    data: &'a DepthProfiles,
    bed: Vec<(f64, f64)>,
    surfaces: Vec<Vec<Polyline>>,
    references: Vec<Vec<Polyline>>,
    x_range: Range<f64>,
    z_range: Range<f64>,
}

impl Profiles<'_> {
    fn color(&self, i: usize) -> RGBColor {
        time_color(i, self.data.snapshots.len())
    }
}

impl Draw for Profiles<'_> {
    fn legend(&self) -> Vec<LegendEntry> {
        let mut v = vec![LegendEntry {
            label: "bed".into(),
            glyph: Glyph::Line {
                color: BLACK,
                width: 2.0,
                dashed: false,
            },
        }];
        if self.data.reference.iter().any(Option::is_some) {
            let lines = [
                ("PINN", RGBColor(90, 90, 90), 2.5, false),
                ("solver", RGBColor(90, 90, 90), 1.5, true),
            ];
            for (label, color, width, dashed) in lines {
                v.push(LegendEntry {
                    label: label.into(),
                    glyph: Glyph::Line {
                        color,
                        width,
                        dashed,
                    },
                });
            }
        }
        for (i, s) in self.data.snapshots.iter().enumerate() {
            v.push(LegendEntry {
                label: format!("t = {}", trim_number(s.t)),
                glyph: Glyph::Line {
                    color: self.color(i),
                    width: 2.5,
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
        // True proportions, so "normal to the bed" looks normal: widen whichever range has
        // the smaller data-per-pixel so both axes share one scale.
        let (w, h) = area.dim_in_pixel();
        let pw = w.saturating_sub(2 * m + yl).max(1) as f64;
        let ph = h.saturating_sub(2 * m + xl).max(1) as f64;
        let (mut xr, mut zr) = (self.x_range.clone(), self.z_range.clone());
        let per_px = ((xr.end - xr.start) / pw).max((zr.end - zr.start) / ph);
        let widen = |r: &mut Range<f64>, px: f64| {
            let c = 0.5 * (r.start + r.end);
            *r = c - 0.5 * per_px * px..c + 0.5 * per_px * px;
        };
        // A flat bed has no normal to keep: its axes span the data (the domain, the depths).
        if self.data.zeta.iter().any(|&z| z != 0.0) {
            widen(&mut xr, pw);
            widen(&mut zr, ph);
        }

        let mut chart = ChartBuilder::on(area)
            .margin(m)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(xr, zr)?;
        chart
            .configure_mesh()
            .x_desc("horizontal position X")
            .y_desc("elevation Z")
            .label_style(k.font(18.0))
            .axis_desc_style(k.font(22.0))
            .max_light_lines(0)
            .bold_line_style(GRID)
            .draw()?;
        for (i, runs) in self.surfaces.iter().enumerate() {
            for run in strokes(runs.iter().cloned(), |p| chart.backend_coord(p)) {
                chart.draw_series(LineSeries::new(run, self.color(i).stroke_width(k.px(2.5))))?;
            }
        }
        // Thin, in the time's colour, over the PINN's lines: where the two agree the dashes
        // vanish into the line, where they differ both show and the colour says the time.
        for (i, runs) in self.references.iter().enumerate() {
            for run in strokes(runs.iter().cloned(), |p| chart.backend_coord(p)) {
                let style = self.color(i).stroke_width(k.px(1.5));
                chart.draw_series(DashedLineSeries::new(run, k.px(6.0), k.px(5.0), style))?;
            }
        }
        for bed in strokes([self.bed.clone()], |p| chart.backend_coord(p)) {
            chart.draw_series(LineSeries::new(bed, BLACK.stroke_width(k.px(2.0))))?;
        }
        Ok(())
    }
}
