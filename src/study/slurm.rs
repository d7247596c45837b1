//! A plan handed to a Slurm cluster: a manifest with one line per run (its `talus train`,
//! `talus train --resume` and `talus eval` command lines) and a job-array script whose task
//! `i` runs line `i`. The manifest is frozen when emitted, so editing the study afterwards
//! does not change what the submitted array runs. `talus sweep STUDY --collect` reads the
//! run directories afterwards with the same code as a local sweep.
//!
//! The script decides what a task needs exactly as `RunDir::state` does for a local sweep:
//! finished (summary.json) → evaluate only if needed; failed.json → nothing; a checkpoint →
//! resume; only the opening files → remove them and train afresh.

use super::error::SweepError;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use super::plan::{Plan, shell_word};

/// Slurm settings of the emitted script.
pub struct SlurmOptions {
    /// `--partition` (the cluster's default when absent).
    pub partition: Option<String>,
    /// `--time` limit per task, HH:MM:SS.
    pub time: String,
    /// `--cpus-per-task` (the study's threads per run by default).
    pub cpus: usize,
    /// The talus executable on the cluster (`$TALUS` overrides it at submission).
    pub exe: PathBuf,
    /// The directory tasks run in (`--chdir`); relative paths of the plan start there.
    pub workdir: PathBuf,
    /// The command that emitted the script, recorded in it.
    pub command: String,
}

/// Checks HH:MM:SS (or D-HH:MM:SS, Slurm's form with days).
pub fn check_time(t: &str) -> Result<(), SweepError> {
    let (days, hms) = match t.split_once('-') {
        Some((d, rest)) => (Some(d), rest),
        None => (None, t),
    };
    let parts: Vec<&str> = hms.split(':').collect();
    let numeric = |s: &str| !s.is_empty() && s.len() <= 3 && s.bytes().all(|b| b.is_ascii_digit());
    let ok = parts.len() == 3
        && parts.iter().all(|p| numeric(p))
        && parts[1].parse::<u32>().is_ok_and(|m| m < 60)
        && parts[2].parse::<u32>().is_ok_and(|s| s < 60)
        && days.is_none_or(numeric);
    if ok {
        Ok(())
    } else {
        Err(SweepError::Flag {
            flag: "time",
            expected: format!("HH:MM:SS (or D-HH:MM:SS), got `{t}`"),
        })
    }
}

/// The job-array script for `plan`, reading `manifest_path`.
pub fn script(plan: &Plan, opts: &SlurmOptions, manifest_path: &Path) -> String {
    let n = plan.runs.len();
    let q = |p: &Path| shell_word(&p.display().to_string());
    let slurm_dir = plan.root.join("slurm");
    let mut o = String::new();
    let _ = writeln!(o, "#!/bin/bash");
    let _ = writeln!(
        o,
        "# Slurm job array of study `{}` ({}): one task per run, {n} runs.",
        plan.study.name,
        plan.study.path.display()
    );
    let _ = writeln!(o, "# Made by: {}", opts.command);
    let _ = writeln!(
        o,
        "# Submit with `sbatch {}`; afterwards `talus sweep {} --collect` makes the tables.",
        slurm_dir.join("sweep.sbatch").display(),
        plan.study.path.display()
    );
    let _ = writeln!(o, "#SBATCH --job-name=talus-{}", plan.study.name);
    let _ = writeln!(o, "#SBATCH --array=0-{}", n.saturating_sub(1));
    let _ = writeln!(o, "#SBATCH --cpus-per-task={}", opts.cpus);
    let _ = writeln!(o, "#SBATCH --time={}", opts.time);
    if let Some(p) = &opts.partition {
        let _ = writeln!(o, "#SBATCH --partition={p}");
    }
    let _ = writeln!(o, "#SBATCH --chdir={}", opts.workdir.display());
    let _ = writeln!(
        o,
        "#SBATCH --output={}",
        slurm_dir.join("task-%a.out").display()
    );
    let _ = writeln!(o, "set -euo pipefail");
    let _ = writeln!(o, "TALUS=${{TALUS:-{}}}", q(&opts.exe));
    let _ = writeln!(o, "MANIFEST={}", q(manifest_path));
    let _ = writeln!(o, "LOGS={}", q(&plan.root.join("logs")));
    o.push_str(BODY);
    o
}

/// The task body: find this task's manifest line, then train / resume / evaluate as needed.
const BODY: &str = r#"task=${SLURM_ARRAY_TASK_ID:?not running as a Slurm array task}
line=$(awk -F'\t' -v t="$task" 'NR > 1 && $1 == t' "$MANIFEST")
[ -n "$line" ] || { echo "error: task $task is not in $MANIFEST" >&2; exit 1; }
IFS=$'\t' read -r _ variant seed dir train resume eval <<< "$line"
mkdir -p "$LOGS"
log="$LOGS/$variant-seed$seed.log"
# Each process's part of the log opens with its command line, as in a local sweep.
run() { echo "\$ $1" >> "$log"; eval "\"\$TALUS\" ${1#talus }" >> "$log" 2>&1; }
if [ -f "$dir/summary.json" ]; then
    echo "task $task: $dir is trained"
elif [ -f "$dir/failed.json" ]; then
    echo "task $task: $dir failed before (failed.json); not retried"; exit 0
elif [ -f "$dir/checkpoint.json" ]; then
    run "$resume"
else
    if [ -d "$dir" ]; then
        # Killed before its first checkpoint: only the opening files are there.
        rm -f "$dir"/settings.json "$dir"/spec.pinn "$dir"/plan.json "$dir"/history.csv "$dir"/.*.tmp-*
        rmdir "$dir"
    fi
    run "$train"
fi
if [ ! -f "$dir/eval.json" ] || [ "$dir/eval.json" -ot "$dir/summary.json" ]; then
    # Exit code 3: the evaluation FAILED (a collapsed run), which is a result, not an error.
    run "$eval" || [ $? -eq 3 ]
fi
echo "task $task: $variant seed $seed done"
"#;

/// Writes `runs/<study>/slurm/manifest.tsv` and `sweep.sbatch`; returns their paths.
pub fn write(plan: &Plan, opts: &SlurmOptions) -> Result<(PathBuf, PathBuf), SweepError> {
    use crate::atomic::write_atomic;
    let dir = plan.root.join("slurm");
    std::fs::create_dir_all(&dir).map_err(SweepError::io("create", &dir))?;
    if plan.runs.is_empty() {
        return Err(SweepError::NoRuns);
    }
    let manifest_path = dir.join("manifest.tsv");
    let script_path = dir.join("sweep.sbatch");
    write_atomic(&manifest_path, plan.manifest().as_bytes())?;
    write_atomic(&script_path, script(plan, opts, &manifest_path).as_bytes())?;
    Ok((script_path, manifest_path))
}
