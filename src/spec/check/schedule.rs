//! The train block's phases: each phase's optimiser (`adam(...)`, `lbfgs(...)`), its time
//! window or curriculum of windows, the loss terms it trains, and its batch, warm-up, ramp
//! and balance settings; and the combinations an optimiser cannot run.

use super::Checker;
use super::values::item_spans;
use crate::spec::ast::{self, Expr, ExprKind, Object, SValue, Span};
use crate::spec::diag::{Diagnostic, suggest};
use crate::spec::model::{Balance, LrSchedule, Optimizer, Phase, Windows};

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
            let mut window: Option<(f64, Span)> = None;
            // The windows, the list's span and each window's span.
            let mut windows: Option<(Vec<f64>, Span, Vec<Span>)> = None;
            let mut split: Option<(Vec<u64>, Span)> = None;
            let mut losses: Option<Vec<usize>> = None;
            let mut resample = true;
            let mut warmup: Option<(u64, Span)> = None;
            let mut ramp: Option<(u64, Span)> = None;
            let mut balance: Option<(Balance, Span)> = None;
            for e in &p.entries {
                match (&e.key, &e.value) {
                    (None, SValue::Object(o)) => {
                        if optimizer.is_some() {
                            self.err(
                                Diagnostic::error(o.span, "a phase has one optimiser")
                                    .label("second optimiser"),
                            );
                        } else {
                            optimizer_given = true;
                            optimizer = self.optimizer(o);
                        }
                    }
                    (None, v) => {
                        self.err(Diagnostic::error(v.span(), "expected an optimiser (`adam(...)`, `lbfgs(...)`) or `name = value`").label("not a phase entry"));
                    }
                    (Some(k), v) => match k.text.as_str() {
                        "window" => {
                            if let Some(w) = self.svalue_number(v, "the window") {
                                window = Some((w, v.span()));
                            }
                        }
                        "windows" => {
                            if let Some(ws) = self.number_list(v, "curriculum windows") {
                                let at = item_spans(v, ws.len());
                                windows = Some((ws, v.span(), at));
                            }
                        }
                        "split" => {
                            if let Some(ws) = self.count_list(v, "steps per stage") {
                                split =
                                    Some((ws.into_iter().map(|s| s as u64).collect(), v.span()));
                            }
                        }
                        "losses" => {
                            if let Some(ns) = self.name_list(v, "a loss term") {
                                let mut idx = vec![];
                                for n in ns {
                                    match self.losses_names.iter().position(|l| *l == n.text) {
                                        Some(i) => idx.push(i),
                                        None => {
                                            let mut d = Diagnostic::error(
                                                n.span,
                                                format!("no loss term named `{}`", n.text),
                                            )
                                            .label("not a loss term");
                                            if let Some(s) = suggest(
                                                &n.text,
                                                self.losses_names.iter().map(String::as_str),
                                            ) {
                                                d = d.help(format!("did you mean `{s}`?"));
                                            }
                                            self.err(d);
                                        }
                                    }
                                }
                                losses = Some(idx);
                            }
                        }
                        "batch" => {
                            if let Some(w) = self.word(v, &["resample", "fixed"]) {
                                resample = w == "resample";
                            }
                        }
                        "warmup" => warmup = self.step_count(v, "the warm-up"),
                        "ramp" => ramp = self.step_count(v, "the window ramp"),
                        "balance" => balance = self.balance(v),
                        _ => self.unknown_key(
                            k,
                            "a phase",
                            &[
                                "window", "windows", "split", "losses", "batch", "warmup", "ramp",
                                "balance",
                            ],
                        ),
                    },
                }
            }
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
            if matches!(optimizer, Optimizer::Lbfgs { .. })
                && resample
                && p.entries
                    .iter()
                    .any(|e| e.key.as_ref().is_some_and(|k| k.text == "batch"))
            {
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

    fn optimizer(&mut self, o: &Object) -> Option<Optimizer> {
        // The known settings given, and the ones a misspelt key was taken for: a missing
        // `steps` is not reported again when `setps` was already suggested to be it.
        let mut suggested: Vec<String> = vec![];
        let mut get = |this: &mut Self, keys: &[&str]| -> Vec<(String, SValue)> {
            let mut out = vec![];
            for a in &o.args {
                match &a.key {
                    Some(k) if keys.contains(&k.text.as_str()) => {
                        out.push((k.text.clone(), a.value.clone()))
                    }
                    Some(k) => suggested.extend(this.unknown_key_suggesting(k, &o.name.text, keys)),
                    None => {
                        this.err(
                            Diagnostic::error(a.value.span(), "expected `name = value`")
                                .label(format!("{} settings are named", o.name.text)),
                        );
                    }
                }
            }
            out
        };
        match o.name.text.as_str() {
            "adam" => {
                let args = get(self, &["steps", "lr", "clip"]);
                let mut steps = None;
                let mut lr = LrSchedule::Constant(1e-3);
                let mut clip = None;
                for (k, v) in &args {
                    match k.as_str() {
                        "steps" => steps = self.svalue_count(v, "Adam steps"),
                        "clip" => {
                            let c = self.svalue_number(v, "the clipping norm")?;
                            if !(c > 0.0 && c.is_finite()) {
                                self.err(
                                    Diagnostic::error(
                                        v.span(),
                                        "the clipping norm must be a positive number",
                                    )
                                    .label("not a positive norm"),
                                );
                                return None;
                            }
                            clip = Some(c);
                        }
                        _ => lr = self.lr(v)?,
                    }
                }
                let Some(steps) = steps else {
                    if !args.iter().any(|(k, _)| k == "steps")
                        && !suggested.iter().any(|k| k == "steps")
                    {
                        self.err(
                            Diagnostic::error(o.span, "adam(...) needs `steps`")
                                .label("how many steps?"),
                        );
                    }
                    return None;
                };
                Some(Optimizer::Adam { steps, lr, clip })
            }
            "lbfgs" => {
                let args = get(
                    self,
                    &[
                        "max_iter",
                        "history",
                        "line_search",
                        "tolerance_grad",
                        "tolerance_change",
                        "lr",
                    ],
                );
                let (mut max_iter, mut history, mut strong_wolfe) = (None, 50usize, true);
                let (mut tolerance_grad, mut tolerance_change, mut lr) = (1e-7, 1e-9, 1.0);
                for (k, v) in &args {
                    match k.as_str() {
                        "max_iter" => max_iter = self.svalue_count(v, "L-BFGS iterations"),
                        "history" => history = self.svalue_count(v, "the L-BFGS history")? as usize,
                        "line_search" => {
                            strong_wolfe =
                                self.word(v, &["strong_wolfe", "none"])? == "strong_wolfe"
                        }
                        "tolerance_grad" => {
                            tolerance_grad = self.svalue_number(v, "a tolerance")?
                        }
                        "tolerance_change" => {
                            tolerance_change = self.svalue_number(v, "a tolerance")?
                        }
                        _ => lr = self.svalue_number(v, "a step length")?,
                    }
                }
                let Some(max_iter) = max_iter else {
                    if !args.iter().any(|(k, _)| k == "max_iter")
                        && !suggested.iter().any(|k| k == "max_iter")
                    {
                        self.err(
                            Diagnostic::error(o.span, "lbfgs(...) needs `max_iter`")
                                .label("how many iterations?"),
                        );
                    }
                    return None;
                };
                Some(Optimizer::Lbfgs {
                    max_iter,
                    history,
                    strong_wolfe,
                    tolerance_grad,
                    tolerance_change,
                    lr,
                })
            }
            other => {
                let mut d = Diagnostic::error(o.name.span, format!("unknown optimiser `{other}`"))
                    .label("expected adam(...) or lbfgs(...)");
                if let Some(s) = suggest(other, ["adam", "lbfgs"]) {
                    d = d.help(format!("did you mean `{s}`?"));
                }
                self.err(d);
                None
            }
        }
    }

    fn lr(&mut self, v: &SValue) -> Option<LrSchedule> {
        let cosine_args: Option<Vec<&Expr>> = match v {
            SValue::Expr(Expr {
                kind: ExprKind::Call(f, args),
                ..
            }) if f.text == "cosine" => Some(args.iter().collect()),
            SValue::Object(o) if o.name.text == "cosine" => o
                .args
                .iter()
                .map(|a| match (&a.key, &a.value) {
                    (_, SValue::Expr(e)) => Some(e),
                    _ => None,
                })
                .collect(),
            _ => None,
        };
        match cosine_args {
            Some(args) if args.len() == 2 => {
                let from = self.setting_number(args[0], "the initial learning rate")?;
                let to = self.setting_number(args[1], "the final learning rate")?;
                Some(LrSchedule::Cosine { from, to })
            }
            Some(_) => {
                self.err(
                    Diagnostic::error(
                        v.span(),
                        "cosine(...) takes the initial and the final learning rate",
                    )
                    .label("e.g. cosine(1e-3, 0)"),
                );
                None
            }
            None => {
                let lr = self.svalue_number(v, "the learning rate")?;
                if lr <= 0.0 {
                    self.err(
                        Diagnostic::error(v.span(), "the learning rate must be positive")
                            .label(format!("{lr}")),
                    );
                    return None;
                }
                Some(LrSchedule::Constant(lr))
            }
        }
    }
}
