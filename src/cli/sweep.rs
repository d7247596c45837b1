//! `talus sweep`: the study loaded and planned, then run here, written out as a Slurm job
//! array, or only collected; the tables printed.

use super::args::{Emit, SweepArgs};
use super::error::CliError;
use crate::study::{file, local, plan, report, slurm};

/// Runs `talus sweep`.
pub(super) fn sweep(a: SweepArgs) -> Result<(), CliError> {
    let mut study = file::load(&a.study).map_err(|e| {
        eprint!("{}", e.render());
        CliError::Shown
    })?;
    study.adjust(&file::Adjust {
        budget: a.budget,
        points: a.points,
        seeds: a.seeds,
        threads: a.threads,
    })?;
    let plan = plan::plan(study, &a.runs, &a.only)?;
    for (i, v) in plan.variants.iter().enumerate() {
        if let (plan::VariantPlan::Invalid { rendered, .. }, true) = (v, plan.selected[i]) {
            eprintln!(
                "variant `{}` does not load; its runs are recorded as failed:",
                plan.study.variants[i].name
            );
            eprint!("{rendered}");
        }
    }
    if a.dry_run {
        print!("{}", plan.describe());
        return Ok(());
    }
    let exe = std::env::current_exe().map_err(|source| CliError::Process {
        what: "talus itself",
        source,
    })?;
    if a.emit == Some(Emit::Slurm) {
        return emit_slurm(&a, &plan, exe);
    }
    if !a.collect {
        run_here(&a, &plan, exe)?;
    }
    let (tables, files) = report::write(&plan)?;
    print!("{}", tables.markdown());
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `--emit slurm`: the manifest and the job-array script, and how to submit them.
fn emit_slurm(a: &SweepArgs, plan: &plan::Plan, exe: std::path::PathBuf) -> Result<(), CliError> {
    slurm::check_time(&a.time)?;
    let cpus = a.cpus.unwrap_or(plan.study.threads);
    if cpus == 0 {
        return Err(CliError::flag("--cpus", "must be at least 1"));
    }
    let opts = slurm::SlurmOptions {
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus,
        exe,
        workdir: std::env::current_dir().map_err(|source| CliError::Process {
            what: "the working directory",
            source,
        })?,
        command: format!(
            "talus {}",
            std::env::args().skip(1).collect::<Vec<_>>().join(" ")
        ),
    };
    let (script, manifest) = slurm::write(plan, &opts)?;
    println!(
        "wrote {} ({} array tasks) and {}",
        script.display(),
        plan.runs.len(),
        manifest.display()
    );
    println!("submit: sbatch {}", script.display());
    println!("then:   talus sweep {} --collect", a.study.display());
    Ok(())
}

/// Runs the plan's runs on this machine, `--jobs` at a time, and says what was done.
fn run_here(a: &SweepArgs, plan: &plan::Plan, exe: std::path::PathBuf) -> Result<(), CliError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = plan.study.threads;
    let jobs = a.jobs.unwrap_or((cores / threads).max(1));
    if jobs == 0 {
        return Err(CliError::flag("--jobs", "must be at least 1"));
    }
    if jobs * threads > cores && !a.oversubscribe {
        return Err(CliError::Oversubscribed {
            jobs,
            threads,
            cores,
        });
    }
    let t = local::run(plan, &local::LocalOptions { jobs, exe })?;
    eprintln!(
        "sweep: {} runs: {} trained, {} resumed, {} evaluated only, {} skipped (finished), {} failed",
        plan.runs.len(),
        t.trained,
        t.resumed,
        t.evaluated,
        t.skipped,
        t.failed
    );
    Ok(())
}
