//! Study file text → [`Study`]: the pest grammar in `grammar/study.pest`, then every setting
//! checked with a span, so a mistake is reported with file:line:col like a spec's.
//!
//! ```text
//! base     = "../specs/savage_hutter_curved.pinn"
//! seeds    = 4                      # seeds 0..3, or a list: [0, 3, 7]
//! budget   = 0.05                   # optional, as `talus train --budget`
//! points   = 0.25                   # optional, as `talus train --points`
//! success  = status ok and track_err <= 1 and mass_err <= 5
//! metrics  = [track_err, mass_err, ref_track_err, wall]
//!
//! variant reference "8-stage curriculum" {}
//! variant no_staging "no staging" {
//!     curriculum.windows = [14]
//! }
//! table curriculum "Curriculum": reference, no_staging
//! ```

use super::error::SweepError;
use std::path::{Path, PathBuf};

use pest::Parser;
use pest::iterators::Pair;

use super::metric::{self, Metric};
use crate::lang::ast::Span;
use crate::lang::diag::{Diagnostic, Source, render_all, suggest};
use crate::lang::overrides::Override;

#[allow(missing_docs)]
mod grammar {
    /// The pest parser generated from `grammar/study.pest`.
    #[derive(pest_derive::Parser)]
    #[grammar = "../grammar/study.pest"]
    pub struct StudyParser;
}
use grammar::{Rule, StudyParser};

/// A checked study.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study's name: the file's stem (`runs/<name>/` holds its runs).
    pub name: String,
    /// The study file as given.
    pub path: PathBuf,
    /// The base spec, relative to the working directory the study was read from.
    pub base: PathBuf,
    /// Seeds of every variant.
    pub seeds: Vec<u64>,
    /// `--budget` of every run.
    pub budget: f64,
    /// `--points` of every run.
    pub points: f64,
    /// Threads per run.
    pub threads: usize,
    /// `--checkpoint-every` of every run, when the file sets it.
    pub checkpoint_every: Option<u64>,
    /// `--keep-checkpoints` on every run (`keep_checkpoints = true`).
    pub keep_checkpoints: bool,
    /// `--score-every` of every run, when the file sets it (`score_every = 250`): the runs'
    /// `scores.csv` give the `time_to_success` metric.
    pub score_every: Option<u64>,
    /// What a successful run is.
    pub success: Criterion,
    /// Whether the file wrote `success` (else it follows the base spec's evaluate block,
    /// see [`Study::follow_evaluation`]).
    pub success_given: bool,
    /// Whether the file wrote `metrics`.
    pub metrics_given: bool,
    /// The metrics tabulated, in order.
    pub metrics: Vec<Metric>,
    /// The variants, in file order.
    pub variants: Vec<Variant>,
    /// The tables, in file order (one of every variant when the file names none).
    pub tables: Vec<Table>,
    /// The file's text, for diagnostics about its lines.
    pub source: Source,
}

/// A named variant of the base spec.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Name (a directory name under `runs/<study>/`).
    pub name: String,
    /// What tables call it.
    pub label: String,
    /// The `common` overrides, then the variant's own, in order.
    pub overrides: Vec<Override>,
    /// Where each override is written in the study file.
    pub spans: Vec<Span>,
}

/// A table comparing some variants.
#[derive(Clone, Debug)]
pub struct Table {
    /// Name.
    pub name: String,
    /// Heading.
    pub label: String,
    /// Indices into [`Study::variants`].
    pub variants: Vec<usize>,
}

/// A success criterion: every condition must hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Criterion {
    /// The evaluation's status must be ok.
    pub status_ok: bool,
    /// Bounds on metrics.
    pub bounds: Vec<Bound>,
}

/// `metric <= value` and its kin.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    /// The metric bounded.
    pub metric: Metric,
    /// The comparison, as written (`<=`, `<`, `>=`, `>`).
    pub cmp: String,
    /// The bound.
    pub value: f64,
}

impl Bound {
    /// Whether `v` satisfies the bound.
    pub fn holds(&self, v: f64) -> bool {
        match self.cmp.as_str() {
            "<=" => v <= self.value,
            "<" => v < self.value,
            ">=" => v >= self.value,
            _ => v > self.value,
        }
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = vec![];
        if self.status_ok {
            parts.push("status ok".to_string());
        }
        for b in &self.bounds {
            parts.push(format!("{} {} {}", b.metric.name(), b.cmp, b.value));
        }
        f.write_str(&parts.join(" and "))
    }
}

impl Default for Criterion {
    /// The issue's default: a clean evaluation, held-out track_err ≤ 1, mass error ≤ 5 %.
    fn default() -> Self {
        let bound = |metric, value| Bound {
            metric,
            cmp: "<=".into(),
            value,
        };
        Criterion {
            status_ok: true,
            bounds: vec![bound(Metric::TrackErr, 1.0), bound(Metric::MassErr, 5.0)],
        }
    }
}

/// The metrics a study tabulates unless it says: the edges', the solver's and the wall time.
fn default_metrics() -> Vec<Metric> {
    vec![
        Metric::TrackErr,
        Metric::MassErr,
        Metric::RefTrackErr,
        Metric::Wall,
    ]
}

impl Study {
    /// The defaults of what the file leaves unwritten, made to follow what the base spec's
    /// evaluate block measures: the edges' ([`Criterion::default`], [`default_metrics`],
    /// and the truth's worst rel L2 when there is a truth too); a truth's alone (status ok
    /// and worst_rel_l2 <= 0.1; worst_rel_l2, worst_max_abs_err, wall); neither (status ok;
    /// wall). A criterion the spec cannot measure would miss every run.
    pub fn follow_evaluation(&mut self, ev: &crate::lang::model::Evaluation) {
        let (success, mut metrics) = match (ev.edge_field.is_some(), ev.has_truth()) {
            (true, _) => (Criterion::default(), default_metrics()),
            (false, true) => (
                Criterion {
                    status_ok: true,
                    bounds: vec![Bound {
                        metric: Metric::WorstRelL2,
                        cmp: "<=".into(),
                        value: 0.1,
                    }],
                },
                vec![Metric::WorstRelL2, Metric::WorstMaxAbsErr],
            ),
            (false, false) => (
                Criterion {
                    status_ok: true,
                    bounds: vec![],
                },
                vec![],
            ),
        };
        if ev.edge_field.is_some() && ev.has_truth() {
            metrics.insert(metrics.len() - 1, Metric::WorstRelL2);
        }
        if ev.edge_field.is_none() {
            metrics.push(Metric::Wall);
        }
        if !self.success_given {
            self.success = success;
        }
        if !self.metrics_given {
            self.metrics = metrics;
        }
    }
}

/// Settings of a study that the command line replaces.
#[derive(Clone, Debug, Default)]
pub struct Adjust {
    /// `--budget`.
    pub budget: Option<f64>,
    /// `--points`.
    pub points: Option<f64>,
    /// `--seeds K`: seeds 0..K instead of the file's.
    pub seeds: Option<u64>,
    /// `--threads` per run.
    pub threads: Option<usize>,
}

impl Study {
    /// Replaces the settings the command line gives, checking each.
    pub fn adjust(&mut self, a: &Adjust) -> Result<(), SweepError> {
        let positive = |v: f64| v > 0.0 && v.is_finite();
        let flag = |flag, expected: &str| SweepError::Flag {
            flag,
            expected: expected.to_string(),
        };
        if let Some(b) = a.budget {
            if !positive(b) {
                return Err(flag("budget", "a positive number"));
            }
            self.budget = b;
        }
        if let Some(p) = a.points {
            if !positive(p) {
                return Err(flag("points", "a positive number"));
            }
            self.points = p;
        }
        if let Some(k) = a.seeds {
            if k == 0 || k > MAX_SEEDS {
                return Err(flag("seeds", &format!("from 1 to {MAX_SEEDS}")));
            }
            self.seeds = (0..k).collect();
        }
        if let Some(t) = a.threads {
            crate::exec::team::check_threads(t)?;
            self.threads = t;
        }
        Ok(())
    }
}

/// A study file that could not be read or is not valid.
#[derive(Debug)]
pub enum StudyError {
    /// The file could not be read.
    Io(String),
    /// Diagnostics against the file's text.
    Invalid(Box<Source>, Vec<Diagnostic>),
}

impl StudyError {
    /// The message for a terminal.
    pub fn render(&self) -> String {
        match self {
            StudyError::Io(m) => format!("error: {m}\n"),
            StudyError::Invalid(src, ds) => render_all(ds, src),
        }
    }
}

const SETTINGS: &[&str] = &[
    "base",
    "seeds",
    "budget",
    "points",
    "threads",
    "checkpoint_every",
    "keep_checkpoints",
    "score_every",
    "success",
    "metrics",
];

/// The most seeds a study may name: beyond this a typo (`seeds = 1e6`) would queue years.
pub const MAX_SEEDS: u64 = 10_000;

/// Reads and checks a study file.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let text = crate::lang::diag::read_text(path)
        .map_err(|e| StudyError::Io(e.describe(&path.display().to_string())))?;
    let source = Source::new(path.display().to_string(), text);
    let invalid = |ds: Vec<Diagnostic>| StudyError::Invalid(Box::new(source.clone()), ds);
    pest::set_error_detail(true);
    let file = StudyParser::parse(Rule::file, &source.text)
        .map_err(|e| invalid(vec![syntax_error(&source.text, &e)]))?
        .next()
        .expect("file rule yields one pair");
    let mut b = Builder::default();
    for item in file.into_inner() {
        match item.as_rule() {
            Rule::setting => b.setting(item),
            Rule::variant => b.variant(item),
            Rule::common => b.common(item),
            Rule::table => b.table(item),
            _ => {}
        }
    }
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new(""));
    b.finish(name, path, dir, source.clone()).map_err(invalid)
}

fn span(p: &Pair<Rule>) -> Span {
    Span {
        start: p.as_span().start(),
        end: p.as_span().end(),
    }
}

fn unquote(p: &Pair<Rule>) -> String {
    let s = p.as_str();
    s[1..s.len() - 1].to_string()
}

/// The study as it is read, with every problem found collected rather than the first.
#[derive(Default)]
struct Builder {
    errors: Vec<Diagnostic>,
    base: Option<(String, Span)>,
    seeds: Option<Vec<u64>>,
    budget: Option<f64>,
    points: Option<f64>,
    threads: Option<usize>,
    checkpoint_every: Option<u64>,
    keep_checkpoints: bool,
    score_every: Option<u64>,
    success: Option<Criterion>,
    metrics: Option<Vec<Metric>>,
    seen: Vec<(String, Span)>,
    common: Vec<(Override, Span)>,
    variants: Vec<(String, String, Vec<(Override, Span)>, Span)>,
    tables: Vec<(String, String, Vec<(String, Span)>, Span)>,
}

impl Builder {
    fn error(&mut self, span: Span, msg: impl Into<String>, label: &str) {
        self.errors
            .push(Diagnostic::error(span, msg).label(label.to_string()));
    }

    fn number(&mut self, v: &Pair<Rule>, what: &str) -> Option<f64> {
        let x = (v.as_rule() == Rule::number)
            .then(|| v.as_str().parse::<f64>().ok())
            .flatten();
        if x.is_none() {
            self.error(span(v), format!("{what} must be a number"), "not a number");
        }
        x
    }

    fn positive(&mut self, v: &Pair<Rule>, what: &str) -> Option<f64> {
        let x = self.number(v, what)?;
        if !(x > 0.0 && x.is_finite()) {
            self.error(span(v), format!("{what} must be positive"), "not positive");
            return None;
        }
        Some(x)
    }

    fn count(&mut self, v: &Pair<Rule>, what: &str, max: u64) -> Option<u64> {
        let x = self.number(v, what)?;
        if x.fract() != 0.0 || x < 1.0 || x > max as f64 {
            self.error(
                span(v),
                format!("{what} must be a whole number from 1 to {max}"),
                "out of range",
            );
            return None;
        }
        Some(x as u64)
    }

    fn setting(&mut self, p: Pair<Rule>) {
        let mut it = p.into_inner();
        let key = it.next().expect("setting has a key");
        let value = it.next().expect("setting has a value");
        let name = key.as_str().to_string();
        if let Some((_, first)) = self.seen.iter().find(|(n, _)| *n == name) {
            let first = *first;
            self.errors.push(
                Diagnostic::error(span(&key), format!("`{name}` is set twice"))
                    .label("set again here")
                    .note(first, "first set here"),
            );
            return;
        }
        self.seen.push((name.clone(), span(&key)));
        match name.as_str() {
            "base" if value.as_rule() == Rule::string => {
                self.base = Some((unquote(&value), span(&value)))
            }
            "base" => self.error(span(&value), "base must be a quoted path", "not a string"),
            "seeds" => self.seeds = self.seeds(&value),
            "budget" => self.budget = self.positive(&value, "budget"),
            "points" => self.points = self.positive(&value, "points"),
            "threads" => self.threads = self.count(&value, "threads", 1024).map(|t| t as usize),
            "checkpoint_every" => {
                self.checkpoint_every = self.count(&value, "checkpoint_every", u64::MAX >> 11)
            }
            "score_every" => self.score_every = self.count(&value, "score_every", u64::MAX >> 11),
            "keep_checkpoints" => match value.as_str() {
                "true" => self.keep_checkpoints = true,
                "false" => self.keep_checkpoints = false,
                _ => self.error(
                    span(&value),
                    "keep_checkpoints is true or false",
                    "not a truth value",
                ),
            },
            "success" => self.success = self.criterion(&value),
            "metrics" => self.metrics = self.metric_list(&value),
            other => {
                let mut d = Diagnostic::error(span(&key), format!("unknown setting `{other}`"))
                    .label("not a study setting")
                    .help(format!("settings are {}", SETTINGS.join(", ")));
                if let Some(s) = suggest(other, SETTINGS.iter().copied()) {
                    d = d.help(format!("did you mean `{s}`?"));
                }
                self.errors.push(d);
            }
        }
    }

    fn seeds(&mut self, v: &Pair<Rule>) -> Option<Vec<u64>> {
        if v.as_rule() != Rule::list {
            return self
                .count(v, "seeds", MAX_SEEDS)
                .map(|n| (0..n).collect::<Vec<_>>());
        }
        let mut out = vec![];
        for item in v.clone().into_inner() {
            let s = self.number(&item, "a seed")?;
            if s.fract() != 0.0 || !(0.0..9.0e15).contains(&s) {
                self.error(
                    span(&item),
                    "a seed must be a whole number ≥ 0",
                    "not a seed",
                );
                return None;
            }
            if out.contains(&(s as u64)) {
                self.error(span(&item), "this seed is listed twice", "again");
                return None;
            }
            out.push(s as u64);
        }
        if out.is_empty() || out.len() as u64 > MAX_SEEDS {
            self.error(
                span(v),
                format!("seeds must list 1 to {MAX_SEEDS} seeds"),
                "no seeds",
            );
            return None;
        }
        Some(out)
    }

    fn metric(&mut self, p: &Pair<Rule>) -> Option<Metric> {
        let m = Metric::from_name(p.as_str());
        if m.is_none() {
            let mut names: Vec<String> = metric::ALL.iter().map(|m| m.name().into()).collect();
            names.push(format!("{}NAME (a param)", metric::PARAM_PREFIX));
            names.push(format!(
                "{}FIELD (a truth field)",
                metric::FIELD_REL_L2_PREFIX
            ));
            let mut d = Diagnostic::error(span(p), format!("unknown metric `{}`", p.as_str()))
                .label("not a metric")
                .help(format!("metrics are {}", names.join(", ")));
            if let Some(s) = suggest(p.as_str(), names.iter().map(String::as_str)) {
                d = d.help(format!("did you mean `{s}`?"));
            }
            self.errors.push(d);
        }
        m
    }

    fn metric_list(&mut self, v: &Pair<Rule>) -> Option<Vec<Metric>> {
        if v.as_rule() != Rule::list {
            self.error(
                span(v),
                "metrics must be a list, e.g. [track_err, mass_err]",
                "not a list",
            );
            return None;
        }
        let ms: Vec<Option<Metric>> = v.clone().into_inner().map(|p| self.metric(&p)).collect();
        ms.into_iter().collect()
    }

    fn criterion(&mut self, v: &Pair<Rule>) -> Option<Criterion> {
        if v.as_rule() != Rule::criterion {
            self.error(
                span(v),
                "success must be conditions joined by `and`, e.g. status ok and track_err <= 1",
                "not a condition",
            );
            return None;
        }
        let mut c = Criterion {
            status_ok: false,
            bounds: vec![],
        };
        for cond in v.clone().into_inner() {
            if cond.as_rule() == Rule::status_ok {
                c.status_ok = true;
                continue;
            }
            let mut it = cond.into_inner();
            let (m, cmp, x) = (it.next()?, it.next()?, it.next()?);
            let metric = self.metric(&m)?;
            let value = self.number(&x, "a bound")?;
            c.bounds.push(Bound {
                metric,
                cmp: cmp.as_str().to_string(),
                value,
            });
        }
        Some(c)
    }

    fn common(&mut self, p: Pair<Rule>) {
        let s = span(&p);
        if !self.common.is_empty() {
            self.error(s, "a study has one `common` block", "second block");
        }
        for line in p
            .into_inner()
            .filter(|q| q.as_rule() == Rule::override_line)
        {
            self.common.extend(Builder::overrides_of_line(line));
        }
    }

    fn variant(&mut self, p: Pair<Rule>) {
        let mut name = None;
        let mut label = None;
        let mut overrides = vec![];
        for part in p.into_inner() {
            match part.as_rule() {
                Rule::ident => name = Some((part.as_str().to_string(), span(&part))),
                Rule::string => label = Some(unquote(&part)),
                Rule::override_line => overrides.extend(Builder::overrides_of_line(part)),
                _ => {}
            }
        }
        let (name, s) = name.expect("variant has a name");
        if let Some(first) = self.variants.iter().find(|v| v.0 == name).map(|v| v.3) {
            self.errors.push(
                Diagnostic::error(s, format!("variant `{name}` is defined twice"))
                    .label("defined again")
                    .note(first, "first defined here"),
            );
            return;
        }
        let label = label.unwrap_or_else(|| name.clone());
        self.variants.push((name, label, overrides, s));
    }

    fn overrides_of_line(line: Pair<Rule>) -> Vec<(Override, Span)> {
        let s = span(&line);
        let mut it = line.into_inner();
        let key = it.next().expect("key").as_str().to_string();
        let value = it.next().expect("value").as_str().trim().to_string();
        vec![(Override { key, value }, s)]
    }

    fn table(&mut self, p: Pair<Rule>) {
        let s = span(&p);
        let mut it = p.into_inner().filter(|q| q.as_rule() != Rule::kw_table);
        let name = it.next().expect("table name").as_str().to_string();
        let mut label = name.clone();
        let mut members = vec![];
        for part in it {
            match part.as_rule() {
                Rule::string => label = unquote(&part),
                _ => members.push((part.as_str().to_string(), span(&part))),
            }
        }
        if self.tables.iter().any(|t| t.0 == name) {
            self.error(s, format!("table `{name}` is defined twice"), "again");
            return;
        }
        self.tables.push((name, label, members, s));
    }

    fn finish(
        mut self,
        name: String,
        path: &Path,
        dir: &Path,
        source: Source,
    ) -> Result<Study, Vec<Diagnostic>> {
        let end = Span {
            start: source.text.len(),
            end: source.text.len(),
        };
        let base = match self.base.take() {
            Some((b, s)) => {
                let p = lexical_join(dir, &b);
                if !p.is_file() {
                    self.error(
                        s,
                        format!("base spec `{b}` does not exist (a relative path starts at the study file's directory)"),
                        "no such file",
                    );
                }
                p
            }
            None => {
                self.errors.push(
                    Diagnostic::error(end, "the study names no base spec")
                        .label("expected `base = \"path/to/spec.pinn\"`"),
                );
                PathBuf::new()
            }
        };
        if self.variants.is_empty() {
            self.errors.push(
                Diagnostic::error(end, "the study has no variants")
                    .label("expected `variant NAME { ... }`")
                    .help("`variant reference {}` runs the base spec as it is"),
            );
        }
        let variants: Vec<Variant> = self
            .variants
            .iter()
            .map(|(n, l, own, _)| Variant {
                name: n.clone(),
                label: l.clone(),
                overrides: self.common.iter().chain(own).map(|o| o.0.clone()).collect(),
                spans: self.common.iter().chain(own).map(|o| o.1).collect(),
            })
            .collect();
        let mut tables = vec![];
        for (tname, label, members, _) in std::mem::take(&mut self.tables) {
            let mut idx = vec![];
            for (m, s) in members {
                match variants.iter().position(|v| v.name == m) {
                    Some(i) => idx.push(i),
                    None => {
                        let mut d = Diagnostic::error(s, format!("no variant named `{m}`"))
                            .label("not defined in this study");
                        if let Some(x) = suggest(&m, variants.iter().map(|v| v.name.as_str())) {
                            d = d.help(format!("did you mean `{x}`?"));
                        }
                        self.errors.push(d);
                    }
                }
            }
            tables.push(Table {
                name: tname,
                label,
                variants: idx,
            });
        }
        if tables.is_empty() {
            tables.push(Table {
                name: name.clone(),
                label: name.clone(),
                variants: (0..variants.len()).collect(),
            });
        }
        if !self.errors.is_empty() {
            return Err(self.errors);
        }
        Ok(Study {
            name,
            path: path.to_path_buf(),
            base,
            seeds: self.seeds.unwrap_or_else(|| (0..3).collect()),
            budget: self.budget.unwrap_or(1.0),
            points: self.points.unwrap_or(1.0),
            threads: self.threads.unwrap_or(1),
            checkpoint_every: self.checkpoint_every,
            keep_checkpoints: self.keep_checkpoints,
            score_every: self.score_every,
            success_given: self.success.is_some(),
            metrics_given: self.metrics.is_some(),
            success: self.success.unwrap_or_default(),
            metrics: self.metrics.unwrap_or_else(default_metrics),
            variants,
            tables,
            source,
        })
    }
}

/// A pest error in words: what was expected where.
fn syntax_error(text: &str, e: &pest::error::Error<Rule>) -> Diagnostic {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(text.len());
    let wanted: Vec<&str> = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut w: Vec<&str> = positives.iter().filter_map(|r| words(*r)).collect();
            w.sort();
            w.dedup();
            w
        }
        ErrorVariant::CustomError { .. } => vec![],
    };
    // Literals tried at the same place (the `}` closing a block, the `=` of a setting).
    let tokens: Vec<String> = e
        .parse_attempts()
        .filter(|a| a.max_position == pos)
        .map(|a| {
            let mut t: Vec<String> = a
                .expected_tokens()
                .iter()
                .map(|t| t.to_string())
                .filter(|t| {
                    !t.is_empty()
                        && t.chars()
                            .all(|c| c.is_ascii_punctuation() && !"#_-\"".contains(c))
                })
                .map(|t| format!("`{t}`"))
                .collect();
            t.sort();
            t.dedup();
            t
        })
        .unwrap_or_default();
    let wanted: Vec<&str> = wanted
        .into_iter()
        .chain(tokens.iter().map(String::as_str))
        .collect();
    let rest = &text[pos..];
    // The token as the spec language's syntax errors cut it (a word, a number, an operator).
    let len = crate::lang::parse::syntax_error::token_len(rest);
    let found = if rest.is_empty() {
        "the end of the file".to_string()
    } else if rest.starts_with('\n') {
        "the end of the line".to_string()
    } else {
        format!("`{}`", &rest[..len])
    };
    let expected = match wanted.len() {
        0 => "something else".to_string(),
        _ => crate::lang::diag::one_of(&wanted),
    };
    Diagnostic::error(
        Span {
            start: pos,
            end: pos + len,
        },
        format!("expected {expected}, found {found}"),
    )
    .label(format!("expected {expected}"))
    .help("a study file has lines `name = value`, `variant NAME \"label\" { key = value }`, `common { ... }` and `table NAME \"label\": variant, ...`")
}

fn words(r: Rule) -> Option<&'static str> {
    Some(match r {
        Rule::setting => "a setting, variant or table",
        Rule::ident => "a name",
        Rule::key => "a setting name",
        Rule::override_line => "an override `name = value`",
        Rule::raw => "a value",
        Rule::number => "a number",
        Rule::string => "a quoted string",
        Rule::list => "a list",
        Rule::criterion | Rule::status_ok | Rule::comparison => "a condition",
        Rule::cmp => "a comparison (<=, <, >=, >)",
        Rule::EOI => "the end of the file",
        _ => return None,
    })
}

/// `dir/rel` with `x/..` pairs folded (`studies/../specs/a.pinn` → `specs/a.pinn`), so the
/// command lines of runs read as a person would type them. Only names are folded, never
/// a `..` that climbs out of `dir`'s start.
fn lexical_join(dir: &Path, rel: &str) -> PathBuf {
    use std::path::Component;
    let joined = dir.join(rel);
    let mut out: Vec<Component> = vec![];
    for c in joined.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out.iter().collect()
}
