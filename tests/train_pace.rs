//! Pacing by progress (`until = plateau(every, drop)`) and scoring while training
//! (`--score-every`):
//! - every stage that ended early ended where the plateau rule holds on the history's own
//!   totals, recomputed here, and at no earlier check; the rest ran to their caps;
//! - a paced run stopped and resumed ends bit-identical to an uninterrupted one;
//! - the last row of `scores.csv` is what `talus eval` reports for the finished run.

mod common;

use std::path::{Path, PathBuf};

use talus::train::run::{Settings, Summary, TrainOptions, train};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-pace-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The tiny spec with its curriculum paced: means of 6 steps, a fall under 20 % ends a stage.
const PACED: (&str, &str) = ("stages.until", "plateau(every = 6, drop = 0.2)");
const EVERY: usize = 6;
const DROP: f64 = 0.2;

fn run(s: &Settings, out: &Path, opts: TrainOptions) -> Summary {
    let o = s.overrides();
    let spec = if opts.resume {
        out.join("spec.pinn")
    } else {
        PathBuf::from(&s.spec)
    };
    let (m, _, _) = talus::load::load_with_base(&spec, &s.spec_dir, &o)
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&spec).unwrap();
    train::<f64>(&m, s, &text, out, opts).unwrap()
}

/// (phase, window, total) of every history row.
fn rows(out: &Path) -> Vec<(String, f64, f64)> {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (p, w, t) = (col("phase"), col("window"), col("total"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[p].to_string(),
                f[w].parse().unwrap(),
                f[t].parse().unwrap(),
            )
        })
        .collect()
}

fn plateau(totals: &[f64]) -> bool {
    let n = totals.len();
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    mean(&totals[n - EVERY..]) >= (1.0 - DROP) * mean(&totals[n - 2 * EVERY..n - EVERY])
}

#[test]
fn a_paced_stage_ends_at_its_first_plateau_and_never_before() {
    let out = tmp("rule");
    let s = common::tiny_settings("tiny.pinn", 4, &[PACED]);
    let summary = run(&s, &out, TrainOptions::default());
    let stages = &summary.paced["stages"];
    let planned = [15, 15, 15, 15];
    assert_eq!(stages.iter().map(|s| s[1]).collect::<Vec<_>>(), planned);
    assert!(
        stages.iter().any(|s| s[0] < s[1]),
        "no stage ended early: {stages:?} (the test needs one that does)"
    );
    // The curriculum's rows, split by stage from the windows the history records.
    let h: Vec<(f64, f64)> = (rows(&out).into_iter())
        .filter(|r| r.0 == "stages")
        .map(|r| (r.1, r.2))
        .collect();
    let ran: u64 = stages.iter().map(|s| s[0]).sum();
    assert_eq!(h.len() as u64, ran, "one history row per step run");
    let mut start = 0;
    for (i, st) in stages.iter().enumerate() {
        let len = st[0] as usize;
        let totals: Vec<f64> = h[start..start + len].iter().map(|r| r.1).collect();
        let window = h[start].0;
        assert!(
            h[start..start + len].iter().all(|r| r.0 == window),
            "stage {i}: one window"
        );
        // The tiny spec has no ramp: checks every 6 steps from step 12 of a stage.
        let checks: Vec<usize> = (2 * EVERY..=len).step_by(EVERY).collect();
        for &k in &checks {
            let last = k == len && st[0] < st[1];
            assert_eq!(
                plateau(&totals[..k]),
                last,
                "stage {i} ({st:?}) at step {k}: the rule {} here",
                if last { "must hold" } else { "must not hold" }
            );
        }
        if st[0] < st[1] {
            assert_eq!(checks.last(), Some(&len), "stage {i} ended off a check");
        }
        start += len;
    }
}

#[test]
fn a_paced_run_resumed_ends_as_the_uninterrupted_one() {
    let (whole, split) = (tmp("whole"), tmp("split"));
    let s = common::tiny_settings("tiny.pinn", 4, &[PACED]);
    let a = run(&s, &whole, TrainOptions::default());
    // Stop inside the curriculum, after its first stages have been paced.
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(20 + a.paced["stages"][0][0] + 3),
    };
    let o = s.overrides();
    let (m, _, _) = talus::load::load_with(Path::new(&s.spec), &o).unwrap();
    let text = std::fs::read_to_string(&s.spec).unwrap();
    assert!(train::<f64>(&m, &s, &text, &split, stop).is_err());
    let resume = TrainOptions {
        resume: true,
        stop_after: None,
    };
    let b = run(&s, &split, resume);
    assert_eq!(a.paced, b.paced);
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&whole, "history.csv"), read(&split, "history.csv"));
    let params = |d: &Path| {
        let c: serde_json::Value = serde_json::from_str(&read(d, "checkpoint.json")).unwrap();
        c["params"].clone()
    };
    assert_eq!(params(&whole), params(&split));
}

/// The reference spec, shrunk to seconds: a small network, few steps and points.
const SMALL: &[&str] = &[
    "--budget",
    "0.003",
    "--points",
    "0.05",
    "--set",
    "network.hidden=[8; 2]",
    "--set",
    "polish.max_iter=100",
    "--score-every",
    "40",
];

#[test]
fn the_last_score_of_a_run_is_what_talus_eval_reports() {
    let dir = common::train("specs/savage_hutter_curved.pinn", "scores", 0, SMALL);
    let eval = std::process::Command::new(env!("CARGO_BIN_EXE_talus"))
        .arg("eval")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let text = std::fs::read_to_string(dir.join("scores.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "steps",
            "phase",
            "window",
            "train_seconds",
            "track_err",
            "mass_err",
            "ref_track_err"
        ]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plan.json")).unwrap()).unwrap();
    let mut ends = vec![];
    let mut at = 0;
    for p in plan["phases"].as_array().unwrap() {
        at += (p["stages"].as_array().unwrap().iter())
            .map(|s| s["steps"].as_u64().unwrap())
            .sum::<u64>();
        ends.push(at);
    }
    let steps: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    for e in &ends {
        assert!(steps.contains(e), "no row at the phase end {e}: {steps:?}");
    }
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
    let secs: Vec<f64> = rows.iter().map(|r| r[3].parse().unwrap()).collect();
    assert!(
        secs.windows(2).all(|w| w[0] <= w[1]) && secs[0] > 0.0,
        "{secs:?}"
    );
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    let last = rows.last().unwrap();
    let value = |path: &[&str]| path.iter().fold(&e, |v, k| &v[k]).as_f64().unwrap();
    let pairs = [
        (4, value(&["edges", "summary", "track_err"])),
        (5, value(&["mass", "summary", "max_rel_err_pct"])),
        (6, value(&["comparison", "summary", "edges", "track_err"])),
    ];
    for (c, expected) in pairs {
        let got: f64 = last[c].parse().unwrap();
        assert_eq!(
            got, expected,
            "{}: scores.csv {got}, eval.json {expected}",
            header[c]
        );
    }
}
