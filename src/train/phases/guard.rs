//! The guard at run time: good states kept in memory, and the rollback to one of them when a
//! check fails. The trainer asks [`is_check`] after every Adam step; on a pass it
//! hands over a [`Snapshot`], on a failure it gets one back to restore.
//!
//! Which state to go back to: a check can pass while the run is already on its way down
//! (the network wrecked by one large step, the monitor not yet below its bound), so a state
//! that fails again after being restored is discarded and the one before it is tried next,
//! and with `confirm = n` a state is returned to only once n later checks have passed too.
//! The snapshot taken at the start of each stage is a check like any other, so a collapse
//! right after a window switch goes back to the state before the switch.

use serde::{Deserialize, Serialize};

use crate::exec::Float;
use crate::lang::model::{Exhausted, Guard, RetriesPer, Watched};
use crate::train::optim::adam::AdamState;
use crate::train::phases::plan::PlannedPhase;
use crate::train::record::rng::RngState;

/// Most good states kept; older ones are dropped.
const DEPTH: usize = 8;

/// A state the guard's conditions held in.
#[derive(Clone, Debug)]
pub struct Snapshot<F> {
    /// Steps done in the phase.
    pub step: u64,
    /// The parameters.
    pub params: Vec<F>,
    /// Adam's moments.
    pub adam: AdamState<F>,
    /// The sampler's state.
    pub rng: RngState,
    /// The watched values there (monitors, then loss terms; empty at a phase start), the
    /// base of `growth(...)` conditions.
    pub values: Vec<f64>,
    /// Rows of history.csv and diagnostics.csv at that point.
    pub history_len: usize,
    /// See `history_len`.
    pub diagnostics_len: usize,
    /// The balance weights of the terms there (empty when no phase balances).
    pub balance: Vec<f64>,
    /// Times it has been restored.
    restored: u32,
    /// Checks passed after it.
    later: u32,
}

impl<F> Snapshot<F> {
    /// A snapshot of a state that passed.
    pub fn new(
        step: u64,
        params: Vec<F>,
        adam: AdamState<F>,
        rng: RngState,
        values: Vec<f64>,
        history_len: usize,
        diagnostics_len: usize,
    ) -> Snapshot<F> {
        Snapshot {
            step,
            params,
            adam,
            rng,
            values,
            history_len,
            diagnostics_len,
            balance: vec![],
            restored: 0,
            later: 0,
        }
    }

    /// The same snapshot, with the terms' balance weights.
    pub fn with_balance(mut self, weights: &[f64]) -> Snapshot<F> {
        self.balance = weights.to_vec();
        self
    }
}

/// One failed check, as summary.json records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GuardEvent {
    /// The phase.
    pub phase: String,
    /// Global step after which the check failed.
    pub at_step: u64,
    /// The window then.
    pub window: f64,
    /// The conditions that failed, with the values found (`wet >= 0.05: 0.0012`).
    pub failed: String,
    /// Global step the run went back to (none: no retries left, the run went on, or it
    /// stopped where it was).
    pub to_step: Option<u64>,
    /// The run ended here (`exhausted = stop`), in the state at `to_step`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stopped: bool,
    /// Learning-rate factor for the cool-down after the rollback.
    pub lr_factor: f64,
}

/// The counters a resumed run must continue with (checkpointed; the snapshots are not:
/// after a resume the first check's state is the first good one).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardCounters {
    /// Rollbacks in the current phase (or stage, with `per = stage`).
    pub retries_used: u32,
    /// The stage `retries_used` counts in (with `per = stage`).
    #[serde(default)]
    pub stage: usize,
    /// Rollbacks since the last cool-down ended (the back-off compounds over them).
    pub consecutive: u32,
    /// Steps of backed-off learning rate left.
    pub cooldown_left: u64,
    /// Whether the retries of this phase ran out (recorded once).
    pub exhausted: bool,
    /// Every failed check of the run so far.
    pub events: Vec<GuardEvent>,
}

/// The guard's state during a run.
#[derive(Clone, Debug, Default)]
pub struct GuardRun<F> {
    snapshots: Vec<Snapshot<F>>,
    /// What a checkpoint carries.
    pub counters: GuardCounters,
}

impl<F: Float> GuardRun<F> {
    /// Continues from checkpointed counters.
    pub fn resume(counters: GuardCounters) -> GuardRun<F> {
        GuardRun {
            snapshots: vec![],
            counters,
        }
    }

    /// A new phase: no good states yet, its own retries.
    pub fn start_phase(&mut self) {
        self.snapshots.clear();
        let c = &mut self.counters;
        (c.retries_used, c.consecutive, c.cooldown_left, c.exhausted) = (0, 0, 0, false);
        c.stage = 0;
    }

    /// The factor on the learning rate for the next step: `backoff^consecutive` right after
    /// a rollback, rising linearly back to 1 over the cool-down. (A cool-down that ended in
    /// one jump back to the full rate was itself measured to set off collapses, 200 steps
    /// after the rollback: docs/robustness-log.md.)
    pub fn lr_factor(&self, g: &Guard) -> f64 {
        let c = &self.counters;
        if c.cooldown_left == 0 || g.cooldown == 0 {
            return 1.0;
        }
        let low = g.backoff.powi(c.consecutive as i32);
        let done = (g.cooldown - c.cooldown_left.min(g.cooldown)) as f64 / g.cooldown as f64;
        low + (1.0 - low) * done
    }

    /// Counts one step of the cool-down.
    pub fn tick(&mut self) {
        let c = &mut self.counters;
        if c.cooldown_left > 0 {
            c.cooldown_left -= 1;
            if c.cooldown_left == 0 {
                c.consecutive = 0;
            }
        }
    }

    /// The watched values at the last check that passed (empty: none in this phase yet).
    pub fn good_values(&self) -> &[f64] {
        self.snapshots.last().map_or(&[], |s| s.values.as_slice())
    }

    /// A check passed in state `s`.
    pub fn passed(&mut self, s: Snapshot<F>) {
        if self.snapshots.len() == DEPTH {
            self.snapshots.remove(0);
        }
        for older in &mut self.snapshots {
            older.later += 1;
        }
        self.snapshots.push(s);
    }

    /// A check failed in stage `stage` of the phase: what the run does next. It retries
    /// from a good state while the phase (or the stage, with `per = stage`) has retries left
    /// and a good state to go back to; after that it goes on, or stops in the state a
    /// rollback would have chosen (`exhausted = stop`). The event is recorded (once per
    /// allowance when going on); `to_step`, `lr_factor` and `stopped` are filled in here,
    /// the rest by the caller.
    pub fn failed(
        &mut self,
        g: &Guard,
        mut event: GuardEvent,
        base: u64,
        stage: usize,
    ) -> Verdict<'_, F> {
        let c = &mut self.counters;
        // A later stage brings its own retries. (A rollback may return to the stage before;
        // a failure there still counts against the later stage's allowance.)
        if g.per == RetriesPer::Stage && stage > c.stage {
            (c.stage, c.retries_used, c.exhausted) = (stage, 0, false);
        }
        let out_of_retries = c.retries_used >= g.retries || self.snapshots.is_empty();
        if out_of_retries && g.exhausted == Exhausted::GoOn {
            if !c.exhausted {
                c.exhausted = true;
                event.to_step = None;
                event.lr_factor = 1.0;
                c.events.push(event);
            }
            return Verdict::GoOn;
        }
        self.drop_untrusted(g);
        let c = &mut self.counters;
        if out_of_retries {
            c.exhausted = true;
            event.to_step = self.snapshots.last().map(|s| base + s.step);
            (event.lr_factor, event.stopped) = (1.0, true);
            c.events.push(event);
            return Verdict::Stop(self.snapshots.last());
        }
        c.retries_used += 1;
        c.consecutive += 1;
        c.cooldown_left = g.cooldown;
        let top = self.snapshots.last_mut().expect("not empty");
        top.restored += 1;
        event.to_step = Some(base + top.step);
        event.lr_factor = g.backoff.powi(c.consecutive as i32);
        c.events.push(event);
        Verdict::Retry(top)
    }

    /// Drops the good states a failure makes untrustworthy, keeping at least one: the last
    /// one if it failed again after being restored, and those too few later checks confirmed.
    fn drop_untrusted(&mut self, g: &Guard) {
        if self.snapshots.last().is_some_and(|s| s.restored > 0) && self.snapshots.len() > 1 {
            self.snapshots.pop();
        }
        // (A restored state was trusted once, so it needs no confirmation.)
        while self.snapshots.len() > 1
            && self
                .snapshots
                .last()
                .is_some_and(|s| s.restored == 0 && s.later < g.confirm)
        {
            self.snapshots.pop();
        }
    }
}

/// What the run does after a failed check.
#[derive(Debug)]
pub enum Verdict<'a, F> {
    /// Go back to this state (and retry with a smaller rate and fresh samples).
    Retry(&'a Snapshot<F>),
    /// No retries left, or no good state yet: train on from here.
    GoOn,
    /// No retries left (`exhausted = stop`): end the run in this state, or where it is when
    /// no state of the phase passed a check.
    Stop(Option<&'a Snapshot<F>>),
}

impl<'a, F> Verdict<'a, F> {
    /// The state to go back to, if the run retries.
    pub fn retry(self) -> Option<&'a Snapshot<F>> {
        match self {
            Verdict::Retry(s) => Some(s),
            Verdict::GoOn | Verdict::Stop(_) => None,
        }
    }
}

/// Whether the guard checks after `done` steps of phase `pp`: every `every` steps from
/// the start of each stage, and at the end of every stage.
pub fn is_check(g: &Guard, pp: &PlannedPhase, done: u64) -> bool {
    pp.stage_span(done).is_some_and(|(_, start, end)| {
        done > start && ((done - start).is_multiple_of(g.every) || done == end)
    })
}

/// A fresh sampling stream after a rollback: the restored state's next word, mixed with the
/// number of rollbacks so far, seeds it (deterministic, so a guarded run is reproducible).
pub fn fresh_stream(rng: &RngState, rollbacks: usize) -> crate::train::record::rng::TrainRng {
    let mut r =
        crate::train::record::rng::TrainRng::from_state(rng).expect("a state the run was in");
    let mix = (rollbacks as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    crate::train::record::rng::TrainRng::from_seed(r.next_u64() ^ mix)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::CmpOp;
    use crate::lang::model::{GuardCondition, Watched};
    use crate::train::phases::plan::Stage;

    fn guard(every: u64, retries: u32) -> Guard {
        Guard {
            conditions: vec![GuardCondition {
                watched: Watched::Monitor(0),
                growth: false,
                op: CmpOp::Ge,
                bound: 0.05,
                text: "wet >= 0.05".into(),
            }],
            every,
            retries,
            per: RetriesPer::Phase,
            backoff: 0.5,
            cooldown: 3,
            confirm: 0,
            exhausted: Exhausted::GoOn,
            phases: vec![0],
            span: Default::default(),
        }
    }

    fn snap(step: u64) -> Snapshot<f64> {
        let rng = crate::train::record::rng::TrainRng::from_seed(1).state();
        Snapshot::new(
            step,
            vec![step as f64],
            AdamState::new(1),
            rng,
            vec![],
            0,
            0,
        )
    }

    fn event() -> GuardEvent {
        GuardEvent {
            phase: "p".into(),
            at_step: 0,
            window: 1.0,
            failed: "wet >= 0.05: 0".into(),
            to_step: None,
            stopped: false,
            lr_factor: 0.0,
        }
    }

    #[test]
    fn checks_fall_every_n_steps_of_a_stage_and_at_its_end() {
        let pp = PlannedPhase {
            phase: 0,
            stages: vec![
                Stage {
                    window: 1.0,
                    steps: 7,
                },
                Stage {
                    window: 2.0,
                    steps: 5,
                },
            ],
            lbfgs: false,
            warmup: 0,
            ramp: 0,
            until: None,
        };
        let checks: Vec<u64> = (0..=12)
            .filter(|&d| is_check(&guard(3, 1), &pp, d))
            .collect();
        assert_eq!(checks, vec![3, 6, 7, 10, 12]);
    }

    #[test]
    fn a_state_that_fails_again_is_dropped_and_the_back_off_compounds() {
        let g = guard(3, 3);
        let mut run = GuardRun::<f64>::default();
        run.passed(snap(0));
        run.passed(snap(3));
        assert_eq!(
            run.failed(&g, event(), 100, 0).retry().map(|s| s.step),
            Some(3)
        );
        assert_eq!(run.lr_factor(&g), 0.5);
        // Restored step 3 failed again: back to step 0, at a quarter of the rate, which
        // rises linearly back to the full rate over the 3-step cool-down.
        assert_eq!(
            run.failed(&g, event(), 100, 0).retry().map(|s| s.step),
            Some(0)
        );
        assert_eq!(run.lr_factor(&g), 0.25);
        run.tick();
        assert_eq!(run.lr_factor(&g), 0.5);
        run.tick();
        assert_eq!(run.lr_factor(&g), 0.75);
        assert_eq!(run.counters.events[1].to_step, Some(100));
        // The cool-down ends after 3 steps and the factor returns to 1.
        run.tick();
        assert_eq!((run.lr_factor(&g), run.counters.consecutive), (1.0, 0));
        // The third retry is the last; the fourth failure is recorded once and not retried.
        assert!(run.failed(&g, event(), 100, 0).retry().is_some());
        assert!(run.failed(&g, event(), 100, 0).retry().is_none());
        assert!(run.failed(&g, event(), 100, 0).retry().is_none());
        assert_eq!(run.counters.events.len(), 4);
        assert_eq!(run.counters.events[3].to_step, None);
        run.start_phase();
        assert_eq!(run.counters.retries_used, 0);
        assert!(
            run.failed(&g, event(), 0, 0).retry().is_none(),
            "no good state yet"
        );
    }

    #[test]
    fn an_exhausted_guard_that_stops_ends_in_the_state_a_rollback_would_pick() {
        let g = Guard {
            exhausted: Exhausted::Stop,
            ..guard(3, 1)
        };
        let mut run = GuardRun::<f64>::default();
        run.passed(snap(0));
        run.passed(snap(3));
        assert_eq!(
            run.failed(&g, event(), 100, 0).retry().map(|s| s.step),
            Some(3)
        );
        // Restored step 3 failed again with no retry left: the run stops at step 0, the
        // state a second rollback would have gone back to.
        match run.failed(&g, event(), 100, 0) {
            Verdict::Stop(Some(s)) => assert_eq!(s.step, 0),
            v => panic!("expected a stop at step 0, got {v:?}"),
        }
        let last = run.counters.events.last().unwrap();
        assert_eq!((last.to_step, last.stopped), (Some(100), true));
        // A phase with no good state stops where it is.
        let mut fresh = GuardRun::<f64>::default();
        assert!(matches!(
            fresh.failed(&g, event(), 0, 0),
            Verdict::Stop(None)
        ));
        assert_eq!(fresh.counters.events[0].to_step, None);
    }

    #[test]
    fn per_stage_retries_refill_at_each_later_stage_only() {
        let g = Guard {
            per: RetriesPer::Stage,
            ..guard(3, 1)
        };
        let mut run = GuardRun::<f64>::default();
        run.passed(snap(0));
        // Stage 0: one retry, then no more.
        assert!(run.failed(&g, event(), 0, 0).retry().is_some());
        assert!(run.failed(&g, event(), 0, 0).retry().is_none());
        // Stage 1 brings its own retry, once; a failure back in stage 0 (after a rollback
        // across the switch) does not refill it.
        assert!(run.failed(&g, event(), 0, 1).retry().is_some());
        assert!(run.failed(&g, event(), 0, 0).retry().is_none());
        assert!(run.failed(&g, event(), 0, 1).retry().is_none());
        assert!(run.failed(&g, event(), 0, 2).retry().is_some());
        // Each exhaustion is recorded once per allowance: 5 events of the 6 failures.
        assert_eq!(run.counters.events.len(), 5);
        // The same failures with `per = phase` retry once in all.
        let mut phase = GuardRun::<f64>::default();
        phase.passed(snap(0));
        let g = guard(3, 1);
        let tried: Vec<bool> = [0, 0, 1, 0, 1, 2]
            .iter()
            .map(|&st| phase.failed(&g, event(), 0, st).retry().is_some())
            .collect();
        assert_eq!(tried, [true, false, false, false, false, false]);
    }

    #[test]
    fn with_confirm_a_rollback_skips_the_states_no_later_check_passed() {
        let g = Guard {
            confirm: 1,
            ..guard(3, 4)
        };
        let mut run = GuardRun::<f64>::default();
        for step in [0, 3, 6] {
            run.passed(snap(step));
        }
        // Step 6 passed, but no check after it did: back to step 3.
        assert_eq!(
            run.failed(&g, event(), 0, 0).retry().map(|s| s.step),
            Some(3)
        );
        // Restored step 3 passes one check (step 9), then the run fails: 9 is unconfirmed,
        // 3 was trusted once and is returned to again.
        run.passed(snap(9));
        assert_eq!(
            run.failed(&g, event(), 0, 0).retry().map(|s| s.step),
            Some(3)
        );
        // Step 3 fails again straight away: it is dropped, and step 0 (confirmed by 3) follows.
        assert_eq!(
            run.failed(&g, event(), 0, 0).retry().map(|s| s.step),
            Some(0)
        );
        // The oldest state is kept whatever its confirmations.
        let mut lone = GuardRun::<f64>::default();
        lone.passed(snap(0));
        assert_eq!(
            lone.failed(&g, event(), 0, 0).retry().map(|s| s.step),
            Some(0)
        );
        // Without `confirm`, the same first failure returns to step 6.
        let mut plain = GuardRun::<f64>::default();
        for step in [0, 3, 6] {
            plain.passed(snap(step));
        }
        assert_eq!(
            plain
                .failed(&guard(3, 4), event(), 0, 0)
                .retry()
                .map(|s| s.step),
            Some(6)
        );
    }

    #[test]
    fn fresh_streams_differ_per_rollback() {
        let s = crate::train::record::rng::TrainRng::from_seed(7).state();
        let a = fresh_stream(&s, 0).next_u64();
        let b = fresh_stream(&s, 1).next_u64();
        let mut same = crate::train::record::rng::TrainRng::from_state(&s).unwrap();
        assert_ne!(a, b);
        assert_ne!(a, same.next_u64());
        assert_eq!(a, fresh_stream(&s, 0).next_u64());
    }
}

/// The guard's conditions that fail, each with the value found (empty: all hold).
/// `watched` holds the monitors' values, then the terms'; `good` the same at the last check
/// that passed (empty when there was none, and then no growth is measured). Conditions on
/// loss terms not active in the phase are not checked.
pub(in crate::train) fn failed_conditions(
    g: &Guard,
    watched: &[f64],
    good: &[f64],
    n_monitors: usize,
    active: &[usize],
) -> String {
    let mut out = vec![];
    for c in &g.conditions {
        let i = match c.watched {
            Watched::Monitor(i) => i,
            Watched::Term(k) if active.contains(&k) => n_monitors + k,
            Watched::Term(_) => continue,
        };
        let value = match (c.growth, good.get(i)) {
            (false, _) => watched[i],
            (true, Some(&base)) if base > 0.0 => watched[i] / base,
            (true, _) => continue,
        };
        if !c.holds(value) {
            out.push(format!("{}: {value:.4e}", c.text));
        }
    }
    out.join(", ")
}

/// A failed check in words, for the log.
pub(in crate::train) fn describe_event(e: &GuardEvent) -> String {
    let head = format!(
        "guard failed after global step {} (phase `{}`, window {}): {}",
        e.at_step, e.phase, e.window, e.failed
    );
    match e.to_step {
        Some(to) if e.stopped => format!(
            "{head}; no retries left: the run ends in its last good state, step {to} (`exhausted = stop`)"
        ),
        None if e.stopped => format!(
            "{head}; no state of this phase passed a check: the run ends here (`exhausted = stop`)"
        ),
        Some(to) => format!(
            "{head}; back to step {to}, learning rate x {} for the cool-down, fresh samples",
            e.lr_factor
        ),
        None => format!(
            "{head}; no rollback (this phase's retries are used up, or none of its states passed a check), going on"
        ),
    }
}
