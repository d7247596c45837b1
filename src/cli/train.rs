//! `talus train`: the run's settings from the flags (or, with `--resume`, from its
//! directory), the spec loaded, the optional scorer, the trainer called, its summary printed.

use std::path::PathBuf;

use super::args::TrainArgs;
use super::error::{CliError, exit_code};
use super::{init_threads, parse_sets, refused, spec_dir, warned};
use crate::train::record::resume::ResumeFlags;
use crate::train::record::run_dir::RunDir;
use crate::train::run::{Precision, Settings, TrainOptions, train_scored};
use crate::train::summary::Summary;

/// Runs `talus train`; a run stopped by Ctrl-C or `kill` (with a checkpoint) exits with the
/// status a shell expects of it.
pub(super) fn train(a: TrainArgs) -> i32 {
    crate::interrupt::install();
    let code = exit_code(train_run(a));
    match crate::interrupt::requested() {
        Some(signal) if code != 0 => signal.exit_code(),
        _ => code,
    }
}

fn train_run(a: TrainArgs) -> Result<(), CliError> {
    check_flags(&a)?;
    let (settings, out, resume) = match &a.resume {
        Some(dir) => {
            let s = RunDir::existing(dir).settings_to_resume(&resume_flags(&a))?;
            (s, dir.clone(), true)
        }
        None => {
            let (s, out) = fresh_settings(&a)?;
            (s, out, false)
        }
    };
    init_threads(settings.threads)?;
    // A resumed run reads the spec as it was run, from its own directory.
    let spec_path = if resume {
        RunDir::existing(&out).spec()
    } else {
        PathBuf::from(&settings.spec)
    };
    // The program the load's memory check compiled is the one the run trains.
    let (loaded, program) =
        crate::load::load_for_run(&spec_path, &settings.spec_dir, &settings.overrides())
            .map_err(refused)?;
    let model = warned(loaded);
    let original = std::fs::read_to_string(&spec_path).map_err(|source| CliError::Read {
        path: spec_path.clone(),
        source,
    })?;
    let options = TrainOptions {
        resume,
        stop_after: None,
    };
    let mut scorer = match settings.score_every {
        Some(_) => crate::evaluate::LiveScorer::new(&model, &settings).map_err(CliError::Scorer)?,
        None => None,
    };
    let scorer = scorer
        .as_mut()
        .map(|s| s as &mut dyn crate::train::phases::score::Scorer);
    let summary = if settings.precision == Precision::F64 {
        train_scored::<f64>(
            &model,
            program.as_ref(),
            &settings,
            &original,
            &out,
            options,
            scorer,
        )?
    } else {
        train_scored::<f32>(
            &model,
            program.as_ref(),
            &settings,
            &original,
            &out,
            options,
            scorer,
        )?
    };
    println!("trained: {}", out.display());
    print_summary(&summary, &model);
    Ok(())
}

/// The ranges of the flags, before anything is read.
fn check_flags(a: &TrainArgs) -> Result<(), CliError> {
    let positive = |v: Option<f64>| v.is_none_or(|v| v > 0.0 && v.is_finite());
    if !positive(a.budget) || !positive(a.points) {
        return Err(CliError::flag(
            "--budget and --points",
            "must be positive numbers",
        ));
    }
    for (flag, value) in [
        ("--checkpoint-every", a.checkpoint_every),
        ("--diagnostics", a.diagnostics),
        ("--score-every", a.score_every),
    ] {
        if value == Some(0) {
            return Err(CliError::flag(flag, "must be at least 1"));
        }
    }
    Ok(())
}

/// What `--resume` was given besides the directory.
fn resume_flags(a: &TrainArgs) -> ResumeFlags<'_> {
    ResumeFlags {
        spec: a.spec.as_deref(),
        seed: a.seed,
        threads: a.threads,
        precision: a.precision,
        budget: a.budget,
        points: a.points,
        sets: &a.sets,
        checkpoint_every: a.checkpoint_every,
        keep_checkpoints: a.keep_checkpoints,
        diagnostics: a.diagnostics,
        score_every: a.score_every,
    }
}

/// The settings of a fresh run from the flags, and its directory.
fn fresh_settings(a: &TrainArgs) -> Result<(Settings, PathBuf), CliError> {
    let spec = a.spec.clone().ok_or(CliError::NoSpec)?;
    let stem = spec
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().into_owned());
    let seed = a.seed.unwrap_or(0);
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-seed{seed}")));
    let overrides = parse_sets(&a.sets)?;
    let s = Settings {
        spec: spec.display().to_string(),
        spec_dir: spec_dir(&spec)?,
        overrides: overrides
            .iter()
            .map(|o| (o.key.clone(), o.value.clone()))
            .collect(),
        seed,
        threads: a.threads.unwrap_or(2),
        precision: a.precision.unwrap_or(Precision::F32),
        budget: a.budget.unwrap_or(1.0),
        points: a.points.unwrap_or(1.0),
        checkpoint_every: a.checkpoint_every.unwrap_or(1000),
        diagnostics_every: a.diagnostics,
        keep_checkpoints: a.keep_checkpoints,
        score_every: a.score_every,
    };
    Ok((s, out))
}

/// The final loss terms, the params, the L-BFGS stops, the paced stages and the wall time.
fn print_summary(summary: &Summary, model: &crate::lang::Model) {
    if let Some(step) = summary.stopped_by_guard {
        println!(
            "  stopped by its guard in the state of step {step}: no retries left, the phases after it did not run"
        );
    }
    for (name, v) in &summary.final_terms {
        println!("  {name:<8} {v:.4e}");
    }
    for (k, term) in model.losses.iter().enumerate() {
        if !summary.untrained_at_end.contains(&term.name) {
            continue;
        }
        let trained = model.phases.iter().any(|p| p.losses.contains(&k));
        let why = if trained {
            "not trained by the last phase"
        } else {
            "never trained: no phase lists it"
        };
        println!("  {:<8} {why}", term.name);
    }
    println!("  total    {:.4e}", summary.final_total);
    for p in &model.params {
        if let Some(v) = summary.params.get(&p.name) {
            println!(
                "  param {} = {v:.6}{} (from {}{})",
                p.name,
                p.unit.suffix(),
                crate::expr::print::fmt_num(p.unit.show(p.init)),
                p.unit.suffix()
            );
        }
    }
    for s in &summary.lbfgs_stops {
        println!("  {s}");
    }
    for (phase, stages) in &summary.paced {
        let (ran, cap): (u64, u64) = stages.iter().fold((0, 0), |a, s| (a.0 + s[0], a.1 + s[1]));
        let each: Vec<String> = stages.iter().map(|s| s[0].to_string()).collect();
        println!(
            "  {phase}: {ran} of {cap} steps, paced by its plateau rule (stages {})",
            each.join(", ")
        );
    }
    println!("  wall time {:.1} s", summary.wall_seconds);
}
