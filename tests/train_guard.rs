//! The guard on a tiny spec (tests/specs/tiny_guard.pinn): a guard that holds changes nothing
//! of a run; a guard that fails rolls the run back, records every failure, backs off the
//! learning rate, and stops retrying when its retries run out (then trains on, or ends the
//! run with `exhausted = stop`); monitors land in diagnostics.
//! Which earlier state a rollback picks is unit-tested in src/train/guard.rs.

mod common;

use std::path::{Path, PathBuf};

use talus::train::run::{Settings, Summary, TrainError, TrainOptions, train};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-guard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn settings(spec: &str, sets: &[(&str, &str)]) -> Settings {
    common::tiny_settings(spec, 3, sets)
}

fn run(s: &Settings, out: &Path) -> Result<Summary, TrainError> {
    let (m, _, _) = talus::load::load_with_base(Path::new(&s.spec), &s.spec_dir, &s.overrides())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&s.spec).unwrap();
    train::<f64>(&m, s, &text, out, opts(false))
}

/// history.csv rows as (step, phase, lr) and the whole text.
fn history(out: &Path) -> (Vec<(u64, String, f64)>, String) {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let rows = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].to_string(),
                f[f.len() - 1].parse().unwrap(),
            )
        })
        .collect();
    (rows, text)
}

#[test]
fn a_guard_that_holds_changes_nothing() {
    let (plain, guarded) = (tmp("plain"), tmp("holds"));
    run(&settings("tiny.pinn", &[]), &plain).unwrap();
    let s = run(&settings("tiny_guard.pinn", &[]), &guarded).unwrap();
    assert!(s.guard_events.is_empty(), "{:?}", s.guard_events);
    assert_eq!(history(&plain).1, history(&guarded).1);
}

#[test]
fn a_failing_guard_rolls_back_backs_off_and_gives_up_after_its_retries() {
    let out = tmp("fails");
    // The wall term is above 1e-30 at every step: every check fails, though the phase's
    // start (where term conditions are not checked yet) is a good state.
    let s = settings(
        "tiny_guard.pinn",
        &[("wall_max", "1e-30"), ("guard.retries", "2")],
    );
    let summary = run(&s, &out).unwrap();
    let ev = &summary.guard_events;
    // Two rollbacks, then one record that the retries ran out; all in the guarded phase.
    assert_eq!(ev.len(), 3, "{ev:?}");
    assert!(ev.iter().all(|e| e.phase == "stages"));
    assert!(
        ev[0].failed.starts_with("wall <= 1e-30: "),
        "{}",
        ev[0].failed
    );
    // The curriculum starts at global step 20; its first check is after 5 steps. The first
    // failure goes back to the phase start; that state failed again after being restored,
    // but it is the only good one, so the second goes back there too.
    assert_eq!((ev[0].at_step, ev[0].to_step), (25, Some(20)));
    assert_eq!((ev[1].at_step, ev[1].to_step), (25, Some(20)));
    assert_eq!((ev[0].lr_factor, ev[1].lr_factor), (0.5, 0.25));
    assert_eq!(ev[2].to_step, None);
    // The history is the path that survived: every step once, in order, and the run did
    // all its steps.
    let (rows, _) = history(&out);
    let steps: Vec<u64> = (rows.iter().filter(|r| r.1 != "polish"))
        .map(|r| r.0)
        .collect();
    assert_eq!(steps, (0..120).collect::<Vec<_>>());
    assert_eq!(
        summary.adam_steps,
        120 + 2 * 5,
        "the 10 discarded steps count as taken"
    );
    // After the second rollback the rate is a quarter of 1e-2, rising linearly back to 1e-2
    // over the 10-step cool-down.
    let lr = |step: u64| rows.iter().find(|r| r.0 == step).unwrap().2;
    for k in 0..10 {
        let want = (0.25 + 0.75 * k as f64 / 10.0) * 1e-2;
        assert!(
            (lr(20 + k) - want).abs() < 1e-15,
            "step {}: {}",
            20 + k,
            lr(20 + k)
        );
    }
    assert_eq!(lr(30), 1e-2);
    // A second run of the same settings is the same run.
    let again = tmp("fails-again");
    let s2 = run(&s, &again).unwrap();
    assert_eq!(s2.guard_events, summary.guard_events);
    assert_eq!(history(&out).1, history(&again).1);
}

#[test]
fn an_exhausted_guard_told_to_stop_ends_the_run_in_its_last_good_state() {
    let out = tmp("stops");
    let sets = [
        ("wall_max", "1e-30"),
        ("guard.retries", "2"),
        ("guard.exhausted", "stop"),
    ];
    let s = settings("tiny_guard.pinn", &sets);
    let summary = run(&s, &out).unwrap();
    let ev = &summary.guard_events;
    // Two rollbacks to the phase start (global step 20), then the third failure ends the
    // run there instead of training on.
    assert_eq!(ev.len(), 3, "{ev:?}");
    assert!(!ev[0].stopped && !ev[1].stopped);
    assert_eq!(
        (ev[2].at_step, ev[2].to_step, ev[2].stopped),
        (25, Some(20), true)
    );
    assert_eq!(summary.stopped_by_guard, Some(20));
    assert_eq!(
        summary.adam_steps,
        20 + 3 * 5,
        "warm-up, then three tries of 5 steps"
    );
    assert_eq!(
        summary.lbfgs_iterations, 0,
        "the phases after the stop did not run"
    );
    let (rows, _) = history(&out);
    let steps: Vec<u64> = rows.iter().map(|r| r.0).collect();
    assert_eq!(
        steps,
        (0..20).collect::<Vec<_>>(),
        "the history ends at the good state"
    );
    // The state it ended in is the one after the warm-up: the same parameters as a run
    // with a guard that holds, stopped after step 20.
    let at20 = tmp("stops-at-20");
    let holds = settings("tiny_guard.pinn", &[]);
    let (m, _, _) =
        talus::load::load_with_base(Path::new(&holds.spec), &holds.spec_dir, &holds.overrides())
            .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&holds.spec).unwrap();
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(20),
    };
    assert!(matches!(
        train::<f64>(&m, &holds, &text, &at20, stop),
        Err(TrainError::Stopped(20))
    ));
    let params = |dir: &Path| {
        let c: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint.json")).unwrap())
                .unwrap();
        c["checkpoint"]["params"].as_str().unwrap().to_string()
    };
    assert_eq!(params(&out), params(&at20));
    // Killed before its summary, the run resumes straight to the same summary.
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let (m, _, _) = talus::load::load_with_base(Path::new(&s.spec), &s.spec_dir, &s.overrides())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&s.spec).unwrap();
    let again = train::<f64>(&m, &s, &text, &out, opts(true)).unwrap();
    assert_eq!(again.stopped_by_guard, Some(20));
    assert_eq!(again.guard_events, summary.guard_events);
    assert_eq!(history(&out).0.len(), 20);
}

#[test]
fn a_phase_that_starts_in_violation_has_nothing_to_go_back_to() {
    let out = tmp("start");
    let s = settings(
        "tiny_guard.pinn",
        &[("top_max", "1e-12"), ("guard.retries", "2")],
    );
    let summary = run(&s, &out).unwrap();
    let ev = &summary.guard_events;
    assert_eq!(ev.len(), 1, "{ev:?}");
    assert!(
        ev[0].failed.starts_with("top <= 1e-12: "),
        "{}",
        ev[0].failed
    );
    assert_eq!((ev[0].at_step, ev[0].to_step), (25, None));
    assert_eq!(summary.adam_steps, 120);
}

#[test]
fn monitors_end_the_diagnostics_rows() {
    let out = tmp("diag");
    let mut s = settings("tiny_guard.pinn", &[]);
    s.diagnostics_every = Some(10);
    run(&s, &out).unwrap();
    let text = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"top"));
    let top: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(top.len(), 12);
    assert!(top.iter().all(|v| v.is_finite() && *v > 0.0), "{top:?}");
    assert!(
        top.windows(2).any(|w| w[0] != w[1]),
        "the monitor follows the network"
    );
}

/// The options of a run that goes to its end (`resume`: from the directory's checkpoint).
fn opts(resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        stop_after: None,
    }
}
