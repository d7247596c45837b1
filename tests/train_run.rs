//! The trainer on a tiny spec: the loss falls, runs are reproducible from their seed, a
//! resumed run ends bit-identical to an uninterrupted one, rows enter with the window, and
//! bad input leaves no output directory behind.

mod common;

use std::path::{Path, PathBuf};

use talus::lang::overrides::Override;
use talus::load::load_with;
use talus::train::run::{Settings, TrainError, TrainOptions, train};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn settings(seed: u64, sets: &[(&str, &str)]) -> Settings {
    common::tiny_settings("tiny.pinn", seed, sets)
}

fn run(s: &Settings, out: &Path, resume: bool) -> Result<talus::train::run::Summary, TrainError> {
    let o = s.overrides();
    let spec = if resume {
        out.join("spec.pinn")
    } else {
        PathBuf::from(&s.spec)
    };
    let (m, _, _) = talus::load::load_with_base(&spec, &s.spec_dir, &o)
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let text = std::fs::read_to_string(&spec).unwrap();
    train::<f64>(&m, s, &text, out, opts(resume))
}

/// (step, phase, window, term values by name, total) per history row.
fn history(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect(),
    )
}

fn column(h: &(Vec<String>, Vec<Vec<String>>), name: &str) -> Vec<f64> {
    let c = h.0.iter().position(|x| x == name).unwrap();
    h.1.iter().map(|r| r[c].parse().unwrap()).collect()
}

#[test]
fn loss_falls_and_same_seed_gives_the_same_history() {
    let (a, b) = (tmp("a"), tmp("b"));
    let s = settings(3, &[]);
    let sa = run(&s, &a, false).unwrap();
    run(&s, &b, false).unwrap();
    let ha = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let hb = std::fs::read_to_string(b.join("history.csv")).unwrap();
    assert_eq!(ha, hb, "same seed, same history");
    let h = history(&a);
    let pde = column(&h, "pde");
    // The residual loss at the end is at least 20x below its first value.
    let (first, last) = (pde[0], *pde.last().unwrap());
    assert!(last * 20.0 < first, "pde loss {first} -> {last}");
    assert!(sa.final_total.is_finite());
    assert!(a.join("summary.json").exists() && a.join("weights.safetensors").exists());
    let other = tmp("c");
    run(&settings(4, &[]), &other, false).unwrap();
    assert_ne!(
        ha,
        std::fs::read_to_string(other.join("history.csv")).unwrap(),
        "seed changes the run"
    );
}

#[test]
fn resumed_run_is_bit_identical() {
    let (full, stopped) = (tmp("full"), tmp("stopped"));
    let s = settings(5, &[]);
    let whole = run(&s, &full, false).unwrap();
    // The same run, interrupted mid-curriculum (global step 55, between checkpoints), then
    // resumed from what it left on disk.
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(55),
    };
    let r = train::<f64>(&load(&s), &s, &spec_text(), &stopped, stop);
    assert!(matches!(r, Err(TrainError::Stopped(_))), "{r:?}");
    assert!(
        !stopped.join("summary.json").exists(),
        "an interrupted run must not look complete"
    );
    // Another budget is another run: its checkpoint is refused, not continued.
    let shorter = Settings {
        budget: 0.2,
        ..s.clone()
    };
    match run(&shorter, &stopped, true) {
        Err(e @ TrainError::NotThisRun { .. }) => {
            assert!(e.to_string().contains("is not of this run"), "{e}")
        }
        other => panic!("expected the checkpoint refused, got {other:?}"),
    }
    let resumed = run(&s, &stopped, true).unwrap();
    for f in ["history.csv", "weights.safetensors"] {
        assert_eq!(
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(stopped.join(f)).unwrap(),
            "{f} differs after resume"
        );
    }
    // The summary counts the whole run, not only the part after the resume.
    assert_eq!(resumed.adam_steps, whole.adam_steps);
    assert_eq!(resumed.lbfgs_iterations, whole.lbfgs_iterations);
    assert_eq!(resumed.lbfgs_stops, whole.lbfgs_stops);
    assert_eq!(resumed.final_terms, whole.final_terms);
}

/// Edits the `checkpoint` object of a checkpoint file.
fn edit_checkpoint(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v["checkpoint"]);
    std::fs::write(path, v.to_string()).unwrap();
}

/// A checkpoint is continued only by its own run, and only with finite parameters: one of
/// another seed copied in, one whose parameters went NaN, and (for checkpoints without an
/// identity, as older builds wrote them) one past the plan are each refused with a reason.
#[test]
fn a_checkpoint_of_another_run_or_not_finite_is_refused() {
    let (mine, other) = (tmp("mine"), tmp("other"));
    let stop = TrainOptions {
        resume: false,
        stop_after: Some(55),
    };
    let (s, s7) = (settings(5, &[]), settings(7, &[]));
    let _ = train::<f64>(&load(&s), &s, &spec_text(), &mine, stop);
    let _ = train::<f64>(&load(&s7), &s7, &spec_text(), &other, stop);
    let ckpt = mine.join("checkpoint.json");
    let own = std::fs::read(&ckpt).unwrap();

    std::fs::copy(other.join("checkpoint.json"), &ckpt).unwrap();
    assert!(matches!(
        run(&s, &mine, true),
        Err(TrainError::NotThisRun { .. })
    ));

    std::fs::write(&ckpt, &own).unwrap();
    edit_checkpoint(&ckpt, |c| {
        let params = c["params"].as_str().unwrap();
        let mut words: Vec<String> = params.split(' ').map(String::from).collect();
        words[3] = "NaN".into();
        c["params"] = words.join(" ").into();
    });
    match run(&s, &mine, true) {
        Err(e @ TrainError::SavedState { .. }) => {
            assert!(e.to_string().contains("parameter 3 is NaN"), "{e}")
        }
        other => panic!("expected NaN parameters refused, got {other:?}"),
    }

    std::fs::write(&ckpt, &own).unwrap();
    edit_checkpoint(&ckpt, |c| {
        c["labels"].as_object_mut().unwrap().remove("identity");
    });
    let shorter = Settings {
        budget: 0.2,
        ..s.clone()
    };
    match run(&shorter, &mine, true) {
        Err(e @ TrainError::PastThePlan { .. }) => {
            assert!(
                e.to_string().contains("was the spec or --budget changed?"),
                "{e}"
            )
        }
        other => panic!("expected the position refused, got {other:?}"),
    }
    // The run's own checkpoint, as it was, still resumes.
    std::fs::write(&ckpt, &own).unwrap();
    run(&s, &mine, true).unwrap();
}

fn load(s: &Settings) -> talus::lang::Model {
    let o = s.overrides();
    load_with(Path::new(&s.spec), &o)
        .map_err(|e| e.render())
        .unwrap()
        .0
}

fn spec_text() -> String {
    std::fs::read_to_string("tests/specs/tiny.pinn").unwrap()
}

#[test]
fn a_data_row_enters_exactly_when_the_window_reaches_it() {
    let out = tmp("gate");
    run(&settings(1, &[]), &out, false).unwrap();
    let h = history(&out);
    let (win, data) = (column(&h, "window"), column(&h, "data"));
    let phase_col = h.0.iter().position(|x| x == "phase").unwrap();
    for (i, row) in h.1.iter().enumerate() {
        if row[phase_col] == "warm" {
            assert_eq!(data[i], 0.0, "the warm phase does not train the data term");
        } else if win[i] < 0.2 {
            assert_eq!(
                data[i], 0.0,
                "step {i}: window {} is before the first row",
                win[i]
            );
        } else {
            assert!(data[i] > 0.0, "step {i}: window {} has a row", win[i]);
        }
    }
    assert!(win.iter().any(|&w| w < 0.2) && win.iter().any(|&w| w >= 0.2));
}

#[test]
fn bad_input_leaves_no_output_directory() {
    let out = tmp("bad");
    let s = Settings {
        spec_dir: PathBuf::from("tests/specs/missing-dir"),
        ..settings(1, &[])
    };
    // Data path resolves against a directory without the CSV: the loader refuses at the
    // term that reads it; past a loader that lets it through (the solver's), the trainer
    // refuses before creating anything.
    let o: Vec<Override> = vec![];
    match talus::load::load_with_base(Path::new(&s.spec), &s.spec_dir, &o) {
        Err(e) => assert!(e.render().contains("does not exist"), "{}", e.render()),
        Ok(_) => panic!("a term reads a missing file: the load must fail"),
    }
    let (m, _, _) = talus::load::load_for_solver(Path::new(&s.spec), &s.spec_dir, &o).unwrap();
    let r = train::<f64>(&m, &s, &spec_text(), &out, opts(false));
    match r {
        Err(e @ TrainError::Sample(_)) => {
            assert!(e.to_string().contains("does not exist"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    assert!(!out.exists());
}

#[test]
fn non_finite_loss_names_the_term_and_keeps_the_checkpoint() {
    let out = tmp("nan");
    // A term that is NaN wherever u < 1000, i.e. at once: sqrt of a negative number.
    let dir = tmp("nan-spec");
    std::fs::create_dir_all(&dir).unwrap();
    let text = spec_text().replace(
        "loss pde ",
        "loss blow on interior(8): sqrt(u - 1000)\nloss pde ",
    );
    std::fs::write(dir.join("tiny.pinn"), &text).unwrap();
    std::fs::copy("tests/specs/tiny_obs.csv", dir.join("tiny_obs.csv")).unwrap();
    let s = Settings {
        spec: dir.join("tiny.pinn").display().to_string(),
        spec_dir: dir.clone(),
        ..settings(1, &[("stages.losses", "[pde, blow]")])
    };
    match run(&s, &out, false) {
        Err(e @ TrainError::NonFinite { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("loss term `blow` became non-finite at step 0 of phase `stages`"),
                "{msg}"
            );
        }
        other => panic!("expected a non-finite stop, got {other:?}"),
    }
    let failed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("failed.json")).unwrap()).unwrap();
    assert_eq!(failed["term"], "blow", "{failed}");
    assert_eq!(
        (failed["phase"].as_str(), failed["step"].as_u64()),
        (Some("stages"), Some(0))
    );
    assert!(
        out.join("checkpoint.json").exists(),
        "the checkpoint from the end of `warm` is kept"
    );
    assert!(
        failed["error"]
            .as_str()
            .unwrap()
            .contains("the last good checkpoint is")
    );
    assert!(!out.join("summary.json").exists());

    // The same term in the first phase: no checkpoint exists yet, and the message says so
    // instead of naming a file that is not there.
    let first = tmp("nan-first");
    let s = Settings {
        spec: dir.join("tiny.pinn").display().to_string(),
        spec_dir: dir.clone(),
        ..settings(1, &[("warm.losses", "[pde, blow]")])
    };
    let e = run(&s, &first, false).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("no checkpoint was written before it"),
        "{e}"
    );
    assert!(!first.join("checkpoint.json").exists());
    let failed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(first.join("failed.json")).unwrap()).unwrap();
    assert_eq!(
        (failed["term"].as_str(), failed["phase"].as_str()),
        (Some("blow"), Some("warm"))
    );
    assert!(failed["checkpoint"].is_null());
}

#[test]
fn a_finished_run_loads_back_and_evaluates_its_fields() {
    let out = tmp("load");
    let s = settings(2, &[]);
    run(&s, &out, false).unwrap();
    let tr = talus::trained::TrainedRun::load(&out).unwrap();
    assert!(tr.finished);
    // The field u evaluated through the run equals the network's raw output at the same points.
    let u = tr.model.graph.leaves(&[tr.model.equations[0].residual]);
    assert!(!u.is_empty());
    let mut g = tr.model.graph.clone();
    let u_id = g.leaf(0, talus::expr::Deriv::VALUE, 0);
    let xs = vec![0.1, 0.7, 1.9];
    let ts = vec![0.0, 0.5, 1.0];
    let mut m2 = tr.model.clone();
    m2.graph = g;
    let tr2 = talus::trained::TrainedRun { model: m2, ..tr };
    let vals = tr2.field_at("u", u_id, &[xs.clone(), ts.clone()]).unwrap();
    let mut ws = talus::exec::Workspace::new(faer::Par::Seq);
    let jets = talus::compile::JetSet::value();
    tr2.net.forward(&mut ws, &[&xs, &ts], &jets).unwrap();
    assert_eq!(vals, ws.output_jet(0, 0).to_vec());
}

#[test]
fn every_history_row_holds_the_terms_of_its_own_total_lbfgs_rows_included() {
    // The history is the instrument for reading a run: a row's terms must add up to its
    // total, in every phase. (L-BFGS rows once repeated the phase's final terms while the
    // total changed.)
    let out = tmp("history-terms");
    let s = settings(1, &[]);
    run(&s, &out, false).unwrap();
    let h = history(&out);
    let terms: Vec<Vec<f64>> = ["pde", "wall", "data"]
        .iter()
        .map(|t| column(&h, t))
        .collect();
    let total = column(&h, "total");
    let phase = h.1.iter().map(|r| r[1].clone()).collect::<Vec<_>>();
    let mut polish_rows = vec![];
    for (i, t) in total.iter().enumerate() {
        let sum: f64 = terms.iter().map(|c| c[i]).sum();
        assert!(
            (sum - t).abs() <= 1e-12 * t.abs().max(1e-300),
            "row {i} ({}): terms sum to {sum:e}, total {t:e}",
            phase[i]
        );
        if phase[i] == "polish" {
            polish_rows.push(terms.iter().map(|c| c[i]).collect::<Vec<_>>());
        }
    }
    assert!(polish_rows.len() >= 3, "{} L-BFGS rows", polish_rows.len());
    assert!(
        polish_rows.windows(2).any(|w| w[0] != w[1]),
        "every L-BFGS row has the same terms"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn diagnostics_record_gradient_norms_and_change_nothing_of_the_run() {
    let (plain, diag) = (tmp("diag-off"), tmp("diag-on"));
    let s = settings(2, &[]);
    run(&s, &plain, false).unwrap();
    let mut d = s.clone();
    d.diagnostics_every = Some(7);
    run(&d, &diag, false).unwrap();
    assert_eq!(
        std::fs::read_to_string(plain.join("history.csv")).unwrap(),
        std::fs::read_to_string(diag.join("history.csv")).unwrap(),
        "diagnostics changed the run"
    );
    assert!(!plain.join("diagnostics.csv").exists());
    let text = std::fs::read_to_string(diag.join("diagnostics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "step",
            "phase",
            "window",
            "lr",
            "grad_total",
            "grad_pde",
            "grad_wall",
            "grad_data",
            "update",
            "params"
        ]
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    // Adam steps 0..120 (20 + 60 + 40), every 7th.
    let steps: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(steps, (0..120).step_by(7).collect::<Vec<u64>>());
    for r in &rows {
        let x: Vec<f64> = r[3..].iter().map(|v| v.parse().unwrap()).collect();
        // (data is 0 until the window reaches its first row, and where it is inactive.)
        let (total, terms, update) = (x[1], &x[2..5], x[5]);
        // The total's gradient is the sum of the terms' gradients: the triangle inequality
        // bounds its norm by theirs.
        assert!(total <= terms.iter().sum::<f64>() * (1.0 + 1e-12), "{r:?}");
        assert!(update > 0.0 && update.is_finite(), "{r:?}");
        assert!(terms[0] > 0.0 && terms[1] > 0.0, "{r:?}");
        if r[1] == "warm" {
            assert_eq!(terms[2], 0.0, "data is not active in `warm`: {r:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&plain);
    let _ = std::fs::remove_dir_all(&diag);
}

#[test]
fn term_gradient_norms_match_finite_differences_of_each_term() {
    use talus::compile::net_config;
    use talus::exec::Net;
    use talus::train::phases::step::LossRunner;
    use talus::train::record::rng::TrainRng;
    let m = load(&settings(0, &[]));
    let net: Net<f64> = Net::new(net_config(&m), 4).unwrap();
    let mut runner = LossRunner::<f64>::new(
        &m,
        &talus::compile::Program::from_model(&m).unwrap(),
        faer::Par::Seq,
    );
    let active: Vec<usize> = (0..m.losses.len()).collect();
    let mut rng = TrainRng::from_seed(9);
    let window = 0.7;
    runner
        .sample(&m, &active, window, 1.0, &mut || rng.uniform())
        .unwrap();
    let mut scratch = vec![0.0; net.n_params()];
    let norms = runner.term_gradient_norms(&net, &[], &active, window, &mut scratch);
    for (i, &k) in active.iter().enumerate() {
        let mut fd = 0.0;
        for p in 0..net.n_params() {
            let h = 1e-6 * (1.0 + net.params()[p].abs());
            let mut at = |d: f64| {
                let mut n2 = net.clone();
                n2.params_mut()[p] += d;
                runner.evaluate(&n2, &[], &[k], window, None)
            };
            let g = (at(h) - at(-h)) / (2.0 * h);
            fd += g * g;
        }
        let fd = fd.sqrt();
        assert!(
            (norms[i] - fd).abs() <= 1e-6 * fd.max(1e-12),
            "term {}: norm {} vs finite differences {fd}",
            m.losses[k].name,
            norms[i]
        );
    }
}

#[test]
fn a_warm_up_ramps_the_learning_rate_after_every_window_switch() {
    let out = tmp("warmup");
    let s = settings(0, &[("stages.warmup", "4")]);
    run(&s, &out, false).unwrap();
    let h = history(&out);
    let lr = column(&h, "lr");
    let window = column(&h, "window");
    let phase: Vec<&str> = h.1.iter().map(|r| r[1].as_str()).collect();
    // `stages`: 60 steps over windows 0.1, 0.3, 0.7, 1 at lr 1e-2, after 20 steps of `warm`.
    let starts: Vec<usize> = (20..80).filter(|&i| window[i] != window[i - 1]).collect();
    assert_eq!(starts, [20, 35, 50, 65]);
    for &i in &starts {
        assert_eq!(phase[i], "stages");
        let ramp: Vec<f64> = lr[i..i + 5].iter().map(|v| v / 1e-2).collect();
        for (got, want) in ramp.iter().zip([0.25, 0.5, 0.75, 1.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "steps {i}..: {ramp:?}");
        }
    }
    assert!(lr[..20].iter().all(|&v| v == 1e-2), "`warm` has no warm-up");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn gradient_clipping_bounds_what_adam_sees_and_is_inert_above_every_norm() {
    let (plain, loose, tight) = (tmp("clip-off"), tmp("clip-loose"), tmp("clip-tight"));
    let mut s = settings(5, &[]);
    s.diagnostics_every = Some(1);
    run(&s, &plain, false).unwrap();
    let grads = column(
        &{
            let text = std::fs::read_to_string(plain.join("diagnostics.csv")).unwrap();
            let mut l = text.lines();
            let header = l.next().unwrap().split(',').map(String::from).collect();
            (
                header,
                l.map(|r| r.split(',').map(String::from).collect())
                    .collect(),
            )
        },
        "grad_total",
    );
    // A bound above every gradient of the run changes nothing.
    let above = grads.iter().cloned().fold(0.0, f64::max) * 2.0;
    let mut a = settings(5, &[("stages.clip", &above.to_string())]);
    a.diagnostics_every = Some(1);
    run(&a, &loose, false).unwrap();
    assert_eq!(
        std::fs::read_to_string(plain.join("history.csv")).unwrap(),
        std::fs::read_to_string(loose.join("history.csv")).unwrap()
    );
    // A bound below the median gradient clips some steps of `stages`, and the run differs.
    let mut sorted = grads.clone();
    sorted.sort_by(f64::total_cmp);
    let below = sorted[sorted.len() / 2];
    run(
        &settings(5, &[("stages.clip", &below.to_string())]),
        &tight,
        false,
    )
    .unwrap();
    let (p, t) = (history(&plain), history(&tight));
    let (pt, tt) = (column(&p, "total"), column(&t, "total"));
    assert_eq!(
        pt[..21],
        tt[..21],
        "`warm` has no clipping: the same until `stages` moves"
    );
    assert!(
        pt[21..80] != tt[21..80],
        "clipping below the median changed nothing"
    );
    for d in [plain, loose, tight] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn kept_checkpoints_are_the_checkpoints_as_they_were_written() {
    let out = tmp("kept");
    let mut s = settings(2, &[]);
    s.keep_checkpoints = true;
    run(&s, &out, false).unwrap();
    let mut kept: Vec<u64> = std::fs::read_dir(out.join("checkpoints"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            p.file_stem().unwrap().to_str().unwrap().parse().unwrap()
        })
        .collect();
    kept.sort();
    // Every 25 Adam steps within a phase, and at every phase end (20, 80, 120 and the
    // L-BFGS phase's end, which is the last checkpoint.json).
    assert_eq!(kept, vec![20, 45, 70, 80, 105, 120, 130]);
    assert_eq!(
        std::fs::read(out.join("checkpoints/130.json")).unwrap(),
        std::fs::read(out.join("checkpoint.json")).unwrap()
    );
}

/// The options of a run that goes to its end (`resume`: from the directory's checkpoint).
fn opts(resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        stop_after: None,
    }
}
