//! The Slurm job array a study becomes: the script and the manifest are snapshotted (what a
//! cluster user submits is reviewed text), and the script's decisions are run under bash
//! with a stand-in for talus, so each branch (train, resume, skip, restart) is exercised.

use std::path::{Path, PathBuf};
use std::process::Command;

use talus::study::file::load;
use talus::study::plan::{Plan, plan};
use talus::study::slurm::{SlurmOptions, check_time, script};

fn two() -> Plan {
    plan(
        load(Path::new("tests/studies/two.study")).unwrap(),
        Path::new("runs"),
        &[],
    )
    .unwrap()
}

fn options() -> SlurmOptions {
    SlurmOptions {
        partition: Some("short".into()),
        time: "00:30:00".into(),
        cpus: 1,
        exe: PathBuf::from("/opt/talus/bin/talus"),
        workdir: PathBuf::from("/home/user/talus"),
        command:
            "talus sweep tests/studies/two.study --emit slurm --partition short --time 00:30:00"
                .into(),
    }
}

#[test]
fn the_emitted_script_and_manifest() {
    let p = two();
    insta::assert_snapshot!(
        "slurm_script",
        script(&p, &options(), Path::new("runs/two/slurm/manifest.tsv"))
    );
    insta::assert_snapshot!("slurm_manifest", p.manifest());
}

#[test]
fn slurm_times_are_checked() {
    for ok in ["00:30:00", "12:00:00", "2-00:00:00", "100:00:00"] {
        assert!(check_time(ok).is_ok(), "{ok}");
    }
    for bad in ["30", "00:60:00", "1:2", "1-2-03:00:00", "aa:bb:cc", ""] {
        assert!(check_time(bad).is_err(), "{bad}");
    }
}

/// Runs task `task` of the script in `dir` with `talus` replaced by a script that records its
/// arguments and plays the part of train/eval (writing the files they would).
fn run_task(dir: &Path, p: &Plan, task: usize) -> String {
    let fake = dir.join("fake-talus");
    std::fs::write(
        &fake,
        r#"#!/bin/bash
echo "$@" >> calls.txt
case "$1" in
  train)
    if [ "$2" = "--resume" ]; then d="$3"; else d=$(echo "$@" | sed 's/.*--out \([^ ]*\).*/\1/'); fi
    mkdir -p "$d"; echo {} > "$d/settings.json"; echo {} > "$d/summary.json" ;;
  eval) sleep 0.01; echo '{"status": "failed"}' > "$2/eval.json"; exit 3 ;;
esac
"#,
    )
    .unwrap();
    Command::new("chmod")
        .args(["+x", fake.to_str().unwrap()])
        .status()
        .unwrap();
    let manifest = dir.join("manifest.tsv");
    std::fs::write(&manifest, p.manifest()).unwrap();
    let mut o = options();
    o.exe = fake;
    o.workdir = dir.to_path_buf();
    std::fs::write(dir.join("task.sh"), script(p, &o, &manifest)).unwrap();
    let _ = std::fs::remove_file(dir.join("calls.txt"));
    let out = Command::new("bash")
        .arg("task.sh")
        .current_dir(dir)
        .env("SLURM_ARRAY_TASK_ID", task.to_string())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(dir.join("calls.txt")).unwrap_or_default()
}

#[test]
fn a_task_trains_resumes_skips_or_restarts_as_its_directory_says() {
    let dir = std::env::temp_dir().join(format!("talus-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = two();
    let run_dir = dir.join(&p.runs[3].dir);

    // Fresh: train, then eval (whose exit code 3, a FAILED evaluation, is not an error).
    let calls = run_task(&dir, &p, 3);
    assert!(
        calls.starts_with(
            "train specs/savage_hutter_curved.pinn --out runs/two/coarse/seed1 --seed 1"
        ),
        "{calls}"
    );
    assert!(
        calls.contains("--set curriculum.windows=[2, 6, 14]"),
        "{calls}"
    );
    assert!(calls.ends_with("eval runs/two/coarse/seed1\n"), "{calls}");
    assert!(dir.join("runs/two/logs/coarse-seed1.log").exists());

    // Finished and evaluated: nothing runs.
    assert_eq!(run_task(&dir, &p, 3), "");

    // Interrupted after a checkpoint: resume.
    std::fs::remove_file(run_dir.join("summary.json")).unwrap();
    std::fs::remove_file(run_dir.join("eval.json")).unwrap();
    std::fs::write(run_dir.join("checkpoint.json"), "{}").unwrap();
    let calls = run_task(&dir, &p, 3);
    assert!(
        calls.starts_with("train --resume runs/two/coarse/seed1\n"),
        "{calls}"
    );

    // Killed before its first checkpoint: the opening files go, training starts afresh.
    std::fs::remove_dir_all(&run_dir).unwrap();
    std::fs::create_dir_all(&run_dir).unwrap();
    for f in ["settings.json", "spec.pinn", "plan.json"] {
        std::fs::write(run_dir.join(f), "x").unwrap();
    }
    let calls = run_task(&dir, &p, 3);
    assert!(calls.starts_with("train specs/"), "{calls}");

    // failed.json: not retried.
    std::fs::remove_file(run_dir.join("summary.json")).unwrap();
    std::fs::write(run_dir.join("failed.json"), "{\"error\": \"x\"}").unwrap();
    assert_eq!(run_task(&dir, &p, 3), "");
    let _ = std::fs::remove_dir_all(&dir);
}
