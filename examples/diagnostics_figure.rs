//! Two figures of a run trained with `talus train --diagnostics N`, over a range of steps: the
//! loss terms (history.csv) and the gradient norms of each term with the norm of the Adam
//! update (diagnostics.csv), with every change of phase or curriculum window marked. For
//! reading what happens around a window switch.
//!
//! ```sh
//! cargo run --release --example diagnostics_figure -- RUN_DIR [FROM TO]
//! # writes RUN_DIR/diag_losses.{png,svg} and RUN_DIR/diag_grads.{png,svg}
//! ```

use std::path::{Path, PathBuf};

use talus::analysis::plot::{Figure, LossHistory, plot_losses};
use talus::analysis::sig4;

/// A CSV written by talus train: header and rows of fields.
fn read(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .ok_or(format!("{} is empty", path.display()))?
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    Ok((header, rows))
}

/// Steps, named columns (all but step, phase, window) and the marks (phase or window changes)
/// of the rows with FROM ≤ step ≤ TO.
fn series(
    csv: &(Vec<String>, Vec<Vec<String>>),
    from: f64,
    to: f64,
    skip: &[&str],
    y_label: &str,
) -> LossHistory {
    let (header, rows) = csv;
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let rows: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| (from..=to).contains(&num(&r[0])))
        .collect();
    // Marks: a change of phase, and the start of each change of window (a jump, or the first
    // step of a window ramp; the ramp's later steps are not marked).
    let mut phases = vec![];
    let (mut phase, mut window, mut held) = (String::new(), f64::NAN, true);
    for r in &rows {
        let w = num(&r[2]);
        if r[1] != phase {
            phases.push((num(&r[0]), format!("{} w={}", r[1], sig4(w))));
        } else if w != window && held {
            phases.push((num(&r[0]), format!("w {} -> {}", sig4(window), sig4(w))));
        }
        held = w == window;
        phase = r[1].clone();
        window = w;
    }
    let terms = header
        .iter()
        .enumerate()
        .skip(3)
        .filter(|(_, h)| !skip.contains(&h.as_str()))
        .map(|(c, h)| (h.clone(), rows.iter().map(|r| num(&r[c])).collect()))
        .collect();
    LossHistory {
        steps: rows.iter().map(|r| num(&r[0])).collect(),
        terms,
        total: None,
        phases,
        y_label: y_label.into(),
        levels: vec![],
        ..Default::default()
    }
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .ok_or("usage: diagnostics_figure RUN_DIR [FROM TO]")?,
    );
    let from = args
        .get(1)
        .map_or(Ok(0.0), |s| s.parse::<f64>())
        .map_err(|e| e.to_string())?;
    let to = args
        .get(2)
        .map_or(Ok(f64::INFINITY), |s| s.parse::<f64>())
        .map_err(|e| e.to_string())?;
    let range = format!("steps {from}–{to}");
    let losses = series(&read(&dir.join("history.csv"))?, from, to, &["lr"], "loss");
    let fig = Figure::new("Loss terms").with_caption(format!("{}, {range}", dir.display()));
    plot_losses(&dir.join("diag_losses"), &fig, &losses).map_err(|e| e.to_string())?;
    if !dir.join("diagnostics.csv").exists() {
        println!(
            "wrote {}/diag_losses.png (no diagnostics.csv: trained without --diagnostics)",
            dir.display()
        );
        return Ok(());
    }
    let grads = series(
        &read(&dir.join("diagnostics.csv"))?,
        from,
        to,
        &["lr", "params"],
        "Euclidean norm",
    );
    let fig = Figure::new("Gradient norm of each term, and of the Adam update")
        .with_caption(format!("{}, {range}", dir.display()));
    plot_losses(&dir.join("diag_grads"), &fig, &grads).map_err(|e| e.to_string())?;
    println!(
        "wrote {0}/diag_losses.png and {0}/diag_grads.png",
        dir.display()
    );
    Ok(())
}
