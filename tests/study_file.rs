//! Study files: what a valid file means, and every mistake reported with file:line:col and a
//! caret, like a spec's diagnostics (snapshotted, so the wording is reviewed).

use std::path::{Path, PathBuf};

use talus::lang::diag::{Source, render_all};
use talus::study::file::{Study, StudyError, load};
use talus::study::metric::Metric;
use talus::study::plan::{VariantPlan, plan};

/// Writes `text` as `<name>.study` in a fresh temp directory: base paths in the texts are
/// absolute.
fn write(name: &str, text: &str) -> PathBuf {
    // Tests run in parallel: each file gets a directory of its own.
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("talus-study-file-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.study"));
    std::fs::write(&p, text).unwrap();
    p
}

fn base() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("specs/savage_hutter_curved.pinn")
        .display()
        .to_string()
}

fn ok(text: &str) -> Study {
    match load(&write("ok", text)) {
        Ok(s) => s,
        Err(e) => panic!("{}", e.render()),
    }
}

/// The diagnostics of an invalid file, rendered as if the file were `bad.study` (the temp
/// path would change the snapshot from run to run).
fn errors(text: &str) -> String {
    match load(&write("bad", text)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(StudyError::Io(m)) => panic!("io: {m}"),
        Err(StudyError::Invalid(src, diags)) => {
            render_all(&diags, &Source::new("bad.study", src.text.clone()))
        }
    }
}

#[test]
fn a_full_file_means_what_it_says() {
    let s = ok(&format!(
        r#"# comment
base = "{}"
seeds = [3, 1, 7]   # a list
budget = 0.05
points = 0.25
threads = 2
checkpoint_every = 100
success = status ok and track_err < 0.5 and mass_err <= 2
metrics = [rmse_front, wall]
common {{
    network.hidden = [16; 2]
}}
variant a "first" {{
    pde.weight = 1   # trailing comment
    data.t = [0.9, 3.4]
}}
variant b {{}}
table t "The table": b, a
"#,
        base()
    ));
    assert_eq!(s.name, "ok");
    assert_eq!(s.seeds, vec![3, 1, 7]);
    assert_eq!((s.budget, s.points, s.threads), (0.05, 0.25, 2));
    assert_eq!(s.checkpoint_every, Some(100));
    assert_eq!(
        s.success.to_string(),
        "status ok and track_err < 0.5 and mass_err <= 2"
    );
    assert!(s.success.bounds[0].holds(0.49) && !s.success.bounds[0].holds(0.5));
    assert_eq!(s.metrics, vec![Metric::RmseFront, Metric::Wall]);
    let a = &s.variants[0];
    assert_eq!(a.label, "first");
    let sets: Vec<String> = a
        .overrides
        .iter()
        .map(|o| format!("{}={}", o.key, o.value))
        .collect();
    assert_eq!(
        sets,
        [
            "network.hidden=[16; 2]",
            "pde.weight=1",
            "data.t=[0.9, 3.4]"
        ]
    );
    assert_eq!(s.variants[1].label, "b");
    assert_eq!(s.tables.len(), 1);
    assert_eq!(s.tables[0].variants, vec![1, 0]);
}

#[test]
fn defaults_are_the_issues_criterion_and_one_table_of_every_variant() {
    let s = ok(&format!(
        "base = \"{}\"\nvariant x {{}}\nvariant y {{}}\n",
        base()
    ));
    assert_eq!(s.seeds, vec![0, 1, 2]);
    assert_eq!(
        s.success.to_string(),
        "status ok and track_err <= 1 and mass_err <= 5"
    );
    assert_eq!((s.budget, s.points, s.threads), (1.0, 1.0, 1));
    assert_eq!(s.tables[0].variants, vec![0, 1]);
}

#[test]
fn a_relative_base_is_read_from_the_studys_directory() {
    let s = load(Path::new("studies/paper.study")).unwrap();
    assert_eq!(s.base, Path::new("specs/savage_hutter_curved.pinn"));
    assert_eq!(s.name, "paper");
    assert_eq!(s.tables.len(), 4);
}

#[test]
fn identical_variants_run_once_whatever_the_spelling_or_order() {
    let s = ok(&format!(
        r#"base = "{}"
seeds = 2
variant reference {{}}
variant restated {{
    pde.weight = 1   +  9 * t / T
}}
variant both_a {{
    pde.weight = 1
    ic.weight = 1
}}
variant both_b {{
    ic.weight = 1
    pde.weight = 2
    pde.weight = 1
}}
variant other {{
    ic.weight = 2
}}
"#,
        base()
    ));
    let p = plan(s, Path::new("/tmp/unused"), &[]).unwrap();
    let owners: Vec<Option<usize>> = (0..5).map(|i| p.owner(i)).collect();
    assert_eq!(owners, [Some(0), Some(0), Some(2), Some(2), Some(4)]);
    assert_eq!(p.runs.len(), 3 * 2);
    assert!(p.runs.iter().all(|r| [0, 2, 4].contains(&r.variant)));
}

#[test]
fn a_variant_that_does_not_load_is_planned_as_failed_not_fatal() {
    let s = ok(&format!(
        "base = \"{}\"\nvariant good {{}}\nvariant typo {{\n    pde.wieght = 1\n}}\n",
        base()
    ));
    let p = plan(s, Path::new("/tmp/unused"), &[]).unwrap();
    match &p.variants[1] {
        VariantPlan::Invalid { reason, rendered } => {
            assert!(reason.contains("has no setting `wieght`"), "{reason}");
            assert!(rendered.contains("# --set pde.wieght = 1"), "{rendered}");
        }
        v => panic!("{v:?}"),
    }
    assert_eq!(p.runs.len(), 3);
}

#[test]
fn only_selects_variants_but_directories_keep_their_owner() {
    let s = ok(&format!(
        "base = \"{}\"\nvariant reference {{}}\nvariant same {{\n    ic.weight = max(0.2, 1 - 0.7 * window / T)\n}}\n",
        base()
    ));
    let p = plan(s.clone(), Path::new("/r"), &["same".into()]).unwrap();
    assert!(p.runs.iter().all(|r| r.dir.starts_with("/r/ok/reference")));
    let e = plan(s, Path::new("/r"), &["nope".into()]).unwrap_err();
    assert!(e.to_string().contains("no variant `nope`"), "{e}");
}

#[test]
fn syntax_errors_say_what_was_expected_where() {
    insta::assert_snapshot!(
        "syntax_missing_brace",
        errors("base = \"x\"\nvariant a {\n    pde.weight = 1\n")
    );
    insta::assert_snapshot!(
        "syntax_bad_line",
        errors("base = \"x\"\nvariant a {}\nseeds 4\n")
    );
    insta::assert_snapshot!(
        "syntax_table_without_colon",
        errors("base = \"x\"\nvariant a {}\ntable t a\n")
    );
}

#[test]
fn meaning_errors_point_at_the_setting() {
    let b = base();
    insta::assert_snapshot!(
        "unknown_setting_and_metric",
        errors(&format!(
            "base = \"{b}\"\nseed = 4\nmetrics = [track_er]\nvariant a {{}}\n"
        ))
    );
    insta::assert_snapshot!(
        "bad_numbers",
        errors(&format!(
            "base = \"{b}\"\nseeds = 0\nbudget = -1\nthreads = 1.5\nvariant a {{}}\n"
        ))
    );
    insta::assert_snapshot!(
        "duplicates_and_undefined",
        errors(&format!(
            "base = \"{b}\"\nseeds = [1, 1]\nvariant a {{}}\nvariant a {{}}\ntable t: a, b\n"
        ))
    );
    insta::assert_snapshot!(
        "missing_base_and_variants",
        errors("base = \"no/such.pinn\"\n")
    );
    insta::assert_snapshot!(
        "bad_success",
        errors(&format!(
            "base = \"{b}\"\nsuccess = track_err <= 1 and speed > 2\nvariant a {{}}\n"
        ))
    );
}

#[test]
fn too_many_seeds_are_refused_before_anything_is_queued() {
    let e = errors(&format!(
        "base = \"{}\"\nseeds = 1e6\nvariant a {{}}\n",
        base()
    ));
    assert!(
        e.contains("seeds must be a whole number from 1 to 10000"),
        "{e}"
    );
}
