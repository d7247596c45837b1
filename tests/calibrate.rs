//! `talus calibrate`, the solver baseline of an inverse problem: a twin record made by the
//! reference solver at a known friction angle is calibrated back to it, and the searches it
//! cannot run are refused.

use std::process::{Command, Output};

const SPEC: &str = "specs/examples/delta_inverse.pinn";
const TIMES: &str = "0.9,1.7,2.5,3.4,4.2,5.1,6.0,6.8,7.6,8.5,9.3,10.1,11.0,11.8,12.4,13.2";

fn talus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .output()
        .expect("run talus")
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("talus-calibrate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn the_solver_calibrates_a_twin_back_to_its_friction_angle() {
    let dir = tmp("twin");
    let twin = dir.join("twin.csv");
    // The twin at delta = 27 deg (the param fixed by --set), on a coarse grid to be quick.
    stdout(&talus(&[
        "simulate",
        SPEC,
        "--set",
        "delta=27 deg",
        "--cells",
        "300",
        "--times",
        TIMES,
        "--twin",
        twin.to_str().unwrap(),
    ]));
    let obs = format!(
        "obs=csv(\"{}\", columns = [t, x_front, x_rear], key = [t])",
        twin.display()
    );
    let misfit = dir.join("misfit.csv");
    let (grid, rounds) = (5, 5);
    let out = stdout(&talus(&[
        "calibrate",
        SPEC,
        "--set",
        &obs,
        "--cells",
        "300",
        "--grid",
        &grid.to_string(),
        "--rounds",
        &rounds.to_string(),
        "--out",
        misfit.to_str().unwrap(),
    ]));
    let best: f64 = out
        .split("delta = ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no estimate in {out}"));
    // Each round keeps three cells of the last: the last round's cell width, in degrees.
    let mut width = 30.0 / grid as f64;
    for _ in 0..rounds {
        width *= 3.0 / grid as f64;
    }
    assert!(
        (best - 27.0).abs() <= width,
        "{best} deg from 27 deg (cell {width})"
    );
    // The surface: every solve, the least misfit the reported one, and far from the truth
    // the misfit is large (the edges tell delta apart).
    let rows: Vec<(f64, f64)> = std::fs::read_to_string(&misfit)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), grid * (rounds + 1));
    let least = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    let at_best = rows.iter().find(|r| (r.0 - best).abs() < 1e-3).unwrap().1;
    assert_eq!(least, at_best);
    assert!(least < 0.05, "{least}");
    assert!(
        rows.iter().any(|r| (r.0 - 19.0).abs() < 1e-9 && r.1 > 1.0),
        "{rows:?}"
    );
}

#[test]
fn searches_it_cannot_run_are_refused() {
    let no_params = talus(&["calibrate", "specs/savage_hutter_curved.pinn"]);
    assert_eq!(no_params.status.code(), Some(1));
    let err = String::from_utf8_lossy(&no_params.stderr);
    assert!(
        err.contains("the spec has no `param` to calibrate"),
        "{err}"
    );
    let coarse = talus(&["calibrate", SPEC, "--grid", "2"]);
    assert_ne!(coarse.status.code(), Some(0));
    let err = String::from_utf8_lossy(&coarse.stderr);
    assert!(err.contains("--grid must be at least 3"), "{err}");
}
