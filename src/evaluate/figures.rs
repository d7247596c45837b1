//! The figures of `talus eval`: edge trajectories against the data and the reference solver,
//! the height field over the curved bed, the loss terms against step, and each field against
//! its exact solution.

use crate::expr::print::fmt_num;
use std::path::{Path, PathBuf};

use super::{EvalError, EvalGrid};
use crate::analysis::Snapshot;
use crate::analysis::plot::{
    DepthProfiles, EdgeTrajectories, Figure, FigureFiles, HeatMap, LossHistory, TruthProfile,
    TruthProfiles, plot_depth_profiles, plot_edge_trajectories, plot_heat_map, plot_losses,
    plot_truth_profiles,
};
use crate::analysis::{Edges, Observation};
use crate::expr::eval::{Point, PointEval};
use crate::lang::Model;

/// Points of a truth figure's profiles.
const TRUTH_PROFILE_POINTS: usize = 401;
/// Points in space and times of a truth field's heat maps.
const HEAT_MAP_SIZE: (usize, usize) = (121, 61);

/// Times the edge trajectories are drawn at, over the time domain.
const TRAJECTORY_TIMES: usize = 141;

/// The edges figure: the network's and the reference solver's edge trajectories, the
/// training rows and (starred) the held-out rows.
pub(super) fn edges(
    dir: &Path,
    grid: &EvalGrid,
    label: &str,
    training: Vec<Observation>,
    held_out: Vec<Observation>,
) -> Result<Vec<PathBuf>, EvalError> {
    let (lo, hi) = grid.t_range;
    let last = (TRAJECTORY_TIMES - 1) as f64;
    let dense: Vec<f64> = (0..TRAJECTORY_TIMES)
        .map(|i| lo + (hi - lo) * i as f64 / last)
        .collect();
    let model: Vec<(f64, Edges)> = dense
        .iter()
        .map(|&t| Ok((t, grid.edges(t)?)))
        .collect::<Result<_, EvalError>>()?;
    let reference = match super::scores::reference_solution(grid.model(), &dense)? {
        Some(sol) => {
            let traj = dense
                .iter()
                .map(|&t| {
                    let s = sol.snapshot_at(t).expect("an output time");
                    let h: Vec<f64> = grid.xs.iter().map(|&x| s.depth_at(x)).collect();
                    Ok((t, grid.edges_of(&h)?))
                })
                .collect::<Result<_, EvalError>>()?;
            Some(("reference solver".to_string(), traj))
        }
        None => None,
    };
    let caption = if held_out.is_empty() {
        label.to_string()
    } else {
        format!("{label}; stars: held-out rows")
    };
    let fig = Figure::new("Front and rear edges").with_caption(caption);
    let data = EdgeTrajectories {
        model,
        model_label: "PINN".into(),
        training,
        held_out,
        reference,
    };
    Ok(files(plot_edge_trajectories(
        &dir.join("edges"),
        &fig,
        &data,
    )?))
}

/// The heights figure: h at the snapshot times drawn over the bed of the reference solver's
/// bed angle.
pub(super) fn heights(
    dir: &Path,
    grid: &EvalGrid,
    label: &str,
    reference: Option<&crate::fv::Solution>,
) -> Result<Vec<PathBuf>, EvalError> {
    let m = grid.model();
    let r = crate::fv::from_spec::reference(m)?;
    let zeta: Vec<f64> = match r.bed_angle() {
        None => vec![0.0; grid.xs.len()],
        Some(angle) => {
            let mut bed = PointEval::new(&m.graph, &[angle]).map_err(|_| EvalError::BedAngle)?;
            let mut inputs = vec![0.0; m.graph.input_names.len()];
            let params = m.param_values();
            grid.xs
                .iter()
                .map(|&x| {
                    inputs[r.argument as usize] = x;
                    bed.eval1(Point {
                        coords: &[],
                        window: 0.0,
                        inputs: &inputs,
                        params: &params,
                    })
                })
                .collect()
        }
    };
    let snapshots: Vec<Snapshot> = m
        .evaluation
        .snapshots
        .iter()
        .map(|&t| Ok(Snapshot { t, h: grid.h(t)? }))
        .collect::<Result<_, EvalError>>()?;
    let fig = Figure::new("PINN height h(x, t) over the bed").with_caption(label);
    let solver = |t: f64| {
        let snap = reference?.snapshot_at(t)?;
        Some(grid.xs.iter().map(|&x| snap.depth_at(x)).collect())
    };
    let data = DepthProfiles {
        depth_scale: depth_scale(&grid.xs, &zeta, &snapshots, grid.threshold),
        reference: (reference.is_some())
            .then(|| snapshots.iter().map(|s| solver(s.t)).collect())
            .unwrap_or_default(),
        x: grid.xs.clone(),
        zeta,
        snapshots,
        wet_threshold: grid.threshold,
    };
    Ok(files(plot_depth_profiles(
        &dir.join("heights"),
        &fig,
        &data,
    )?))
}

/// How much the heights figure exaggerates depths: three times (h ≤ 1 on a bed 20 long is
/// thin), but never so much that depths drawn normal to a curving bed would cross (at most
/// half the radius of curvature 1/|ζ'| at every wet point), and never below true size. A flat
/// bed is drawn true: the figure then stretches its height axis instead.
fn depth_scale(xs: &[f64], zeta: &[f64], snapshots: &[Snapshot], threshold: f64) -> f64 {
    if zeta.iter().all(|&z| z == 0.0) {
        return 1.0;
    }
    let mut scale: f64 = 3.0;
    for i in 1..xs.len().saturating_sub(1) {
        let curvature = ((zeta[i + 1] - zeta[i - 1]) / (xs[i + 1] - xs[i - 1])).abs();
        let deepest = (snapshots.iter().map(|s| s.h[i]))
            .filter(|h| h.is_finite() && *h > threshold)
            .fold(0.0, f64::max);
        if curvature > 0.0 && deepest > 0.0 {
            scale = scale.min(0.5 / (curvature * deepest));
        }
    }
    scale.max(1.0)
}

/// The losses figure, from the run's history.csv: each loss term of the spec and the total
/// against step, with the phase starts marked.
pub(super) fn losses(dir: &Path, m: &Model) -> Result<Vec<PathBuf>, EvalError> {
    let hist =
        std::fs::read_to_string(crate::train::record::run_dir::RunDir::existing(dir).history())
            .map_err(EvalError::History)?;
    let mut lines = hist.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // A run stopped before its first step has no losses to draw; the scores stand alone.
    if rows.is_empty() {
        return Ok(vec![]);
    }
    let column = |c: usize| -> Vec<f64> {
        rows.iter()
            .map(|r| r.get(c).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN))
            .collect()
    };
    let terms: Vec<(String, Vec<f64>)> = m
        .losses
        .iter()
        .filter_map(|t| {
            let c = header.iter().position(|h| *h == t.name)?;
            Some((t.name.clone(), column(c)))
        })
        .collect();
    let steps = column(0);
    let mut phases = vec![];
    let mut last = "";
    for (r, &step) in rows.iter().zip(&steps) {
        if let Some(p) = r.get(1)
            && *p != last
        {
            last = p;
            phases.push((step, last.to_string()));
        }
    }
    let data = LossHistory {
        total: header.iter().position(|h| *h == "total").map(column),
        steps,
        terms,
        phases,
        y_label: "loss".into(),
        levels: vec![],
        ..Default::default()
    };
    let fig =
        Figure::new("Loss terms").with_caption("per step, log scale; lines mark phase starts");
    Ok(files(plot_losses(&dir.join("losses"), &fig, &data)?))
}

fn files(f: FigureFiles) -> Vec<PathBuf> {
    vec![f.png, f.svg]
}

/// One figure per truth field, for a spec in one space coordinate (with or without time):
/// `truth_<field>.png/svg`, the network's profile against the true one at each time; for
/// exact solutions also their heat maps over the domain.
pub(super) fn truth(
    dir: &Path,
    run: &crate::trained::TrainedRun,
    table_values: Option<&super::scores::TruthValues>,
) -> Result<Vec<PathBuf>, EvalError> {
    let m = &run.model;
    let space: Vec<usize> = (0..m.coords.len()).filter(|&c| Some(c) != m.time).collect();
    if let [cx, cy] = space[..]
        && !m.evaluation.truth.is_empty()
    {
        return plane_maps(dir, run, (cx, cy));
    }
    let [c] = space[..] else {
        return Ok(vec![]);
    };
    if let (Some(table), Some(values)) = (&m.evaluation.truth_table, table_values) {
        return table_profiles(dir, m, table, values, c);
    }
    let values = super::scores::truth_values(run, TRUTH_PROFILE_POINTS)?;
    let x = crate::analysis::uniform_grid(m.coords[c].lo, m.coords[c].hi, TRUTH_PROFILE_POINTS);
    let fields: Vec<&str> = m
        .evaluation
        .truth
        .iter()
        .map(|t| t.field.as_str())
        .collect();
    let mut out = profiles(dir, &m.coords[c].name, &fields, &x, &values, "exact")?;
    out.extend(truth_maps(dir, run, c)?);
    Ok(out)
}

/// The profiles of a truth table's fields, when every time has the same points (a table
/// on a grid); none otherwise: scattered rows make no profile.
fn table_profiles(
    dir: &Path,
    m: &Model,
    table: &crate::lang::model::TruthTable,
    values: &super::scores::TruthValues,
    c: usize,
) -> Result<Vec<PathBuf>, EvalError> {
    let col = table.coord_columns[c];
    let mut xs: Vec<Vec<f64>> = vec![];
    for t in values
        .iter()
        .map(|v| v.1)
        .collect::<Vec<_>>()
        .chunk_by(|a, b| a == b)
    {
        let mut x: Vec<f64> = (table.table.rows.iter())
            .filter(|r| {
                m.time
                    .is_none_or(|tc| Some(r[table.coord_columns[tc]]) == t[0])
            })
            .map(|r| r[col])
            .collect();
        x.sort_by(f64::total_cmp);
        xs.push(x);
    }
    if xs.windows(2).any(|w| w[0] != w[1]) || xs[0].windows(2).any(|w| w[0] == w[1]) {
        return Ok(vec![]);
    }
    let fields: Vec<&str> = table.fields.iter().map(|f| f.field.as_str()).collect();
    profiles(dir, &m.coords[c].name, &fields, &xs[0], values, "true")
}

/// `truth_<field>` for each field: the network's profile (solid) against `values`' truth
/// (dashed, called `kind`) at each time.
fn profiles(
    dir: &Path,
    coord: &str,
    fields: &[&str],
    x: &[f64],
    values: &super::scores::TruthValues,
    kind: &str,
) -> Result<Vec<PathBuf>, EvalError> {
    let mut out = vec![];
    for &field in fields {
        let profiles = (values.iter())
            .filter(|v| v.0 == field)
            .map(|(_, t, predicted, exact)| TruthProfile {
                t: *t,
                predicted: predicted.clone(),
                exact: exact.clone(),
            })
            .collect();
        let data = TruthProfiles {
            coord: coord.to_string(),
            field: field.to_string(),
            x: x.to_vec(),
            profiles,
            truth_label: kind.to_string(),
        };
        let title = if kind == "exact" {
            format!("{field} against its exact solution")
        } else {
            format!("{field} against its true values")
        };
        let figure = Figure::new(title).with_caption(format!("network solid, {kind} dashed"));
        let stem = dir.join(format!("truth_{field}"));
        out.extend(files(plot_truth_profiles(&stem, &figure, &data)?));
    }
    Ok(out)
}

/// Points per space coordinate of a two-space field's heat maps.
const PLANE_MAP_SIZE: usize = 101;

/// For a spec in two space coordinates, three heat maps per exact-truth field and time (each
/// snapshot time, or six, or once when steady) over the plane: the network's field, the
/// exact one and their distance (`truth_<field>[_t<time>]_network`, `_exact`, `_error`).
fn plane_maps(
    dir: &Path,
    run: &crate::trained::TrainedRun,
    (cx, cy): (usize, usize),
) -> Result<Vec<PathBuf>, EvalError> {
    let m = &run.model;
    let n = PLANE_MAP_SIZE;
    let x = crate::analysis::uniform_grid(m.coords[cx].lo, m.coords[cx].hi, n);
    let y = crate::analysis::uniform_grid(m.coords[cy].lo, m.coords[cy].hi, n);
    let values = super::scores::truth_values_at(run, n, &super::scores::truth_times(m))?;
    let mut out = vec![];
    for (field, t, predicted, exact) in &values {
        let at = t.map_or(String::new(), |t| format!("_t{}", fmt_num(t)));
        let when = t.map_or(String::new(), |t| {
            format!(
                " at {} = {}",
                m.coords[m.time.expect("timed")].name,
                fmt_num(t)
            )
        });
        let error: Vec<f64> = predicted
            .iter()
            .zip(exact)
            .map(|(p, e)| (p - e).abs())
            .collect();
        for (kind, title, v) in [
            ("network", format!("network {field}{when}"), predicted),
            ("exact", format!("exact {field}{when}"), exact),
            ("error", format!("|{field} - exact {field}|{when}"), &error),
        ] {
            let map = HeatMap {
                x_name: m.coords[cx].name.clone(),
                x: x.clone(),
                t_name: m.coords[cy].name.clone(),
                t: y.clone(),
                values: plane_rows(v, n),
            };
            let stem = dir.join(format!("truth_{field}{at}_{kind}"));
            out.extend(files(plot_heat_map(&stem, &Figure::new(title), &map)?));
        }
    }
    Ok(out)
}

/// Values on an n × n tensor grid of (x, y) as heat-map rows, `rows[iy][ix]`: the grid runs
/// its last coordinate (y) fastest, so value k is at (x[k / n], y[k % n]).
fn plane_rows(v: &[f64], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|iy| (0..n).map(|ix| v[ix * n + iy]).collect())
        .collect()
}

/// For a spec in one space coordinate and time, two heat maps per truth field over the whole
/// domain: the network's field (`truth_<field>_map`) and its distance from the exact solution
/// (`truth_<field>_error`).
fn truth_maps(
    dir: &Path,
    run: &crate::trained::TrainedRun,
    space: usize,
) -> Result<Vec<PathBuf>, EvalError> {
    let m = &run.model;
    let Some(tc) = m.time else {
        return Ok(vec![]);
    };
    let (nx, nt) = HEAT_MAP_SIZE;
    let x = crate::analysis::uniform_grid(m.coords[space].lo, m.coords[space].hi, nx);
    let t = crate::analysis::uniform_grid(m.coords[tc].lo, m.coords[tc].hi, nt);
    let times: Vec<Option<f64>> = t.iter().map(|&t| Some(t)).collect();
    let values = super::scores::truth_values_at(run, nx, &times)?;
    let mut out = vec![];
    for truth in &m.evaluation.truth {
        let rows: Vec<(&Vec<f64>, &Vec<f64>)> = (values.iter())
            .filter(|v| v.0 == truth.field)
            .map(|(_, _, p, e)| (p, e))
            .collect();
        let map = |values: Vec<Vec<f64>>| HeatMap {
            x_name: m.coords[space].name.clone(),
            x: x.clone(),
            t_name: m.coords[tc].name.clone(),
            t: t.clone(),
            values,
        };
        let field = map(rows.iter().map(|(p, _)| p.to_vec()).collect());
        let error = map((rows.iter())
            .map(|(p, e)| p.iter().zip(e.iter()).map(|(a, b)| (a - b).abs()).collect())
            .collect());
        let f = &truth.field;
        let fig = Figure::new(format!("network {f}"));
        out.extend(files(plot_heat_map(
            &dir.join(format!("truth_{f}_map")),
            &fig,
            &field,
        )?));
        let fig = Figure::new(format!("|{f} - exact {f}|"));
        out.extend(files(plot_heat_map(
            &dir.join(format!("truth_{f}_error")),
            &fig,
            &error,
        )?));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use crate::analysis::Snapshot;

    /// Three times on a gently curving bed, less where depths normal to a tight bend would
    /// cross (half the radius of curvature over the depth), never below 1, and 1 on a flat
    /// bed.
    #[test]
    fn depths_are_exaggerated_only_as_far_as_the_bed_allows() {
        let xs: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
        let pile = |depth: f64| Snapshot {
            t: 0.0,
            h: xs
                .iter()
                .map(|&x| if x < 5.0 { depth } else { 0.0 })
                .collect(),
        };
        let gentle: Vec<f64> = xs.iter().map(|&x| 0.5 - 0.01 * x).collect();
        assert_eq!(super::depth_scale(&xs, &gentle, &[pile(1.0)], 1e-3), 3.0);
        // ζ' = -0.5: radius 2, so a unit depth may be drawn at most once (2 / 2 / 1).
        let tight: Vec<f64> = xs.iter().map(|&x| 0.8 - 0.5 * x).collect();
        let s = super::depth_scale(&xs, &tight, &[pile(0.4)], 1e-3);
        assert!((s - 2.5).abs() < 1e-9, "{s}");
        assert_eq!(super::depth_scale(&xs, &tight, &[pile(1.0)], 1e-3), 1.0);
        assert_eq!(
            super::depth_scale(&xs, &vec![0.0; xs.len()], &[pile(1.0)], 1e-3),
            1.0
        );
    }

    /// A heat map's row is one y and its column one x, whatever the grid's order.
    #[test]
    fn plane_rows_put_y_up_and_x_across() {
        let (x, y) = (vec![0.0, 1.0, 2.0], vec![10.0, 20.0, 30.0]);
        let grid = crate::analysis::tensor_grid(&[x.clone(), y.clone()]);
        let v: Vec<f64> = grid[0].iter().zip(&grid[1]).map(|(a, b)| a + b).collect();
        let rows = super::plane_rows(&v, 3);
        for (iy, row) in rows.iter().enumerate() {
            for (ix, &value) in row.iter().enumerate() {
                assert_eq!(value, x[ix] + y[iy]);
            }
        }
    }
}
