//! `talus sweep` end to end at tiny budgets: runs in parallel, skips finished runs, resumes a
//! killed sweep to the same tables, records failing variants without stopping, and tabulates
//! exactly what `talus eval` prints for each run directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant, SystemTime};

fn talus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .output()
        .expect("talus runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("talus-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A study of the reference spec on a 16×2 network with 2 % of its points; `body` adds the
/// budget, seeds and variants.
fn study(dir: &Path, body: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/savage_hutter_curved.pinn");
    let p = dir.join("tiny.study");
    let text = format!(
        "base = \"{}\"\npoints = 0.02\ncommon {{\n    network.hidden = [16; 2]\n}}\n{body}",
        base.display()
    );
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(study: &Path, runs: &Path, extra: &[&str]) -> Output {
    let (s, r) = (study.display().to_string(), runs.display().to_string());
    let mut args = vec!["sweep", &s, "--runs", &r];
    args.extend_from_slice(extra);
    talus(&args)
}

/// A one-job sweep left running, in a process group of its own if `own_group`.
fn background_sweep(study: &Path, runs: &Path, own_group: bool) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(env!("CARGO_BIN_EXE_talus"));
    c.args([
        "sweep",
        study.to_str().unwrap(),
        "--runs",
        runs.to_str().unwrap(),
    ])
    .args(["--jobs", "1"])
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null());
    if own_group {
        c.process_group(0);
    }
    c.spawn().unwrap()
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn mtime(p: &Path) -> SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

/// The runs of tables.json as (variant, seed, outcome, reason).
fn runs_of(tables: &serde_json::Value) -> Vec<(String, u64, String, String)> {
    tables["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["variant"].as_str().unwrap().to_string(),
                r["seed"].as_u64().unwrap(),
                r["outcome"].as_str().unwrap().to_string(),
                r["reason"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

const TWO_BY_TWO: &str = "seeds = 2\nbudget = 0.002\n\
    variant reference {}\nvariant no_staging \"no staging\" {\n    curriculum.windows = [14]\n}\n";

#[test]
fn two_variants_by_two_seeds_then_a_second_sweep_retrains_nothing() {
    let dir = tmp("two");
    let s = study(&dir, TWO_BY_TWO);
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "2", "--oversubscribe"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let root = runs.join("tiny");
    for f in [
        "tables.md",
        "summary.csv",
        "runs.csv",
        "tables.json",
        "track_err.png",
        "track_err.svg",
        "manifest.tsv",
    ] {
        assert!(root.join(f).exists(), "{f} missing");
    }
    let stdout = text(&out.stdout);
    assert!(stdout.contains("| no staging | 2 |"), "{stdout}");
    assert!(!stdout.contains("foreign"), "{stdout}");
    let t = json(&root.join("tables.json"));
    let first = runs_of(&t);
    assert_eq!(first.len(), 4);
    for (v, seed, outcome, reason) in &first {
        assert!(
            ["success", "missed", "collapsed"].contains(&outcome.as_str()),
            "{v} seed {seed}: {outcome} {reason}"
        );
    }
    let dirs: Vec<PathBuf> = ["reference", "no_staging"]
        .iter()
        .flat_map(|v| {
            let root = &root;
            (0..2).map(move |k| root.join(v).join(format!("seed{k}")))
        })
        .collect();
    let stamps: Vec<(SystemTime, SystemTime)> = dirs
        .iter()
        .map(|d| (mtime(&d.join("summary.json")), mtime(&d.join("eval.json"))))
        .collect();

    let again = sweep(&s, &runs, &["--jobs", "2", "--oversubscribe"]);
    assert!(again.status.success(), "{}", text(&again.stderr));
    let err = text(&again.stderr);
    assert!(
        err.contains("0 trained, 0 resumed, 0 evaluated only, 4 skipped"),
        "{err}"
    );
    for (d, (s0, e0)) in dirs.iter().zip(&stamps) {
        assert_eq!(
            mtime(&d.join("summary.json")),
            *s0,
            "{} retrained",
            d.display()
        );
        assert_eq!(
            mtime(&d.join("eval.json")),
            *e0,
            "{} re-evaluated",
            d.display()
        );
    }
    assert_eq!(runs_of(&json(&root.join("tables.json"))), first);

    // The directories do not name the budget: tables asked for at another budget must not
    // show these runs' numbers under it (a sweep skips them as foreign).
    let other = sweep(&s, &runs, &["--collect", "--budget", "0.004"]);
    // Counted apart from failures, in a column of their own.
    let table = text(&other.stdout);
    let head = table.lines().find(|l| l.starts_with("| variant | seeds |"));
    assert!(
        head.is_some_and(|h| h.contains("| failed | foreign |")),
        "{table}"
    );
    assert!(
        table.contains("| no staging | 2 | 0 | 0 | 0 | 0 | 2 |"),
        "{table}"
    );
    let t = json(&root.join("tables.json"));
    for (v, seed, outcome, reason) in runs_of(&t) {
        assert_eq!(outcome, "foreign", "{v} seed {seed}");
        assert!(
            reason.contains("made with other settings (budget 0.002, not 0.004)"),
            "{v} seed {seed}: {reason}"
        );
    }

    // Nor numbers of a spec edited since: a run's own copy of the spec is compared with the
    // base, comments and layout aside.
    let copy = root.join("reference/seed0/spec.pinn");
    let trained = std::fs::read_to_string(&copy).unwrap();
    let outcome_of = |v: &str, k: u64| {
        sweep(&s, &runs, &["--collect"]);
        let t = json(&root.join("tables.json"));
        let r = runs_of(&t).into_iter().find(|r| r.0 == v && r.1 == k);
        r.unwrap()
    };
    std::fs::write(&copy, format!("# a comment added\n{trained}")).unwrap();
    let before = first.iter().find(|r| r.0 == "reference" && r.1 == 0);
    assert_eq!(Some(&outcome_of("reference", 0)), before);
    assert!(trained.contains("weight 5:"));
    std::fs::write(&copy, trained.replacen("weight 5:", "weight 6:", 1)).unwrap();
    let (_, _, outcome, reason) = outcome_of("reference", 0);
    assert_eq!(outcome, "foreign");
    assert!(reason.contains("its spec.pinn differs from"), "{reason}");

    // A run its guard ended (`exhausted = stop`) counts as collapsed, whatever its last good
    // state scores.
    let summary = root.join("no_staging/seed1/summary.json");
    let mut js = json(&summary);
    js["stopped_by_guard"] = 123.into();
    std::fs::write(&summary, js.to_string()).unwrap();
    // (An evaluation older than its summary is stale: write it again after.)
    let eval = root.join("no_staging/seed1/eval.json");
    std::fs::write(&eval, std::fs::read(&eval).unwrap()).unwrap();
    let (_, _, outcome, reason) = outcome_of("no_staging", 1);
    assert_eq!(outcome, "collapsed");
    assert!(
        reason.contains("ended the run in the state of step 123"),
        "{reason}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The numbers of a `talus eval` table section, by metric name.
fn eval_numbers(stdout: &str, section: &str) -> Vec<(String, String)> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with(section))
        .skip(1)
        .take_while(|l| l.starts_with("  ") && l.split_whitespace().count() == 2)
        .map(|l| {
            let mut w = l.split_whitespace();
            (w.next().unwrap().into(), w.next().unwrap().into())
        })
        .collect()
}

#[test]
fn table_numbers_are_what_talus_eval_prints_for_the_same_directory() {
    let dir = tmp("eval");
    let s = study(
        &dir,
        "seeds = [5]\nbudget = 0.002\nmetrics = [track_err, rmse_front, rmse_rear, max_err, mass_err, ref_track_err]\nvariant reference {}\n",
    );
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(runs.join("tiny/tables.md")).unwrap();
    let row = md
        .lines()
        .find(|l| l.starts_with("| `reference` | 5 |"))
        .expect("run row")
        .to_string();
    let cells: Vec<&str> = row.split(" | ").map(str::trim).collect();

    let run_dir = runs.join("tiny/reference/seed5");
    let e = talus(&["eval", run_dir.to_str().unwrap()]);
    let printed = text(&e.stdout);
    assert!(e.status.code() == Some(0) || e.status.code() == Some(3));
    let edges = eval_numbers(&printed, "edges vs observations");
    let mass = eval_numbers(&printed, "mass conservation");
    let reference = eval_numbers(&printed, "comparison with reference");
    let get = |v: &[(String, String)], k: &str| {
        v.iter()
            .find(|(n, _)| n == k)
            .map(|(_, x)| x.clone())
            .unwrap_or_else(|| panic!("{k} not printed:\n{printed}"))
    };
    // Columns: variant, seed, outcome, then the six metrics in the study's order.
    assert_eq!(cells[3], get(&edges, "track_err"), "{row}");
    assert_eq!(cells[4], get(&edges, "rmse_front"), "{row}");
    assert_eq!(cells[5], get(&edges, "rmse_rear"), "{row}");
    assert_eq!(cells[6], get(&edges, "max_abs_edge_err"), "{row}");
    assert_eq!(cells[7], get(&mass, "mass_err_max_pct"), "{row}");
    assert_eq!(cells[8], get(&reference, "track_err"), "{row}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn failing_variants_are_recorded_with_their_reason_and_the_others_complete() {
    let dir = tmp("fail");
    let s = study(
        &dir,
        "seeds = 1\nbudget = 0.002\nvariant reference {}\n\
         variant typo \"bad override name\" {\n    pde.wieght = 1\n}\n\
         variant blowup \"non-finite loss\" {\n    pde.weight = 1e39\n}\n",
    );
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "2", "--oversubscribe"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("variant `typo` does not load"), "{err}");
    assert!(err.contains("# --set pde.wieght = 1"), "{err}");
    let runs = runs_of(&json(&runs.join("tiny/tables.json")));
    let find = |v: &str| runs.iter().find(|r| r.0 == v).unwrap().clone();
    let ok = find("reference");
    assert!(
        ["success", "missed", "collapsed"].contains(&ok.2.as_str()),
        "{ok:?}"
    );
    let typo = find("typo");
    assert_eq!(typo.2, "failed");
    assert!(
        typo.3
            .starts_with("bad override: loss term `pde` has no setting `wieght`"),
        "{typo:?}"
    );
    let blowup = find("blowup");
    assert_eq!(blowup.2, "failed");
    assert!(blowup.3.contains("became non-finite"), "{blowup:?}");
    let md = text(&out.stdout);
    assert!(
        md.contains("| bad override name | 1 | 0 | 0 | 0 | 1 |"),
        "{md}"
    );
    assert!(
        md.contains("| non-finite loss | 1 | 0 | 0 | 0 | 1 |"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn unfinished(root: &Path) -> bool {
    ["seed0", "seed1"].iter().any(|s| {
        let d = root.join("reference").join(s);
        d.join("checkpoint.json").exists() && !d.join("summary.json").exists()
    })
}

#[test]
fn a_killed_sweep_resumes_to_the_tables_of_an_uninterrupted_one() {
    let dir = tmp("kill");
    // Long enough (about 1,200 steps a run) to be killed mid-run; checkpoints every 50 steps.
    // No wall time in the tables: it is the one number a resumed run may differ in.
    let s = study(
        &dir,
        "seeds = 2\nbudget = 0.02\ncheckpoint_every = 50\n\
         metrics = [track_err, mass_err, ref_track_err]\nvariant reference {}\n",
    );
    let whole = dir.join("whole");
    let out = sweep(&s, &whole, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));

    let cut = dir.join("cut");
    // Its own process group, so the kill takes the sweep and its training processes at once,
    // as Ctrl-C or a cluster's job kill does.
    let mut child = background_sweep(&s, &cut, true);
    let root = cut.join("tiny");
    let t0 = Instant::now();
    while !unfinished(&root) {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pgid = format!("-{}", child.id());
    let k = Command::new("kill")
        .args(["-KILL", "--", &pgid])
        .status()
        .unwrap();
    assert!(k.success());
    let _ = child.wait();
    assert!(unfinished(&root), "the kill left no unfinished run");

    let again = sweep(&s, &cut, &["--jobs", "1"]);
    assert!(again.status.success(), "{}", text(&again.stderr));
    let err = text(&again.stderr);
    assert!(
        err.contains(": resume"),
        "the rerun resumed nothing:\n{err}"
    );
    let a = std::fs::read_to_string(whole.join("tiny/tables.md")).unwrap();
    let b = std::fs::read_to_string(root.join("tables.md")).unwrap();
    assert_eq!(a, b);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_command_lines_are_refused_before_anything_runs() {
    let dir = tmp("flags");
    let s = study(&dir, TWO_BY_TWO);
    let runs = dir.join("runs");
    let cores = std::thread::available_parallelism().unwrap().get();
    let too_many = (cores + 1).to_string();
    let out = sweep(&s, &runs, &["--jobs", &too_many, "--threads", "1"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("exceed this machine's"),
        "{}",
        text(&out.stderr)
    );
    let out = sweep(&s, &runs, &["--only", "nope"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("no variant `nope`"));
    let out = sweep(&s, &runs, &["--budget", "0"]);
    assert_eq!(out.status.code(), Some(1));
    let out = sweep(&s, &runs, &["--emit", "slurm", "--time", "90 minutes"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("--time must be HH:MM:SS"));
    assert!(!runs.exists(), "a refused sweep wrote {}", runs.display());

    std::fs::write(dir.join("broken.study"), "base = \"x.pinn\"\nvariant {}\n").unwrap();
    let out = talus(&["sweep", dir.join("broken.study").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("broken.study:2:9"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_dry_run_lists_every_run_and_writes_nothing() {
    let dir = tmp("dry");
    let s = study(&dir, TWO_BY_TWO);
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--dry-run", "--seeds", "3"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("6 run(s):"), "{o}");
    assert!(o.contains("no_staging seed 2: train"), "{o}");
    assert!(o.contains("--set 'curriculum.windows=[14]'"), "{o}");
    assert!(!runs.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Processes whose command line mentions `needle`.
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut out = vec![];
    for e in std::fs::read_dir("/proc").unwrap().filter_map(Result::ok) {
        if let Ok(c) = std::fs::read(e.path().join("cmdline")) {
            let c = String::from_utf8_lossy(&c).replace('\0', " ");
            if c.contains(needle) {
                out.push(c);
            }
        }
    }
    out
}

#[test]
fn training_processes_die_with_a_killed_sweep() {
    let dir = tmp("orphans");
    let s = study(
        &dir,
        "seeds = 1\nbudget = 0.05\ncheckpoint_every = 50\nvariant reference {}\n",
    );
    let runs = dir.join("runs");
    let mut child = background_sweep(&s, &runs, false);
    let run = runs.join("tiny/reference/seed0");
    let t0 = Instant::now();
    while !run.join("checkpoint.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Only the sweep is killed, as `kill PID` would; its training must not live on. (Two
    // things see to it: the kernel's parent-death signal, and, at the training's next
    // progress line, a broken pipe to the sweep. A short run here does not tell them apart.)
    child.kill().unwrap();
    let _ = child.wait();
    let needle = run.display().to_string();
    let t0 = Instant::now();
    while !processes_mentioning(&needle).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "left running: {:?}",
            processes_mentioning(&needle)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!run.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// (train_seconds, track_err, mass_err) of every row of a run's scores.csv.
fn score_rows(run: &Path) -> Vec<(f64, f64, f64)> {
    let text = std::fs::read_to_string(run.join("scores.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (s, t, m) = (col("train_seconds"), col("track_err"), col("mass_err"));
    lines
        .map(|l| {
            let f: Vec<f64> = l
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect();
            (f[s], f[t], f[m])
        })
        .collect()
}

#[test]
fn time_to_success_is_the_first_scored_row_that_meets_the_criterion() {
    let dir = tmp("tta");
    // A bound between the run's first and last scores, so the first row meeting it is
    // neither the first nor (necessarily) the last; chosen from a first sweep's rows.
    let body = |bound: &str| {
        format!(
            "seeds = [2]\nbudget = 0.004\nscore_every = 20\nsuccess = status ok and track_err <= {bound} and mass_err <= 1000\nmetrics = [track_err, time_to_success]\nvariant reference {{}}\n"
        )
    };
    let runs = dir.join("runs");
    let s = study(&dir, &body("1000"));
    let out = sweep(&s, &runs, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let run = runs.join("tiny/reference/seed2");
    let rows = score_rows(&run);
    assert!(rows.len() >= 3, "{rows:?}");
    let tables = json(&runs.join("tiny/tables.json"));
    let value = |t: &serde_json::Value| t["runs"][0]["values"]["time_to_success"].as_f64();
    // The criterion judged here on each row, independently of the sweep's code.
    let first = |bound: f64| {
        rows.iter()
            .find(|r| r.1 <= bound && r.2 <= 1000.0)
            .map(|r| r.0)
    };
    assert_eq!(value(&tables), first(1000.0), "{rows:?}");
    assert!(value(&tables).is_some());
    assert!(runs.join("tiny/tta_track_err.png").exists());

    // The median track_err as the bound: the answer is the first row at or below it.
    let mut errs: Vec<f64> = rows.iter().map(|r| r.1).filter(|v| v.is_finite()).collect();
    errs.sort_by(f64::total_cmp);
    let bound = errs[errs.len() / 2];
    std::fs::write(
        &s,
        std::fs::read_to_string(&s)
            .unwrap()
            .replace("track_err <= 1000", &format!("track_err <= {bound:e}")),
    )
    .unwrap();
    let out = sweep(&s, &runs, &["--collect"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let tables = json(&runs.join("tiny/tables.json"));
    let met = |r: &(f64, f64, f64)| r.1 <= bound && r.2 <= 1000.0;
    let expected = rows.last().filter(|r| met(r)).and_then(|_| first(bound));
    assert_eq!(value(&tables), expected, "bound {bound}: {rows:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A param is a metric: `param_kappa` of each run is its `eval.json` value, and the table's
/// median and spread are over the seeds.
#[test]
fn a_param_is_tabulated_with_its_spread_over_seeds() {
    let dir = tmp("param");
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/examples/heat_inverse.pinn");
    let s = dir.join("kappa.study");
    std::fs::write(
        &s,
        format!(
            "base = \"{}\"\nseeds = [0, 1, 2]\nbudget = 0.05\nmetrics = [param_kappa, wall]\n\
             variant reference {{}}\nvariant slow \"half the param's rate\" {{\n    fit.param_lr = 1.5e-3\n}}\n",
            base.display()
        ),
    )
    .unwrap();
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let tables = json(&runs.join("kappa/tables.json"));
    for variant in ["reference", "slow"] {
        let mut learned = vec![];
        for seed in 0..3 {
            let eval = json(&runs.join(format!("kappa/{variant}/seed{seed}/eval.json")));
            let kappa = eval["params"]["kappa"].as_f64().unwrap();
            // Moved from its start of 0.3, inside its bounds.
            assert!(kappa < 0.3 && kappa > 0.01, "{variant} {seed}: {kappa}");
            learned.push(kappa);
            let run = (tables["runs"].as_array().unwrap().iter())
                .find(|r| r["variant"] == variant && r["seed"] == seed)
                .unwrap();
            assert_eq!(run["values"]["param_kappa"].as_f64(), Some(kappa));
        }
        learned.sort_by(f64::total_cmp);
        let row = (tables["tables"][0]["rows"].as_array().unwrap().iter())
            .find(|r| r["variant"] == variant)
            .unwrap();
        let stats = &row["stats"]["param_kappa"];
        assert_eq!(stats["median"].as_f64(), Some(learned[1]), "{stats}");
        assert_eq!(stats["min"].as_f64(), Some(learned[0]), "{stats}");
        assert_eq!(stats["max"].as_f64(), Some(learned[2]), "{stats}");
    }
    // The figure is of the first metric that is not a param.
    assert!(runs.join("kappa/wall.png").exists());
    assert!(!runs.join("kappa/param_kappa.png").exists());
    let md = std::fs::read_to_string(runs.join("kappa/tables.md")).unwrap();
    assert!(md.contains("| kappa |"), "{md}");
    let csv = std::fs::read_to_string(runs.join("kappa/runs.csv")).unwrap();
    assert!(
        csv.lines().next().unwrap().contains(",param_kappa,"),
        "{csv}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A variant may override a function with its parameters (`h0(x) = ...`), and a run whose
/// evaluation is suspect (here a pile over the whole chute: the front at the domain's end)
/// is counted as missed, with the suspicion as its reason.
#[test]
fn a_function_override_and_a_suspect_run_are_tabulated() {
    let dir = tmp("suspect");
    let s = study(
        &dir,
        "seeds = [0]\nbudget = 0.01\nvariant fill \"a pile everywhere\" {\n    h0(x) = 0.5 + 0 * x\n}\n",
    );
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let tables = json(&runs.join("tiny/tables.json"));
    let r = &runs_of(&tables)[0];
    assert_eq!((r.0.as_str(), r.2.as_str()), ("fill", "missed"), "{r:?}");
    assert!(
        r.3.starts_with("suspect: the front is at the domain's end"),
        "{r:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A study of a spec scored by a truth (no edges) that writes no `success` and no `metrics`
/// gets both from the spec's evaluate block: the truth's worst rel L2 (it was "missed:
/// track_err not measured" for every run), tabulated with the truth's numbers as `talus
/// eval` wrote them.
#[test]
fn a_truth_spec_is_judged_and_tabulated_by_its_truth() {
    let dir = tmp("truth");
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/examples/heat.pinn");
    let s = dir.join("heat.study");
    let body = format!(
        "base = \"{}\"\nseeds = [0]\nbudget = 0.05\nvariant plain \"as written\" {{}}\n",
        base.display()
    );
    std::fs::write(&s, body).unwrap();
    let runs = dir.join("runs");
    let out = sweep(&s, &runs, &["--jobs", "1"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let tables = json(&runs.join("heat/tables.json"));
    assert_eq!(
        tables["success"], "status ok and worst_rel_l2 <= 0.1",
        "{tables}"
    );
    let metrics: Vec<&str> = (tables["metrics"].as_array().unwrap().iter())
        .map(|m| m.as_str().unwrap())
        .collect();
    assert_eq!(metrics, ["worst_rel_l2", "worst_max_abs_err", "wall"]);
    let eval = json(&runs.join("heat/plain/seed0/eval.json"));
    let run = &tables["runs"][0];
    for (metric, path) in [
        ("worst_rel_l2", "/truth/summary/worst_rel_l2"),
        ("worst_max_abs_err", "/truth/summary/worst_max_abs_err"),
    ] {
        let want = eval.pointer(path).and_then(|v| v.as_f64()).unwrap();
        assert_eq!(
            run["values"][metric].as_f64(),
            Some(want),
            "{metric}: {run}"
        );
    }
    let rel = run["values"]["worst_rel_l2"].as_f64().unwrap();
    let judged = if rel <= 0.1 { "success" } else { "missed" };
    assert_eq!(run["outcome"], judged, "{run}");
    assert!(
        !text(&out.stdout).contains("not measured"),
        "{}",
        text(&out.stdout)
    );
    // The per-field metric is the field's worst time.
    let rows = eval.pointer("/truth/rows").unwrap().as_array().unwrap();
    let worst_u = (rows.iter())
        .filter_map(|r| r["rel_l2"].as_f64())
        .fold(0.0, f64::max);
    assert_eq!(run["values"]["rel_l2_u"].as_f64(), Some(worst_u), "{run}");
    let _ = std::fs::remove_dir_all(&dir);
}
