//! A figure of time to accuracy: held-out track_err of each run's kept checkpoints against the
//! global step, one line per CSV written by `examples/time_to_accuracy.rs --all`, with the
//! success bound (0.1) and the accuracy target (0.02) as labelled levels. A line is named by
//! its file's stem (`seed3.csv` → `seed3`); `--column` picks another column (`ref_track_err`:
//! against the reference solver), and given more than once draws each, named `stem: column`.
//! `--marks RUN/history.csv` marks each phase start and each widening of the curriculum
//! window (labelled with the window it widens to), since the fit waits on the window.
//!
//! ```sh
//! cargo run --release --example tta_figure -- OUT_STEM "TITLE" a.csv b.csv … [--column NAME]… [--marks HISTORY]
//! # writes OUT_STEM.png and OUT_STEM.svg
//! ```

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use talus::analysis::plot::{Figure, LossHistory, plot_losses};

/// (step, value) of one column of a time-to-accuracy CSV.
fn read_column(path: &Path, column: &str) -> Result<Vec<(f64, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let find = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("{}: no column {name:?}", path.display()))
    };
    let (s, c) = (find("step")?, find(column)?);
    lines
        .enumerate()
        .map(|(i, line)| {
            let f: Vec<&str> = line.split(',').collect();
            // An empty field is a checkpoint without a value (a failed evaluation): a gap.
            let num = |k: usize| {
                let v = f.get(k).map(|v| v.trim());
                if v == Some("") {
                    return Ok(f64::NAN);
                }
                v.and_then(|v| v.parse::<f64>().ok()).ok_or(format!(
                    "{}:{}: not a number in column {}",
                    path.display(),
                    i + 2,
                    k + 1
                ))
            };
            Ok((num(s)?, num(c)?))
        })
        .collect()
}

/// Phase starts and window widenings of a run's history.csv (step, phase, window, …): a
/// widening is marked at its first step (a jump, or a ramp's start) with the window it
/// settles at.
fn marks(path: &Path) -> Result<Vec<(f64, String)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let rows: Vec<(f64, &str, f64)> = (text.lines().skip(1))
        .filter_map(|l| {
            let mut f = l.split(',');
            let step = f.next()?.parse().ok()?;
            let phase = f.next()?;
            Some((step, phase, f.next()?.parse().ok()?))
        })
        .collect();
    let mut out = vec![];
    let mut i = 0;
    while i < rows.len() {
        let (step, phase, w) = rows[i];
        if i == 0 || phase != rows[i - 1].1 {
            out.push((step, phase.to_string()));
        } else if w > rows[i - 1].2 {
            // Follow a ramp to the window it settles at.
            let mut j = i;
            while j + 1 < rows.len() && rows[j + 1].2 > rows[j].2 && rows[j + 1].1 == phase {
                j += 1;
            }
            // Windows are round numbers (0.5, 1, 14): print them so, not as 1.000.
            let w = (rows[j].2 * 1e3).round() / 1e3;
            out.push((step, format!("t≤{w}")));
            i = j;
        }
        i += 1;
    }
    Ok(out)
}

/// A column's name as the figure says it.
fn describe(column: &str) -> String {
    match column {
        "track_err" => "held-out track_err".into(),
        "ref_track_err" => "track_err vs solver".into(),
        c => c.into(),
    }
}

fn main() -> Result<(), String> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut columns = vec![];
    while let Some(i) = args.iter().position(|a| a == "--column") {
        if i + 1 >= args.len() {
            return Err("--column takes a column name".into());
        }
        columns.push(args.remove(i + 1));
        args.remove(i);
    }
    if columns.is_empty() {
        columns.push("track_err".into());
    }
    let phases = match args.iter().position(|a| a == "--marks") {
        Some(i) if i + 1 < args.len() => {
            let h = args.remove(i + 1);
            args.remove(i);
            marks(Path::new(&h))?
        }
        Some(_) => return Err("--marks takes a history.csv".into()),
        None => vec![],
    };
    let [stem, title, csvs @ ..] = &args[..] else {
        return Err(
            "usage: tta_figure OUT_STEM TITLE CSV... [--column NAME]... [--marks HISTORY]".into(),
        );
    };
    if csvs.is_empty() {
        return Err("no CSV given".into());
    }
    // One line per CSV and column; named by the file's stem, and the column when there are
    // several.
    let mut runs: Vec<(String, Vec<(f64, f64)>)> = vec![];
    for p in csvs.iter().map(PathBuf::from) {
        let stem = p
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into());
        for c in &columns {
            let name = match columns.len() {
                1 => stem.clone(),
                _ => format!("{stem}: {}", describe(c)),
            };
            runs.push((name, read_column(&p, c)?));
        }
    }
    // The runs' steps on one axis; a run without a checkpoint at a step has a gap there.
    let steps: Vec<f64> = (runs.iter())
        .flat_map(|(_, r)| r.iter().map(|p| p.0 as u64))
        .collect::<BTreeSet<u64>>()
        .into_iter()
        .map(|s| s as f64)
        .collect();
    let terms = runs
        .into_iter()
        .map(|(name, r)| {
            let at = |s: f64| r.iter().find(|p| p.0 == s).map_or(f64::NAN, |p| p.1);
            (name, steps.iter().map(|&s| at(s)).collect())
        })
        .collect();
    let what = match &columns[..] {
        [c] => describe(c),
        _ => "track_err".into(),
    };
    let data = LossHistory {
        steps,
        terms,
        total: None,
        phases,
        y_label: format!("{what} (log)"),
        levels: vec![
            (0.1, "success: ≤ 0.1".into()),
            (0.02, "target: ≤ 0.02".into()),
        ],
        ..Default::default()
    };
    let fig = Figure::new(title.as_str()).with_caption(format!(
        "{what} of every kept checkpoint, by global Adam step"
    ));
    let files = plot_losses(Path::new(stem), &fig, &data).map_err(|e| e.to_string())?;
    println!("wrote {} and {}", files.png.display(), files.svg.display());
    Ok(())
}
