//! Records → the study's tables: per variant the outcome counts and each metric's median and
//! spread over seeds; one row per run; as Markdown for people, CSV and JSON for programs.
//!
//! Numbers print with 4 significant digits, the way `talus eval` prints them, so a table cell
//! can be checked against the evaluation of its run directory by eye or by test.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use super::collect::{Outcome, Record};
use super::metric::Metric;
use super::plan::{Plan, VariantPlan};
use crate::analysis::format::sig4;

/// A metric's spread over the runs that measured it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Runs that measured it.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Lower and upper quartile (linear interpolation), given when n ≥ 5.
    pub iqr: Option<(f64, f64)>,
}

/// The quantile `q` of sorted values, interpolated linearly between order statistics.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// The spread of `values` (none when empty).
pub fn stats(values: &[f64]) -> Option<Stats> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(Stats {
        n: v.len(),
        median: quantile(&v, 0.5),
        min: v[0],
        max: v[v.len() - 1],
        iqr: (v.len() >= 5).then(|| (quantile(&v, 0.25), quantile(&v, 0.75))),
    })
}

/// One variant's line of a table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    /// Variant name.
    pub variant: String,
    /// Its label.
    pub label: String,
    /// The variant whose run directories it reads (itself unless identical to an earlier one).
    pub runs_of: String,
    /// Seeds.
    pub seeds: usize,
    /// Runs per outcome.
    pub counts: BTreeMap<String, usize>,
    /// Spread of each tabulated metric.
    pub stats: BTreeMap<String, Option<Stats>>,
}

/// One table of the study.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableOut {
    /// Name.
    pub name: String,
    /// Heading.
    pub label: String,
    /// Rows, in the order the study lists them.
    pub rows: Vec<Row>,
}

/// Everything the sweep reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tables {
    /// Study name.
    pub study: String,
    /// Base spec.
    pub base: String,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// `--budget`.
    pub budget: f64,
    /// `--points`.
    pub points: f64,
    /// Threads per run.
    pub threads: usize,
    /// The success criterion, as written.
    pub success: String,
    /// Metric names tabulated.
    pub metrics: Vec<String>,
    /// What the evaluations said of their observations: each distinct note once, one a line
    /// (variants may read different records).
    pub data_note: Option<String>,
    /// The tables.
    pub tables: Vec<TableOut>,
    /// Every run.
    pub runs: Vec<Record>,
}

const OUTCOMES: [Outcome; 6] = [
    Outcome::Success,
    Outcome::Missed,
    Outcome::Collapsed,
    Outcome::Failed,
    Outcome::Foreign,
    Outcome::Pending,
];

/// Builds the tables of a plan from its records.
pub fn build(plan: &Plan, records: &[Record]) -> Tables {
    let study = &plan.study;
    let row = |i: usize| -> Row {
        let v = &study.variants[i];
        let runs_of = match &plan.variants[i] {
            VariantPlan::Runs { owner } => study.variants[*owner].name.clone(),
            VariantPlan::Invalid { .. } => v.name.clone(),
        };
        let mine: Vec<&Record> = records.iter().filter(|r| r.variant == runs_of).collect();
        let counts = OUTCOMES
            .iter()
            .map(|o| {
                let n = mine.iter().filter(|r| r.outcome == *o).count();
                (o.word().to_string(), n)
            })
            .collect();
        let stats = study
            .metrics
            .iter()
            .map(|m| {
                let vals: Vec<f64> = mine.iter().filter_map(|r| r.value(m)).collect();
                (m.name().to_string(), stats(&vals))
            })
            .collect();
        Row {
            variant: v.name.clone(),
            label: v.label.clone(),
            runs_of,
            seeds: mine.len(),
            counts,
            stats,
        }
    };
    let tables = study
        .tables
        .iter()
        .map(|t| TableOut {
            name: t.name.clone(),
            label: t.label.clone(),
            rows: t
                .variants
                .iter()
                .copied()
                .filter(|&i| plan.selected[i])
                .map(row)
                .collect(),
        })
        .filter(|t| !t.rows.is_empty())
        .collect();
    Tables {
        study: study.name.clone(),
        base: study.base.display().to_string(),
        seeds: study.seeds.clone(),
        budget: study.budget,
        points: study.points,
        threads: study.threads,
        success: study.success.to_string(),
        metrics: study.metrics.iter().map(|m| m.name().to_string()).collect(),
        data_note: data_notes(records),
        tables,
        runs: records.to_vec(),
    }
}

fn cell(s: &Option<Stats>, seeds: usize) -> String {
    let Some(s) = s else {
        return "—".into();
    };
    let mut c = format!("{} [{}–{}]", sig4(s.median), sig4(s.min), sig4(s.max));
    if let Some((q1, q3)) = s.iqr {
        let _ = write!(c, " IQR {}–{}", sig4(q1), sig4(q3));
    }
    if s.n < seeds {
        let _ = write!(c, " (n={})", s.n);
    }
    c
}

/// The runs' distinct observation notes, in run order, one a line.
fn data_notes(records: &[Record]) -> Option<String> {
    let mut notes: Vec<&str> = vec![];
    for n in records.iter().filter_map(|r| r.data_note.as_deref()) {
        if !notes.contains(&n) {
            notes.push(n);
        }
    }
    (!notes.is_empty()).then(|| notes.join("\n"))
}

fn heading(m: &str) -> String {
    Metric::from_name(m).map_or("?".into(), |m| m.heading().into())
}

impl Tables {
    /// The Markdown report: the study's settings, one table per study table, then every run.
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(o, "# Study `{}`\n", self.study);
        let _ = writeln!(
            o,
            "Base `{}`; seeds {}; budget {}, points {}, {} thread(s) per run; success: {}.",
            self.base,
            seeds_text(&self.seeds),
            self.budget,
            self.points,
            self.threads,
            self.success
        );
        for n in self.data_note.iter().flat_map(|n| n.lines()) {
            let _ = writeln!(o, "{}", n.replacen("observations:", "Observations:", 1));
        }
        let _ = writeln!(
            o,
            "\nCells: median [min–max] over the seeds that measured the number (n when fewer; IQR from 5)."
        );
        // The outcome columns; those that are mostly empty appear only when a run needs them.
        let columns: Vec<&str> = (OUTCOMES.iter())
            .filter(|&&w| {
                !matches!(w, Outcome::Foreign | Outcome::Pending)
                    || self.runs.iter().any(|r| r.outcome == w)
            })
            .map(|w| w.word())
            .collect();
        for t in &self.tables {
            let _ = writeln!(o, "\n## {}\n", t.label);
            let mut head = vec!["variant", "seeds"];
            head.extend(&columns);
            let headings: Vec<String> = self.metrics.iter().map(|m| heading(m)).collect();
            head.extend(headings.iter().map(String::as_str));
            table_head(&mut o, &head);
            for r in &t.rows {
                let mut label = r.label.clone();
                if r.runs_of != r.variant {
                    let _ = write!(label, " (= `{}`)", r.runs_of);
                }
                let mut cells = vec![label, r.seeds.to_string()];
                cells.extend(columns.iter().map(|w| r.counts[*w].to_string()));
                for m in &self.metrics {
                    cells.push(cell(&r.stats[m], r.seeds));
                }
                table_line(&mut o, &cells);
            }
        }
        let _ = writeln!(o, "\n## Runs\n");
        let mut head = vec!["variant", "seed", "outcome"];
        let headings: Vec<String> = self.metrics.iter().map(|m| heading(m)).collect();
        head.extend(headings.iter().map(String::as_str));
        head.push("reason");
        table_head(&mut o, &head);
        for r in &self.runs {
            let mut cells = vec![
                format!("`{}`", r.variant),
                r.seed.to_string(),
                r.outcome.word().to_string(),
            ];
            for m in &self.metrics {
                cells.push(r.values.get(m.as_str()).map_or("—".into(), |&v| sig4(v)));
            }
            cells.push(r.reason.replace('|', "\\|"));
            table_line(&mut o, &cells);
        }
        o
    }

    /// One line per (table, variant): counts and every statistic, at full precision.
    pub fn summary_csv(&self) -> String {
        let mut o = String::from("table,variant,label,runs_of,seeds");
        for w in OUTCOMES {
            let _ = write!(o, ",{}", w.word());
        }
        for m in &self.metrics {
            for s in ["n", "median", "min", "max", "q1", "q3"] {
                let _ = write!(o, ",{m}_{s}");
            }
        }
        o.push('\n');
        for t in &self.tables {
            for r in &t.rows {
                let mut f = vec![
                    csv_field(&t.name),
                    csv_field(&r.variant),
                    csv_field(&r.label),
                    csv_field(&r.runs_of),
                    r.seeds.to_string(),
                ];
                f.extend(OUTCOMES.iter().map(|w| r.counts[w.word()].to_string()));
                for m in &self.metrics {
                    match &r.stats[m] {
                        Some(s) => {
                            let (q1, q3) = s.iqr.map_or((String::new(), String::new()), |q| {
                                (q.0.to_string(), q.1.to_string())
                            });
                            f.extend([
                                s.n.to_string(),
                                s.median.to_string(),
                                s.min.to_string(),
                                s.max.to_string(),
                                q1,
                                q3,
                            ]);
                        }
                        None => f.extend(["0".into()].into_iter().chain(vec![String::new(); 5])),
                    }
                }
                o.push_str(&f.join(","));
                o.push('\n');
            }
        }
        o
    }

    /// One line per run: outcome, every metric measured, reason, directory.
    pub fn runs_csv(&self) -> String {
        // The fixed metrics, then every param any run learned.
        let mut all: Vec<String> = super::metric::ALL.iter().map(|m| m.name().into()).collect();
        let params: std::collections::BTreeSet<&String> = (self.runs.iter())
            .flat_map(|r| r.values.keys())
            .filter(|k| k.starts_with(super::metric::PARAM_PREFIX))
            .collect();
        all.extend(params.into_iter().cloned());
        let mut o = format!("variant,seed,outcome,{},reason,dir\n", all.join(","));
        for r in &self.runs {
            let mut f = vec![
                csv_field(&r.variant),
                r.seed.to_string(),
                r.outcome.word().into(),
            ];
            f.extend(
                all.iter()
                    .map(|m| r.values.get(m).map_or(String::new(), |v| v.to_string())),
            );
            f.push(csv_field(&r.reason));
            f.push(csv_field(r.dir.as_deref().unwrap_or("")));
            o.push_str(&f.join(","));
            o.push('\n');
        }
        o
    }
}

fn seeds_text(seeds: &[u64]) -> String {
    let contiguous = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    if contiguous && seeds.len() > 2 {
        format!("{}–{}", seeds[0], seeds[seeds.len() - 1])
    } else {
        seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn table_head(o: &mut String, head: &[&str]) {
    let _ = writeln!(o, "| {} |", head.join(" | "));
    let _ = writeln!(o, "|{}", "---|".repeat(head.len()));
}

/// One row of a Markdown table; a `|` inside a cell (a variant's label may have one) is
/// escaped, so it does not split the cell.
fn table_line(o: &mut String, cells: &[String]) {
    let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
    let _ = writeln!(o, "| {} |", cells.join(" | "));
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_bar_in_a_cell_does_not_split_it() {
        let mut o = String::new();
        super::table_line(&mut o, &["k on |residual|".to_string(), "0.1".to_string()]);
        assert_eq!(o, "| k on \\|residual\\| | 0.1 |\n");
        // As many unescaped separators as a two-cell row has.
        let bars = o.replace("\\|", "").matches('|').count();
        assert_eq!(bars, 3, "{o}");
    }

    use super::*;

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        // Type-7 quantiles (R's and numpy's default), worked by hand.
        let s = stats(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(
            (s.n, s.median, s.min, s.max, s.iqr),
            (4, 2.5, 1.0, 4.0, None)
        );
        let s = stats(&[5.0, 1.0, 4.0, 2.0, 3.0, 10.0]).unwrap();
        assert_eq!(s.median, 3.5);
        assert_eq!(s.iqr, Some((2.25, 4.75)));
        assert_eq!(stats(&[f64::NAN, 7.0]).unwrap().n, 1);
        assert!(stats(&[]).is_none());
    }

    #[test]
    fn a_cell_shows_the_spread_and_how_many_seeds_measured_it() {
        let s = stats(&[0.5, 2.0, 1.0]);
        assert_eq!(cell(&s, 3), "1.000 [0.5000–2.000]");
        assert_eq!(cell(&s, 4), "1.000 [0.5000–2.000] (n=3)");
        let s = stats(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(cell(&s, 5), "3.000 [1.000–5.000] IQR 2.000–4.000");
        assert_eq!(cell(&None, 5), "—");
    }

    #[test]
    fn every_distinct_observation_note_is_kept_once() {
        let run = |note: Option<&str>| Record {
            variant: "v".into(),
            seed: 0,
            dir: None,
            outcome: Outcome::Success,
            reason: String::new(),
            values: Default::default(),
            data_note: note.map(String::from),
        };
        let (a, b) = ("observations: a.csv is SYNTHETIC", "observations: b.csv");
        let runs = [run(Some(a)), run(None), run(Some(b)), run(Some(a))];
        assert_eq!(
            data_notes(&runs).as_deref(),
            Some(format!("{a}\n{b}").as_str())
        );
        assert_eq!(data_notes(&[run(None)]), None);
    }

    #[test]
    fn csv_fields_with_commas_or_quotes_are_quoted() {
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
