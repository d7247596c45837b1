//! The layout every figure shares: a title band, the chart, and a hand-drawn legend column;
//! the bundled font; the figure and file types.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::analysis::error::AnalysisError;

static FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Makes the bundled font known to plotters (once per process).
fn register_font() -> Result<(), AnalysisError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok =
        *OK.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(AnalysisError::PlotBackend {
            path: "fonts/DejaVuSans.ttf".to_string(),
            message: "bundled font could not be parsed".to_string(),
        })
    }
}

/// Title, optional caption line and pixel size of a figure (the SVG uses the same size).
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Main title.
    pub title: String,
    /// A smaller line under the title: data provenance, configuration, warnings.
    pub caption: Option<String>,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Figure {
    /// A 1200 × 800 figure with this title and no caption.
    pub fn new(title: impl Into<String>) -> Self {
        Figure {
            title: title.into(),
            caption: None,
            width: 1200,
            height: 800,
        }
    }

    /// The same figure with a caption line.
    pub fn with_caption(mut self, caption: impl Into<String>) -> Self {
        self.caption = Some(caption.into());
        self
    }

    /// The same figure at another size.
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }
}

/// The two files a figure function wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct FigureFiles {
    /// `<stem>.png`.
    pub png: PathBuf,
    /// `<stem>.svg`.
    pub svg: PathBuf,
}

// ---------------------------------------------------------------------------------------
// Shared layout, for the figure files beside this one

/// Points of one unbroken line in data coordinates.
pub(super) type Polyline = Vec<(f64, f64)>;

/// Light grey of the major grid lines.
pub(super) const GRID: RGBColor = RGBColor(225, 225, 225);

pub(super) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure body drawn on any plotters backend, so one implementation serves PNG and SVG.
pub(super) trait Draw {
    /// The legend entries, top to bottom.
    fn legend(&self) -> Vec<LegendEntry>;
    /// The chart itself, filling `area`.
    fn chart<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, k: &Scale)
    -> DrawResult<DB>;
}

/// Pixel sizes derived from the figure height, so a larger figure keeps its proportions.
pub(super) struct Scale {
    s: f64,
}

impl Scale {
    pub(super) fn px(&self, base: f64) -> u32 {
        (base * self.s).round().max(1.0) as u32
    }
    pub(super) fn font(&self, base: f64) -> TextStyle<'static> {
        (FAMILY, base * self.s).into_font().color(&BLACK)
    }
}

/// What a legend entry shows before its label.
#[derive(Clone)]
pub(super) enum Glyph {
    Line {
        color: RGBColor,
        width: f64,
        dashed: bool,
    },
    Circle {
        color: RGBColor,
    },
    Star {
        color: RGBColor,
    },
    /// A filled square (a colour of a heat map's scale).
    Swatch {
        color: RGBColor,
    },
    /// A text-only line (a note such as a scale factor).
    Blank,
}

/// One line of a figure's legend.
pub(super) struct LegendEntry {
    pub(super) label: String,
    pub(super) glyph: Glyph,
}

/// Draws `body` under the figure's title band into `<stem>.png` and `<stem>.svg`.
pub(super) fn render<T: Draw>(
    stem: &Path,
    figure: &Figure,
    body: &T,
) -> Result<FigureFiles, AnalysisError> {
    register_font()?;
    // Appended, not `with_extension`: a stem may hold a dot (`truth_u_t0.5_error`).
    let with = |ext: &str| {
        let mut name = stem.as_os_str().to_owned();
        name.push(".");
        name.push(ext);
        std::path::PathBuf::from(name)
    };
    let (png, svg) = (with("png"), with("svg"));
    let size = (figure.width, figure.height);
    let fail = |path: &Path, e: String| AnalysisError::PlotBackend {
        path: path.display().to_string(),
        message: e,
    };
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_figure(&root, figure, body).map_err(|e| fail(&png, e.to_string()))?;
        root.present().map_err(|e| fail(&png, e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_figure(&root, figure, body).map_err(|e| fail(&svg, e.to_string()))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    Ok(FigureFiles { png, svg })
}

fn draw_figure<DB: DrawingBackend, T: Draw>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
    body: &T,
) -> DrawResult<DB> {
    let k = Scale {
        s: figure.height as f64 / 800.0,
    };
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();

    let title_px = 30.0;
    let caption_px = 20.0;
    let band = k.px(20.0
        + title_px
        + if figure.caption.is_some() {
            8.0 + caption_px
        } else {
            0.0
        }
        + 12.0);
    let (top, rest) = root.split_vertically(band);
    let centre = Pos::new(HPos::Center, VPos::Top);
    top.draw(&Text::new(
        figure.title.clone(),
        ((w / 2) as i32, k.px(16.0) as i32),
        k.font(title_px).pos(centre),
    ))?;
    if let Some(c) = &figure.caption {
        let y = k.px(20.0 + title_px + 6.0) as i32;
        let style = k.font(caption_px).color(&RGBColor(70, 70, 70)).pos(centre);
        top.draw(&Text::new(c.clone(), ((w / 2) as i32, y), style))?;
    }

    let entries = body.legend();
    let label_style = k.font(18.0);
    let mut widest = 0u32;
    for e in &entries {
        widest = widest.max(rest.estimate_text_size(&e.label, &label_style)?.0);
    }
    // The glyph sample and padding take 70 px; the rest is slack because plotters' text
    // width estimate runs a few per cent short of what it draws.
    let legend_w = if entries.is_empty() {
        0
    } else {
        widest + widest / 10 + k.px(84.0)
    };
    let (chart_area, legend_area) = rest.split_horizontally(w.saturating_sub(legend_w));
    body.chart(&chart_area, &k)?;
    draw_legend(&legend_area, &entries, &k)
}

/// The legend column: a framed box at the top of the area, one entry per line.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    k: &Scale,
) -> DrawResult<DB> {
    if entries.is_empty() {
        return Ok(());
    }
    let (w, _) = area.dim_in_pixel();
    let row = k.px(30.0) as i32;
    let (x0, y0) = (k.px(4.0) as i32, k.px(28.0) as i32);
    let x1 = w as i32 - k.px(12.0) as i32;
    let y1 = y0 + row * entries.len() as i32 + k.px(12.0) as i32;
    area.draw(&Rectangle::new([(x0, y0), (x1, y1)], WHITE.filled()))?;
    area.draw(&Rectangle::new(
        [(x0, y0), (x1, y1)],
        RGBColor(150, 150, 150).stroke_width(1),
    ))?;
    let sample = k.px(34.0) as i32;
    for (i, e) in entries.iter().enumerate() {
        let yc = y0 + k.px(6.0) as i32 + row * i as i32 + row / 2;
        let xs = x0 + k.px(10.0) as i32;
        match &e.glyph {
            Glyph::Line {
                color,
                width,
                dashed,
            } => {
                let style = color.stroke_width(k.px(*width));
                if *dashed {
                    let seg = sample / 3;
                    area.draw(&PathElement::new(vec![(xs, yc), (xs + seg, yc)], style))?;
                    area.draw(&PathElement::new(
                        vec![(xs + 2 * seg, yc), (xs + sample, yc)],
                        style,
                    ))?;
                } else {
                    area.draw(&PathElement::new(vec![(xs, yc), (xs + sample, yc)], style))?;
                }
            }
            Glyph::Circle { color } => {
                area.draw(&Circle::new(
                    (xs + sample / 2, yc),
                    k.px(6.0),
                    color.filled(),
                ))?;
            }
            Glyph::Star { color } => {
                area.draw(&star(
                    (xs + sample / 2, yc),
                    k.px(9.0) as f64,
                    color.filled(),
                ))?;
            }
            Glyph::Swatch { color } => {
                let r = k.px(9.0) as i32;
                let c = xs + sample / 2;
                area.draw(&Rectangle::new(
                    [(c - r, yc - r), (c + r, yc + r)],
                    color.filled(),
                ))?;
            }
            Glyph::Blank => {}
        }
        let text = k.font(18.0).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(
            e.label.clone(),
            (xs + sample + k.px(10.0) as i32, yc),
            text,
        ))?;
    }
    Ok(())
}

/// A five-pointed star centred on `c` with outer radius `r` (pixels).
pub(super) fn star(c: (i32, i32), r: f64, style: ShapeStyle) -> Polygon<(i32, i32)> {
    Polygon::new(star_points(c, r), style)
}

pub(super) fn star_points(c: (i32, i32), r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|i| {
            let radius = if i % 2 == 0 { r } else { 0.42 * r };
            let a = std::f64::consts::PI * (i as f64 / 5.0 - 0.5);
            (
                c.0 + (radius * a.cos()).round() as i32,
                c.1 + (radius * a.sin()).round() as i32,
            )
        })
        .collect()
}

/// `[min, max]` of the finite values widened by `frac` of the span on each side (a lone
/// value gets a span of 1), or None if there is no finite value.
pub(super) fn padded_range(values: &[f64], frac: f64) -> Option<Range<f64>> {
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if lo > hi {
        return None;
    }
    let span = if hi > lo { hi - lo } else { 1.0 };
    Some(lo - frac * span..hi + frac * span)
}

pub(super) fn no_data(figure: &'static str) -> AnalysisError {
    AnalysisError::PlotInput {
        figure,
        message: "no finite value to draw".to_string(),
    }
}

/// Lines as the figures stroke them: each reduced to what each pixel column shows
/// ([`per_column`]), thinned ([`thin`]) and cut at every hairpin turn (more than 120°) into
/// pieces that share the turning point. plotters' bitmap backend joins the segments of a
/// thick line with a miter, and at a near-reversal (a loss spike one pixel wide) the miter
/// runs far past both segments: a spurious line across the whole figure.
pub(super) fn strokes(
    lines: impl IntoIterator<Item = Polyline>,
    to_px: impl Fn(&(f64, f64)) -> (i32, i32),
) -> Vec<Polyline> {
    let mut out = vec![];
    for line in lines {
        // Pixel positions once per point; every stage below reads them.
        let line: Vec<Pixel> = line.into_iter().map(|p| (p, to_px(&p))).collect();
        let line = thin(per_column(line));
        let mut piece = vec![];
        for (i, (p, _)) in line.iter().enumerate() {
            piece.push(*p);
            if i > 0 && i + 1 < line.len() && hairpin(line[i - 1].1, line[i].1, line[i + 1].1) {
                out.push(std::mem::replace(&mut piece, vec![*p]));
            }
        }
        out.push(piece);
    }
    out
}

/// A point of a line with its pixel position.
type Pixel = ((f64, f64), (i32, i32));

/// Of each run of consecutive points in one pixel column, the first, the lowest, the highest
/// and the last, in their order: the same picture from at most four points a column, so a
/// history of 100,000 steps costs a few thousand (and the SVG stays small).
fn per_column(points: Vec<Pixel>) -> Vec<Pixel> {
    let mut out = Vec::with_capacity(points.len().min(4096));
    let mut i = 0;
    while i < points.len() {
        let column = points[i].1.0;
        let mut j = i;
        while j + 1 < points.len() && points[j + 1].1.0 == column {
            j += 1;
        }
        let by_y = |a: &usize, b: &usize| points[*a].0.1.total_cmp(&points[*b].0.1);
        let lo = (i..=j).min_by(by_y).unwrap_or(i);
        let hi = (i..=j).max_by(by_y).unwrap_or(i);
        let mut keep = [i, lo, hi, j];
        keep.sort_unstable();
        let mut last = None;
        for k in keep {
            if last != Some(k) {
                out.push(points[k]);
                last = Some(k);
            }
        }
        i = j + 1;
    }
    out
}

/// Whether the path a → b → c (pixels) turns by more than 120° at b.
fn hairpin(a: (i32, i32), b: (i32, i32), c: (i32, i32)) -> bool {
    let (u, v) = ((b.0 - a.0, b.1 - a.1), (c.0 - b.0, c.1 - b.1));
    let (u, v) = ((u.0 as f64, u.1 as f64), (v.0 as f64, v.1 as f64));
    let dot = u.0 * v.0 + u.1 * v.1;
    let norms = (u.0.hypot(u.1)) * (v.0.hypot(v.1));
    norms > 0.0 && dot < -0.5 * norms
}

/// Drops points closer than 2 px to the last kept one (the last point is always kept).
/// plotters' bitmap backend strokes thick lines segment by segment without anti-aliasing,
/// so sub-pixel segments turn a smooth curve ragged; thinning keeps it smooth.
fn thin(points: Vec<Pixel>) -> Vec<Pixel> {
    let n = points.len();
    let mut out: Vec<Pixel> = Vec::with_capacity(n);
    let mut last: Option<(i32, i32)> = None;
    for (i, (p, q)) in points.into_iter().enumerate() {
        let far = last.is_none_or(|l| (q.0 - l.0).abs().max((q.1 - l.1).abs()) >= 2);
        if far || i + 1 == n {
            out.push((p, q));
            last = Some(q);
        }
    }
    out
}

/// Maximal runs of consecutive indices for which `keep` holds.
pub(super) fn runs(n: usize, keep: impl Fn(usize) -> bool) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..=n {
        match (i < n && keep(i), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Tableau-10, the usual categorical palette: distinct in print and for most colour-blind readers.
pub(super) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Chart margins shared by the figures: (margin, x label area, y label area).
pub(super) fn chart_frame(k: &Scale) -> (u32, u32, u32) {
    (k.px(18.0), k.px(60.0), k.px(80.0))
}

/// A perceptually ordered ramp (viridis anchors, linearly interpolated), `s` in [0, 1].
pub(super) fn ramp(s: f64) -> RGBColor {
    const V: [(u8, u8, u8); 6] = [
        (68, 1, 84),
        (65, 68, 135),
        (42, 120, 142),
        (34, 168, 132),
        (122, 209, 81),
        (223, 227, 24),
    ];
    let s = s.clamp(0.0, 1.0) * (V.len() - 1) as f64;
    let i = (s.floor() as usize).min(V.len() - 2);
    let f = s - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    RGBColor(
        mix(V[i].0, V[i + 1].0),
        mix(V[i].1, V[i + 1].1),
        mix(V[i].2, V[i + 1].2),
    )
}

/// The colour of line `i` of `n` drawn one per time: along the ramp, stopping short of
/// viridis' pale yellow end, which is hard to see on white.
pub(super) fn time_color(i: usize, n: usize) -> RGBColor {
    ramp(if n > 1 {
        0.9 * i as f64 / (n - 1) as f64
    } else {
        0.0
    })
}

/// A time for a legend: as short as it can be without losing digits (0.5, 14, 1.25).
pub(super) fn trim_number(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::strokes;

    /// Pixel = data coordinates, so the test reads in pixels.
    fn px(p: &(f64, f64)) -> (i32, i32) {
        (p.0.round() as i32, p.1.round() as i32)
    }

    #[test]
    fn a_one_pixel_spike_is_cut_at_its_tip_and_a_smooth_line_is_not() {
        // A flat line with a spike 500 px tall and 2 px wide in the middle.
        let spike = vec![
            (0.0, 0.0),
            (10.0, 0.0),
            (12.0, 500.0),
            (14.0, 0.0),
            (30.0, 0.0),
        ];
        let pieces = strokes([spike], px);
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.0), (10.0, 0.0), (12.0, 500.0)],
                vec![(12.0, 500.0), (14.0, 0.0), (30.0, 0.0)],
            ],
            "cut at the tip only: the turns at its foot are about 90°, not hairpins"
        );
        // A quarter circle turns by 90° in all, a few degrees a vertex: one piece.
        let arc: Vec<(f64, f64)> = (0..=40)
            .map(|i| {
                let a = i as f64 / 40.0 * std::f64::consts::FRAC_PI_2;
                (200.0 * a.cos(), 200.0 * a.sin())
            })
            .collect();
        let n = arc.len();
        let pieces = strokes([arc], px);
        assert_eq!(pieces.len(), 1);
        assert_eq!(pieces[0].len(), n, "points 8 px apart are all kept");
        // A line that doubles back on itself is cut where it turns.
        let back = vec![(0.0, 0.0), (100.0, 0.0), (50.0, 3.0)];
        assert_eq!(strokes([back], px).len(), 2);
    }

    #[test]
    fn a_dense_noisy_line_keeps_its_extremes_in_each_pixel_column() {
        // 10,000 points over 100 pixel columns, each column's values between -c and c
        // (c ≥ 10 px: beyond thinning's 2 px), with one outlier at 1,000 px in column 37.
        let mut line: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                let x = i as f64 / 100.0;
                let c = 10.0 * (x.floor() + 1.0);
                (x, if i % 2 == 0 { c } else { -c } * ((i % 7) as f64 / 6.0))
            })
            .collect();
        line[3_750].1 = 1_000.0;
        let pieces = strokes([line.clone()], |p| (p.0.floor() as i32, p.1.round() as i32));
        let kept: Vec<(f64, f64)> = pieces.iter().flatten().copied().collect();
        assert!(kept.len() <= 2 * 4 * 100, "{} points kept", kept.len());
        for col in 0..100 {
            let in_col = |p: &&(f64, f64)| p.0.floor() as i32 == col;
            let ys = |v: &[(f64, f64)]| -> (f64, f64) {
                let y: Vec<f64> = v.iter().filter(in_col).map(|p| p.1).collect();
                (
                    y.iter().copied().fold(f64::INFINITY, f64::min),
                    y.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            };
            assert_eq!(ys(&kept), ys(&line), "column {col}");
        }
    }
}
