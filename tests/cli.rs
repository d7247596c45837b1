//! The `talus` binary as a user runs it: exit codes, stdout/stderr, messages.

use std::process::Command;

fn talus(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .output()
        .expect("run talus");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_reference_spec_succeeds() {
    let (code, stdout, _) = talus(&["check", "specs/savage_hutter_curved.pinn"]);
    assert_eq!(code, 0);
    assert!(
        stdout.starts_with("ok: specs/savage_hutter_curved.pinn"),
        "{stdout}"
    );
    assert!(
        stdout.contains("zh: value, dx, dt; u: value, dx, dt"),
        "{stdout}"
    );
}

#[test]
fn check_bad_spec_fails_with_location() {
    let dir = std::env::temp_dir().join(format!("talus-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.pinn");
    std::fs::write(
        &path,
        "domain x in [0, 1], t in [0, 1]\nnetwork (x, t) -> (u): mlp(hidden = [4])\nloss l on interior(10): dx(v)^2\n",
    )
    .unwrap();
    let p = path.display().to_string();
    let (code, stdout, stderr) = talus(&["check", &p]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty(), "{stdout}");
    assert!(stderr.contains(&format!("--> {p}:3:28")), "{stderr}");
    assert!(stderr.contains("undefined name `v`"), "{stderr}");
}

/// The language reference of the built-ins, as a user reads it.
#[test]
fn builtins_lists_every_function_with_its_derivatives() {
    let (code, out, err) = talus(&["builtins"]);
    assert_eq!(code, 0, "{err}");
    for b in talus::expr::builtins::BUILTINS {
        assert!(
            out.contains(&format!("  {}(", b.name)),
            "{} missing:\n{out}",
            b.name
        );
    }
    assert!(out.contains("d/da = cos(a)"), "{out}");
    insta::assert_snapshot!(out);
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let (code, _, stderr) = talus(&["check", "specs/does_not_exist.pinn"]);
    assert_eq!(code, 1);
    assert!(
        stderr.starts_with("error: cannot read specs/does_not_exist.pinn"),
        "{stderr}"
    );
}

#[test]
fn unknown_flag_is_a_usage_error() {
    let (code, _, stderr) = talus(&["compile", "--nope", "specs/savage_hutter_curved.pinn"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--nope"), "{stderr}");
}

#[test]
fn train_then_eval_the_reference_spec_at_a_tiny_budget() {
    // The user's path end to end: train (0.1 % of the steps, 2 % of the points), then score
    // it. At this budget the fit is poor; what is asserted is that every output exists and
    // that the evaluation says what it measured against.
    let out = std::env::temp_dir().join(format!("talus-cli-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = out.display().to_string();
    let (code, stdout, stderr) = talus(&[
        "train",
        "specs/savage_hutter_curved.pinn",
        "--budget",
        "0.001",
        "--points",
        "0.02",
        "--out",
        &o,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.starts_with(&format!("trained: {o}")), "{stdout}");
    for f in [
        "settings.json",
        "plan.json",
        "spec.pinn",
        "history.csv",
        "checkpoint.json",
        "weights.safetensors",
        "summary.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // Training again into the same directory is refused, and nothing is overwritten.
    let before = std::fs::read(out.join("history.csv")).unwrap();
    let (code, _, stderr) = talus(&[
        "train",
        "specs/savage_hutter_curved.pinn",
        "--budget",
        "0.001",
        "--out",
        &o,
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("already exists"), "{stderr}");
    assert_eq!(before, std::fs::read(out.join("history.csv")).unwrap());
    // Resuming a finished run is refused, and its summary is left as it was.
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    let (code, _, stderr) = talus(&["train", "--resume", &o]);
    assert_eq!(code, 1);
    assert!(stderr.contains("the run is finished"), "{stderr}");
    assert_eq!(summary, std::fs::read(out.join("summary.json")).unwrap());

    let (code, stdout, stderr) = talus(&["eval", &o]);
    assert!(code == 0 || code == 3, "{stderr}");
    assert!(stdout.contains("SYNTHETIC"), "{stdout}");
    assert!(stdout.contains("track_err"), "{stdout}");
    assert!(stdout.contains("comparison with reference"), "{stdout}");
    for f in [
        "edges.png",
        "edges.svg",
        "heights.png",
        "heights.svg",
        "losses.png",
        "losses.svg",
        "eval.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let png = std::fs::read(out.join("edges.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // A precision the engine does not have is an error, not a silent f32 evaluation.
    let settings = std::fs::read_to_string(out.join("settings.json")).unwrap();
    assert!(settings.contains("\"precision\": \"f32\""), "{settings}");
    let edited = settings.replace("\"precision\": \"f32\"", "\"precision\": \"f16\"");
    std::fs::write(out.join("settings.json"), edited).unwrap();
    let (code, _, stderr) = talus(&["eval", &o]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("settings.json is not valid"), "{stderr}");
    assert!(stderr.contains("unknown variant `f16`"), "{stderr}");
    std::fs::write(out.join("settings.json"), &settings).unwrap();

    // A run whose own spec no longer checks: its diagnostics, under one headline, not
    // "error: error: ...".
    let spec = std::fs::read_to_string(out.join("spec.pinn")).unwrap();
    let broken = spec.replace("(h - h0(x))", "(h - h9(x))");
    assert_ne!(broken, spec);
    std::fs::write(out.join("spec.pinn"), broken).unwrap();
    let (code, _, stderr) = talus(&["eval", &o]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("the run's own spec does not check"),
        "{stderr}"
    );
    assert!(stderr.contains("undefined name `h9`"), "{stderr}");
    assert!(!stderr.contains("error: error:"), "{stderr}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Output into a pipe nobody reads any more (`talus check spec | head -0`) ends talus the way
/// it ends other tools (SIGPIPE), not with a panic and exit code 101.
#[test]
fn output_into_a_closed_pipe_is_not_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let status = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["check", "specs/savage_hutter_curved.pinn"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .status()
        .unwrap();
    assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}");
}

/// `simulate --twin FILE` never replaces an existing record unless asked: the file the
/// README's command writes is where a real record would go.
#[test]
fn twin_does_not_overwrite_a_record_without_force() {
    let dir = std::env::temp_dir().join(format!("talus-twin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("record.csv");
    std::fs::write(&record, "t,x_front,x_rear\n1.7,3.4,0.5\n").unwrap();
    let path = record.to_str().unwrap();
    let args = [
        "simulate",
        "specs/savage_hutter_curved.pinn",
        "--cells",
        "200",
        "--times",
        "1.7",
        "--twin",
        path,
    ];
    let (code, _, err) = talus(&args);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("pass --force to replace it"), "{err}");
    let kept = std::fs::read_to_string(&record).unwrap();
    assert_eq!(kept, "t,x_front,x_rear\n1.7,3.4,0.5\n");
    let (code, out, err) = talus(&[&args[..], &["--force"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("SYNTHETIC"), "{out}");
    let made = std::fs::read_to_string(&record).unwrap();
    assert!(made.starts_with("# SYNTHETIC"), "{made}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `bench --points 0` (or negative, or not finite) would time a step over no points: it is
/// refused, as `train` refuses it.
#[test]
fn bench_refuses_a_point_scale_that_is_not_positive() {
    for p in ["0", "-1", "inf", "NaN"] {
        let points = format!("--points={p}");
        let args = [
            "bench",
            "specs/savage_hutter_curved.pinn",
            &points,
            "--steps",
            "1",
        ];
        let (code, _, err) = talus(&args);
        assert_eq!(code, 1, "--points {p}: {err}");
        assert!(err.contains("--points must be a positive number"), "{err}");
    }
}

/// The reference solver's roles are `fv`'s to decode, yet a bad one fails `train` before
/// any training, located, with no run directory left behind (and `check` says the same).
#[test]
fn a_bad_reference_role_fails_before_training() {
    let dir = std::env::temp_dir().join(format!("talus-role-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = std::fs::canonicalize("data/exp73_twin.csv").unwrap();
    let text = std::fs::read_to_string("specs/savage_hutter_curved.pinn")
        .unwrap()
        .replace("../data/exp73_twin.csv", data.to_str().unwrap())
        .replace("friction = coulomb", "friction = colomb");
    let line = text.lines().position(|l| l.contains("colomb")).unwrap() + 1;
    let spec = dir.join("typo.pinn");
    std::fs::write(&spec, &text).unwrap();
    let spec = spec.to_str().unwrap();
    let run = dir.join("run");
    for args in [
        vec!["check", spec],
        vec![
            "train",
            spec,
            "--budget",
            "0.001",
            "--out",
            run.to_str().unwrap(),
        ],
    ] {
        let (code, _, err) = talus(&args);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("expected one of: coulomb, as_printed"),
            "{err}"
        );
        assert!(err.contains("did you mean `coulomb`?"), "{err}");
        assert!(err.contains(&format!("{spec}:{line}:")), "{err}");
    }
    assert!(!run.exists(), "a run directory was left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `talus compile --format F --set ...` prints what the library's snapshot call returns, so
/// a user's snapshot can be reproduced from the command line.
#[test]
fn compile_prints_what_the_snapshot_call_returns() {
    use talus::compile::report::Format;
    let spec = "specs/examples/planar_chute.pinn";
    for (flag, format) in [
        ("exact", Format::Exact),
        ("json", Format::Json),
        ("plain", Format::Plain),
    ] {
        let (code, out, err) = talus(&["compile", spec, "--format", flag, "--set", "eps=0.2"]);
        assert_eq!(code, 0, "{err}");
        let lib = talus::snapshot::compiled(std::path::Path::new(spec), &["eps=0.2"], format);
        assert_eq!(out, lib.unwrap(), "--format {flag}");
    }
    let (code, _, err) = talus(&["compile", spec, "--set", "nosuch=1"]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown setting"), "{err}");
}

/// `talus check --set` shows the overridden spec's summary (here a guard setting), and an
/// unknown name fails as it does for `train`.
#[test]
fn check_applies_set_overrides() {
    let spec = "specs/savage_hutter_curved.pinn";
    let (code, plain, err) = talus(&["check", spec]);
    assert_eq!(code, 0, "{err}");
    assert!(!plain.contains("more check(s) confirmed"), "{plain}");
    // The reference solver's equations were compared with the spec's, and the summary says so.
    assert!(
        plain.contains("reference  solves the spec's equations mass, momentum"),
        "{plain}"
    );
    let (code, out, err) = talus(&["check", spec, "--set", "guard.confirm=2"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("back to states 2 more check(s) confirmed"),
        "{out}"
    );
    let (code, _, err) = talus(&["check", spec, "--set", "nosuch=1"]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown setting"), "{err}");
}

/// `simulate --times 5` writes t = 5 only (it used to add the end of the domain), and the
/// least number of cells is the same on the command line as in the solver.
#[test]
fn simulate_writes_the_times_asked_for_and_one_cell_bound() {
    let dir = std::env::temp_dir().join(format!("talus-sim-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    let spec = "specs/savage_hutter_curved.pinn";
    let (code, _, err) = talus(&[
        "simulate", spec, "--times", "5", "--cells", "200", "--out", out,
    ]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(dir.join("snapshots.csv")).unwrap();
    let times: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(times.into_iter().collect::<Vec<_>>(), ["5"]);
    for cells in ["0", "1", "3", "100001", "18446744073709551615"] {
        let (code, _, err) = talus(&["simulate", spec, "--cells", cells, "--out", out]);
        assert_eq!(code, 1);
        assert!(
            err.contains("--cells must be at least 4 and at most 100000"),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A full disk under stdout is an error with exit code 1, not a panic (exit 101).
#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["check", "specs/examples/heat.pinn"])
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: cannot write to stdout"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// An absurd thread count is refused before anything starts (10^8 threads used to spend
/// minutes starting them) and leaves no run directory.
#[test]
fn an_absurd_thread_count_is_refused_before_the_run() {
    let dir = std::env::temp_dir().join(format!("talus-threads-{}", std::process::id()));
    let (code, _, err) = talus(&[
        "train",
        "specs/examples/heat.pinn",
        "--threads",
        "100000000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--threads 100000000 is more than a run may start here"),
        "{err}"
    );
    assert!(!dir.exists());
}

/// `--resume` continues the run as it started: a flag that would change what it computes is
/// refused with the run's own value, one that repeats it is fine, and a directory whose claim
/// was killed before its settings.json is reclaimed by a fresh `train`, not a dead end.
#[test]
fn resume_refuses_flags_that_change_the_run() {
    let dir = std::env::temp_dir().join(format!("talus-cli-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    // What a claim killed after its first file leaves.
    std::fs::write(out.join("spec.pinn"), "half").unwrap();
    let o = out.display().to_string();
    let (code, _, err) = talus(&["train", "--resume", &o]);
    assert_eq!(code, 1);
    assert!(err.contains("it was never fully created"), "{err}");
    let (code, _, err) = talus(&[
        "train",
        "tests/specs/tiny.pinn",
        "--out",
        &o,
        "--threads",
        "1",
        "--budget",
        "0.5",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let (code, _, err) = talus(&[
        "train", "--resume", &o, "--seed", "7", "--budget", "0.5", "--set", "a=1",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--seed 7 (the run's: 0)") && err.contains("--set a=1 (the run's: none)"),
        "{err}"
    );
    assert!(
        !err.contains("--budget"),
        "the same budget is no conflict: {err}"
    );
    let (code, _, err) = talus(&["train", "--resume", &o, "--threads", "1", "--seed", "0"]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `f1 = f0 + f0, f2 = f1 + f1, ...`: sixty levels stand for 2^60 terms; `compile` prints
/// each level once as a binding instead of never finishing.
#[test]
fn compile_prints_doubling_definitions_in_linear_size() {
    let dir = std::env::temp_dir().join(format!("talus-cli-double-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::from(
        "domain x in [0, 1], time t in [0, 1]\nnetwork (x, t) -> (u): mlp(hidden = [4])\nf0 = u\n",
    );
    for i in 1..=60 {
        text.push_str(&format!("f{i} = f{} + f{}\n", i - 1, i - 1));
    }
    text.push_str("equation e: dt(u) = f60\nloss l on interior(10): e^2\n");
    let path = dir.join("double.pinn");
    std::fs::write(&path, text).unwrap();
    let (code, out, err) = talus(&["compile", &path.display().to_string()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.len() < 100_000, "{} bytes", out.len());
    assert!(
        out.contains("residual = u_t - (#59 + #59) where #1 = u + u; #2 = #1 + #1;"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The exit codes are the README's table: one command for each.
#[test]
fn exit_codes_are_the_readmes() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    for row in [
        "| 0 | done |",
        "| 1 | bad input",
        "| 2 | usage",
        "| 3 | a failed evaluation",
        "| 130, 143 | training stopped",
    ] {
        assert!(readme.contains(row), "README lacks `{row}`");
    }
    let dir = std::env::temp_dir().join(format!("talus-cli-codes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    assert_eq!(talus(&["check", "tests/specs/tiny.pinn"]).0, 0);
    assert_eq!(
        talus(&["check", "tests/bad_specs/undefined_name.pinn"]).0,
        1
    );
    assert_eq!(talus(&["check", "--no-such-flag", "x"]).0, 2);
    // A training that diverges: 1, and its evaluation: 3.
    let run = dir.join("diverged").display().to_string();
    let (code, _, err) = talus(&[
        "train",
        "tests/specs/tiny.pinn",
        "--out",
        &run,
        "--threads",
        "1",
        "--set",
        "stages.lr=1e30",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("became non-finite"), "{err}");
    let (code, _, err) = talus(&["eval", &run]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("the run failed, so there is nothing to score"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--precision bf16` runs the products on the best bfloat16 tier the CPU has (AMX tiles,
/// else AVX-512 BF16) or the one `TALUS_BF16` caps it at, and falls back to float32 (saying
/// so in summary.json) where it has none or `TALUS_BF16=off` says no; a
/// phase's own `precision = f32` keeps that phase in float32 either way.
#[test]
fn bf16_precision_uses_tiles_or_says_it_fell_back() {
    let dir = std::env::temp_dir().join(format!("talus-bf16-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = std::fs::read_to_string("tests/specs/tiny.pinn")
        .unwrap()
        .replace("hidden = [8, 8]", "hidden = [32, 32]")
        .replace("batch = fixed", "batch = fixed, precision = f32");
    std::fs::write(dir.join("tiny.pinn"), spec).unwrap();
    std::fs::copy("tests/specs/tiny_obs.csv", dir.join("tiny_obs.csv")).unwrap();
    let fallback = "f32 (bf16 asked; no bfloat16 products here)";
    let best = match talus::exec::bf16::tier() {
        talus::exec::bf16::Tier::Amx => "bf16 on AMX tiles",
        talus::exec::bf16::Tier::Avx512 => "bf16 on AVX-512 BF16 dot products",
        talus::exec::bf16::Tier::Off => fallback,
    };
    let avx512 = if best == fallback {
        fallback
    } else {
        "bf16 on AVX-512 BF16 dot products"
    };
    for (cap, label) in [
        (None, best),
        (Some("avx512"), avx512),
        (Some("off"), fallback),
    ] {
        let out = dir.join(format!("run-{}", cap.unwrap_or("best")));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_talus"));
        cmd.args([
            "train",
            "tiny.pinn",
            "--precision",
            "bf16",
            "--threads",
            "1",
        ])
        .args(["--out", &out.display().to_string()])
        .current_dir(&dir);
        cmd.env_remove("TALUS_AMX").env_remove("TALUS_BF16");
        if let Some(cap) = cap {
            cmd.env("TALUS_BF16", cap);
        }
        let done = cmd.output().unwrap();
        assert!(
            done.status.success(),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["gemm"]["stages"], label, "{summary}");
        assert_eq!(summary["gemm"]["polish"], "f32", "{summary}");
        let total = summary["final_total"].as_f64().unwrap();
        assert!(total.is_finite() && total < 1.0, "{summary}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A term the last phase does not train has no final value: `train` names it as not
/// trained (never trained, or not by the last phase) instead of printing a 0, and
/// summary.json lists it apart from the final values.
#[test]
fn a_term_the_last_phase_does_not_train_is_not_printed_as_zero() {
    let dir = std::env::temp_dir().join(format!("talus-untrained-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("untrained.pinn");
    std::fs::write(
        &spec,
        "domain x in [0, 1], time t in [0, 1]\n\
         network (x, t) -> (u): mlp(hidden = [4])\n\
         equation heat: dt(u) = d(u, x, 2)\n\
         loss pde on interior(16): heat^2\n\
         loss ic on t = 0 (8): (u - sin(pi * x))^2\n\
         loss right on x = 1 (8): u^2\n\
         train {\n\
             phase first: adam(steps = 5, lr = 1e-3), window = 1, losses = [pde, ic]\n\
             phase last: adam(steps = 5, lr = 1e-3), window = 1, losses = [pde]\n\
         }\n",
    )
    .unwrap();
    let out = dir.join("run");
    let args = ["train", spec.to_str().unwrap(), "--threads", "1"];
    let (code, stdout, stderr) = talus(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("  ic       not trained by the last phase"),
        "{stdout}"
    );
    assert!(
        stdout.contains("  right    never trained: no phase lists it"),
        "{stdout}"
    );
    assert!(!stdout.contains("0.0000e0"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let finals = summary["final_terms"].as_object().unwrap();
    assert_eq!(finals.keys().collect::<Vec<_>>(), ["pde"], "{summary}");
    assert_eq!(
        summary["untrained_at_end"],
        serde_json::json!(["ic", "right"])
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `simulate` reports the mass that left through the open end apart from the budget error
/// (which stays at round-off: the outflow is accounted for), and the share it prints is the
/// one in mass.csv.
#[test]
fn simulate_reports_outflow_apart_from_the_budget_error() {
    let dir = std::env::temp_dir().join(format!("talus-outflow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let planar = std::fs::read_to_string("specs/examples/planar_chute.pinn").unwrap();
    let short = planar.replace("domain x in [0, 15]", "domain x in [0, 4]");
    assert_ne!(short, planar);
    let spec = dir.join("short.pinn");
    std::fs::write(&spec, short).unwrap();
    let out = dir.join("sim");
    let args = [
        "simulate",
        spec.to_str().unwrap(),
        "--cells",
        "400",
        "--out",
    ];
    let (code, stdout, stderr) = talus(&[&args[..], &[out.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{stderr}");
    let mass = std::fs::read_to_string(out.join("mass.csv")).unwrap();
    let row = |line: &str| -> Vec<f64> { line.split(',').map(|v| v.parse().unwrap()).collect() };
    let (first, last) = (
        row(mass.lines().nth(1).unwrap()),
        row(mass.lines().last().unwrap()),
    );
    let share = 100.0 * last[2] / first[1];
    assert!(share > 1.0, "{mass}");
    let said = format!("{share:.2} % of the mass left through the open end; mass budget error");
    assert!(stdout.contains(&said), "{stdout} (expected {said})");
    // The whole chute keeps its mass: no outflow is mentioned.
    let (code, stdout, _) = talus(&[
        "simulate",
        "specs/examples/planar_chute.pinn",
        "--cells",
        "400",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert!(!stdout.contains("left through"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A data file that does not exist is an error where a term reads it (it was a warning, and
/// `check` said ok): once, at the first selection, naming every reader. `simulate`, which
/// may be writing that record, still loads the spec, and once it has, the spec checks.
#[test]
fn a_missing_data_file_is_an_error_where_a_term_reads_it() {
    let dir = std::env::temp_dir().join(format!("talus-nodata-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("specs")).unwrap();
    let text = std::fs::read_to_string("specs/savage_hutter_curved.pinn").unwrap();
    let spec = dir.join("specs/chute.pinn");
    std::fs::write(&spec, text).unwrap();
    let spec = spec.to_str().unwrap();
    let (code, _, err) = talus(&["check", spec]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("data file ../data/exp73_twin.csv of `obs` does not exist"),
        "{err}"
    );
    assert!(
        err.contains("read by loss term `data`, loss term `dry`, the held-out rows"),
        "{err}"
    );
    assert_eq!(err.matches("does not exist").count(), 1, "{err}");
    assert!(err.contains("1 error found"), "{err}");
    let record = dir.join("data/exp73_twin.csv");
    std::fs::create_dir_all(record.parent().unwrap()).unwrap();
    let times = "0.9,1.7,3.4,4.2,5.1,6.8,7.6,8.5,10.1,11.0,11.8,13.2";
    let (code, _, err) = talus(&[
        "simulate",
        spec,
        "--cells",
        "200",
        "--times",
        times,
        "--twin",
        record.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = talus(&["check", spec]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("ok: "), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `check` says what the fields are scored against: a table of true values, or exact
/// solutions.
#[test]
fn check_names_the_truth() {
    let (code, out, err) = talus(&["check", "specs/examples/burgers.pinn"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("  truth      u from ../../data/burgers_reference.csv (205 rows)"),
        "{out}"
    );
    let (code, out, err) = talus(&["check", "specs/examples/heat.pinn"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("  truth      exact: u = sin("), "{out}");
}
