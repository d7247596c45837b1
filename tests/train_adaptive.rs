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
    run_with(out, stop_after, resume, &[])
}

/// [`run`] with `--set` overrides.
fn run_with(out: &Path, stop_after: Option<u64>, resume: bool, sets: &[(&str, &str)]) -> bool {
    let s = common::tiny_settings(SPEC, 3, sets);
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

/// The checkpoint's entry for the held points of the PDE term (the only term holding any).
fn held_entry(dir: &Path) -> serde_json::Value {
    let c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    let label = c["checkpoint"]["labels"]["adaptive_points"]
        .as_str()
        .unwrap();
    let held: serde_json::Value = serde_json::from_str(label).unwrap();
    assert_eq!(held.as_array().unwrap().len(), 1, "{held}");
    assert_eq!(held[0]["term"], 0);
    held[0].clone()
}

/// The checkpoint's held points of the PDE term: the step they were drawn at, and the
/// points as saved.
fn held(dir: &Path) -> (u64, serde_json::Value) {
    let h = held_entry(dir);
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
    common::assert_same_run_files(&full, &stopped);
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

/// The fixture with its window switch ramped over 30 steps (from step 12, 0.5 to 1).
const RAMP: [(&str, &str); 1] = [("stages.ramp", "30")];

/// The held points of `dir`'s checkpoint as numbers: the step they were drawn at, the
/// window they cover, and their x and t.
fn held_points(dir: &Path) -> (u64, f64, Vec<f64>, Vec<f64>) {
    let h = held_entry(dir);
    let numbers = |v: &serde_json::Value| -> Vec<f64> {
        (v.as_str().unwrap().split_whitespace())
            .map(|x| x.parse().unwrap())
            .collect()
    };
    let window = numbers(&h["drawn"]["window"])[0];
    let (x, t) = (numbers(&h["coords"][0]), numbers(&h["coords"][1]));
    (h["drawn"]["step"].as_u64().unwrap(), window, x, t)
}

/// In a window ramp the held points are not redrawn at every step (a pass over the pool
/// each): they move with the window, each keeping its fraction of it, until the next
/// redraw (step 20), which draws in the window of its step.
#[test]
fn in_a_ramp_the_held_points_stretch_with_the_window() {
    let at = |stop: u64| {
        let dir = tmp(&format!("ramp-{stop}"));
        assert!(
            !run_with(&dir, Some(stop), false, &RAMP),
            "stopped at {stop}"
        );
        let held = held_points(&dir);
        let _ = std::fs::remove_dir_all(&dir);
        held
    };
    let (drawn, w0, x0, t0) = at(11);
    assert_eq!((drawn, w0), (10, 0.5));
    let (drawn, w, x, t) = at(17);
    assert_eq!(drawn, 10, "redrawn in the ramp");
    assert!(w > 0.5 && w < 1.0, "window {w}");
    assert_eq!(x, x0, "a stretch moves time only");
    for (a, b) in t0.iter().zip(&t) {
        assert!((b - a * w / 0.5).abs() <= 1e-12, "{a} -> {b} in window {w}");
    }
    assert!(t.iter().all(|v| (0.0..w).contains(v)), "{t:?}");
    let (drawn, w, x, t) = at(21);
    assert_eq!(drawn, 20);
    assert_ne!(x, x0);
    assert!(t.iter().all(|v| (0.0..w).contains(v)), "{t:?}");
    assert!(t.iter().any(|&v| v > 0.5), "{t:?}");
}

/// Stopped inside the ramp between redraws and resumed, the run ends bit for bit where the
/// whole run does.
#[test]
fn a_run_resumed_inside_a_ramp_is_bit_identical() {
    let (full, stopped) = (tmp("ramp-full"), tmp("ramp-stopped"));
    assert!(run_with(&full, None, false, &RAMP));
    assert!(!run_with(&stopped, Some(16), false, &RAMP));
    assert!(run_with(&stopped, None, true, &RAMP));
    common::assert_same_run_files(&full, &stopped);
    for d in [full, stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The fixture's PDE term as RAR-D: 30 points added at each redraw.
const RARD: [(&str, &str); 1] = [(
    "pde.adaptive",
    "adaptive(every = 10, pool = 400, k = 1, c = 0.5, add = 30)",
)];

/// The held x coordinates of the PDE term in `dir`'s checkpoint.
fn held_x(dir: &Path) -> (u64, Vec<String>) {
    let (step, coords) = held(dir);
    let x = coords[0].as_str().unwrap().split_whitespace();
    (step, x.map(String::from).collect())
}

/// RAR-D: the term starts from its 100 uniform points, each redraw adds 30 and keeps the
/// points it had (they stay a prefix), and the window switch at step 12 starts it again.
#[test]
fn rar_d_adds_points_at_each_redraw_and_restarts_on_a_new_window() {
    let mut last: Option<(u64, Vec<String>)> = None;
    for (stop, drawn, count) in [
        (5, 0, 100),
        (11, 10, 130),
        (13, 12, 100),
        (21, 20, 130),
        (31, 30, 160),
        (41, 40, 190),
    ] {
        let dir = tmp(&format!("rard-{stop}"));
        assert!(
            !run_with(&dir, Some(stop), false, &RARD),
            "stopped at {stop}"
        );
        let (step, x) = held_x(&dir);
        assert_eq!((step, x.len()), (drawn, count), "stopped after step {stop}");
        if let Some((_, before)) = last.as_ref().filter(|_| count > 100) {
            assert_eq!(
                &x[..before.len()],
                &before[..],
                "step {drawn} dropped held points"
            );
        }
        last = Some((step, x));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// RAR-D stopped at step 25 (130 held points, 30 more due at 30) and resumed ends bit for
/// bit where the whole run does.
#[test]
fn a_rar_d_run_resumed_between_redraws_is_bit_identical() {
    let (full, stopped) = (tmp("rard-full"), tmp("rard-stopped"));
    assert!(run_with(&full, None, false, &RARD));
    assert!(!run_with(&stopped, Some(25), false, &RARD));
    assert_eq!(held_x(&stopped).1.len(), 130);
    assert!(run_with(&stopped, None, true, &RARD));
    common::assert_same_run_files(&full, &stopped);
    assert_eq!(held_x(&full), held_x(&stopped));
    assert_eq!(held_x(&full).1.len(), 190);
    for d in [full, stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The integrand a redraw weighs the candidates by is the term's own: on a trained network,
/// over more candidates than one chunk of them, ε equals |burgers²| as `predict`'s field
/// evaluation (another compiled program of the same expression) gives it, point for point.
#[test]
fn the_redraw_weighs_each_candidate_by_its_own_integrand() {
    use talus::exec::loss::{TermBatch, TermEngine};
    use talus::train::phases::adaptive::{POOL_CHUNK, integrands};
    let dir = common::train(&format!("tests/specs/{SPEC}"), "adaptive-eps", 0, &[]);
    let run =
        talus::trained::TrainedRun::load_with_fields(&dir, &["burgers^2".to_string()]).unwrap();
    let n = POOL_CHUNK + 900;
    let x: Vec<f64> = (0..n)
        .map(|i| -1.0 + 2.0 * ((i as f64 * 0.618_034) % 1.0))
        .collect();
    let t: Vec<f64> = (0..n)
        .map(|i| (i as f64 * 0.414_214 + 0.05) % 1.0)
        .collect();
    let field = run.model.field("#field0").expect("the extra field");
    let want = run
        .field_at("burgers^2", field, &[x.clone(), t.clone()])
        .unwrap();
    let program = talus::compile::Program::from_model(&run.model).unwrap();
    let pde = run
        .model
        .losses
        .iter()
        .position(|l| l.name == "pde")
        .unwrap();
    let mut engine = TermEngine::<f64>::new(&program.terms[pde], faer::Par::Seq);
    let pool = TermBatch {
        n,
        coords: vec![x, t],
        ..TermBatch::default()
    };
    let mut eps = vec![];
    integrands(
        &mut engine,
        (&run.net, &run.model.param_values()),
        &pool,
        1.0,
        &mut eps,
    );
    assert_eq!(eps.len(), n);
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0);
    for (i, (e, w)) in eps.iter().zip(&want).enumerate() {
        assert!(
            (e.abs() - w.abs()).abs() <= 1e-9 * scale,
            "candidate {i}: {e} vs {w}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A step a stop request drops is undone: a RAR-D term gives back the points that step added
/// (it keeps those of the redraw before, as the checkpoint has them), and a rollback forgets
/// its points altogether (the next step starts again from n uniform ones).
#[test]
fn a_dropped_rar_d_step_gives_back_its_points() {
    use talus::train::phases::step::LossRunner;
    let s = common::tiny_settings(SPEC, 3, &RARD);
    let (m, _, _) =
        talus::load::load_with_base(std::path::Path::new(&s.spec), &s.spec_dir, &s.overrides())
            .unwrap_or_else(|e| panic!("{}", e.render()));
    let program = talus::compile::Program::from_model(&m).unwrap();
    let net = talus::exec::Net::<f64>::new(talus::compile::net_config(&m), 0).unwrap();
    let mut runner = LossRunner::<f64>::new(&m, &program, faer::Par::Seq);
    let mut rng = talus::train::record::rng::TrainRng::from_seed(5);
    let pde = [0usize];
    let mut step = |runner: &mut LossRunner<f64>, k: u64| {
        let state = (&net, &[][..]);
        runner
            .sample_step(&m, &pde, (k, 1.0, 1.0), state, &mut || rng.uniform())
            .unwrap();
    };
    step(&mut runner, 0);
    assert_eq!(runner.batch_len(0), 100);
    let first: Vec<f64> = runner.held(0).unwrap().1[0].clone();
    step(&mut runner, 10);
    assert_eq!(runner.batch_len(0), 130);
    runner.forget_held(Some(10));
    let (drawn, coords) = runner.held(0).expect("the points before the dropped step");
    assert_eq!((drawn.step, runner.batch_len(0)), (0, 100));
    assert_eq!(coords[0], first);
    runner.forget_held(None);
    assert!(runner.held(0).is_none());
}
