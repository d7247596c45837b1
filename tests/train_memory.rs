//! Sizes that would exhaust memory are refused before anything is allocated, with the
//! estimate and the limit; and the estimate is honest: a lower bound close to the peak a
//! real run measures. (One test per file: the peak is read from getrusage over the test
//! process's children, which other tests' children would mix into.)

use std::path::Path;
use std::process::Command;

use talus::compile::Program;
use talus::train::memory::{estimate, parse_bytes};

const TINY: &str = "tests/specs/tiny.pinn";

/// `talus args` in `dir`, with the memory limit `limit` (none: the machine's).
fn talus_limited(args: &[&str], dir: &Path, limit: Option<&str>) -> (i32, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_talus"));
    match limit {
        Some(l) => cmd.env("TALUS_MAX_MEMORY", l),
        None => cmd.env_remove("TALUS_MAX_MEMORY"),
    };
    let out = cmd.args(args).current_dir(dir).output().expect("run talus");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn talus(args: &[&str], dir: &Path) -> (i32, String) {
    talus_limited(args, dir, Some("16G"))
}

/// tiny.pinn with `edit` applied, in a scratch directory beside its data.
fn variant(name: &str, edit: impl Fn(&str) -> String) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("talus-mem-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(TINY).unwrap();
    std::fs::write(dir.join("s.pinn"), edit(&text)).unwrap();
    std::fs::copy("tests/specs/tiny_obs.csv", dir.join("tiny_obs.csv")).unwrap();
    dir
}

fn peak_rss_of_children() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) }, 0);
    u.ru_maxrss as f64 * 1024.0
}

#[test]
fn sizes_past_memory_are_refused_and_the_estimate_is_close() {
    assert_eq!(parse_bytes("2G"), Some(2.0 * 1024.0 * 1024.0 * 1024.0));
    assert_eq!(parse_bytes("1000"), Some(1000.0));
    assert_eq!(parse_bytes("-1M"), None);
    assert_eq!(parse_bytes("lots"), None);

    // Refused at check and at train, before the output directory exists, fast. (A billion
    // points of two coordinates, 7.5 GiB, would fit; ten billion do not.)
    let cases = [
        ("hidden", "hidden = [8, 8]", "hidden = [1000000000]"),
        ("points", "interior(64)", "interior(10000000000)"),
        (
            "grid",
            "loss wall on x = 0 (16), weight 2: u^2",
            "loss wall on times(1000000) x grid(1000000): integral(u, x)^2",
        ),
    ];
    for (name, from, to) in cases {
        let dir = variant(name, |t| t.replace(from, to));
        let started = std::time::Instant::now();
        let (code, err) = talus(&["check", "s.pinn"], &dir);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains("the run would need about"), "{name}: {err}");
        assert!(
            err.contains("than 16.0 GiB (TALUS_MAX_MEMORY)"),
            "{name}: {err}"
        );
        let (code, err) = talus(&["train", "s.pinn", "--out", "run", "--threads", "1"], &dir);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains("the run would need about"), "{name}: {err}");
        assert!(!dir.join("run").exists(), "{name}: a directory was left");
        assert!(
            started.elapsed().as_secs() < 20,
            "{name}: refused only after allocating"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
    // Without a limit set, the machine's memory is the limit.
    let dir = variant("machine", |t| {
        t.replace("hidden = [8, 8]", "hidden = [1000000000]")
    });
    let (code, err) = talus_limited(&["check", "s.pinn"], &dir, None);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("(this machine's memory)"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    // A point scale is checked where it applies: the spec fits, `--points 1e8` (6.4 billion points) does not.
    let dir = variant("scale", |t| t.to_string());
    let (code, err) = talus(
        &["train", "s.pinn", "--points", "1e8", "--out", "run"],
        &dir,
    );
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("the run would need about"), "{err}");
    assert!(!dir.join("run").exists());

    // A run whose memory is its points: the estimate is below the measured peak, and the
    // peak above it is the constant rest (program, graph, buffers of fixed size).
    let text = std::fs::read_to_string(TINY)
        .unwrap()
        .replace("interior(64)", "interior(6000000)");
    std::fs::write(dir.join("s.pinn"), &text).unwrap();
    let (m, _, _) = talus::load::load(&dir.join("s.pinn"))
        .map_err(|e| e.render())
        .unwrap();
    let est = estimate(&m, &Program::from_model(&m).unwrap(), 1.0, 4, 1).total();
    let (code, err) = talus(
        &[
            "train",
            "s.pinn",
            "--budget",
            "0.05",
            "--threads",
            "1",
            "--out",
            "big",
        ],
        &dir,
    );
    assert_eq!(code, 0, "{err}");
    let peak = peak_rss_of_children();
    let mib = 1024.0 * 1024.0;
    assert!(est > 40.0 * mib, "the points dominate: {est}");
    assert!(
        est <= peak && peak <= est + 32.0 * mib,
        "estimate {:.1} MiB, measured peak {:.1} MiB",
        est / mib,
        peak / mib
    );
    let _ = std::fs::remove_dir_all(&dir);
}
