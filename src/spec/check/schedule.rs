//! The train block's phases: each phase's optimiser (`adam(...)`, `lbfgs(...)`), its time
//! window or curriculum of windows, the loss terms it trains, and its batch, warm-up, ramp
//! and balance settings; and the combinations an optimiser cannot run.

use std::ops::ControlFlow;

use super::Checker;
use super::settings::{Block, Entry, Key, Kind, Positional};
use super::values::item_spans;
use crate::spec::ast::{self, SValue, Span};
use crate::spec::diag::{Diagnostic, suggest};
use crate::spec::model::{Balance, Optimizer, Phase, Windows};

/// A phase's entries: its optimiser is the one value without a key.
const PHASE: Block = Block::new(
    "a phase",
    &[
        Key::new("window", Kind::Number("the window")).keep(),
        Key::new("windows", Kind::Numbers("curriculum windows")).keep(),
        Key::new("split", Kind::Counts("steps per stage")).keep(),
        Key::new("losses", Kind::Custom),
        Key::new("batch", Kind::Word(&["resample", "fixed"])).keep(),
        Key::new("warmup", Kind::Steps("the warm-up")),
        Key::new("ramp", Kind::Steps("the window ramp")),
        Key::new("balance", Kind::Custom),
    ],
    Positional::Custom,
);

impl<'a> Checker<'a> {
    pub(super) fn phases(&mut self, ps: &[ast::Phase], span: Span) -> Vec<Phase> {
        if ps.is_empty() {
            self.err(
                Diagnostic::error(span, "the train block has no phases")
                    .label("add `phase name: adam(steps = ..., lr = ...)`"),
            );
        }
        let (t_lo, t_hi) = match self.time {
            Some(t) => (self.coords[t].lo, self.coords[t].hi),
            None => (0.0, 0.0),
        };
        let mut seen = vec![];
        let mut out = vec![];
        for p in ps {
            self.unique_in(&mut seen, &p.name, "phase");
            let mut optimizer = None;
            // An optimiser that was given but is wrong has been reported already.
            let mut optimizer_given = false;
            let mut losses: Option<Vec<usize>> = None;
            let mut balance: Option<(Balance, Span)> = None;
            let s = self.settings_with(&PHASE, &p.entries, |this, entry| {
                match entry {
                    Entry::Positional(SValue::Object(o)) => {
                        if optimizer.is_some() {
                            this.err(
                                Diagnostic::error(o.span, "a phase has one optimiser")
                                    .label("second optimiser"),
                            );
                        } else {
                            optimizer_given = true;
                            optimizer = this.optimizer(o);
                        }
                    }
                    Entry::Positional(v) => {
                        this.err(Diagnostic::error(v.span(), "expected an optimiser (`adam(...)`, `lbfgs(...)`) or `name = value`").label("not a phase entry"));
                    }
                    Entry::Key(k, v) if k.text == "losses" => {
                        if let Some(idx) = this.loss_indices(v) {
                            losses = Some(idx);
                        }
                    }
                    // `balance`, the other custom key.
                    Entry::Key(_, v) => balance = this.balance(v),
                }
                ControlFlow::Continue(())
            });
            let window: Option<(f64, Span)> = s.number("window").zip(s.span("window"));
            // The windows, the list's span and each window's span.
            let windows: Option<(Vec<f64>, Span, Vec<Span>)> =
                s.numbers("windows").zip(s.value("windows")).map(|(ws, v)| {
                    let at = item_spans(v, ws.len());
                    (ws, v.span(), at)
                });
            let split: Option<(Vec<u64>, Span)> = s
                .counts("split")
                .map(|ws| ws.into_iter().map(|s| s as u64).collect())
                .zip(s.span("split"));
            let resample = s.word("batch").is_none_or(|w| w == "resample");
            let warmup: Option<(u64, Span)> = s.count("warmup").zip(s.span("warmup"));
            let ramp: Option<(u64, Span)> = s.count("ramp").zip(s.span("ramp"));
            let Some(optimizer) = optimizer else {
                if optimizer_given {
                    continue;
                }
                self.err(
                    Diagnostic::error(
                        p.name.span,
                        format!("phase `{}` has no optimiser", p.name.text),
                    )
                    .label("add adam(steps = ..., lr = ...) or lbfgs(max_iter = ...)"),
                );
                continue;
            };
            let in_range = |w: f64| w >= t_lo && w <= t_hi;
            let windows = match (window, windows) {
                (Some(_), Some((_, sp, _))) => {
                    self.err(
                        Diagnostic::error(sp, "give either `window` or `windows`, not both")
                            .label("second window setting"),
                    );
                    continue;
                }
                (Some((w, sp)), None) => {
                    if !in_range(w) {
                        self.err(
                            Diagnostic::error(
                                sp,
                                format!("window {w} is outside the time domain [{t_lo}, {t_hi}]"),
                            )
                            .label("out of range"),
                        );
                    }
                    Windows::Fixed(w)
                }
                (None, None) => Windows::Fixed(t_hi),
                (None, Some((ws, sp, at))) => {
                    let Optimizer::Adam { steps, .. } = optimizer else {
                        self.err(
                            Diagnostic::error(
                                sp,
                                "L-BFGS runs on one fixed batch: give it one `window`",
                            )
                            .label("a curriculum needs Adam"),
                        );
                        continue;
                    };
                    if ws.is_empty() {
                        self.err(Diagnostic::error(sp, "empty list of windows").label("no stages"));
                        continue;
                    }
                    if let Some(i) = ws.iter().position(|w| !in_range(*w)) {
                        self.err(
                            Diagnostic::error(
                                at[i],
                                format!(
                                    "window {} is outside the time domain [{t_lo}, {t_hi}]",
                                    ws[i]
                                ),
                            )
                            .label("out of range"),
                        );
                    }
                    if let Some(i) = (1..ws.len()).find(|&i| ws[i] <= ws[i - 1]) {
                        self.err(
                            Diagnostic::error(at[i], "curriculum windows must increase")
                                .label(format!("{} is not above the window before it, {}", ws[i], ws[i - 1]))
                                .help("each stage widens the time window: list the windows in increasing order"),
                        );
                    }
                    let per = match split {
                        Some((s, ssp)) => {
                            if s.len() != ws.len() || s.iter().sum::<u64>() != steps {
                                self.err(
                                    Diagnostic::error(ssp, format!("the split must give one step count per window ({}) summing to the phase's {steps} steps", ws.len()))
                                        .label(format!("{} counts summing to {}", s.len(), s.iter().sum::<u64>())),
                                );
                                continue;
                            }
                            s
                        }
                        None => {
                            // Equal split; any remainder goes to the earliest stages.
                            let n = ws.len() as u64;
                            (0..n)
                                .map(|i| steps / n + u64::from(i < steps % n))
                                .collect()
                        }
                    };
                    if per.contains(&0) {
                        self.err(
                            Diagnostic::error(sp, "a curriculum stage would get 0 steps")
                                .label(format!("{steps} steps over {} stages", ws.len())),
                        );
                        continue;
                    }
                    Windows::Stages(ws.into_iter().zip(per).collect())
                }
            };
            if matches!(optimizer, Optimizer::Lbfgs { .. }) && resample && s.given("batch") {
                self.err(
                    Diagnostic::error(p.name.span, "L-BFGS needs one fixed batch")
                        .label("batch = resample is not possible here"),
                );
            }
            if let (Optimizer::Lbfgs { .. }, Some((n, sp))) = (&optimizer, warmup)
                && n > 0
            {
                self.err(
                    Diagnostic::error(sp, "L-BFGS has no learning-rate schedule to warm up")
                        .label("only Adam phases take `warmup`"),
                );
            }
            if let (Optimizer::Lbfgs { .. }, Some((_, sp))) = (&optimizer, balance) {
                self.err(
                    Diagnostic::error(sp, "L-BFGS keeps its term weights fixed")
                        .label("only Adam phases take `balance`")
                        .help(
                            "the weights an Adam phase balanced carry over to the phases after it",
                        ),
                );
            }
            if let (Windows::Fixed(_), Some((n, sp))) = (&windows, ramp)
                && n > 0
            {
                self.err(
                    Diagnostic::error(sp, "a window ramp needs `windows = [...]`")
                        .label("one window: nothing to ramp between")
                        .help(
                            "the ramp widens the window gradually from one stage's to the next's",
                        ),
                );
            }
            let resample = resample && !matches!(optimizer, Optimizer::Lbfgs { .. });
            let losses = losses.unwrap_or_else(|| (0..self.losses_names.len()).collect());
            out.push(Phase {
                name: p.name.text.clone(),
                optimizer,
                windows,
                losses,
                resample,
                warmup: warmup.map_or(0, |w| w.0),
                ramp: ramp.map_or(0, |w| w.0),
                balance: balance.map(|b| b.0),
                span: p.span,
            });
        }
        out
    }

    /// The loss terms a phase's `losses = [...]` names (the names found, when some are not).
    fn loss_indices(&mut self, v: &SValue) -> Option<Vec<usize>> {
        let ns = self.name_list(v, "a loss term")?;
        let mut idx = vec![];
        for n in ns {
            match self.losses_names.iter().position(|l| *l == n.text) {
                Some(i) => idx.push(i),
                None => {
                    let mut d =
                        Diagnostic::error(n.span, format!("no loss term named `{}`", n.text))
                            .label("not a loss term");
                    if let Some(s) = suggest(&n.text, self.losses_names.iter().map(String::as_str))
                    {
                        d = d.help(format!("did you mean `{s}`?"));
                    }
                    self.err(d);
                }
            }
        }
        Some(idx)
    }
}
