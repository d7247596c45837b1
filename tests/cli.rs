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
