//! How long a run took to reach an accuracy: evaluates every checkpoint a run kept
//! (`talus train --keep-checkpoints`, or `keep_checkpoints = true` in a study) with the same
//! code as `talus eval`, in a scratch copy of the run directory, and prints one CSV row per
//! checkpoint up to the first at which held-out track_err is at most the bound (every one with
//! `--all`), then that step and its wall time. Each evaluation runs the reference solver too,
//! a few seconds each. `--from STEP` skips the checkpoints before a global step (e.g. to
//! evaluate only the last one before an L-BFGS polish).
//!
//! ```sh
//! cargo run --release --example time_to_accuracy -- runs/robust/chosen/seed0 0.1 [--all] [--from 2500]
//! ```

use std::path::{Path, PathBuf};

use serde_json::Value;
use talus::study::metric::Metric;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let all = args.iter().any(|a| a == "--all");
    args.retain(|a| a != "--all");
    let from = match args.iter().position(|a| a == "--from") {
        Some(i) if i + 1 < args.len() => {
            let v = args.remove(i + 1);
            args.remove(i);
            v.parse::<u64>().unwrap_or_else(|_| {
                eprintln!("--from takes a step number, not {v:?}");
                std::process::exit(2)
            })
        }
        Some(_) => {
            eprintln!("--from takes a step number");
            std::process::exit(2)
        }
        None => 0,
    };
    let (Some(dir), bound) = (args.first(), args.get(1)) else {
        eprintln!("usage: time_to_accuracy RUN_DIR [BOUND (default 0.1)] [--all] [--from STEP]");
        std::process::exit(2);
    };
    let bound: f64 = bound.map_or(Ok(0.1), |b| b.parse()).unwrap_or_else(|_| {
        eprintln!("the bound must be a number");
        std::process::exit(2)
    });
    if let Err(e) = run(Path::new(dir), bound, all, from) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run(dir: &Path, bound: f64, all: bool, from: u64) -> Result<(), String> {
    let kept = dir.join("checkpoints");
    let mut steps: Vec<(u64, PathBuf)> = std::fs::read_dir(&kept)
        .map_err(|e| format!("{}: {e} (train with --keep-checkpoints)", kept.display()))?
        .filter_map(|e| {
            let p = e.ok()?.path();
            Some((p.file_stem()?.to_str()?.parse().ok()?, p))
        })
        .collect();
    steps.sort();
    steps.retain(|(s, _)| *s >= from);
    let scratch = std::env::temp_dir().join(format!("talus-tta-{}", std::process::id()));
    println!("step,wall_seconds,track_err,mass_err,ref_track_err");
    let mut first = None;
    for (step, ckpt) in &steps {
        let _ = std::fs::remove_dir_all(&scratch);
        std::fs::create_dir_all(&scratch).map_err(|e| e.to_string())?;
        for f in ["settings.json", "spec.pinn", "plan.json", "history.csv"] {
            std::fs::copy(dir.join(f), scratch.join(f)).map_err(|e| format!("{f}: {e}"))?;
        }
        std::fs::copy(ckpt, scratch.join("checkpoint.json")).map_err(|e| e.to_string())?;
        let wall = read(ckpt)?
            .pointer("/checkpoint/labels/wall_seconds")
            .and_then(Value::as_str)
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        // A dry or failed network is a result here, not an error: its track_err is missing.
        let eval = match talus::evaluate::evaluate(&scratch) {
            Ok(_) => read(&scratch.join("eval.json")).ok(),
            Err(e) => {
                eprintln!("step {step}: {e}");
                None
            }
        };
        let get = |m: Metric| {
            eval.as_ref()
                .and_then(|e| m.read(e, None))
                .map_or(String::new(), |v| format!("{v:.4e}"))
        };
        let track = eval.as_ref().and_then(|e| Metric::TrackErr.read(e, None));
        println!(
            "{step},{wall:.1},{},{},{}",
            get(Metric::TrackErr),
            get(Metric::MassErr),
            get(Metric::RefTrackErr)
        );
        if first.is_none() && track.is_some_and(|t| t <= bound) {
            first = Some((*step, wall));
            if !all {
                break;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    match first {
        Some((s, w)) => eprintln!("track_err <= {bound} first at step {s}, {w:.1} s of training"),
        None => eprintln!("track_err never <= {bound} at a kept checkpoint"),
    }
    Ok(())
}

fn read(p: &Path) -> Result<Value, String> {
    let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}
