//! Optimisers and schedules against independent truth: Adam against the textbook algorithm
//! written out in scalars, cosine annealing at closed-form points, L-BFGS on problems with
//! known minimisers, the strong Wolfe conditions re-checked from outside, and each stop
//! reason provoked on purpose.

use talus::exec::Float;
use talus::lang::model::LrSchedule;
use talus::train::optim::adam::{Adam, AdamConfig};
use talus::train::optim::lbfgs::{Lbfgs, LbfgsConfig, LbfgsState, StopReason};
use talus::train::optim::schedule::lr_at;

// ---------------------------------------------------------------- Adam

/// Kingma & Ba, Algorithm 1, in plain f64 scalars: m̂ = m/(1−β1^t), v̂ = v/(1−β2^t),
/// p ← p − lr·m̂/(√v̂ + ε). Algebraically PyTorch's form; written independently of it.
fn adam_reference(
    p0: [f64; 2],
    grad: impl Fn([f64; 2]) -> [f64; 2],
    lr: f64,
    steps: usize,
) -> Vec<[f64; 2]> {
    let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
    let (mut p, mut m, mut v) = (p0, [0.0; 2], [0.0; 2]);
    let mut out = Vec::new();
    for t in 1..=steps {
        let g = grad(p);
        for i in 0..2 {
            m[i] = b1 * m[i] + (1.0 - b1) * g[i];
            v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
            let m_hat = m[i] / (1.0 - b1.powi(t as i32));
            let v_hat = v[i] / (1.0 - b2.powi(t as i32));
            p[i] -= lr * m_hat / (v_hat.sqrt() + eps);
        }
        out.push(p);
    }
    out
}

/// The test problem f(p) = p0² + 3·p1: one gradient that follows p, one that is constant.
fn grad2(p: [f64; 2]) -> [f64; 2] {
    [2.0 * p[0], 3.0]
}

fn run_adam<F: Float>(p0: [f64; 2], lr: f64, steps: usize) -> (Vec<[f64; 2]>, Adam<F>) {
    let mut adam = Adam::<F>::new(2, AdamConfig::default()).unwrap();
    let mut p = [F::from_f64(p0[0]), F::from_f64(p0[1])];
    let mut out = Vec::new();
    for _ in 0..steps {
        let g = grad2([p[0].to_f64(), p[1].to_f64()]);
        adam.step(&mut p, &[F::from_f64(g[0]), F::from_f64(g[1])], lr);
        out.push([p[0].to_f64(), p[1].to_f64()]);
    }
    (out, adam)
}

#[test]
fn adam_three_steps_match_the_textbook_algorithm() {
    let (got, adam) = run_adam::<f64>([1.0, 0.5], 0.1, 3);
    let want = adam_reference([1.0, 0.5], grad2, 0.1, 3);
    for (g, w) in got.iter().zip(&want) {
        for i in 0..2 {
            assert!((g[i] - w[i]).abs() <= 1e-15, "step {g:?} vs {w:?}");
        }
    }
    // By hand: the first step moves p0 by lr·g/(|g| + ε) = 0.1·2/(2 + 1e-8) = 0.0999999995.
    assert!((got[0][0] - 0.9000000005).abs() < 1e-15, "{}", got[0][0]);
    // A constant gradient has m̂ = g and v̂ = g² exactly in exact arithmetic, so each step is
    // lr·3/(3 + 1e-8) = 0.09999999966…: after three, p1 = 0.5 − 0.299999999 = 0.200000001.
    assert!((got[2][1] - 0.200000001).abs() < 1e-14, "{}", got[2][1]);
    // The state: t = 3, and the constant-gradient moments in closed form.
    let s = adam.state();
    assert_eq!(s.step, 3);
    assert!((s.m[1] - 3.0 * (1.0 - 0.9f64.powi(3))).abs() < 1e-15);
    assert!((s.v[1] - 9.0 * (1.0 - 0.999f64.powi(3))).abs() < 1e-15);
}

#[test]
fn adam_in_f32_tracks_the_f64_reference() {
    let (got, _) = run_adam::<f32>([1.0, 0.5], 0.1, 3);
    let want = adam_reference([1.0, 0.5], grad2, 0.1, 3);
    for (g, w) in got.iter().zip(&want) {
        for i in 0..2 {
            assert!(
                (g[i] - w[i]).abs() <= 4.0 * f32::EPSILON as f64,
                "{g:?} vs {w:?}"
            );
        }
    }
}

#[test]
fn adam_adds_eps_after_the_root_of_the_corrected_second_moment() {
    // g = 1e-8 = ε: √v̂ = 1e-8 so the step is lr·g/(g + ε) = lr/2. ε inside the root would
    // give ≈ lr·1e-4, and ε added to the uncorrected √v (TensorFlow's ε̂) ≈ lr·0.97.
    let mut adam = Adam::<f64>::new(1, AdamConfig::default()).unwrap();
    let mut p = [0.0];
    adam.step(&mut p, &[1e-8], 1.0);
    assert!((p[0] + 0.5).abs() < 1e-9, "{}", p[0]);
}

#[test]
fn adam_rejects_out_of_range_settings() {
    for c in [
        AdamConfig {
            beta1: 1.0,
            ..Default::default()
        },
        AdamConfig {
            beta2: -0.1,
            ..Default::default()
        },
        AdamConfig {
            eps: f64::NAN,
            ..Default::default()
        },
    ] {
        let e = Adam::<f32>::new(3, c).unwrap_err();
        assert!(e.to_string().starts_with("invalid Adam setting"), "{e}");
    }
}

// ---------------------------------------------------------------- schedules

#[test]
fn cosine_annealing_at_endpoints_midpoint_and_quarter() {
    let s = LrSchedule::Cosine {
        from: 1e-2,
        to: 1e-4,
    };
    let lr = |t| lr_at(&s, t, 8000);
    assert_eq!(lr(0), 1e-2);
    assert!((lr(8000) - 1e-4).abs() < 1e-18);
    assert!((lr(4000) - 0.5 * (1e-2 + 1e-4)).abs() < 1e-17);
    // cos(π/4) = √2/2.
    let quarter = 1e-4 + 0.5 * (1e-2 - 1e-4) * (1.0 + 0.5f64.sqrt());
    assert!((lr(2000) - quarter).abs() < 1e-17);
    // Monotone on [0, T]; the last step of a T-step phase is just above lr_min.
    assert!((0..8000).all(|t| lr(t + 1) < lr(t)));
    assert!(lr(7999) > 1e-4 && lr(7999) < 1e-4 + 1e-9);
    // PyTorch's closed form is periodic: at 2T it is back at lr0.
    assert!((lr(16000) - 1e-2).abs() < 1e-17);
    // Annealing to zero reaches exactly zero, since cos π is exactly −1 in f64.
    let to_zero = LrSchedule::Cosine {
        from: 1e-3,
        to: 0.0,
    };
    assert_eq!(lr_at(&to_zero, 10, 10), 0.0);
}

#[test]
fn constant_schedule_and_invalid_schedules() {
    let s = LrSchedule::Constant(3e-4);
    assert!([0, 1, 1_000_000].iter().all(|&t| lr_at(&s, t, 10) == 3e-4));
    // Rates outside their domain are the spec check's to refuse.
    let check = |lr: &str| {
        let src = talus::lang::Source::new(
            "t.pinn",
            format!(
                "domain x in [0, 1]\nnetwork (x) -> (u): mlp(hidden = [4])\nloss fit on interior(10): u^2\ntrain {{ phase a: adam(steps = 10, lr = {lr}) }}\n"
            ),
        );
        talus::load::check_source(&src, std::path::Path::new("."))
    };
    assert!(check("cosine(1e-3, 0)").0.is_some());
    for bad in ["-1", "cosine(-1e-3, 0)", "cosine(1e-3, -1)", "0"] {
        let (model, diags) = check(bad);
        assert!(model.is_none(), "lr = {bad} accepted");
        assert!(
            diags.iter().any(|d| d.message.contains("learning rate")),
            "lr = {bad}: {diags:?}"
        );
    }
}

// ---------------------------------------------------------------- L-BFGS problems

/// Rosenbrock's function, computed in F as a network loss would be.
fn rosenbrock<F: Float>(x: &[F], g: &mut [F]) -> F {
    let (a, b) = (x[0], x[1]);
    let one = F::from_f64(1.0);
    let hundred = F::from_f64(100.0);
    let r = b - a * a;
    g[0] = F::from_f64(-2.0) * (one - a) - F::from_f64(400.0) * a * r;
    g[1] = F::from_f64(200.0) * r;
    (one - a) * (one - a) + hundred * r * r
}

fn rosenbrock_f64(x: [f64; 2]) -> (f64, [f64; 2]) {
    let mut g = [0.0; 2];
    let f = rosenbrock(&x, &mut g);
    (f, g)
}

/// f(x) = ½ Σ λ_i (Q(x − c))_i² with λ log-spaced over [1, 1e4] (condition number 1e4) and
/// Q = I − 2vvᵀ/vᵀv a Householder reflection, so the minimiser c is known and the Hessian
/// QΛQ is not diagonal.
struct Quadratic {
    lambda: Vec<f64>,
    v: Vec<f64>,
    c: Vec<f64>,
}

impl Quadratic {
    fn new(n: usize) -> Self {
        Quadratic {
            lambda: (0..n)
                .map(|i| 10f64.powf(4.0 * i as f64 / (n - 1) as f64))
                .collect(),
            v: (0..n).map(|i| (1.0 + i as f64).sin() + 0.3).collect(),
            c: (0..n).map(|i| (0.7 * i as f64).cos()).collect(),
        }
    }

    fn reflect<F: Float>(&self, z: &mut [F]) {
        let vv: f64 = self.v.iter().map(|v| v * v).sum();
        let vz: F = z
            .iter()
            .zip(&self.v)
            .map(|(&z, &v)| z * F::from_f64(v))
            .sum();
        let k = F::from_f64(2.0 / vv) * vz;
        for (z, &v) in z.iter_mut().zip(&self.v) {
            *z -= k * F::from_f64(v);
        }
    }

    fn eval<F: Float>(&self, x: &[F], g: &mut [F]) -> F {
        let mut z: Vec<F> = x
            .iter()
            .zip(&self.c)
            .map(|(&x, &c)| x - F::from_f64(c))
            .collect();
        self.reflect(&mut z);
        let mut f = F::from_f64(0.0);
        for (z, &l) in z.iter_mut().zip(&self.lambda) {
            let lz = F::from_f64(l) * *z;
            f += F::from_f64(0.5) * lz * *z;
            *z = lz;
        }
        self.reflect(&mut z);
        g.copy_from_slice(&z);
        f
    }
}

fn max_err<F: Float>(x: &[F], want: &[f64]) -> f64 {
    x.iter()
        .zip(want)
        .map(|(a, b)| (a.to_f64() - b).abs())
        .fold(0.0, f64::max)
}

fn lbfgs(config: LbfgsConfig) -> Lbfgs {
    Lbfgs::new(config).unwrap()
}

/// PyTorch's default tolerance_change (1e-9) is an absolute bound on the loss change, which
/// stops Rosenbrock at a loss near 1e-10, i.e. |x − 1| ≈ 1e-5. To test the method to 1e-6
/// the loss-change test is tightened.
const TIGHT: LbfgsConfig = LbfgsConfig {
    max_iter: 1000,
    max_eval: None,
    tolerance_grad: 1e-7,
    tolerance_change: 1e-15,
    history_size: 100,
    lr: 1.0,
    c1: 1e-4,
    c2: 0.9,
    max_ls: 25,
};

/// Stopped by the method's own tests, not by a budget.
fn stopped_by_itself(r: StopReason) -> bool {
    !matches!(r, StopReason::MaxIterations | StopReason::MaxEvaluations)
}

#[test]
fn lbfgs_solves_rosenbrock_in_f64() {
    let mut x = [-1.2f64, 1.0];
    let r = lbfgs(TIGHT).minimize(&mut x, rosenbrock);
    assert!(stopped_by_itself(r.reason), "{r:?}");
    assert!(max_err(&x, &[1.0, 1.0]) < 1e-6, "{x:?}");
    assert!(r.loss < 1e-12 && r.iterations < 100, "{r:?}");
}

#[test]
fn lbfgs_solves_rosenbrock_in_f32() {
    // In f32 the gradient near (1, 1) carries an error of about 400·ε_f32·|x| ≈ 5e-5 (from
    // rounding y − x²), and the flattest curvature of the valley at the minimum is ≈ 0.4,
    // so a point closer than ~1e-4 cannot be told apart; ask for 1e-3.
    let mut x = [-1.2f32, 1.0];
    let r = lbfgs(TIGHT).minimize(&mut x, rosenbrock);
    assert!(stopped_by_itself(r.reason), "{r:?}");
    assert!(max_err(&x, &[1.0, 1.0]) < 1e-3, "{x:?} {r:?}");
}

#[test]
fn lbfgs_solves_an_ill_conditioned_quadratic_in_f64_and_f32() {
    // The history of the method section (50), and a gradient tolerance the f64 run reaches.
    // (PyTorch's L-BFGS needs some hundreds of iterations here: its c2 = 0.9 line search
    // accepts loose steps, and pairs with yᵀs ≤ 1e-10 are dropped late in the run. The
    // trajectory was checked against a line-by-line Python port of torch.optim.LBFGS: the
    // losses agree to 1e-10 relative over the first 60 iterations.)
    let q = Quadratic::new(50);
    let config = LbfgsConfig {
        history_size: 50,
        tolerance_grad: 1e-5,
        ..TIGHT
    };

    let mut x = vec![0.0f64; 50];
    let r = lbfgs(config).minimize(&mut x, |x, g| q.eval(x, g));
    assert_eq!(r.reason, StopReason::Converged, "{r:?}");
    // ‖x − c‖ = ‖A⁻¹g‖ ≤ ‖g‖₂/λ_min ≤ √n·1e-5 with λ_min = 1.
    let bound = 50f64.sqrt() * 1e-5;
    assert!(max_err(&x, &q.c) < bound, "{}", max_err(&x, &q.c));

    // f32 cannot place x finer than its grid (ulp ≈ 1e-7 for |c| ≤ 1). The grid alone costs
    // ½·Σλ·ulp²/12 ≈ 3e-11 of loss, which is the loss of an error ≈ 1e-5 along the flattest
    // direction (λ = 1): below that no trial can lower the f32 loss. Measured 3e-5; ask 1e-4.
    let mut x = vec![0.0f32; 50];
    let r = lbfgs(config).minimize(&mut x, |x, g| q.eval(x, g));
    assert!(stopped_by_itself(r.reason), "{r:?}");
    assert!(max_err(&x, &q.c) < 1e-4, "{} {r:?}", max_err(&x, &q.c));
}

#[test]
fn accepted_steps_satisfy_the_strong_wolfe_conditions() {
    let config = LbfgsConfig {
        max_iter: 200,
        ..Default::default()
    };
    let (c1, c2) = (config.c1, config.c2);
    let mut x = [-1.2f64, 1.0];
    let mut before = x;
    let (mut checked, mut total) = (0, 0);
    lbfgs(config).minimize_observed(&mut x, rosenbrock, |it| {
        total += 1;
        let after = [it.params[0], it.params[1]];
        if it.wolfe {
            // Recompute both ends independently; with s = x_after − x_before = t·d the
            // conditions read f(x+s) ≤ f(x) + c1·gᵀs and |g(x+s)ᵀs| ≤ c2·|g(x)ᵀs|.
            let (f0, g0) = rosenbrock_f64(before);
            let (f1, g1) = rosenbrock_f64(after);
            let s = [after[0] - before[0], after[1] - before[1]];
            let gs0 = g0[0] * s[0] + g0[1] * s[1];
            let gs1 = g1[0] * s[0] + g1[1] * s[1];
            let slack = 1e-12 * f0.abs().max(1e-300);
            assert!(gs0 < 0.0, "iteration {} not a descent step", it.iteration);
            assert!(
                f1 <= f0 + c1 * gs0 + slack,
                "Armijo fails at iteration {}",
                it.iteration
            );
            assert!(
                gs1.abs() <= c2 * gs0.abs() * (1.0 + 1e-9),
                "curvature fails at {}",
                it.iteration
            );
            assert_eq!(
                f1, it.loss,
                "the reported loss is the loss at the new point"
            );
            checked += 1;
        }
        before = after;
    });
    // Not vacuous: nearly every step on Rosenbrock ends on a Wolfe point.
    assert!(
        checked >= 20 && checked * 10 >= total * 9,
        "{checked} of {total}"
    );
}

// ---------------------------------------------------------------- stop reasons

#[test]
fn stops_converged_at_once_when_started_at_the_minimum() {
    let mut x = [1.0f64, 1.0];
    let r = lbfgs(LbfgsConfig::default()).minimize(&mut x, rosenbrock);
    assert_eq!(
        (r.reason, r.iterations, r.evaluations, r.loss),
        (StopReason::Converged, 0, 1, 0.0)
    );
}

#[test]
fn stops_at_max_iterations_and_max_evaluations() {
    let mut x = [-1.2f64, 1.0];
    let r = lbfgs(LbfgsConfig {
        max_iter: 5,
        max_eval: Some(1000),
        ..Default::default()
    })
    .minimize(&mut x, rosenbrock);
    assert_eq!((r.reason, r.iterations), (StopReason::MaxIterations, 5));

    let mut x = [-1.2f64, 1.0];
    let mut calls = 0;
    let r = lbfgs(LbfgsConfig {
        max_iter: 1000,
        max_eval: Some(10),
        ..Default::default()
    })
    .minimize(&mut x, |x, g| {
        calls += 1;
        rosenbrock(x, g)
    });
    assert_eq!(r.reason, StopReason::MaxEvaluations);
    assert_eq!(r.evaluations, calls);
    assert!(calls >= 10, "{calls}");
    // The reported loss is the loss at the returned point.
    assert_eq!(r.loss, rosenbrock_f64(x).0);
}

#[test]
fn stops_for_lack_of_progress_before_the_gradient_is_small() {
    let q = Quadratic::new(50);
    let mut x = vec![0.0f64; 50];
    let r = lbfgs(LbfgsConfig {
        max_iter: 1000,
        tolerance_change: 1e-2,
        ..Default::default()
    })
    .minimize(&mut x, |x, g| q.eval(x, g));
    assert_eq!(r.reason, StopReason::NoProgress, "{r:?}");
    let mut g = vec![0.0; 50];
    q.eval(&x, &mut g);
    assert!(
        g.iter().any(|g| g.abs() > 1e-7),
        "stopped for progress, not convergence"
    );
}

#[test]
fn stops_when_the_line_search_finds_no_lower_point() {
    // The gradient is reported with the wrong sign, so every step along −g climbs.
    let start = [0.5f64, -2.0];
    let mut x = start;
    let r = lbfgs(LbfgsConfig::default()).minimize(&mut x, |x, g| {
        g[0] = -2.0 * x[0];
        g[1] = -2.0 * x[1];
        x[0] * x[0] + x[1] * x[1]
    });
    assert_eq!(r.reason, StopReason::LineSearchFailed, "{r:?}");
    assert_eq!(x, start, "a failed search leaves the parameters alone");
    assert_eq!(r.loss, 4.25);
}

#[test]
fn stops_on_a_non_finite_start_and_leaves_parameters_alone() {
    let mut x = [1.0f32, 2.0];
    let r = lbfgs(LbfgsConfig::default()).minimize(&mut x, |_, _| f32::NAN);
    assert_eq!(
        (r.reason, r.iterations, r.evaluations),
        (StopReason::NonFinite, 0, 1)
    );
    assert_eq!(x, [1.0, 2.0]);
    // A finite loss with an infinite gradient is just as unusable.
    let r = lbfgs(LbfgsConfig::default()).minimize(&mut x, |_, g| {
        g[1] = f32::INFINITY;
        1.0
    });
    assert_eq!(r.reason, StopReason::NonFinite);
}

#[test]
fn a_non_finite_trial_point_is_a_failed_trial_not_a_failure() {
    // (x − 1)², undefined beyond x = 1.2. From 0.5 the first trial step has length 1 and
    // lands at 1.5; the line search must back off instead of accepting or propagating NaN.
    let mut x = [0.5f64];
    let mut nan_calls = 0;
    let r = lbfgs(LbfgsConfig::default()).minimize(&mut x, |x, g| {
        if x[0] > 1.2 {
            nan_calls += 1;
            g[0] = f64::NAN;
            return f64::NAN;
        }
        g[0] = 2.0 * (x[0] - 1.0);
        (x[0] - 1.0) * (x[0] - 1.0)
    });
    assert!(nan_calls >= 1);
    assert_eq!(r.reason, StopReason::Converged, "{r:?}");
    assert!((x[0] - 1.0).abs() < 1e-7, "{x:?}");
}

#[test]
fn stop_reasons_read_as_words() {
    for (r, word) in [
        (StopReason::Converged, "converged"),
        (StopReason::NoProgress, "no progress"),
        (StopReason::LineSearchFailed, "line search failed"),
        (StopReason::MaxIterations, "maximum number of iterations"),
        (StopReason::MaxEvaluations, "maximum number of evaluations"),
        (StopReason::NonFinite, "not finite"),
    ] {
        assert!(r.to_string().contains(word), "{r}");
    }
}

#[test]
fn invalid_lbfgs_settings_are_errors() {
    for c in [
        LbfgsConfig {
            c1: 0.95,
            ..Default::default()
        },
        LbfgsConfig {
            history_size: 0,
            ..Default::default()
        },
        LbfgsConfig {
            max_iter: 0,
            ..Default::default()
        },
        LbfgsConfig {
            lr: 0.0,
            ..Default::default()
        },
        LbfgsConfig {
            tolerance_grad: f64::NAN,
            ..Default::default()
        },
    ] {
        let e = Lbfgs::new(c).unwrap_err();
        assert!(e.to_string().starts_with("invalid L-BFGS setting"), "{e}");
    }
}

// ---------------------------------------------------------------- resumption

#[test]
fn lbfgs_in_chunks_through_serialised_state_matches_one_long_call() {
    let long = LbfgsConfig {
        max_iter: 24,
        max_eval: Some(1000),
        ..Default::default()
    };
    let mut x_long = [-1.2f32, 1.0];
    let r = lbfgs(long).minimize(&mut x_long, rosenbrock);
    assert_eq!(
        r.reason,
        StopReason::MaxIterations,
        "the long run must not stop early"
    );

    let chunk = LbfgsConfig {
        max_iter: 8,
        ..long
    };
    let mut x = [-1.2f32, 1.0];
    let mut state = LbfgsState::default();
    for _ in 0..3 {
        let mut opt = Lbfgs::resume(chunk, state).unwrap();
        let r = opt.minimize(&mut x, rosenbrock);
        assert_eq!(r.reason, StopReason::MaxIterations);
        let json = serde_json::to_string(opt.state()).unwrap();
        state = serde_json::from_str(&json).unwrap();
        assert_eq!(&state, opt.state());
    }
    assert_eq!(state.iterations(), 24);
    assert_eq!(
        x.map(f32::to_bits),
        x_long.map(f32::to_bits),
        "{x:?} vs {x_long:?}"
    );
}
