//! `talus predict RUN_DIR`: a trained run's network outputs and any field of its spec at the
//! points a user names, as CSV.
//!
//! A field is any expression of the spec, as written in the spec itself: an output (`zh`), a
//! definition with its output transform (`h`), a derivative (`dx(u)`, `d(h, t, 2)`), an
//! equation's residual (`mass`), or a combination (`h * u`). Each is checked as a definition
//! of the run's own spec would be (so the diagnostics are the language's, located on the
//! command line's text), then compiled and evaluated on the network in chunks.
//!
//! Points are a tensor grid (`x=0:22:221,t=0:14:15`: lo:hi:n per coordinate, every
//! coordinate once) or a CSV file with a column per coordinate.

use std::path::{Path, PathBuf};

use crate::analysis::{tensor_grid, uniform_grid};
use crate::compile::CompileError;
use crate::lang::data::{DataError, Table};
use crate::lang::overrides::extra_field_name;
use crate::trained::{RunLoadError, TrainedRun};

/// Most points one prediction evaluates: a CSV of this many rows is already hundreds of MB.
pub const MAX_POINTS: usize = 10_000_000;

/// Where to predict.
#[derive(Clone, Debug, PartialEq)]
pub enum Points {
    /// A tensor grid: per coordinate, `n` uniform points on [lo, hi].
    Grid(Vec<Axis>),
    /// The rows of a CSV file with one column per coordinate.
    Csv(PathBuf),
}

/// One coordinate of a grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The coordinate.
    pub name: String,
    /// Bounds.
    pub lo: f64,
    /// Bounds.
    pub hi: f64,
    /// Points (1: just `lo`).
    pub n: usize,
}

/// Why a prediction could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// The run (or a field asked for) does not load.
    #[error(transparent)]
    Run(#[from] RunLoadError),
    /// The grid text is malformed.
    #[error("--grid: {0}")]
    Grid(String),
    /// The points file is malformed.
    #[error(transparent)]
    Csv(#[from] DataError),
    /// The grid or file does not give one of the spec's coordinates.
    #[error(
        "{source_name} gives no values for the coordinate `{coord}` (the spec's coordinates: {all})"
    )]
    MissingCoordinate {
        /// `--grid` or the file.
        source_name: String,
        /// The coordinate.
        coord: String,
        /// All of them.
        all: String,
    },
    /// Too many points.
    #[error("{n} points asked for; at most {MAX_POINTS} per prediction")]
    TooManyPoints {
        /// Points asked for.
        n: u128,
    },
    /// A field cannot be compiled for the network.
    #[error(transparent)]
    Compile(#[from] CompileError),
}

/// A prediction: one column per coordinate, then one per field, all of one length.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Column names: the coordinates, then the fields as asked for.
    pub columns: Vec<String>,
    /// Column values.
    pub values: Vec<Vec<f64>>,
    /// How many of the columns are coordinates.
    pub n_coords: usize,
    /// For each coordinate some points lie outside the domain in: what the network did not
    /// learn there (it extrapolates), in words.
    pub outside: Vec<String>,
}

impl Prediction {
    /// CSV text: a header, then one row per point; numbers in the shortest form that reads
    /// back to the same f64.
    pub fn to_csv(&self) -> String {
        let mut out = self.columns.join(",");
        out.push('\n');
        let n = self.values.first().map_or(0, Vec::len);
        for i in 0..n {
            let row: Vec<String> = self.values.iter().map(|c| format!("{}", c[i])).collect();
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}

/// Parses `x=0:22:221,t=0:14:15`.
pub fn parse_grid(text: &str) -> Result<Vec<Axis>, PredictError> {
    let bad = |m: String| PredictError::Grid(m);
    let mut axes: Vec<Axis> = vec![];
    for part in text.split(',').map(str::trim) {
        let (name, range) = part
            .split_once('=')
            .ok_or_else(|| bad(format!("expected name=lo:hi:n, found `{part}`")))?;
        let name = name.trim();
        let fields: Vec<&str> = range.split(':').map(str::trim).collect();
        let [lo, hi, n] = fields[..] else {
            return Err(bad(format!(
                "expected lo:hi:n for `{name}`, found `{range}`"
            )));
        };
        let number = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("`{s}` is not a finite number (in `{part}`)")))
        };
        let (lo, hi) = (number(lo)?, number(hi)?);
        let n: usize = n.parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
            bad(format!(
                "`{n}` is not a number of points >= 1 (in `{part}`)"
            ))
        })?;
        if hi < lo {
            return Err(bad(format!("`{part}`: hi is below lo")));
        }
        if axes.iter().any(|a| a.name == name) {
            return Err(bad(format!("`{name}` is given twice")));
        }
        axes.push(Axis {
            name: name.to_string(),
            lo,
            hi,
            n,
        });
    }
    Ok(axes)
}

/// Splits `h,dx(u),d(u, x, 2)` at the commas outside parentheses.
pub fn split_fields(text: &str) -> Vec<String> {
    let (mut out, mut depth, mut cur) = (vec![], 0i32, String::new());
    for c in text.chars() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out.retain(|f| !f.is_empty());
    out
}

/// Predicts `fields` (default: every network output and every field the spec defines) of
/// the run in `dir` at `points`.
pub fn predict(dir: &Path, points: &Points, fields: &[String]) -> Result<Prediction, PredictError> {
    // Loaded first without the fields, so a run that does not load is told apart from a
    // field that does not check.
    let m = TrainedRun::load(dir)?.model;
    let names = if fields.is_empty() {
        let mut all = m.network.outputs.clone();
        all.extend(m.fields.iter().map(|(n, _)| n.clone()));
        all
    } else {
        fields.to_vec()
    };
    let run = TrainedRun::load_with_fields(dir, &names)?;
    let m = &run.model;
    let coords = coordinates(m, points)?;
    let mut columns: Vec<String> = m.coords.iter().map(|c| c.name.clone()).collect();
    let mut values = coords.clone();
    for (i, name) in names.iter().enumerate() {
        let id = m
            .field(&extra_field_name(i))
            .expect("loaded with this field");
        columns.push(name.clone());
        values.push(run.field_at(name, id, &coords)?);
    }
    Ok(Prediction {
        outside: outside_domain(m, &coords),
        columns,
        values,
        n_coords: m.coords.len(),
    })
}

/// One line per coordinate with points outside the domain's interval.
fn outside_domain(m: &crate::lang::Model, coords: &[Vec<f64>]) -> Vec<String> {
    let mut out = vec![];
    for (c, col) in m.coords.iter().zip(coords) {
        let n = col.iter().filter(|&&v| !(c.lo..=c.hi).contains(&v)).count();
        if n > 0 {
            out.push(format!(
                "{n} of {} points have {} outside the domain's [{}, {}]: the network was not trained there and extrapolates",
                col.len(),
                c.name,
                c.lo,
                c.hi
            ));
        }
    }
    out
}

/// The points as one column per coordinate of the model, in the model's order.
fn coordinates(m: &crate::lang::Model, points: &Points) -> Result<Vec<Vec<f64>>, PredictError> {
    let all = m
        .coords
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let missing = |source_name: &str, coord: &str| PredictError::MissingCoordinate {
        source_name: source_name.to_string(),
        coord: coord.to_string(),
        all: all.clone(),
    };
    match points {
        Points::Grid(axes) => {
            if let Some(a) = axes
                .iter()
                .find(|a| !m.coords.iter().any(|c| c.name == a.name))
            {
                return Err(PredictError::Grid(format!(
                    "`{}` is not a coordinate of the spec (its coordinates: {all})",
                    a.name
                )));
            }
            let ordered = m
                .coords
                .iter()
                .map(|c| {
                    axes.iter()
                        .find(|a| a.name == c.name)
                        .ok_or_else(|| missing("--grid", &c.name))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let total = ordered.iter().map(|a| a.n as u128).product::<u128>();
            if total > MAX_POINTS as u128 {
                return Err(PredictError::TooManyPoints { n: total });
            }
            let axes: Vec<Vec<f64>> = (ordered.iter())
                .map(|a| uniform_grid(a.lo, a.hi, a.n))
                .collect();
            Ok(tensor_grid(&axes))
        }
        Points::Csv(path) => {
            let table = Table::read(path)?;
            if table.rows.len() > MAX_POINTS {
                return Err(PredictError::TooManyPoints {
                    n: table.rows.len() as u128,
                });
            }
            let shown = path.display().to_string();
            m.coords
                .iter()
                .map(|c| {
                    let j = table
                        .column(&c.name)
                        .ok_or_else(|| missing(&shown, &c.name))?;
                    Ok(table.rows.iter().map(|r| r[j]).collect())
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_parse_and_refuse_what_they_should() {
        let a = parse_grid("x=0:22:3, t = 0:14:2").unwrap();
        assert_eq!(
            a[0],
            Axis {
                name: "x".into(),
                lo: 0.0,
                hi: 22.0,
                n: 3
            }
        );
        assert_eq!(a[1].n, 2);
        for bad in [
            "x=0:1",
            "x=0:1:0",
            "x=1:0:3",
            "x=0:nan:3",
            "x",
            "x=0:1:2,x=0:1:2",
        ] {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
        let axes: Vec<Vec<f64>> = a.iter().map(|a| uniform_grid(a.lo, a.hi, a.n)).collect();
        let g = tensor_grid(&axes);
        assert_eq!(g[0], vec![0.0, 0.0, 11.0, 11.0, 22.0, 22.0]);
        assert_eq!(g[1], vec![0.0, 14.0, 0.0, 14.0, 0.0, 14.0]);
    }

    #[test]
    fn fields_split_at_top_level_commas() {
        assert_eq!(
            split_fields("h, dx(u),d(u, x, 2), softplus(zh, 3)"),
            vec!["h", "dx(u)", "d(u, x, 2)", "softplus(zh, 3)"]
        );
    }
}
