//! L-BFGS with a strong-Wolfe line search, following PyTorch's `torch.optim.LBFGS`
//! (`line_search_fn="strong_wolfe"`): the same two-loop recursion, initial step, memory
//! update rule (pairs with yᵀs ≤ 1e-10 are skipped), `_strong_wolfe` bracketing and zoom
//! with cubic interpolation, and the same tolerances and defaults. One call of
//! [`Lbfgs::minimize`] is one PyTorch `step(closure)`: up to `max_iter` iterations, with the
//! history kept in [`LbfgsState`] so that later calls (or a resumed run) continue it.
//!
//! Arithmetic. Parameters and the objective stay in the caller's float type `F`; everything
//! the method itself computes (directions, history, dot products, line-search scalars) is
//! f64. The curvature pairs yᵀs and the cubic fits subtract nearly equal numbers, which in
//! f32 leave few correct digits late in a run, exactly when L-BFGS should be converging
//! fastest; the extra memory (history_size·2·n f64) is small next to one evaluation.
//!
//! Deliberate differences from PyTorch, each for a stated reason:
//! - The step s stored in the history is the difference of the parameter vectors actually
//!   evaluated (x_new − x_old, in f64), not t·d: with f32 parameters the rounding of
//!   x + t·d makes them differ, and the secant pair must describe the evaluated points.
//!   The lack-of-progress test uses the same s.
//! - A non-finite trial point (loss or any gradient entry NaN/∞) is a failed trial: it
//!   bounds the bracket from above like a point that fails sufficient decrease, and the
//!   zoom bisects instead of fitting a cubic through it. PyTorch would propagate NaN.
//! - A line search that ends at its starting point (no trial lowered the loss) stops the
//!   run as [`StopReason::LineSearchFailed`]; PyTorch stops too but calls it lack of progress.
//! - Cubic interpolation that yields NaN falls back to the bound (Rust's `max` ignores NaN),
//!   where PyTorch's Python `max` would return NaN.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::exec::Float;
use crate::exec::exact;

/// L-BFGS settings, named and defaulted as in PyTorch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LbfgsConfig {
    /// Step length tried first on every iteration after the first (PyTorch `lr`, 1).
    pub lr: f64,
    /// Iterations per call (20).
    pub max_iter: usize,
    /// Objective evaluations per call; `None` means `max_iter·5/4` as in PyTorch.
    pub max_eval: Option<usize>,
    /// Stop when max |gradient| ≤ this (1e-7).
    pub tolerance_grad: f64,
    /// Stop when the loss change, the step or the directional derivative is below this
    /// (1e-9); also ends the zoom when the bracket shrinks below it.
    pub tolerance_change: f64,
    /// Curvature pairs remembered (100).
    pub history_size: usize,
    /// Sufficient-decrease constant of the Wolfe conditions (1e-4).
    pub c1: f64,
    /// Curvature constant of the strong Wolfe conditions (0.9).
    pub c2: f64,
    /// Evaluations per line search (25).
    pub max_ls: usize,
}

impl Default for LbfgsConfig {
    fn default() -> Self {
        LbfgsConfig {
            lr: 1.0,
            max_iter: 20,
            max_eval: None,
            tolerance_grad: 1e-7,
            tolerance_change: 1e-9,
            history_size: 100,
            c1: 1e-4,
            c2: 0.9,
            max_ls: 25,
        }
    }
}

/// A setting outside L-BFGS's domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid L-BFGS setting: {0}")]
pub struct LbfgsConfigError(String);

impl LbfgsConfig {
    /// The evaluation budget per call.
    pub fn max_eval(&self) -> usize {
        self.max_eval.unwrap_or(self.max_iter * 5 / 4)
    }

    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), LbfgsConfigError> {
        let bad = |s: String| Err(LbfgsConfigError(s));
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad(format!("lr = {} is not a finite number > 0", self.lr));
        }
        for (name, v) in [
            ("max_iter", self.max_iter),
            ("max_eval", self.max_eval()),
            ("history_size", self.history_size),
            ("max_ls", self.max_ls),
        ] {
            if v == 0 {
                return bad(format!("{name} is 0"));
            }
        }
        for (name, v) in [
            ("tolerance_grad", self.tolerance_grad),
            ("tolerance_change", self.tolerance_change),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(format!("{name} = {v} is not a finite number ≥ 0"));
            }
        }
        if !(0.0 < self.c1 && self.c1 < self.c2 && self.c2 < 1.0) {
            return bad(format!(
                "need 0 < c1 < c2 < 1, have c1 = {} and c2 = {}",
                self.c1, self.c2
            ));
        }
        Ok(())
    }
}

/// What L-BFGS carries between calls; checkpointed bit-exactly.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LbfgsState {
    /// Iterations over all calls (PyTorch `n_iter`).
    iterations: u64,
    /// Objective evaluations over all calls (PyTorch `func_evals`).
    evaluations: u64,
    /// The last step actually taken, x_new − x_old.
    #[serde(with = "exact::vec")]
    last_step: Vec<f64>,
    /// Gradient differences y, oldest first (PyTorch `old_dirs`).
    #[serde(with = "exact::vecs")]
    grad_diffs: Vec<Vec<f64>>,
    /// Steps s, oldest first (PyTorch `old_stps`).
    #[serde(with = "exact::vecs")]
    steps: Vec<Vec<f64>>,
    /// 1 / (yᵀs) for each pair (PyTorch `ro`).
    #[serde(with = "exact::vec")]
    rho: Vec<f64>,
    /// Scale of the initial inverse Hessian, yᵀs / yᵀy of the newest pair.
    #[serde(with = "exact::scalar")]
    h_diag: f64,
    /// Gradient at the start of the last iteration.
    #[serde(with = "exact::vec")]
    prev_grad: Vec<f64>,
}

impl LbfgsState {
    /// Iterations taken over all calls.
    pub fn iterations(&self) -> u64 {
        self.iterations
    }

    /// Objective evaluations over all calls.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Whether a (restored) state fits `n` parameters with a consistent history.
    pub fn fits(&self, n: usize) -> bool {
        if self.iterations == 0 {
            return true;
        }
        let pairs = self.grad_diffs.len();
        self.last_step.len() == n
            && self.prev_grad.len() == n
            && self.steps.len() == pairs
            && self.rho.len() == pairs
            && self
                .grad_diffs
                .iter()
                .chain(&self.steps)
                .all(|v| v.len() == n)
    }
}

/// Why a call of [`Lbfgs::minimize`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// The largest gradient component fell to `tolerance_grad`.
    Converged,
    /// The loss change, the step, or the directional derivative fell below
    /// `tolerance_change`.
    NoProgress,
    /// No point along the search direction lowered the loss.
    LineSearchFailed,
    /// `max_iter` iterations were taken.
    MaxIterations,
    /// `max_eval` evaluations were used.
    MaxEvaluations,
    /// The loss or gradient at the starting point is NaN or infinite.
    NonFinite,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StopReason::Converged => "converged: the gradient is below tolerance",
            StopReason::NoProgress => {
                "no progress: the change in loss or parameters is below tolerance"
            }
            StopReason::LineSearchFailed => "line search failed: no step lowered the loss",
            StopReason::MaxIterations => "reached the maximum number of iterations",
            StopReason::MaxEvaluations => "reached the maximum number of evaluations",
            StopReason::NonFinite => "the loss or gradient at the starting point is not finite",
        })
    }
}

/// The outcome of one call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LbfgsReport {
    /// Why it stopped.
    pub reason: StopReason,
    /// Iterations taken in this call.
    pub iterations: usize,
    /// Objective evaluations in this call.
    pub evaluations: usize,
    /// Loss at the returned parameters.
    pub loss: f64,
}

/// What an observer sees after each iteration.
#[derive(Debug)]
pub struct Iteration<'a, F> {
    /// Iteration number over all calls, from 1.
    pub iteration: u64,
    /// Evaluations so far in this call.
    pub evaluations: usize,
    /// Loss at the new parameters.
    pub loss: f64,
    /// Largest gradient component at the new parameters.
    pub grad_max: f64,
    /// The accepted step length t along the search direction (0 if none was accepted).
    pub step: f64,
    /// Whether the accepted point satisfies the strong Wolfe conditions (otherwise it is
    /// the lowest point the line search found before its budget or bracket ran out).
    pub wolfe: bool,
    /// The new parameters.
    pub params: &'a [F],
}

/// The L-BFGS optimiser: settings plus the state carried between calls.
#[derive(Clone, Debug)]
pub struct Lbfgs {
    config: LbfgsConfig,
    state: LbfgsState,
}

impl Lbfgs {
    /// A fresh optimiser.
    pub fn new(config: LbfgsConfig) -> Result<Self, LbfgsConfigError> {
        Self::resume(config, LbfgsState::default())
    }

    /// Continues from a saved state.
    pub fn resume(config: LbfgsConfig, state: LbfgsState) -> Result<Self, LbfgsConfigError> {
        config.validate()?;
        Ok(Lbfgs { config, state })
    }

    /// The settings.
    pub fn config(&self) -> &LbfgsConfig {
        &self.config
    }

    /// The state to checkpoint.
    pub fn state(&self) -> &LbfgsState {
        &self.state
    }

    /// Minimises `objective` from `params` (updated in place) for up to `max_iter`
    /// iterations. `objective(x, grad)` returns the loss at x and writes its gradient into
    /// `grad`, which is zeroed before each call.
    pub fn minimize<F: Float>(
        &mut self,
        params: &mut [F],
        objective: impl FnMut(&[F], &mut [F]) -> F,
    ) -> LbfgsReport {
        self.minimize_observed(params, objective, |_| {})
    }

    /// [`minimize`](Self::minimize), calling `observe` after every iteration.
    ///
    /// # Panics
    /// If a resumed state describes a different number of parameters (a bug: checkpoint
    /// loading checks this and reports it as an error).
    pub fn minimize_observed<F: Float>(
        &mut self,
        params: &mut [F],
        objective: impl FnMut(&[F], &mut [F]) -> F,
        mut observe: impl FnMut(&Iteration<'_, F>),
    ) -> LbfgsReport {
        let n = params.len();
        assert!(
            self.state.fits(n),
            "L-BFGS resumed on {n} parameters: its state does not describe them with a consistent history"
        );
        let cfg = self.config;
        let max_eval = cfg.max_eval();
        let st = &mut self.state;
        let mut probe = Probe::new(n, objective);

        let start = probe.at(params, 0.0, &[]);
        st.evaluations += 1;
        let mut evals = 1;
        let done = |reason, iterations, evaluations, loss| LbfgsReport {
            reason,
            iterations,
            evaluations,
            loss,
        };
        if !start.finite {
            return done(StopReason::NonFinite, 0, evals, start.f);
        }
        let (mut f, mut g) = (start.f, start.g);
        if max_abs(&g) <= cfg.tolerance_grad {
            return done(StopReason::Converged, 0, evals, f);
        }

        let mut iterations = 0;
        let reason = loop {
            iterations += 1;
            st.iterations += 1;

            let d = direction(st, &g, cfg.history_size);
            st.prev_grad.clone_from(&g);
            let prev_loss = f;

            let t0 = if st.iterations == 1 {
                (1.0f64).min(1.0 / g.iter().map(|x| x.abs()).sum::<f64>()) * cfg.lr
            } else {
                cfg.lr
            };
            let gtd = dot(&g, &d);
            if gtd > -cfg.tolerance_change || gtd.is_nan() {
                break StopReason::NoProgress;
            }

            let ls = strong_wolfe(&mut probe, params, &d, t0, f, &g, gtd, &cfg);
            evals += ls.evals;
            st.evaluations += ls.evals as u64;

            st.last_step.resize(n, 0.0);
            if ls.point.t > 0.0 {
                probe.place(params, ls.point.t, &d);
                for ((s, p), q) in st.last_step.iter_mut().zip(&probe.x).zip(params.iter()) {
                    *s = p.to_f64() - q.to_f64();
                }
                params.copy_from_slice(&probe.x);
            } else {
                st.last_step.fill(0.0);
            }
            f = ls.point.f;
            g = ls.point.g;
            let grad_max = max_abs(&g);
            observe(&Iteration {
                iteration: st.iterations,
                evaluations: evals,
                loss: f,
                grad_max,
                step: ls.point.t,
                wolfe: ls.wolfe,
                params,
            });

            if grad_max <= cfg.tolerance_grad {
                break StopReason::Converged;
            }
            if ls.point.t == 0.0 {
                break StopReason::LineSearchFailed;
            }
            if max_abs(&st.last_step) <= cfg.tolerance_change
                || (f - prev_loss).abs() < cfg.tolerance_change
            {
                break StopReason::NoProgress;
            }
            if iterations == cfg.max_iter {
                break StopReason::MaxIterations;
            }
            if evals >= max_eval {
                break StopReason::MaxEvaluations;
            }
        };
        done(reason, iterations, evals, f)
    }
}

/// The search direction at gradient `g`: steepest descent at a first iteration (which clears
/// the history), else the history updated with the last step's curvature pair (kept to
/// `history` pairs, and only when its curvature is positive) and the two-loop recursion.
fn direction(st: &mut LbfgsState, g: &[f64], history: usize) -> Vec<f64> {
    if st.iterations == 1 {
        st.grad_diffs.clear();
        st.steps.clear();
        st.rho.clear();
        st.h_diag = 1.0;
        return g.iter().map(|x| -x).collect();
    }
    let y: Vec<f64> = g.iter().zip(&st.prev_grad).map(|(a, b)| a - b).collect();
    let s = st.last_step.clone();
    let ys = dot(&y, &s);
    if ys > 1e-10 {
        if st.grad_diffs.len() == history {
            st.grad_diffs.remove(0);
            st.steps.remove(0);
            st.rho.remove(0);
        }
        st.h_diag = ys / dot(&y, &y);
        st.grad_diffs.push(y);
        st.steps.push(s);
        st.rho.push(1.0 / ys);
    }
    two_loop(st, g)
}

/// The two-loop recursion: the L-BFGS inverse-Hessian estimate applied to −g.
fn two_loop(st: &LbfgsState, g: &[f64]) -> Vec<f64> {
    let k = st.grad_diffs.len();
    let mut alpha = vec![0.0; k];
    let mut q: Vec<f64> = g.iter().map(|x| -x).collect();
    for i in (0..k).rev() {
        alpha[i] = dot(&st.steps[i], &q) * st.rho[i];
        axpy(-alpha[i], &st.grad_diffs[i], &mut q);
    }
    for x in &mut q {
        *x *= st.h_diag;
    }
    for (((y, s), rho), alpha) in st.grad_diffs.iter().zip(&st.steps).zip(&st.rho).zip(alpha) {
        let beta = dot(y, &q) * rho;
        axpy(alpha - beta, s, &mut q);
    }
    q
}

/// One evaluated point on the search line.
#[derive(Clone, Debug)]
struct Trial {
    t: f64,
    /// +∞ when the point is not finite, so every comparison treats it as too high.
    f: f64,
    g: Vec<f64>,
    /// gᵀd; NaN when not finite.
    gtd: f64,
    finite: bool,
}

/// Evaluates the objective at x0 + t·d, rounded to `F` the same way every time, so the
/// accepted point is bit-identical to the one evaluated.
struct Probe<F, O> {
    objective: O,
    x: Vec<F>,
    grad: Vec<F>,
}

impl<F: Float, O: FnMut(&[F], &mut [F]) -> F> Probe<F, O> {
    fn new(n: usize, objective: O) -> Self {
        Probe {
            objective,
            x: vec![<F as Float>::zero(); n],
            grad: vec![<F as Float>::zero(); n],
        }
    }

    fn place(&mut self, x0: &[F], t: f64, d: &[f64]) {
        if d.is_empty() {
            self.x.copy_from_slice(x0);
        } else {
            for ((x, &x0), &d) in self.x.iter_mut().zip(x0).zip(d) {
                *x = F::from_f64(x0.to_f64() + t * d);
            }
        }
    }

    /// Evaluates at x0 + t·d (at x0 itself when `d` is empty).
    fn at(&mut self, x0: &[F], t: f64, d: &[f64]) -> Trial {
        self.place(x0, t, d);
        self.grad.fill(<F as Float>::zero());
        let f = (self.objective)(&self.x, &mut self.grad).to_f64();
        let g: Vec<f64> = self.grad.iter().map(|v| v.to_f64()).collect();
        let finite = f.is_finite() && g.iter().all(|v| v.is_finite());
        let gtd = if finite && !d.is_empty() {
            dot(&g, d)
        } else {
            f64::NAN
        };
        Trial {
            t,
            f: if finite { f } else { f64::INFINITY },
            g,
            gtd,
            finite,
        }
    }
}

struct LineSearch {
    point: Trial,
    wolfe: bool,
    evals: usize,
}

/// PyTorch's `_strong_wolfe`: bracket a step satisfying the strong Wolfe conditions, then
/// zoom into the bracket by safeguarded cubic interpolation. Returns the lowest point found,
/// which is the start (t = 0) when nothing lowered the loss.
#[allow(clippy::too_many_arguments)]
fn strong_wolfe<F: Float, O: FnMut(&[F], &mut [F]) -> F>(
    probe: &mut Probe<F, O>,
    x: &[F],
    d: &[f64],
    t: f64,
    f: f64,
    g: &[f64],
    gtd: f64,
    cfg: &LbfgsConfig,
) -> LineSearch {
    let (c1, c2, max_ls) = (cfg.c1, cfg.c2, cfg.max_ls);
    let d_norm = max_abs(d);
    let start = Trial {
        t: 0.0,
        f,
        g: g.to_vec(),
        gtd,
        finite: true,
    };
    let armijo_fails = |p: &Trial| !p.finite || p.f > f + c1 * p.t * gtd;
    let curvature_holds = |p: &Trial| p.gtd.abs() <= -c2 * gtd;

    let mut new = probe.at(x, t, d);
    let mut evals = 1;
    let mut prev = start.clone();
    let mut ls_iter = 0;
    let mut b = loop {
        if ls_iter == max_ls {
            // Budget spent without a bracket: fall back to [start, last trial].
            break [start, new];
        }
        if armijo_fails(&new) || (ls_iter > 1 && new.f >= prev.f) {
            break [prev, new];
        }
        if curvature_holds(&new) {
            return LineSearch {
                point: new,
                wolfe: true,
                evals,
            };
        }
        if new.gtd >= 0.0 {
            break [prev, new];
        }
        // Extrapolate: a cubic minimiser, kept between just beyond t and ten times t.
        let min_step = new.t + 0.01 * (new.t - prev.t);
        let max_step = new.t * 10.0;
        let t_next = cubic_interpolate(&prev, &new, Some((min_step, max_step)));
        prev = std::mem::replace(&mut new, probe.at(x, t_next, d));
        evals += 1;
        ls_iter += 1;
    };

    let mut wolfe = false;
    let order = |b: &[Trial; 2]| if b[0].f <= b[1].f { (0, 1) } else { (1, 0) };
    let (mut low, mut high) = order(&b);
    let mut insufficient_progress = false;
    while !wolfe && ls_iter < max_ls {
        if (b[1].t - b[0].t).abs() * d_norm < cfg.tolerance_change {
            break;
        }
        let mut t = if b[0].finite && b[1].finite {
            cubic_interpolate(&b[0], &b[1], None)
        } else {
            // No derivative information at a failed point: bisect.
            0.5 * (b[0].t + b[1].t)
        };
        // Keep t away from the bracket's ends, so that it keeps shrinking.
        let (lo, hi) = (b[0].t.min(b[1].t), b[0].t.max(b[1].t));
        let eps = 0.1 * (hi - lo);
        if (hi - t).min(t - lo) < eps {
            if insufficient_progress || t >= hi || t <= lo {
                t = if (t - hi).abs() < (t - lo).abs() {
                    hi - eps
                } else {
                    lo + eps
                };
                insufficient_progress = false;
            } else {
                insufficient_progress = true;
            }
        } else {
            insufficient_progress = false;
        }

        let new = probe.at(x, t, d);
        evals += 1;
        ls_iter += 1;
        if armijo_fails(&new) || new.f >= b[low].f {
            b[high] = new;
            (low, high) = order(&b);
        } else {
            wolfe = curvature_holds(&new);
            let flip = !wolfe && new.gtd * (b[high].t - b[low].t) >= 0.0;
            let old_low = std::mem::replace(&mut b[low], new);
            if flip {
                b[high] = old_low;
            }
        }
    }
    let [b0, b1] = b;
    LineSearch {
        point: if low == 0 { b0 } else { b1 },
        wolfe,
        evals,
    }
}

/// Minimiser of the cubic through two points with values and slopes, clamped to `bounds`
/// (default: between the points); the midpoint of the bounds when the cubic has none.
fn cubic_interpolate(p1: &Trial, p2: &Trial, bounds: Option<(f64, f64)>) -> f64 {
    let (x1, f1, g1, x2, f2, g2) = (p1.t, p1.f, p1.gtd, p2.t, p2.f, p2.gtd);
    let (lo, hi) = bounds.unwrap_or(if x1 <= x2 { (x1, x2) } else { (x2, x1) });
    let d1 = g1 + g2 - 3.0 * (f1 - f2) / (x1 - x2);
    let d2_square = d1 * d1 - g1 * g2;
    if d2_square >= 0.0 {
        let d2 = d2_square.sqrt();
        let min_pos = if x1 <= x2 {
            x2 - (x2 - x1) * ((g2 + d2 - d1) / (g2 - g1 + 2.0 * d2))
        } else {
            x1 - (x1 - x2) * ((g1 + d2 - d1) / (g1 - g2 + 2.0 * d2))
        };
        min_pos.max(lo).min(hi)
    } else {
        0.5 * (lo + hi)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}
