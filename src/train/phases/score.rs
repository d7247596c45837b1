//! Scores while training (`--score-every N`): every N Adam steps, and at the end of every
//! phase, a scorer judges the network as it is then, and `scores.csv` gets a row: the steps
//! done, the phase, the window, the seconds of training so far (scoring's own time left
//! out, so the column is what a run without scoring would have taken), and the scores.
//!
//! What is scored is the caller's: the command line builds its scorer from `evaluate`, so
//! time to accuracy needs no checkpoint replay, and the trainer knows no score by name.
//! The table follows the history: rows of states a guard rolled back are dropped with them,
//! and a resumed run keeps the rows up to its checkpoint.

use std::path::Path;
use std::time::Instant;

use crate::exec::{Float, Net};
use crate::train::error::TrainError;
use crate::train::record::history::History;

/// Judges a network: the same scores, in the same order, every time.
pub trait Scorer {
    /// The scores' names (the columns of `scores.csv` after the bookkeeping).
    fn names(&self) -> Vec<String>;
    /// The scores of `net` with the params at `params` (their values, by graph index); an
    /// error (the network is dry everywhere, say) leaves the row's scores empty and the run
    /// going.
    fn score(
        &mut self,
        net: &Net<f64>,
        params: &[f64],
    ) -> Result<Vec<f64>, Box<dyn std::error::Error>>;
}

/// The scorer of a run, its table and its cost.
pub(in crate::train) struct ScoreLog<'s> {
    scorer: &'s mut dyn Scorer,
    /// How many scores a row has.
    columns: usize,
    /// Adam steps between rows.
    pub every: u64,
    pub table: History,
    /// Seconds spent scoring by this process.
    pub seconds: f64,
}

impl<'s> ScoreLog<'s> {
    pub fn new(scorer: &'s mut dyn Scorer, every: u64) -> ScoreLog<'s> {
        let mut header = "steps,phase,window,train_seconds".to_string();
        let names = scorer.names();
        for name in &names {
            header.push(',');
            header.push_str(name);
        }
        ScoreLog {
            columns: names.len(),
            scorer,
            every: every.max(1),
            table: History::plain(header),
            seconds: 0.0,
        }
    }

    /// Whether a row is due after `done` steps of the run.
    pub fn due(&self, done: u64) -> bool {
        done % self.every == 0
    }

    /// Scores `net` after `done` steps of the run, `train_seconds` of training in: a row.
    pub fn record<F: Float>(
        &mut self,
        net: &Net<F>,
        params: &[f64],
        done: u64,
        phase: &str,
        window: f64,
        train_seconds: f64,
    ) {
        let started = Instant::now();
        let n = self.columns;
        let values = match self.scorer.score(&net.cast(), params) {
            Ok(v) if v.len() == n => v,
            _ => vec![f64::NAN; n],
        };
        let mut numbers = vec![train_seconds];
        numbers.extend(values);
        self.table.push_row(done, phase, window, &numbers);
        self.seconds += started.elapsed().as_secs_f64();
    }

    /// The rows of an earlier process up to `done` steps (a resumed run).
    pub fn read(&mut self, path: &Path, done: u64) -> Result<(), TrainError> {
        let empty = History::plain(self.table.header().to_string());
        self.table = History::read(empty, path, done.saturating_add(1))?;
        Ok(())
    }
}
/// A run's `scores.csv` as its header and rows of numbers (NaN where a cell is empty or not
/// a number); none without the file.
pub fn scores_table(scores: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(scores).ok()?;
    let mut lines = text.lines();
    let header = lines.next()?.split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Some((header, rows))
}
