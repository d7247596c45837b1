//! Monitors (`monitor wet = max(h) on times(8) x grid(256)`) and the train block's guard
//! (`guard wet >= 0.05, every = 25, retries = 4`): the first room split out of the checker.

use std::ops::ControlFlow;

use super::settings::{Block, Entry, Key, Kind, Positional};
use super::{Checker, Cx, What};
use crate::expr::CmpOp;
use crate::lang::ast::{self, Arg, BinOp, Expr, ExprKind, Item, Name, Points, SValue, Span};
use crate::lang::diag::{Diagnostic, suggest};
use crate::lang::model::{
    Exhausted, Guard, GuardCondition, Monitor, Optimiser, Phase, PointSet, Reduce, RetriesPer,
    Watched,
};

/// The guard's settings; a wrong value leaves the default (or an earlier value) in place.
const GUARD: Block = Block::new(
    "a guard",
    &[
        Key::new("every", Kind::Count("the steps between checks")).keep(),
        Key::new("retries", Kind::CountOrZero("the retries")).keep(),
        // `per = stage`; without it the retries count per phase (`phase` is a keyword, not a
        // value the grammar reads).
        Key::new("per", Kind::Word(&["stage"])).keep(),
        // `exhausted = stop`; without it the run trains on when the retries are used up.
        Key::new("exhausted", Kind::Word(&["stop"])).keep(),
        Key::new("backoff", Kind::Custom),
        Key::new("cooldown", Kind::CountOrZero("the cool-down")).keep(),
        Key::new("confirm", Kind::CountOrZero("the confirming checks")).keep(),
        Key::new("phases", Kind::Custom),
    ],
    Positional::Error("expected `name = value`", "not a guard setting"),
);

impl Checker<'_> {
    /// Every `monitor` item of the file, in source order.
    pub(super) fn monitors(&mut self) -> Vec<Monitor> {
        let mut seen = vec![];
        let mut out = vec![];
        for item in &self.file.items {
            if let Item::Monitor {
                name,
                reduce,
                body,
                points,
                span,
            } = item
            {
                self.unique_in(&mut seen, name, "monitor");
                if self.losses_names.contains(&name.text) {
                    self.err(
                        Diagnostic::error(
                            name.span,
                            format!("`{}` names a loss term already", name.text),
                        )
                        .label("a monitor needs its own name")
                        .help("a guard reads monitors and loss terms by name; rename one of them"),
                    );
                }
                if let Some(m) = self.monitor(name, reduce, body, points, *span) {
                    out.push(m);
                }
            }
        }
        out
    }

    fn monitor(
        &mut self,
        name: &Name,
        reduce: &Name,
        body: &Expr,
        points: &Points,
        span: Span,
    ) -> Option<Monitor> {
        let reduce = match reduce.text.as_str() {
            "max" => Some(Reduce::Max),
            "min" => Some(Reduce::Min),
            "mean" => Some(Reduce::Mean),
            other => {
                let mut d = Diagnostic::error(reduce.span, format!("unknown reduction `{other}`"))
                    .label("not a reduction")
                    .help("a monitor reads `max(...)`, `min(...)` or `mean(...)` over its points");
                if let Some(s) = suggest(other, ["max", "min", "mean"]) {
                    d = d.help(format!("did you mean `{s}`?"));
                }
                self.err(d);
                None
            }
        };
        if !matches!(points, Points::Slices { .. }) {
            let at = match points {
                Points::Object(o) => o.span,
                Points::Slice { span, .. }
                | Points::Slices { span, .. }
                | Points::RowsGrid { span, .. } => *span,
            };
            self.err(
                Diagnostic::error(at, "a monitor is evaluated on `times(n) x grid(m)`")
                    .label("not a fixed grid")
                    .help("e.g. `monitor wet = max(h) on times(8) x grid(256)`: n times spread over the window, m grid points each"),
            );
            return None;
        }
        let pts = self.points(name, points);
        let n0 = self.diags.len();
        let field = self.expr(body, &Cx::new(What::Monitor));
        if self.diags.len() > n0 {
            return None;
        }
        self.check_jet_order(field, body.span);
        // A monitor's times are spread evenly over the window; how a loss term would draw
        // them (`stratified`) does not apply.
        let Some(PointSet::Slices {
            times,
            grid,
            space,
            time,
            ..
        }) = pts
        else {
            return None;
        };
        Some(Monitor {
            name: name.text.clone(),
            reduce: reduce?,
            field,
            times,
            grid,
            space,
            time,
            span,
        })
    }

    /// The train block's guard (at most one).
    pub(super) fn guard(
        &mut self,
        guards: &[ast::Guard],
        monitors: &[Monitor],
        phases: &[Phase],
    ) -> Option<Guard> {
        let first = guards.first()?;
        if let Some(second) = guards.get(1) {
            self.err(
                Diagnostic::error(second.span, "a train block has one guard")
                    .label("second guard")
                    .note(first.span, "the first one")
                    .help("join the conditions with `and`: `guard a >= 0.05 and b <= 2`"),
            );
        }
        let n0 = self.diags.len();
        let mut conditions = vec![];
        self.guard_conditions(&first.condition, monitors, &mut conditions);
        let mut guard = Guard {
            conditions,
            every: 25,
            retries: 3,
            per: RetriesPer::Phase,
            backoff: 0.5,
            cooldown: 500,
            confirm: 0,
            exhausted: Exhausted::GoOn,
            phases: (0..phases.len())
                .filter(|&i| matches!(phases[i].optimiser, Optimiser::Adam { .. }))
                .collect(),
            span: first.span,
        };
        self.guard_settings(&mut guard, &first.settings, phases);
        (self.diags.len() == n0).then_some(guard)
    }

    /// `every = 25, retries = 3, per = stage, exhausted = stop, backoff = 0.5,
    /// cooldown = 500, confirm = 0, phases = [...]` (each keeps the guard's default when not
    /// given).
    fn guard_settings(&mut self, guard: &mut Guard, args: &[Arg], phases: &[Phase]) {
        let s = self.settings_with(&GUARD, args, |this, entry| {
            let Entry::Key(k, v) = entry else {
                unreachable!("the guard's keyless values are reported by the decoder")
            };
            if k.text == "backoff" {
                if let Some(b) = this.backoff(v) {
                    guard.backoff = b;
                }
            } else if let Some(ps) = this.guarded_phases(v, phases) {
                guard.phases = ps;
            }
            ControlFlow::Continue(())
        });
        if let Some(n) = s.count("every") {
            guard.every = n;
        }
        if let Some(n) = s.count("retries") {
            guard.retries = n.min(u64::from(u32::MAX)) as u32;
        }
        if s.word("per").is_some() {
            guard.per = RetriesPer::Stage;
        }
        if s.word("exhausted").is_some() {
            guard.exhausted = Exhausted::Stop;
        }
        if let Some(n) = s.count("cooldown") {
            guard.cooldown = n;
        }
        if let Some(n) = s.count("confirm") {
            guard.confirm = n.min(u64::from(u32::MAX)) as u32;
        }
    }

    /// The factor a rollback scales the learning rate by, in (0, 1].
    fn backoff(&mut self, v: &SValue) -> Option<f64> {
        let b = self.svalue_number(v, "the back-off")?;
        if b > 0.0 && b <= 1.0 {
            return Some(b);
        }
        self.err(
            Diagnostic::error(v.span(), "the back-off is a factor in (0, 1]")
                .label(format!("{b} would not shrink the learning rate")),
        );
        None
    }

    /// The Adam phases a guard watches (`phases = [a, b]`); the ones found, when some are not.
    fn guarded_phases(&mut self, v: &SValue, phases: &[Phase]) -> Option<Vec<usize>> {
        let names = self.name_list(v, "a phase")?;
        let mut out = vec![];
        for n in names {
            match phases.iter().position(|p| p.name == n.text) {
                Some(i) if matches!(phases[i].optimiser, Optimiser::Adam { .. }) => out.push(i),
                Some(_) => self.err(
                    Diagnostic::error(n.span, "a guard watches Adam phases")
                        .label("an L-BFGS phase")
                        .help("L-BFGS has its own line search; leave it out"),
                ),
                None => {
                    let mut d = Diagnostic::error(n.span, format!("no phase named `{}`", n.text))
                        .label("not a phase");
                    if let Some(s) = suggest(&n.text, phases.iter().map(|p| p.name.as_str())) {
                        d = d.help(format!("did you mean `{s}`?"));
                    }
                    self.err(d);
                }
            }
        }
        Some(out)
    }

    /// `a op bound and ...`: each comparison of a monitor or loss term with a number.
    fn guard_conditions(&mut self, e: &Expr, monitors: &[Monitor], out: &mut Vec<GuardCondition>) {
        let bad = |e: &Expr| {
            Diagnostic::error(e.span, "a guard is comparisons joined by `and`")
                .label("not `name <= number`, `name >= number`, ...")
                .help("e.g. `guard wet >= 0.05 and growth(ic) <= 10`, with `wet` a monitor and `ic` a loss term")
        };
        let ExprKind::Bin(op, a, b) = &e.kind else {
            self.err(bad(e));
            return;
        };
        let op = match op {
            BinOp::And => {
                self.guard_conditions(a, monitors, out);
                self.guard_conditions(b, monitors, out);
                return;
            }
            BinOp::Lt => CmpOp::Lt,
            BinOp::Le => CmpOp::Le,
            BinOp::Gt => CmpOp::Gt,
            BinOp::Ge => CmpOp::Ge,
            _ => {
                self.err(bad(e));
                return;
            }
        };
        // `name op bound`, or `bound op name` read the other way round; `growth(name)` for
        // the ratio to the value at the last check that passed.
        let watched_name = |x: &Expr| match &x.kind {
            ExprKind::Name(n) => Some((n.clone(), false)),
            ExprKind::Call(f, args) if f.text == "growth" => match args.as_slice() {
                [
                    Expr {
                        kind: ExprKind::Name(n),
                        ..
                    },
                ] => Some((n.clone(), true)),
                _ => None,
            },
            _ => None,
        };
        let ((name, growth), bound, op) = match (watched_name(a), watched_name(b)) {
            (Some(n), _) => (n, b.as_ref(), op),
            (_, Some(n)) => (n, a.as_ref(), flip(op)),
            _ => {
                self.err(bad(e));
                return;
            }
        };
        let name = &name;
        let watched = if let Some(i) = monitors.iter().position(|m| m.name == name.text) {
            Watched::Monitor(i)
        } else if let Some(k) = self.losses_names.iter().position(|l| *l == name.text) {
            Watched::Term(k)
        } else {
            let known = monitors
                .iter()
                .map(|m| m.name.as_str())
                .chain(self.losses_names.iter().map(String::as_str))
                .collect::<Vec<_>>();
            let mut d = Diagnostic::error(
                name.span,
                format!("no monitor or loss term named `{}`", name.text),
            )
            .label("a guard compares monitors and loss terms");
            if let Some(s) = suggest(&name.text, known.iter().copied()) {
                d = d.help(format!("did you mean `{s}`?"));
            }
            self.err(d);
            return;
        };
        let Some(bound) = self.setting_number(bound, "a guard's bound") else {
            return;
        };
        let shown = if growth {
            format!("growth({})", name.text)
        } else {
            name.text.clone()
        };
        let text = format!(
            "{shown} {} {}",
            op.symbol(),
            crate::expr::print::fmt_num(bound)
        );
        out.push(GuardCondition {
            watched,
            growth,
            op,
            bound,
            text,
        });
    }
}

/// The comparison with its sides swapped (`0.05 <= wet` is `wet >= 0.05`).
fn flip(op: CmpOp) -> CmpOp {
    match op {
        CmpOp::Lt => CmpOp::Gt,
        CmpOp::Le => CmpOp::Ge,
        CmpOp::Gt => CmpOp::Lt,
        CmpOp::Ge => CmpOp::Le,
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use crate::lang::check_source;
    use crate::lang::model::{Exhausted, RetriesPer, Watched};

    const BASE: &str = "domain x in [0, 1], time t in [0, 1]
network (x, t) -> (u): mlp(hidden = [4], activation = tanh)
loss fit on interior(10): u^2
monitor top = max(u^2) on times(3) x grid(5)
";

    /// The model, or the diagnostics' messages joined by `; `.
    fn check(train: &str) -> Result<crate::lang::Model, Messages> {
        let src = crate::lang::Source::new("t.pinn", format!("{BASE}{train}"));
        let (m, diags) = check_source(&src, std::path::Path::new("."));
        m.ok_or_else(|| {
            Messages(
                diags
                    .iter()
                    .map(|d| d.message.clone())
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })
    }

    /// Diagnostic messages, for assertions on their text.
    #[derive(Debug, PartialEq)]
    struct Messages(String);

    impl std::ops::Deref for Messages {
        type Target = str;
        fn deref(&self) -> &str {
            &self.0
        }
    }

    impl std::fmt::Display for Messages {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(&self.0)
        }
    }

    #[test]
    fn guard_reads_monitors_and_terms_in_either_order() {
        let m = check(
            "train { guard top >= 0.5 and 2 > growth(fit), every = 10, retries = 2, phases = [b]
                     phase a: adam(steps = 10, lr = 1e-3)
                     phase b: adam(steps = 10, lr = 1e-3) }",
        )
        .unwrap();
        assert_eq!(m.monitors[0].times, 3);
        let g = m.guard.unwrap();
        assert_eq!(g.conditions[0].watched, Watched::Monitor(0));
        assert_eq!(g.conditions[1].watched, Watched::Term(0));
        assert_eq!(g.conditions[1].text, "growth(fit) < 2");
        assert!(g.conditions[1].growth && !g.conditions[0].growth);
        assert!(g.conditions[1].holds(1.9) && !g.conditions[1].holds(2.0));
        assert!(!g.conditions[0].holds(f64::NAN));
        assert_eq!((g.every, g.retries, g.phases.clone()), (10, 2, vec![1]));
        assert_eq!(g.per, RetriesPer::Phase);
    }

    #[test]
    fn retries_count_per_phase_or_per_stage() {
        let per = |w: &str| {
            check(&format!(
                "train {{ guard top >= 0.5, per = {w}\n phase a: adam(steps = 10, lr = 1e-3) }}"
            ))
            .map(|m| m.guard.unwrap().per)
        };
        assert_eq!(per("stage"), Ok(RetriesPer::Stage));
        let e = per("window").unwrap_err();
        assert!(e.contains("expected `stage`"), "{e}");
    }

    #[test]
    fn a_guard_out_of_retries_trains_on_unless_told_to_stop() {
        let exhausted = |setting: &str| {
            check(&format!(
                "train {{ guard top >= 0.5{setting}\n phase a: adam(steps = 10, lr = 1e-3) }}"
            ))
            .map(|m| m.guard.unwrap().exhausted)
        };
        assert_eq!(exhausted(""), Ok(Exhausted::GoOn));
        assert_eq!(exhausted(", exhausted = stop"), Ok(Exhausted::Stop));
        // `talus check` says what the run does then.
        let said = |setting: &str| {
            let m = check(&format!(
                "train {{ guard top >= 0.5{setting}\n phase a: adam(steps = 10, lr = 1e-3) }}"
            ))
            .unwrap();
            crate::lang::summary::summary(&m)
        };
        assert!(said(", exhausted = stop").contains("then ends the run in its last good state"));
        assert!(!said("").contains("ends the run"));
        assert!(
            said(", retries = 0, exhausted = stop").contains("ends the run at its first failure")
        );
        let e = exhausted(", exhausted = halt").unwrap_err();
        assert!(e.contains("expected `stop`"), "{e}");
    }

    #[test]
    fn guard_mistakes_are_named() {
        let e = check("train { guard tops >= 0.5\n phase a: adam(steps = 10, lr = 1e-3) }")
            .unwrap_err();
        assert!(e.contains("no monitor or loss term named `tops`"), "{e}");
        let e =
            check("train { guard top + 1, backoff = 2\n phase a: adam(steps = 10, lr = 1e-3) }")
                .unwrap_err();
        assert!(e.contains("comparisons joined by `and`"), "{e}");
        assert!(e.contains("back-off"), "{e}");
    }
}
