//! A study expanded into runs: each variant checked against the base spec, identical
//! variants folded onto one run directory, and each run's exact `talus train` and
//! `talus eval` command lines.
//!
//! A run is `runs/<study>/<variant>/seed<k>/`, where `<variant>` is the first variant in the
//! file with that spec (after overrides); later identical variants read the same directory.
//! Which variant owns a directory never depends on `--only`, so directories stay put.

use super::error::SweepError;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use super::file::Study;
use crate::load::identity;
use crate::train::record::run_dir::{RunDir, RunState};

/// What became of one variant of the study.
#[derive(Clone, Debug, PartialEq)]
pub enum VariantPlan {
    /// Its runs live in the directories of variant `owner` (itself, or an identical one).
    Runs {
        /// Index of the variant whose directories hold the runs.
        owner: usize,
    },
    /// The spec does not load with its overrides; nothing is run.
    Invalid {
        /// The first diagnostic, in words.
        reason: String,
        /// Every diagnostic, rendered against the spec and its overrides.
        rendered: String,
    },
}

/// One training run: a variant (the owner of its directory) and a seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Index of the owning variant.
    pub variant: usize,
    /// Seed.
    pub seed: u64,
    /// Run directory.
    pub dir: PathBuf,
}

/// A study ready to run or collect.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The study (after command-line settings).
    pub study: Study,
    /// `runs/<study>/`.
    pub root: PathBuf,
    /// Per study variant.
    pub variants: Vec<VariantPlan>,
    /// Which variants were asked for (`--only`; all by default).
    pub selected: Vec<bool>,
    /// The runs to make, owners in file order, seeds in study order.
    pub runs: Vec<Run>,
    /// Per variant, its spec after overrides with positions erased (None if invalid): what
    /// a run directory's own copy of the spec must match.
    identities: Vec<Option<String>>,
}

/// Builds the plan of `study` with its runs under `runs_dir/<study name>/`.
pub fn plan(study: Study, runs_dir: &Path, only: &[String]) -> Result<Plan, SweepError> {
    for name in only {
        if !study.variants.iter().any(|v| &v.name == name) {
            let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
            return Err(SweepError::NoVariant {
                name: name.clone(),
                known: names.join(", "),
            });
        }
    }
    let base_dir = match study.base.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut study = study;
    if !(study.success_given && study.metrics_given)
        && let Ok((base, _, _)) = crate::load::load_with_base(&study.base, &base_dir, &[])
    {
        study.follow_evaluation(&base.evaluation);
    }
    let mut identities: Vec<Option<String>> = vec![];
    let mut variants = vec![];
    for v in &study.variants {
        match identity(&study.base, &base_dir, &v.overrides) {
            Ok(id) => {
                let owner = identities
                    .iter()
                    .position(|x| x.as_deref() == Some(id.as_str()))
                    .unwrap_or(identities.len());
                variants.push(VariantPlan::Runs { owner });
                identities.push(Some(id));
            }
            Err(e) => {
                let rendered = e.render();
                variants.push(VariantPlan::Invalid {
                    reason: first_diagnostic(&rendered),
                    rendered,
                });
                identities.push(None);
            }
        }
    }
    let selected: Vec<bool> = study
        .variants
        .iter()
        .map(|v| only.is_empty() || only.contains(&v.name))
        .collect();
    let root = runs_dir.join(&study.name);
    let mut owners: Vec<usize> = variants
        .iter()
        .zip(&selected)
        .filter_map(|(p, &sel)| match p {
            VariantPlan::Runs { owner } if sel => Some(*owner),
            _ => None,
        })
        .collect();
    owners.sort_unstable();
    owners.dedup();
    let runs = owners
        .into_iter()
        .flat_map(|o| {
            let dir = root.join(&study.variants[o].name);
            study.seeds.iter().map(move |&seed| Run {
                variant: o,
                seed,
                dir: dir.join(format!("seed{seed}")),
            })
        })
        .collect();
    Ok(Plan {
        study,
        root,
        variants,
        selected,
        runs,
        identities,
    })
}

/// "error: unknown setting `x`" plus its help lines, from a rendered diagnostic.
fn first_diagnostic(rendered: &str) -> String {
    let mut lines = rendered.lines();
    let mut out = lines
        .next()
        .unwrap_or("invalid")
        .trim_start_matches("error: ")
        .to_string();
    for l in lines.take_while(|l| !l.starts_with("error")) {
        if let Some((_, help)) = l.split_once("= help: ") {
            out.push_str(&format!(" ({help})"));
        }
    }
    out
}

impl Plan {
    /// The run directory holding `variant`'s runs, if it has any.
    pub fn owner(&self, variant: usize) -> Option<usize> {
        match self.variants[variant] {
            VariantPlan::Runs { owner } => Some(owner),
            VariantPlan::Invalid { .. } => None,
        }
    }

    /// The log of a run's processes (train and eval output, appended).
    pub fn log_path(&self, run: &Run) -> PathBuf {
        self.root.join("logs").join(format!(
            "{}-seed{}.log",
            self.study.variants[run.variant].name, run.seed
        ))
    }

    /// The state of a run's directory, as [`state`] reads it, except that a run made with
    /// other settings than this plan's (another `--budget`, `--points`, seed, overrides or
    /// an edited spec: the directory's name does not say) is foreign: its numbers would be tabulated under
    /// the wrong settings, and resuming it would mix two runs.
    pub fn run_state(&self, run: &Run) -> RunState {
        let st = RunDir::existing(&run.dir).state();
        if matches!(st, RunState::Missing | RunState::Foreign(_)) {
            return st;
        }
        match self.settings_mismatch(run) {
            Some(why) => RunState::Foreign(format!(
                "{} was made with other settings ({why}): remove it or use another --runs directory",
                run.dir.display()
            )),
            None => st,
        }
    }

    fn settings_mismatch(&self, run: &Run) -> Option<String> {
        let path = RunDir::existing(&run.dir).settings();
        let text = std::fs::read_to_string(&path).ok()?;
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            return Some("settings.json is unreadable".into());
        };
        let s = &self.study;
        let mut diffs = vec![];
        let num = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
        for (key, want) in [
            ("budget", s.budget),
            ("points", s.points),
            ("seed", run.seed as f64),
        ] {
            // serde_json's float parser may differ from Rust's by an ulp on long decimals.
            let same = num(key).is_some_and(|had| (had - want).abs() <= 1e-12 * want.abs());
            if !same {
                let had = num(key).map_or("none".into(), |x| x.to_string());
                diffs.push(format!("{key} {had}, not {want}"));
            }
        }
        let had: Vec<(String, String)> = (v.get("overrides").and_then(serde_json::Value::as_array))
            .map(|a| {
                a.iter()
                    .filter_map(|p| Some((p.get(0)?.as_str()?.into(), p.get(1)?.as_str()?.into())))
                    .collect()
            })
            .unwrap_or_default();
        let want: Vec<(String, String)> = (s.variants[run.variant].overrides.iter())
            .map(|o| (o.key.clone(), o.value.clone()))
            .collect();
        if had != want {
            diffs.push("other --set overrides".into());
        } else if let Some(why) = self.spec_mismatch(run, &v) {
            diffs.push(why);
        }
        (!diffs.is_empty()).then(|| diffs.join(", "))
    }

    /// Whether the run's own copy of the spec (`spec.pinn`, as it was trained) differs from
    /// the study's base spec in anything but layout and comments: a spec edited since the run
    /// was made would tabulate the old model's numbers under the new one.
    fn spec_mismatch(&self, run: &Run, settings: &serde_json::Value) -> Option<String> {
        let want = self.identities[run.variant].as_deref()?;
        let copy = RunDir::existing(&run.dir).spec();
        if !copy.exists() {
            return None;
        }
        // Relative data paths of the copy resolve against the spec's own folder, as in training.
        let base = (settings.get("spec_dir").and_then(serde_json::Value::as_str))
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                self.study
                    .base
                    .parent()
                    .unwrap_or(Path::new("."))
                    .to_path_buf()
            });
        match identity(&copy, &base, &self.study.variants[run.variant].overrides) {
            Ok(had) if had == want => None,
            Ok(_) => Some(format!(
                "its spec.pinn differs from {}",
                self.study.base.display()
            )),
            Err(_) => Some("its spec.pinn does not load".into()),
        }
    }

    /// `talus train ...` arguments (after the program name) of a fresh run.
    pub fn train_args(&self, run: &Run) -> Vec<String> {
        let s = &self.study;
        let mut a = vec![
            "train".to_string(),
            s.base.display().to_string(),
            "--out".into(),
            run.dir.display().to_string(),
            "--seed".into(),
            run.seed.to_string(),
            "--threads".into(),
            s.threads.to_string(),
            "--budget".into(),
            s.budget.to_string(),
            "--points".into(),
            s.points.to_string(),
        ];
        if let Some(c) = s.checkpoint_every {
            a.extend(["--checkpoint-every".into(), c.to_string()]);
        }
        if s.keep_checkpoints {
            a.push("--keep-checkpoints".into());
        }
        if let Some(n) = s.score_every {
            a.extend(["--score-every".into(), n.to_string()]);
        }
        for o in &s.variants[run.variant].overrides {
            a.push("--set".into());
            a.push(format!("{}={}", o.key, o.value));
        }
        a
    }

    /// `talus train --resume DIR` (the run's settings are in its directory).
    pub fn resume_args(&self, run: &Run) -> Vec<String> {
        vec![
            "train".into(),
            "--resume".into(),
            run.dir.display().to_string(),
        ]
    }

    /// The manifest: a header, then per run `task, variant, seed, dir, train, resume, eval`,
    /// tab-separated.
    pub fn manifest(&self) -> String {
        let mut o = String::from("task\tvariant\tseed\tdir\ttrain\tresume\teval\n");
        for (i, run) in self.runs.iter().enumerate() {
            let _ = writeln!(
                o,
                "{i}\t{}\t{}\t{}\t{}\t{}\t{}",
                self.study.variants[run.variant].name,
                run.seed,
                run.dir.display(),
                shell_line("talus", &self.train_args(run)),
                shell_line("talus", &self.resume_args(run)),
                shell_line("talus", &self.eval_args(run)),
            );
        }
        o
    }

    /// `talus eval DIR`.
    pub fn eval_args(&self, run: &Run) -> Vec<String> {
        vec!["eval".into(), run.dir.display().to_string()]
    }

    /// What `talus sweep --dry-run` prints: the variants (which read another's runs, which do
    /// not load), each run, what it needs next, and its command lines.
    pub fn describe(&self) -> String {
        use super::action::{Action, action};
        let mut o = String::new();
        let s = &self.study;
        let _ = writeln!(
            o,
            "study `{}`: base {}, {} variant(s), seeds {:?}, budget {}, points {}, {} thread(s) per run",
            s.name,
            s.base.display(),
            s.variants.len(),
            s.seeds,
            s.budget,
            s.points,
            s.threads
        );
        for (i, v) in self.variants.iter().enumerate() {
            if !self.selected[i] {
                continue;
            }
            let name = &s.variants[i].name;
            match v {
                VariantPlan::Runs { owner } if *owner != i => {
                    let _ = writeln!(
                        o,
                        "variant {name}: the same spec as `{}`; reads its runs",
                        s.variants[*owner].name
                    );
                }
                VariantPlan::Runs { .. } => {
                    let _ = writeln!(o, "variant {name}:");
                }
                VariantPlan::Invalid { reason, .. } => {
                    let _ = writeln!(o, "variant {name}: FAILED: {reason}");
                }
            }
        }
        let _ = writeln!(o, "{} run(s):", self.runs.len());
        for run in &self.runs {
            let st = self.run_state(run);
            let (what, args) = match action(&st) {
                Action::Train => ("train", vec![self.train_args(run), self.eval_args(run)]),
                Action::Resume => ("resume", vec![self.resume_args(run), self.eval_args(run)]),
                Action::Evaluate => ("evaluate", vec![self.eval_args(run)]),
                Action::Skip => ("skip (finished)", vec![]),
            };
            let _ = writeln!(
                o,
                "  {} seed {}: {what}",
                s.variants[run.variant].name, run.seed
            );
            for a in args {
                let _ = writeln!(o, "    {}", shell_line("talus", &a));
            }
        }
        o
    }
}

/// One shell word: quoted unless it is plainly safe.
pub fn shell_word(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_./=:,+-@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A command line as a shell would take it, with `program` first.
pub fn shell_line(program: &str, args: &[String]) -> String {
    std::iter::once(program.to_string())
        .chain(args.iter().map(|a| shell_word(a)))
        .collect::<Vec<_>>()
        .join(" ")
}
