//! Running a plan on this machine: `jobs` runs at a time, each exactly the `talus train` (or
//! `--resume`) and `talus eval` processes its command lines say, with their output appended
//! to the run's log. What each run needs is read from its directory, so a second sweep skips
//! finished runs, resumes interrupted ones and restarts runs killed before a checkpoint.

use super::error::SweepError;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::action::{Action, COMMAND_MARK, action};
use super::collect::{Outcome, record};
use super::plan::{Plan, Run, shell_line};
use crate::train::record::run_dir::{RunDir, RunState};

/// What a sweep does on this machine.
pub struct LocalOptions {
    /// Runs at a time.
    pub jobs: usize,
    /// The talus executable the runs call.
    pub exe: PathBuf,
}

/// What the sweep did, for its closing line.
#[derive(Default, Debug, Clone, PartialEq, Eq)]
pub struct Tally {
    /// Runs trained from the start.
    pub trained: usize,
    /// Runs resumed from a checkpoint.
    pub resumed: usize,
    /// Runs only evaluated (trained before).
    pub evaluated: usize,
    /// Runs already finished, left alone.
    pub skipped: usize,
    /// Runs whose training or evaluation failed.
    pub failed: usize,
}

/// Lines for people: a bar per running job and one for the sweep on a terminal, plain event
/// lines otherwise (logs, CI).
struct Display {
    multi: MultiProgress,
    overall: ProgressBar,
    terminal: bool,
}

impl Display {
    fn new(total: usize) -> Display {
        let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
        let multi = MultiProgress::with_draw_target(if terminal {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        let overall = multi.add(ProgressBar::new(total as u64));
        overall.set_style(
            ProgressStyle::with_template(
                "sweep {bar:30} {pos}/{len} runs [{elapsed_precise}] {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        // Drawn from the start and redrawn every second, so the elapsed time moves while
        // the first runs are still training.
        overall.enable_steady_tick(std::time::Duration::from_secs(1));
        Display {
            multi,
            overall,
            terminal,
        }
    }

    fn say(&self, line: String) {
        if self.terminal {
            let _ = self.multi.println(line);
        } else {
            eprintln!("{line}");
        }
    }

    /// One more run is done: the bar moves, and the time left is estimated from the runs so
    /// far (finished runs only, so skipped ones make it optimistic at first).
    fn finished_one(&self, elapsed: f64) {
        self.overall.inc(1);
        let (done, total) = (self.overall.position(), self.overall.length().unwrap_or(0));
        if done > 0 && done < total {
            let left = elapsed / done as f64 * (total - done) as f64;
            self.overall.set_message(if left < 60.0 {
                "under a minute left".to_string()
            } else {
                format!("about {:.0} min left", (left / 60.0).round())
            });
        } else {
            self.overall.set_message("");
        }
    }

    fn job(&self, name: &str) -> ProgressBar {
        let b = self.multi.add(ProgressBar::new_spinner());
        b.set_style(
            ProgressStyle::with_template("  {prefix:<28} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        b.set_prefix(name.to_string());
        b
    }
}

/// Runs every run of the plan that needs it; returns what was done.
pub fn run(plan: &Plan, opts: &LocalOptions) -> Result<Tally, SweepError> {
    std::fs::create_dir_all(plan.root.join("logs"))
        .map_err(SweepError::io("create", &plan.root))?;
    let _lock = Lock::take(&plan.root.join(".sweep.lock"))?;
    // The command lines of every run, as a cluster would get them: any run can be redone by
    // hand from here.
    crate::atomic::write_atomic(&plan.root.join("manifest.tsv"), plan.manifest().as_bytes())?;
    let display = Display::new(plan.runs.len());
    let queue = Mutex::new(plan.runs.iter().collect::<std::collections::VecDeque<_>>());
    let tally = Mutex::new(Tally::default());
    let started = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.max(1) {
            s.spawn(|| {
                loop {
                    let Some(run) = queue.lock().expect("queue").pop_front() else {
                        break;
                    };
                    let a = one(plan, run, opts, &display);
                    let mut t = tally.lock().expect("tally");
                    match a {
                        Ok(Action::Train) => t.trained += 1,
                        Ok(Action::Resume) => t.resumed += 1,
                        Ok(Action::Evaluate) => t.evaluated += 1,
                        Ok(Action::Skip) => t.skipped += 1,
                        Err(()) => t.failed += 1,
                    }
                    drop(t);
                    display.finished_one(started.elapsed().as_secs_f64());
                }
            });
        }
    });
    display.overall.finish_and_clear();
    Ok(tally.into_inner().expect("tally"))
}

/// Runs one run as far as it needs; `Err` if a process failed.
fn one(plan: &Plan, run: &Run, opts: &LocalOptions, display: &Display) -> Result<Action, ()> {
    let name = format!("{} seed{}", plan.study.variants[run.variant].name, run.seed);
    let st = plan.run_state(run);
    let act = action(&st);
    if act == Action::Skip {
        let r = record(plan, run);
        display.say(format!("skip  {name}: {} {}", r.outcome.word(), r.reason));
        return Ok(Action::Skip);
    }
    if st == RunState::Started
        && let Err(e) = RunDir::existing(&run.dir).clear_started()
    {
        display.say(format!(
            "fail  {name}: cannot restart {}: {e}",
            run.dir.display()
        ));
        return Err(());
    }
    let bar = display.job(&name);
    let started = Instant::now();
    let log = plan.log_path(run);
    let steps = match act {
        Action::Train => vec![plan.train_args(run), plan.eval_args(run)],
        Action::Resume => vec![plan.resume_args(run), plan.eval_args(run)],
        _ => vec![plan.eval_args(run)],
    };
    display.say(format!(
        "start {name}: {}",
        match act {
            Action::Train => "train",
            Action::Resume => "resume",
            _ => "evaluate",
        }
    ));
    for args in &steps {
        let ok = match spawn(&opts.exe, args, &log, &bar) {
            Ok(code) => code == 0 || (args[0] == "eval" && code == 3),
            Err(e) => {
                display.say(format!("fail  {name}: {e}"));
                false
            }
        };
        if !ok {
            break;
        }
    }
    bar.finish_and_clear();
    let r = record(plan, run);
    let secs = started.elapsed().as_secs_f64();
    let values: Vec<String> = plan
        .study
        .metrics
        .iter()
        .filter_map(|m| {
            r.value(m)
                .map(|v| format!("{} {}", m.name(), crate::analysis::format::sig4(v)))
        })
        .collect();
    display.say(format!(
        "done  {name}: {} {} {} ({secs:.0} s)",
        r.outcome.word(),
        values.join(", "),
        r.reason
    ));
    if matches!(
        r.outcome,
        Outcome::Failed | Outcome::Foreign | Outcome::Pending
    ) {
        Err(())
    } else {
        Ok(act)
    }
}

/// Runs `exe args`, appending its output to `log` and showing its progress on `bar`;
/// returns the exit code (a signal counts as failure, -1).
fn spawn(exe: &Path, args: &[String], log: &Path, bar: &ProgressBar) -> Result<i32, SweepError> {
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(SweepError::io("open", log))?;
    let _ = writeln!(file, "{COMMAND_MARK}{}", shell_line("talus", args));
    let stdout = file.try_clone().map_err(SweepError::io("write", log))?;
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(Stdio::piped());
    die_with_parent(&mut cmd);
    let mut child = cmd.spawn().map_err(SweepError::io("start", exe))?;
    let phase = match (args[0].as_str(), args.get(1).map(String::as_str)) {
        ("eval", _) => "evaluating",
        (_, Some("--resume")) => "resuming",
        _ => "training",
    };
    bar.set_message(phase.to_string());
    let t0 = Instant::now();
    let mut first: Option<(f64, u64)> = None;
    if let Some(err) = child.stderr.take() {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = writeln!(file, "{line}");
            if let Some((pos, total, what)) = progress_line(&line) {
                let now = t0.elapsed().as_secs_f64();
                let (t_a, p_a) = *first.get_or_insert((now, pos));
                let eta = (pos > p_a)
                    .then(|| (total - pos) as f64 * (now - t_a) / (pos - p_a) as f64)
                    .map_or("…".to_string(), |s| format!("{s:.0} s"));
                bar.set_message(format!("{what:<12} step {pos}/{total}  eta {eta}"));
            }
        }
    }
    let status = child.wait().map_err(SweepError::Wait)?;
    Ok(status.code().unwrap_or(-1))
}

/// Asks the kernel to stop the child when the sweep dies, however it dies: a training left
/// running by a killed sweep would later share its directory with the resumed one. (The
/// signal follows the spawning thread, which waits on the child for its whole life.)
#[cfg(target_os = "linux")]
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: prctl and getppid are async-signal-safe; nothing is allocated between fork
    // and exec.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The sweep may have died before the request was made.
            if libc::getppid() == 1 {
                return Err(std::io::Error::other("the sweep is gone"));
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
fn die_with_parent(_cmd: &mut Command) {}

/// `[   15.8s] 445/2418 curriculum w=1 ...` (talus train's progress when not on a terminal)
/// → (445, 2418, "curriculum").
pub fn progress_line(line: &str) -> Option<(u64, u64, String)> {
    let rest = line.strip_prefix('[')?.split_once("] ")?.1;
    let mut words = rest.split_whitespace();
    let (pos, total) = words.next()?.split_once('/')?;
    let (pos, total) = (pos.parse().ok()?, total.parse::<u64>().ok()?);
    let what = words.next().unwrap_or("").to_string();
    (pos <= total).then_some((pos, total, what))
}

/// One sweep per study at a time: two sweeps would train into the same directories.
struct Lock(PathBuf);

impl Lock {
    fn take(path: &Path) -> Result<Lock, SweepError> {
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
            {
                Ok(mut f) => {
                    let _ = write!(f, "{}", std::process::id());
                    return Ok(Lock(path.to_path_buf()));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let pid = std::fs::read_to_string(path).unwrap_or_default();
                    let alive = !pid.trim().is_empty()
                        && Path::new(&format!("/proc/{}", pid.trim())).exists();
                    if alive {
                        return Err(SweepError::Locked {
                            pid: pid.trim().to_string(),
                            lock: path.to_path_buf(),
                        });
                    }
                    // The sweep that took it is gone (killed): the lock is stale.
                    let _ = std::fs::remove_file(path);
                }
                Err(e) => return Err(SweepError::io("create", path)(e)),
            }
        }
        Err(SweepError::Lock(path.to_path_buf()))
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_of_talus_train_are_read() {
        let l = "[   15.8s] 445/2418 curriculum w=1 pde 6.894e-1  ic 1.929e-1";
        assert_eq!(progress_line(l), Some((445, 2418, "curriculum".into())));
        assert_eq!(
            progress_line("[ 1.0s] 3/3 polish lbfgs loss 1e-3"),
            Some((3, 3, "polish".into()))
        );
        for not in [
            "trained: runs/x",
            "[1s] 5/4 x",
            "[1s] a/4 x",
            "error: x",
            "",
        ] {
            assert_eq!(progress_line(not), None, "{not}");
        }
    }
}
