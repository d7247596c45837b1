//! A figure of time to accuracy: held-out track_err of each run's kept checkpoints against the
//! global step, one line per CSV written by `examples/time_to_accuracy.rs --all`, with the
//! success bound (0.1) and the accuracy target (0.02) as labelled levels. A line is named by
//! its file's stem (`seed3.csv` → `seed3`).
//!
//! ```sh
//! cargo run --release --example tta_figure -- OUT_STEM "TITLE" a.csv b.csv … [--column ref_track_err]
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
            let num = |k: usize| {
                f.get(k).and_then(|v| v.parse::<f64>().ok()).ok_or(format!(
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

fn main() -> Result<(), String> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let column = match args.iter().position(|a| a == "--column") {
        Some(i) if i + 1 < args.len() => {
            let c = args.remove(i + 1);
            args.remove(i);
            c
        }
        Some(_) => return Err("--column takes a column name".into()),
        None => "track_err".into(),
    };
    let [stem, title, csvs @ ..] = &args[..] else {
        return Err("usage: tta_figure OUT_STEM TITLE CSV... [--column NAME]".into());
    };
    if csvs.is_empty() {
        return Err("no CSV given".into());
    }
    let runs: Vec<(String, Vec<(f64, f64)>)> = csvs
        .iter()
        .map(|p| {
            let p = PathBuf::from(p);
            let name = p
                .file_stem()
                .map_or(String::new(), |s| s.to_string_lossy().into());
            Ok((name, read_column(&p, &column)?))
        })
        .collect::<Result<_, String>>()?;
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
    let what = if column == "track_err" {
        "held-out track_err".to_string()
    } else {
        column.clone()
    };
    let data = LossHistory {
        steps,
        terms,
        total: None,
        phases: vec![],
        y_label: format!("{what} (log)"),
        levels: vec![
            (0.1, "success: ≤ 0.1".into()),
            (0.02, "target: ≤ 0.02".into()),
        ],
    };
    let fig = Figure::new(title.as_str()).with_caption(format!(
        "{what} of every kept checkpoint, by global Adam step"
    ));
    let files = plot_losses(Path::new(stem), &fig, &data).map_err(|e| e.to_string())?;
    println!("wrote {} and {}", files.png.display(), files.svg.display());
    Ok(())
}
