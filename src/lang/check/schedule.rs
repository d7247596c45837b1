//! The train block's phases: each phase's optimiser (`adam(...)`, `lbfgs(...)`), its time
//! window or curriculum of windows, the loss terms it trains, and its batch, warm-up, ramp
//! and balance settings; and the combinations an optimiser cannot run.

use std::ops::ControlFlow;

use super::Checker;
use super::settings::{Block, Entry, Key, Kind, Positional, Settings};
use super::values::item_spans;
use crate::lang::ast::{self, SValue, Span};
use crate::lang::diag::{Diagnostic, suggest};
use crate::lang::model::{Balance, OperandPrecision, Optimiser, Phase, Plateau, Windows};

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
        Key::new("until", Kind::Custom),
        Key::new("precision", Kind::Word(&["f32", "bf16", "bf16x3"])),
        Key::new("params", Kind::Word(&["trained", "frozen"])),
        Key::new("param_lr", Kind::Number("the params' learning rate")),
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
        let time = match self.time {
            Some(t) => (self.coords[t].lo, self.coords[t].hi),
            None => (0.0, 0.0),
        };
        let mut seen = vec![];
        let mut out = vec![];
        for p in ps {
            self.unique_in(&mut seen, &p.name, "phase");
            out.extend(self.phase(p, time));
        }
        out
    }

    /// One phase, within the time domain `time` (lower and upper bound); `None` when it has
    /// mistakes that leave it without an optimiser or without windows (all reported).
    fn phase(&mut self, p: &ast::Phase, time: (f64, f64)) -> Option<Phase> {
        let mut optimiser = None;
        // An optimiser that was given but is wrong has been reported already.
        let mut optimiser_given = false;
        let mut losses: Option<Vec<usize>> = None;
        let mut balance: Option<(Balance, Span)> = None;
        let mut until: Option<(Plateau, Span)> = None;
        let s = self.settings_with(&PHASE, &p.entries, |this, entry| {
            match entry {
                Entry::Positional(SValue::Object(o)) => {
                    if optimiser.is_some() {
                        this.err(
                            Diagnostic::error(o.span, "a phase has one optimiser")
                                .label("second optimiser"),
                        );
                    } else {
                        optimiser_given = true;
                        optimiser = this.optimiser(o);
                    }
                }
                Entry::Positional(v) => {
                    this.err(
                        Diagnostic::error(
                            v.span(),
                            "expected an optimiser (`adam(...)`, `lbfgs(...)`) or `name = value`",
                        )
                        .label("not a phase entry"),
                    );
                }
                Entry::Key(k, v) if k.text == "losses" => {
                    if let Some(idx) = this.loss_indices(v) {
                        losses = Some(idx);
                    }
                }
                Entry::Key(k, v) if k.text == "until" => until = this.plateau(v),
                // `balance`, the last custom key.
                Entry::Key(_, v) => balance = this.balance(v),
            }
            ControlFlow::Continue(())
        });
        let Some(optimiser) = optimiser else {
            if !optimiser_given {
                self.err(
                    Diagnostic::error(
                        p.name.span,
                        format!("phase `{}` has no optimiser", p.name.text),
                    )
                    .label("add adam(steps = ..., lr = ...) or lbfgs(max_iter = ...)"),
                );
            }
            return None;
        };
        let windows = self.windows(&s, &optimiser, time)?;
        let warmup: Option<(u64, Span)> = s.count("warmup").zip(s.span("warmup"));
        let ramp: Option<(u64, Span)> = s.count("ramp").zip(s.span("ramp"));
        let resample = s.word("batch").is_none_or(|w| w == "resample");
        let lbfgs = matches!(optimiser, Optimiser::Lbfgs { .. });
        if lbfgs && resample && s.given("batch") {
            self.err(
                Diagnostic::error(
                    s.span("batch").unwrap_or(p.name.span),
                    "L-BFGS needs one fixed batch",
                )
                .label("batch = resample is not possible here"),
            );
        }
        if !lbfgs && !resample {
            // It was once accepted and ignored: Adam redrew every step all the same.
            let at = s.span("batch").unwrap_or(p.name.span);
            self.err(
                Diagnostic::error(at, "Adam phases redraw their points every step")
                    .label("batch = fixed is not possible here")
                    .help(
                        "to keep points between steps, give the term `adaptive(...)` (redrawn \
                         where the residual is large, every few steps); an L-BFGS phase \
                         trains one fixed batch",
                    ),
            );
        }
        if let (true, Some((n, sp))) = (lbfgs, warmup)
            && n > 0
        {
            self.err(
                Diagnostic::error(sp, "L-BFGS has no learning-rate schedule to warm up")
                    .label("only Adam phases take `warmup`"),
            );
        }
        if let (true, Some((_, sp))) = (lbfgs, balance) {
            self.err(
                Diagnostic::error(sp, "L-BFGS keeps its term weights fixed")
                    .label("only Adam phases take `balance`")
                    .help("the weights an Adam phase balanced carry over to the phases after it"),
            );
        }
        if let (true, Some((_, sp))) = (lbfgs, until) {
            self.err(
                Diagnostic::error(sp, "L-BFGS stops by its own tolerances")
                    .label("only Adam phases take `until`")
                    .help("lbfgs(tolerance_grad = ..., tolerance_change = ...) end it early"),
            );
        }
        if let (Windows::Fixed(_), Some((n, sp))) = (&windows, ramp)
            && n > 0
        {
            self.err(
                Diagnostic::error(sp, "a window ramp needs `windows = [...]`")
                    .label("one window: nothing to ramp between")
                    .help("the ramp widens the window gradually from one stage's to the next's"),
            );
        }
        let param_rate = self.param_rate(&s, &optimiser)?;
        Some(Phase {
            name: p.name.text.clone(),
            optimiser,
            windows,
            losses: losses.unwrap_or_else(|| (0..self.losses_names.len()).collect()),
            resample: resample && !lbfgs,
            warmup: warmup.map_or(0, |w| w.0),
            ramp: ramp.map_or(0, |w| w.0),
            balance: balance.map(|b| b.0),
            until: until.map(|u| u.0),
            precision: s.word("precision").map(|w| match w {
                "bf16" => OperandPrecision::Bf16,
                "bf16x3" => OperandPrecision::Bf16x3,
                _ => OperandPrecision::Full,
            }),
            param_rate,
            span: p.span,
        })
    }

    /// The params' rate as a multiple of the weights' (see [`Phase::param_rate`]): `params
    /// = frozen` is 0, `param_lr = r` is r over the weights' initial rate (so a schedule or a
    /// guard's back-off scales both alike).
    fn param_rate(&mut self, s: &Settings, optimiser: &Optimiser) -> Option<f64> {
        let frozen = s.word("params") == Some("frozen");
        let Some(r) = s.number("param_lr") else {
            return Some(if frozen { 0.0 } else { 1.0 });
        };
        let sp = s.span("param_lr").expect("given");
        let base = match optimiser {
            Optimiser::Adam { lr, .. } => lr.initial(),
            Optimiser::Lbfgs { .. } => {
                self.err(
                    Diagnostic::error(sp, "L-BFGS has no learning rate to set for the params")
                        .label("only Adam phases take `param_lr`")
                        .help("`params = frozen` keeps them fixed in an L-BFGS phase"),
                );
                return None;
            }
        };
        if frozen {
            self.err(
                Diagnostic::error(sp, "frozen params have no learning rate")
                    .label("`params = frozen` is also given"),
            );
            return None;
        }
        if !(r > 0.0) || base <= 0.0 {
            self.err(
                Diagnostic::error(sp, "the params' learning rate must be positive")
                    .label(format!("{r}"))
                    .help("`params = frozen` keeps them fixed"),
            );
            return None;
        }
        Some(r / base)
    }

    /// A phase's time window (`window = w`, the whole time domain without one) or curriculum
    /// (`windows = [...]`, optionally `split = [...]`).
    fn windows(
        &mut self,
        s: &Settings,
        optimiser: &Optimiser,
        (t_lo, t_hi): (f64, f64),
    ) -> Option<Windows> {
        let window = s.number("window").zip(s.span("window"));
        match (window, s.value("windows")) {
            (Some(_), Some(v)) => {
                self.err(
                    Diagnostic::error(v.span(), "give either `window` or `windows`, not both")
                        .label("second window setting"),
                );
                None
            }
            (Some((w, sp)), None) => {
                if !(w >= t_lo && w <= t_hi) {
                    self.err(
                        Diagnostic::error(
                            sp,
                            format!("window {w} is outside the time domain [{t_lo}, {t_hi}]"),
                        )
                        .label("out of range"),
                    );
                }
                Some(Windows::Fixed(w))
            }
            (None, None) => Some(Windows::Fixed(t_hi)),
            (None, Some(v)) => {
                let Optimiser::Adam { steps, .. } = *optimiser else {
                    self.err(
                        Diagnostic::error(
                            v.span(),
                            "L-BFGS runs on one fixed batch: give it one `window`",
                        )
                        .label("a curriculum needs Adam"),
                    );
                    return None;
                };
                let ws = s.numbers("windows").expect("decoded");
                self.curriculum(s, ws, v, steps, (t_lo, t_hi))
            }
        }
    }

    /// The stages of a curriculum: the windows `ws` (written as `v`) with the phase's `steps`
    /// split over them, equally or as `split` says.
    fn curriculum(
        &mut self,
        s: &Settings,
        ws: Vec<f64>,
        v: &SValue,
        steps: u64,
        (t_lo, t_hi): (f64, f64),
    ) -> Option<Windows> {
        let (sp, at) = (v.span(), item_spans(v, ws.len()));
        if ws.is_empty() {
            self.err(Diagnostic::error(sp, "empty list of windows").label("no stages"));
            return None;
        }
        if let Some(i) = ws.iter().position(|w| !(*w >= t_lo && *w <= t_hi)) {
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
                    .label(format!(
                        "{} is not above the window before it, {}",
                        ws[i],
                        ws[i - 1]
                    ))
                    .help(
                        "each stage widens the time window: list the windows in increasing order",
                    ),
            );
        }
        let split: Option<(Vec<u64>, Span)> = s
            .counts("split")
            .map(|ns| ns.into_iter().map(|n| n as u64).collect())
            .zip(s.span("split"));
        let per: Vec<u64> = match split {
            Some((split, ssp)) => {
                if split.len() != ws.len() || split.iter().sum::<u64>() != steps {
                    self.err(
                        Diagnostic::error(ssp, format!("the split must give one step count per window ({}) summing to the phase's {steps} steps", ws.len()))
                            .label(format!("{} counts summing to {}", split.len(), split.iter().sum::<u64>())),
                    );
                    return None;
                }
                split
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
            return None;
        }
        Some(Windows::Stages(ws.into_iter().zip(per).collect()))
    }

    /// The loss terms a phase's `losses = [...]` names (the names found, when some are not).
    fn loss_indices(&mut self, v: &SValue) -> Option<Vec<usize>> {
        let ns = self.name_list(v, "a loss term")?;
        if ns.is_empty() {
            // A phase of no terms has no loss to descend: it would train nothing and report
            // success.
            self.err(
                Diagnostic::error(v.span(), "a phase needs at least one loss term")
                    .label("no terms: this phase would train nothing"),
            );
            return None;
        }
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
