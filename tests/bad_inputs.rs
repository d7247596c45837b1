//! The bad-input corpus of `tests/bad/`, as a user meets it on the command line: every CSV
//! in `tests/bad/csv/` read by a spec that names it, every command line of
//! `tests/bad/flags.txt`, and run directories broken in each way a crash or a hand could
//! break them. Each case's exit code and messages are a snapshot; none may panic (exit
//! 101), and only the `*_accepted` CSVs may pass. (Bad specs are `tests/bad_specs/`,
//! checked in `spec_diagnostics.rs`.)

use std::path::{Path, PathBuf};
use std::process::Command;

/// A scratch directory with a copy of tiny.pinn whose data is `obs.csv`.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("talus-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = std::fs::read_to_string("tests/specs/tiny.pinn").unwrap();
    std::fs::write(
        dir.join("tiny.pinn"),
        spec.replace("tiny_obs.csv", "obs.csv"),
    )
    .unwrap();
    dir
}

/// `talus args` in `dir`: `exit N` and its stderr, with `dir` written as `DIR`.
fn run(args: &[&str], dir: &Path) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .current_dir(dir)
        .env_remove("TALUS_MAX_MEMORY")
        .env_remove("CLICOLOR_FORCE")
        .env("NO_COLOR", "1")
        .output()
        .expect("run talus");
    let code = out.status.code().unwrap_or(-1);
    assert_ne!(code, 101, "{args:?} panicked");
    // The directory, and the thread limit (four per core of the machine), are not the
    // snapshot's to know.
    let limit = format!("at most {} ", talus::exec::team::thread_limit());
    let err = String::from_utf8_lossy(&out.stderr)
        .replace(&dir.display().to_string(), "DIR")
        .replace(&limit, "at most LIMIT ");
    (code, format!("exit {code}\n{err}"))
}

#[test]
fn bad_csv_files() {
    let mut files: Vec<PathBuf> = std::fs::read_dir("tests/bad/csv")
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 10);
    for f in files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let dir = scratch(&name);
        std::fs::copy(&f, dir.join("obs.csv")).unwrap();
        let (code, text) = run(&["check", "tiny.pinn"], &dir);
        assert_eq!(code == 0, name.ends_with("_accepted"), "{name}: {text}");
        insta::assert_snapshot!(format!("csv_{name}"), text);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn bad_flags() {
    let dir = scratch("flags");
    std::fs::create_dir_all(dir.join("tests/specs")).unwrap();
    for f in ["tiny.pinn", "tiny_obs.csv"] {
        std::fs::copy(
            Path::new("tests/specs").join(f),
            dir.join("tests/specs").join(f),
        )
        .unwrap();
    }
    let cases = std::fs::read_to_string("tests/bad/flags.txt").unwrap();
    let mut all = String::new();
    for line in cases
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
    {
        let line = line.replace("OUT", "out");
        let args: Vec<&str> = line.split(' ').collect();
        let (code, text) = run(&args, &dir);
        assert_ne!(code, 0, "{line} was accepted");
        // clap's usage text is its own; the first lines say what was wrong.
        let head: Vec<&str> = text.lines().take(4).collect();
        all.push_str(&format!("$ talus {line}\n{}\n\n", head.join("\n")));
        assert!(!dir.join("out").exists(), "{line} left an output directory");
    }
    insta::assert_snapshot!("flags", all);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Run directories broken as a crash, a disk or a hand leaves them: each refused with what
/// is wrong, never resumed into nonsense.
#[test]
fn bad_run_directories() {
    let dir = scratch("runs");
    std::fs::copy("tests/specs/tiny_obs.csv", dir.join("obs.csv")).unwrap();
    let train = |out: &str, extra: &[&str]| {
        let mut args = vec!["train", "tiny.pinn", "--out", out, "--threads", "1"];
        args.extend(extra);
        let (code, text) = run(&args, &dir);
        assert_eq!(code, 0, "{text}");
    };
    let mut all = String::new();
    let mut case = |title: &str, args: &[&str]| {
        let (_, text) = run(args, &dir);
        all.push_str(&format!("## {title}\n$ talus {}\n{text}\n", args.join(" ")));
    };
    // A finished run.
    train("done", &[]);
    case("a finished run", &["train", "--resume", "done"]);
    // A checkpoint cut short, one with another run's identity, and an empty history.
    train("cut", &[]);
    std::fs::remove_file(dir.join("cut/summary.json")).unwrap();
    let ckpt = std::fs::read_to_string(dir.join("cut/checkpoint.json")).unwrap();
    // Cut a fixed number of bytes into the weights: the file's length varies with its
    // wall_seconds and with the weights' last bits, so a cut at a fraction of it would move
    // the parser's error column from run to run.
    let cut = ckpt.find("\"params\": \"").unwrap() + 40;
    std::fs::write(dir.join("cut/checkpoint.json"), &ckpt[..cut]).unwrap();
    case("a truncated checkpoint", &["train", "--resume", "cut"]);
    train("other", &["--seed", "9"]);
    std::fs::copy(
        dir.join("other/checkpoint.json"),
        dir.join("cut/checkpoint.json"),
    )
    .unwrap();
    case("another run's checkpoint", &["train", "--resume", "cut"]);
    std::fs::write(dir.join("cut/checkpoint.json"), &ckpt).unwrap();
    let header = std::fs::read_to_string(dir.join("cut/history.csv")).unwrap();
    let header = header.lines().next().unwrap().to_string() + "\n";
    std::fs::write(dir.join("cut/history.csv"), header).unwrap();
    case(
        "a history shorter than its checkpoint",
        &["train", "--resume", "cut"],
    );
    // Settings edited by hand.
    std::fs::create_dir_all(dir.join("edited")).unwrap();
    std::fs::write(dir.join("edited/settings.json"), "{\"seed\": \"zero\"}").unwrap();
    case(
        "settings.json that is not a run's",
        &["train", "--resume", "edited"],
    );
    // Not a run at all, and a file where a directory should be.
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    case("an empty directory", &["train", "--resume", "empty"]);
    case("an empty directory, evaluated", &["eval", "empty"]);
    std::fs::write(dir.join("file"), "x").unwrap();
    case(
        "a file as the output",
        &["train", "tiny.pinn", "--out", "file/run"],
    );
    insta::assert_snapshot!("run_directories", all);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A data path that is not a regular file, or is too large: refused from its metadata
/// before anything is read (a device never ends, a FIFO blocks at open), by `check` and
/// `compile` alike, within a deadline (a hang fails the test instead of stalling it).
#[test]
fn data_paths_that_are_not_regular_files() {
    let dir = scratch("not-files");
    std::fs::create_dir_all(dir.join("a_directory")).unwrap();
    let fifo = dir.join("a_fifo");
    let status = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(status.success());
    // Sparse: 300 MiB by its length, nothing on the disk.
    let big = std::fs::File::create(dir.join("huge.csv")).unwrap();
    big.set_len(300 << 20).unwrap();
    let spec = std::fs::read_to_string(dir.join("tiny.pinn")).unwrap();
    let mut all = String::new();
    for path in ["/dev/zero", "a_directory", "a_fifo", "huge.csv"] {
        let name = format!("{}.pinn", path.trim_start_matches("/dev/"));
        std::fs::write(dir.join(&name), spec.replace("obs.csv", path)).unwrap();
        for command in ["check", "compile"] {
            let mut child = Command::new(env!("CARGO_BIN_EXE_talus"))
                .args([command, &name])
                .current_dir(&dir)
                .env_remove("TALUS_MAX_MEMORY")
                .env("NO_COLOR", "1")
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("run talus");
            let t0 = std::time::Instant::now();
            while child.try_wait().unwrap().is_none() {
                if t0.elapsed() > std::time::Duration::from_secs(20) {
                    let _ = child.kill();
                    panic!("talus {command} {name} gave no answer in 20 s");
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            let out = child.wait_with_output().unwrap();
            let code = out.status.code().unwrap_or(-1);
            assert_eq!(code, 1, "{command} {name}");
            let err = String::from_utf8_lossy(&out.stderr);
            all.push_str(&format!("$ talus {command} {name}\nexit {code}\n{err}\n"));
        }
    }
    insta::assert_snapshot!("data_paths_not_files", all);
    let _ = std::fs::remove_dir_all(&dir);
}
