//! Fault injection: a `talus train` killed at random moments (SIGKILL: no chance to clean
//! up) and resumed each time ends with the same history, diagnostics, weights and summary,
//! byte for byte, as a run never interrupted; so does one stopped by SIGINT, which also
//! says how to resume and exits 130.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SPEC: &str = "tests/specs/tiny.pinn";
/// Small enough for CI, long enough (a few thousand steps) for kills to land mid-run.
const RUN_FLAGS: [&str; 8] = [
    "--threads",
    "1",
    "--budget",
    "25",
    "--checkpoint-every",
    "7",
    "--diagnostics",
    "10",
];

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("talus-kill-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `talus train` fresh into `out` if no run was claimed there yet, else `--resume out`.
fn start(out: &Path) -> Child {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_talus"));
    if out.join("settings.json").exists() {
        cmd.args(["train", "--resume", &out.display().to_string()]);
    } else {
        cmd.args(["train", SPEC, "--out", &out.display().to_string()]);
        cmd.args(RUN_FLAGS);
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    cmd.spawn().expect("start talus train")
}

fn run_to_end(out: &Path) -> Duration {
    let t0 = Instant::now();
    let child = start(out);
    let done = child.wait_with_output().expect("wait");
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    t0.elapsed()
}

/// splitmix64: the kill times are seeded, so a failure repeats.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn summary_without_wall(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let o = v.as_object_mut().expect("object");
    o.remove("wall_seconds");
    o.remove("total_wall_seconds");
    v
}

fn assert_same_run(a: &Path, b: &Path) {
    for file in ["history.csv", "diagnostics.csv", "weights.safetensors"] {
        let x = std::fs::read(a.join(file)).expect("reference file");
        let y = std::fs::read(b.join(file)).expect("interrupted run's file");
        assert!(x == y, "{file} differs from the uninterrupted run's");
    }
    assert_eq!(summary_without_wall(a), summary_without_wall(b));
    let temps: Vec<String> = std::fs::read_dir(b)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(temps.is_empty(), "temp files left behind: {temps:?}");
}

#[test]
fn a_run_killed_fifty_times_ends_as_if_never_killed() {
    let reference = scratch("reference");
    let whole = run_to_end(&reference);

    let out = scratch("killed");
    let mut rng = 73;
    // Each attempt lives a random part of a fortieth of a run, so fifty kills land all
    // over it: in the claim of the directory, in steps, between a table and its
    // checkpoint, in L-BFGS and the summary. The reference may have been slowed by the
    // file's other tests; if the run then ends before fifty kills, it starts over with
    // attempts half as long.
    let mut span = (whole.as_micros() as u64 / 40).max(2_000);
    let (mut kills, mut attempts) = (0, 0);
    for _ in 0..4 {
        (kills, attempts) = (0, 0);
        while kills < 50 && attempts < 1_000 && !out.join("summary.json").exists() {
            attempts += 1;
            let mut child = start(&out);
            std::thread::sleep(Duration::from_micros(next(&mut rng) % span));
            if child.try_wait().expect("poll").is_none() {
                child.kill().expect("SIGKILL");
                kills += 1;
            }
            let status = child.wait().expect("reap");
            // A child that ended by itself must have succeeded.
            if status.code().is_some() {
                let mut err = String::new();
                std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
                assert!(status.success(), "attempt {attempts}: {err}");
            }
        }
        if kills >= 50 {
            break;
        }
        let _ = std::fs::remove_dir_all(&out);
        span = (span / 2).max(1_000);
    }
    assert!(
        kills >= 50,
        "only {kills} kills landed in {attempts} attempts ({whole:?} a run)"
    );
    if !out.join("summary.json").exists() {
        run_to_end(&out);
    }
    assert_same_run(&reference, &out);
    let _ = std::fs::remove_dir_all(&reference);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ctrl_c_writes_a_checkpoint_and_says_how_to_resume() {
    let reference = scratch("reference-int");
    let whole = run_to_end(&reference);

    let out = scratch("interrupted");
    let mut rng = 11;
    let mut span = (whole.as_micros() as u64).max(2_000);
    let mut interrupts = 0;
    for _ in 0..200 {
        if out.join("summary.json").exists() || interrupts == 5 {
            break;
        }
        let child = start(&out);
        std::thread::sleep(Duration::from_micros(next(&mut rng) % span));
        // SAFETY: a plain kill(2) of our own child.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGINT);
        }
        let done = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&done.stderr);
        match done.status.code() {
            // The run ended before the signal: on a loaded machine a run can take less than
            // the reference did. Start over, aiming earlier.
            Some(0) if interrupts == 0 => {
                let _ = std::fs::remove_dir_all(&out);
                span = (span / 2).max(2_000);
            }
            Some(0) => {}
            Some(130) => {
                interrupts += 1;
                assert!(err.contains("interrupted by SIGINT"), "{err}");
                assert!(
                    err.contains(&format!("talus train --resume {}", out.display())),
                    "{err}"
                );
            }
            // Before the handler was installed, SIGINT ends the process as usual.
            None => {}
            Some(c) => panic!("exit {c}: {err}"),
        }
    }
    assert!(interrupts >= 1, "no SIGINT landed mid-run");
    if !out.join("summary.json").exists() {
        run_to_end(&out);
    }
    assert_same_run(&reference, &out);
    let _ = std::fs::remove_dir_all(&reference);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_directory_in_use_is_refused_to_a_second_process() {
    let out = scratch("in-use");
    let mut first = start(&out);
    let t0 = Instant::now();
    while !out.join("settings.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no claim in a minute"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let dir = out.display().to_string();
    for (args, refusal) in [
        (vec!["train", "--resume", &dir], "is in use"),
        (vec!["train", SPEC, "--out", &dir], "already exists"),
    ] {
        let second = Command::new(env!("CARGO_BIN_EXE_talus"))
            .args(&args)
            .output()
            .expect("run the second talus");
        let err = String::from_utf8_lossy(&second.stderr);
        assert_eq!(second.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(refusal), "{args:?}: {err}");
    }
    assert!(
        first.try_wait().expect("poll").is_none(),
        "the first run ended before the second process was tried: the test proves nothing"
    );
    let status = first.wait().expect("wait");
    assert!(status.success());
    assert!(out.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// SIGTERM in the middle of a step that takes about a minute: the engine leaves its passes
/// at the next chunk, the step is dropped whole (no history row; the generator as before
/// its draws) and the run exits 143 with a checkpoint of its last whole step, within
/// seconds rather than at the step's end.
#[test]
fn a_stop_does_not_wait_for_a_long_step() {
    const SLOW: &str = "tests/specs/slow_step.pinn";
    let train = |out: &Path, extra: &[&str]| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_talus"));
        cmd.args(["train", SLOW, "--threads", "1", "--seed", "0", "--out"])
            .arg(out);
        cmd.args(extra).stdout(Stdio::null()).stderr(Stdio::piped());
        cmd.spawn().expect("start talus train")
    };
    // A step at a hundredth of the points, for the full step's length on this machine.
    let small = scratch("slow-small");
    let t0 = Instant::now();
    let done = train(&small, &["--points", "0.01"])
        .wait_with_output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let step = t0.elapsed() * 100 / 2;

    let out = scratch("slow");
    let child = train(&out, &[]);
    let t0 = Instant::now();
    while !out.join("settings.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no claim in a minute"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // Well into the first step: its points are drawn (a second's work) and passes run.
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: a plain kill(2) of our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let sent = Instant::now();
    let done = child.wait_with_output().expect("wait");
    let latency = sent.elapsed();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    assert!(
        latency < Duration::from_secs(10) && latency * 5 < step,
        "the stop took {latency:?}; a step takes about {step:?}"
    );
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert_eq!(
        history.lines().count(),
        1,
        "a row of the dropped step: {history}"
    );
    let ckpt: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("checkpoint.json")).unwrap()).unwrap();
    let c = &ckpt["checkpoint"];
    assert_eq!(c["position"]["step"], 0);
    let words: Vec<u64> = (c["rng"]["words"].as_array().unwrap().iter())
        .map(|w| w.as_u64().unwrap())
        .collect();
    let fresh = talus::train::record::rng::TrainRng::from_seed(0)
        .state()
        .words
        .to_vec();
    assert_eq!(words, fresh, "the dropped step's draws were kept");
    let _ = std::fs::remove_dir_all(&small);
    let _ = std::fs::remove_dir_all(&out);
}
