//! `talus eval` calls a run suspect when its scores are measured but probably describe no
//! fit: here an initial pile that covers the whole chute, so the front sits at the domain's
//! end at every time. Its status says so (exit 0: a result), and a sweep counts it as missed.

mod common;

#[test]
fn a_front_at_the_domains_end_makes_the_run_suspect() {
    let dir = common::train(
        "specs/savage_hutter_curved.pinn",
        "suspect",
        0,
        &[
            "--budget",
            "0.01",
            "--points",
            "0.02",
            "--set",
            "h0(x)=0.5 + 0 * x",
            "--set",
            "network.hidden=[8; 2]",
        ],
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_talus"))
        .arg("eval")
        .arg(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("status: SUSPECT\n"), "{text}");
    assert!(
        text.contains("  suspect: the front is at the domain's end (x = 22.00) at t = 0.000,"),
        "{text}"
    );
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval["status"], "suspect");
    assert!(
        eval["suspicions"][0]
            .as_str()
            .unwrap()
            .starts_with("the front is at")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
