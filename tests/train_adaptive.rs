//! Residual-based redraws of a term's points (`adaptive(...)`) in a training run: when they
//! happen, that the points are kept between them, and that a run stopped between two
//! redraws resumes bit for bit (the held points are in the checkpoint).
//! The density itself is tested in `train::phases::adaptive`.

mod common;

use std::path::{Path, PathBuf};

use talus::train::run::TrainOptions;

const SPEC: &str = "tiny_adaptive.pinn";

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-adaptive-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Trains the fixture into `out`; with `stop_after`, stops there (a checkpoint is written).
fn run(out: &Path, stop_after: Option<u64>, resume: bool) -> bool {
    let s = common::tiny_settings(SPEC, 3, &[]);
    let spec = if resume {
        out.join("spec.pinn")
    } else {
        PathBuf::from(&s.spec)
    };
    let (m, _, _) = talus::load::load_with_base(&spec, &s.spec_dir, &s.overrides())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&spec).unwrap();
    let options = TrainOptions { resume, stop_after };
    talus::train::run::train::<f64>(&m, &s, &text, out, options).is_ok()
}

/// The checkpoint's held points of the PDE term: the step they were drawn at, and the
/// points as saved.
fn held(dir: &Path) -> (u64, serde_json::Value) {
    let c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    let label = c["checkpoint"]["labels"]["adaptive_points"]
        .as_str()
        .unwrap();
    let held: serde_json::Value = serde_json::from_str(label).unwrap();
    assert_eq!(held.as_array().unwrap().len(), 1, "{held}");
    let h = &held[0];
    assert_eq!(h["term"], 0);
    (h["drawn"]["step"].as_u64().unwrap(), h["coords"].clone())
}

/// The fixture redraws every 10 steps and at its window switch (step 12): stopped at a
/// step, the checkpoint holds the points of the last redraw before it, the same points at
/// every step up to the next redraw.
#[test]
fn redraws_happen_every_n_steps_and_at_a_window_switch() {
    let mut seen = vec![];
    for (stop, drawn) in [(5, 0), (11, 10), (13, 12), (19, 12), (21, 20), (29, 20)] {
        let dir = tmp(&format!("at-{stop}"));
        assert!(!run(&dir, Some(stop), false), "stopped at {stop}");
        let (step, coords) = held(&dir);
        assert_eq!(step, drawn, "stopped after step {stop}");
        seen.push((drawn, coords));
        let _ = std::fs::remove_dir_all(&dir);
    }
    for pair in seen.windows(2) {
        let same = pair[0].1 == pair[1].1;
        assert_eq!(same, pair[0].0 == pair[1].0, "held points at {}", pair[1].0);
    }
}

/// Stopped at step 25 (held points drawn at 20, a redraw due at 30) and resumed, the run
/// ends bit for bit where the whole run does, through its L-BFGS polish.
#[test]
fn a_run_resumed_between_redraws_is_bit_identical() {
    let (full, stopped) = (tmp("full"), tmp("stopped"));
    assert!(run(&full, None, false));
    assert!(!run(&stopped, Some(25), false));
    assert_eq!(held(&stopped).0, 20);
    assert!(run(&stopped, None, true));
    for f in ["history.csv", "weights.safetensors", "checkpoint.json"] {
        let (a, b) = (
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(stopped.join(f)).unwrap(),
        );
        if f == "checkpoint.json" {
            // Equal but for the wall seconds.
            let strip = |v: &[u8]| {
                let mut j: serde_json::Value = serde_json::from_slice(v).unwrap();
                j["checkpoint"]["labels"]["wall_seconds"] = serde_json::Value::Null;
                j
            };
            assert_eq!(strip(&a), strip(&b), "{f} differs after resume");
        } else {
            assert_eq!(a, b, "{f} differs after resume");
        }
    }
    for d in [full, stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The redrawn points lie in the domain and, in the first stage, in its window (t ≤ 0.5).
#[test]
fn redrawn_points_stay_in_the_window() {
    let dir = tmp("window");
    assert!(!run(&dir, Some(11), false));
    let (_, coords) = held(&dir);
    let column = |c: usize| -> Vec<f64> {
        (coords[c].as_str().unwrap().split_whitespace())
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let (x, t) = (column(0), column(1));
    assert_eq!((x.len(), t.len()), (100, 100));
    assert!(x.iter().all(|v| (-1.0..1.0).contains(v)), "{x:?}");
    assert!(t.iter().all(|v| (0.0..0.5).contains(v)), "{t:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
