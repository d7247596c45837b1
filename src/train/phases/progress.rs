//! Progress of a run: a bar on a terminal, a log line every 5 s otherwise (batch jobs,
//! pipes), so a long run always shows where it is.

use std::io::IsTerminal;
use std::time::Instant;

use crate::lang::Model;

/// Progress display: a bar on a terminal, plain log lines otherwise.
pub(in crate::train) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    last_log: Instant,
    start: Instant,
}

impl Progress {
    pub(in crate::train) fn new(total: u64, done: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} [{elapsed_precise} eta {eta}] {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done);
            b
        });
        Progress {
            bar,
            total,
            last_log: Instant::now(),
            start: Instant::now(),
        }
    }

    /// The run's steps in all, after a stage ended early.
    pub(in crate::train) fn set_total(&mut self, total: u64) {
        self.total = total;
        if let Some(b) = &self.bar {
            b.set_length(total);
        }
    }

    /// Moves the display to `done` steps (a resumed run), without a message.
    pub(in crate::train) fn resume_at(&mut self, done: u64) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        }
    }

    pub(in crate::train) fn update(&mut self, pos: u64, msg: impl FnOnce() -> String, force: bool) {
        match &self.bar {
            Some(b) => {
                b.set_position(pos);
                if force || pos % 10 == 0 {
                    b.set_message(msg());
                }
            }
            None => {
                if force || self.last_log.elapsed().as_secs_f64() >= 5.0 {
                    self.last_log = Instant::now();
                    eprintln!(
                        "[{:>7.1}s] {pos}/{} {}",
                        self.start.elapsed().as_secs_f64(),
                        self.total,
                        msg()
                    );
                }
            }
        }
    }

    pub(in crate::train) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// The active terms' values, for a progress line: `pde 1.234e-3  ic 5.678e-4`.
/// The params as a progress line shows them (`kappa 0.09913  delta 28.7 deg`), empty
/// without params; `shown` in their spec's units.
pub(in crate::train) fn param_message(m: &Model, shown: &[f64]) -> String {
    (m.params.iter().zip(shown))
        .map(|(p, v)| format!("{} {v:.4}{}", p.name, p.unit.suffix()))
        .collect::<Vec<_>>()
        .join("  ")
}

pub(in crate::train) fn term_message(m: &Model, values: &[f64], active: &[usize]) -> String {
    active
        .iter()
        .map(|&k| format!("{} {:.3e}", m.losses[k].name, values[k]))
        .collect::<Vec<_>>()
        .join("  ")
}
