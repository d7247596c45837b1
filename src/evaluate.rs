//! `talus eval RUN_DIR`: a trained run scored the paper's way, and against the reference solver.
//!
//! - edges of the spec's edge field on its grid (1,200 points, h > 0.025 in the reference
//!   spec) at the held-out rows → track_err, RMSE front/rear, max abs error;
//! - mass error: max over evaluation times of |M(t) − M0| / M0, with M0 the trapezoid of the
//!   reference solver's initial height on the same grid (the network's own h at t = 0 when
//!   the spec names no reference);
//! - with a reference solver: the same edge metrics at every evaluation time and the L1 error
//!   of h and u at the snapshot times — what the paper could not check;
//! - figures: edge trajectories, h(x, t) over the curved bed, loss terms against step.
//!
//! A run that collapsed to h ≈ 0 gets a FAILED status with the dry times named, never a
//! number that looks like a result.

use std::path::Path;

use crate::analysis::plot::{
    DepthProfiles, EdgeTrajectories, Figure, LossHistory, plot_depth_profiles,
    plot_edge_trajectories, plot_losses,
};
use crate::analysis::{
    Edges, FieldSnapshot, Observation, Report, Snapshot, compare_fields, edge_metrics,
    edges_from_samples, mass_metrics, trapezoid, uniform_grid,
};
use crate::spec::Model;
use crate::spec::model::{PointSet, RowSelect};
use crate::train::sample::selected_rows;
use crate::train::trained::TrainedRun;

/// Everything `talus eval` produces.
pub struct Evaluation {
    /// The report (table and JSON).
    pub report: Report,
    /// Files written.
    pub files: Vec<std::path::PathBuf>,
}

fn observations(m: &Model, sel: &RowSelect) -> Result<Vec<Observation>, String> {
    let rows = selected_rows(m, sel).map_err(|e| e.to_string())?;
    let ds = &m.datasets[sel.dataset];
    let t = ds.table.as_ref().expect("selected_rows checked");
    let col = |n: &str| {
        t.column(n)
            .ok_or(format!("{} has no column `{n}`", ds.path_text))
    };
    let (ct, cf, cr) = (col("t")?, col("x_front")?, col("x_rear")?);
    Ok(rows
        .iter()
        .map(|&r| Observation {
            t: t.rows[r][ct],
            front: t.rows[r][cf],
            rear: t.rows[r][cr],
        })
        .collect())
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Evaluates the run in `dir`, writing `eval.json` and the figures into `dir`.
pub fn evaluate(dir: &Path) -> Result<Evaluation, String> {
    let run = TrainedRun::load(dir).map_err(err)?;
    let m = &run.model;
    let ev = &m.evaluation;
    let field = ev
        .edge_field
        .ok_or("the spec's evaluate block names no edge field: edges(h, ...)")?;
    let (space, time) = m
        .space_time()
        .map_err(|e| format!("cannot evaluate: {e}"))?;
    let (x_lo, x_hi) = (m.coords[space].lo, m.coords[space].hi);
    if ev.grid < 2 {
        return Err(
            "the evaluate block needs edges(field, threshold = ..., grid = n) with n >= 2".into(),
        );
    }
    let xs = uniform_grid(x_lo, x_hi, ev.grid);
    let h_at = |t: f64| run.field_on_grid("the edge field", field, &xs, t);
    let edges_at = |t: f64| -> Result<Edges, String> {
        edges_from_samples(&xs, &h_at(t)?, ev.threshold).map_err(err)
    };

    let mut report = Report::new(format!("talus eval {}", dir.display()));
    if !run.finished {
        report
            .notes
            .push("the run did not finish: this evaluates its last checkpoint".into());
    }
    report.notes.push(format!(
        "seed {}, budget {}, points {}, {}",
        run.settings.seed, run.settings.budget, run.settings.points, run.settings.precision
    ));
    let data_path = m
        .datasets
        .first()
        .map(|d| d.path_text.clone())
        .unwrap_or_default();
    let synthetic = m.datasets.iter().any(|d| {
        std::fs::read_to_string(&d.path)
            .map(|s| s.starts_with("# SYNTHETIC"))
            .unwrap_or(false)
    });
    if synthetic {
        report.notes.push(format!(
            "observations: {data_path} is SYNTHETIC (reference-solver twin, not measurements)"
        ));
    }

    // Held-out rows.
    let holdout = match &ev.holdout {
        Some(sel) => observations(m, sel)?,
        None => vec![],
    };
    if !holdout.is_empty() {
        let pred: Vec<Edges> = holdout
            .iter()
            .map(|o| edges_at(o.t))
            .collect::<Result<_, _>>()?;
        let mut edges = edge_metrics(&holdout, &pred).map_err(err)?;
        edges.warn_fronts_at_end(xs[xs.len() - 1]);
        report.edges = Some(edges);
    }
    // Training rows (for the figure): every rows term's selection.
    let mut training = vec![];
    for t in &m.losses {
        if let PointSet::Rows(sel) = &t.points {
            training.extend(observations(m, sel)?);
        }
    }

    // Evaluation times: every observation time and every snapshot time.
    let mut times: Vec<f64> = training
        .iter()
        .chain(&holdout)
        .map(|o| o.t)
        .chain(ev.snapshots.iter().copied())
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();

    // Reference solver, if the spec names it.
    let reference = match &ev.reference {
        Some(_) => {
            let (problem, config) = crate::fv::from_spec::problem(m).map_err(err)?;
            let config = config.with_output_times(&times);
            Some(crate::fv::simulate(&problem, &config).map_err(err)?)
        }
        None => None,
    };
    let ref_h = |t: f64| -> Option<Vec<f64>> {
        let snap = reference.as_ref()?.snapshot_at(t)?;
        Some(xs.iter().map(|&x| snap.depth_at(x)).collect())
    };
    let m0 = match ref_h(0.0) {
        Some(h0) => trapezoid(&xs, &h0).map_err(err)?,
        None => trapezoid(&xs, &h_at(0.0)?).map_err(err)?,
    };
    let snaps: Vec<Snapshot> = times
        .iter()
        .map(|&t| Ok(Snapshot { t, h: h_at(t)? }))
        .collect::<Result<_, String>>()?;
    report.mass = Some(mass_metrics(&xs, &snaps, m0, ev.threshold).map_err(err)?);

    if let Some(sol) = &reference {
        let u_field = m.field("u").or_else(|| {
            let mut g = m.graph.clone();
            m.network
                .outputs
                .iter()
                .position(|o| o == "u")
                .map(|j| g.leaf(j, crate::expr::Deriv::VALUE, 0))
        });
        let mut model_snaps = vec![];
        let mut ref_snaps = vec![];
        for &t in &times {
            let Some(snap) = sol.snapshot_at(t) else {
                continue;
            };
            let h = h_at(t)?;
            let u = match u_field {
                Some(id) if (id.index()) < m.graph.len() => run.field_on_grid("u", id, &xs, t)?,
                _ => vec![0.0; xs.len()],
            };
            model_snaps.push(FieldSnapshot { t, h, u });
            ref_snaps.push(FieldSnapshot {
                t,
                h: xs.iter().map(|&x| snap.depth_at(x)).collect(),
                u: xs.iter().map(|&x| snap.velocity_at(x)).collect(),
            });
        }
        report.comparison =
            Some(compare_fields(&xs, ev.threshold, &model_snaps, &ref_snaps).map_err(err)?);
    }

    // Figures.
    let mut files = vec![];
    let label = if synthetic {
        "SYNTHETIC twin data (reference solver), not measurements"
    } else {
        "observations"
    };
    let dense: Vec<f64> = (0..=140)
        .map(|i| m.coords[time].lo + (m.coords[time].hi - m.coords[time].lo) * i as f64 / 140.0)
        .collect();
    let model_traj: Vec<(f64, Edges)> = dense
        .iter()
        .map(|&t| Ok((t, edges_at(t)?)))
        .collect::<Result<_, String>>()?;
    let ref_traj = reference
        .as_ref()
        .map(|_| -> Result<(String, Vec<(f64, Edges)>), String> {
            let (problem, config) = crate::fv::from_spec::problem(m).map_err(err)?;
            let sol =
                crate::fv::simulate(&problem, &config.with_output_times(&dense)).map_err(err)?;
            let traj = dense
                .iter()
                .map(|&t| {
                    let s = sol.snapshot_at(t).expect("output time");
                    let h: Vec<f64> = xs.iter().map(|&x| s.depth_at(x)).collect();
                    Ok((t, edges_from_samples(&xs, &h, ev.threshold).map_err(err)?))
                })
                .collect::<Result<_, String>>()?;
            Ok(("reference solver".into(), traj))
        });
    let ref_traj = match ref_traj {
        Some(r) => Some(r?),
        None => None,
    };
    let fig =
        Figure::new("Front and rear edges").with_caption(format!("{label}; stars: held-out rows"));
    let data = EdgeTrajectories {
        model: model_traj,
        model_label: "PINN".into(),
        training,
        held_out: holdout,
        reference: ref_traj,
    };
    let f = plot_edge_trajectories(&dir.join("edges"), &fig, &data).map_err(err)?;
    files.extend([f.png, f.svg]);

    if ev.reference.is_some() {
        let r = crate::fv::from_spec::reference(m).map_err(err)?;
        let mut g = crate::expr::eval::PointEval::new(&m.graph, &[r.bed_angle])
            .map_err(|_| "bed angle is not pointwise")?;
        let mut inputs = vec![0.0; m.graph.input_names.len()];
        let zeta: Vec<f64> = xs
            .iter()
            .map(|&x| {
                inputs[r.argument as usize] = x;
                g.eval1(crate::expr::eval::Point {
                    coords: &[],
                    window: 0.0,
                    inputs: &inputs,
                })
            })
            .collect();
        let snapshots: Vec<Snapshot> = ev
            .snapshots
            .iter()
            .map(|&t| Ok(Snapshot { t, h: h_at(t)? }))
            .collect::<Result<_, String>>()?;
        let fig = Figure::new("PINN height h(x, t) over the curved bed").with_caption(label);
        let data = DepthProfiles {
            x: xs.clone(),
            zeta,
            snapshots,
            wet_threshold: ev.threshold,
            // h ≤ 1 on a bed 20 long: exaggerated three times (the legend says so) to be visible.
            depth_scale: 3.0,
        };
        let f = plot_depth_profiles(&dir.join("heights"), &fig, &data).map_err(err)?;
        files.extend([f.png, f.svg]);
    }

    let hist = std::fs::read_to_string(dir.join("history.csv"))
        .map_err(|e| format!("cannot read history.csv: {e}"))?;
    let mut lines = hist.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let num = |r: &Vec<&str>, c: usize| {
        r.get(c)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    let steps: Vec<f64> = rows.iter().map(|r| num(r, 0)).collect();
    let terms: Vec<(String, Vec<f64>)> = m
        .losses
        .iter()
        .filter_map(|t| {
            header
                .iter()
                .position(|h| *h == t.name)
                .map(|c| (t.name.clone(), rows.iter().map(|r| num(r, c)).collect()))
        })
        .collect();
    let total = header
        .iter()
        .position(|h| *h == "total")
        .map(|c| rows.iter().map(|r| num(r, c)).collect());
    let mut phases = vec![];
    let mut last = "";
    for r in &rows {
        if r.get(1).is_some_and(|p| *p != last) {
            last = r[1];
            phases.push((num(r, 0), last.to_string()));
        }
    }
    let fig =
        Figure::new("Loss terms").with_caption("per step, log scale; lines mark phase starts");
    let f = plot_losses(
        &dir.join("losses"),
        &fig,
        &LossHistory {
            steps,
            terms,
            total,
            phases,
            y_label: "loss".into(),
        },
    )
    .map_err(err)?;
    files.extend([f.png, f.svg]);

    let json = report.to_json().map_err(err)?;
    crate::train::atomic::write_atomic(&dir.join("eval.json"), json.as_bytes()).map_err(err)?;
    files.push(dir.join("eval.json"));
    Ok(Evaluation { report, files })
}
