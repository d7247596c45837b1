//! Diagnostics of keyword settings (`key = value` in `mlp(...)`, `csv(...)`, phases,
//! optimisers, the guard, term options, `balance`, the evaluate block and its `edges(...)`
//! and `reference = savage_hutter(...)`, whose roles `fv` decodes once the spec's own checks
//! pass), as a user reads them.
//!
//! Every block is exercised with the mistakes its settings can have: unknown keys (with and
//! without a suggestion), values of the wrong kind, positional values, keys given twice with
//! a bad value after a good one, and several mistakes in one block (which of them are
//! reported, and in which order, is part of the behaviour). The grammar gives guard and
//! evaluate settings always a key, and a phase's keyless entries are objects. Each group's rendered
//! diagnostics are one insta snapshot, with the order the checker found them in, so a change
//! of text, span or order shows as a diff.

use std::path::PathBuf;

use talus::lang::Source;
use talus::lang::diag::render_all;
use talus::load::check_source;

const HEAD: &str = "domain x in [0, 1], time t in [0, 1]\n";
const NET: &str = "network (x, t) -> (u): mlp(hidden = [4])\n";
const LOSS: &str = "loss fit on interior(10): u^2\n";

/// The rendered diagnostics of each case (`name`, full spec text), one after the other.
fn render(cases: &[(&str, String)]) -> String {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut out = String::new();
    for (name, text) in cases {
        let src = Source::new(format!("{name}.pinn"), text.clone());
        // tests/bad_specs holds obs.csv (columns t, x_front, x_rear).
        let (model, diags) = check_source(&src, &root.join("tests/bad_specs"));
        out.push_str(&format!(
            "==== {name}\n{text}---- model: {}\n",
            model.is_some()
        ));
        // Rendering sorts by position; the order the checker found them in is pinned too.
        out.push_str("---- found in this order:\n");
        for d in &diags {
            let (l, c) = src.line_col(d.span.start);
            out.push_str(&format!("{l}:{c} {}\n", d.message));
        }
        out.push_str(&render_all(&diags, &src));
        out.push('\n');
    }
    out
}

/// A spec whose network line is `net`.
fn with_net(net: &str) -> String {
    format!("{HEAD}network (x, t) -> (u): {net}\n{LOSS}")
}

/// A spec with a train block of `body`.
fn with_train(body: &str) -> String {
    format!("{HEAD}{NET}{LOSS}loss wall on x = 0 (10): u^2\ntrain {{\n{body}\n}}\n")
}

/// A spec with the data item `data` and the loss terms `losses`.
fn with_data(data: &str, losses: &str) -> String {
    format!("{HEAD}{NET}data obs = {data}\n{LOSS}{losses}")
}

/// A spec with an evaluate block of `body` (and a one-argument function `zeta`, constants,
/// and the equations the reference solver solves, with its friction as printed).
fn with_evaluate(body: &str) -> String {
    format!(
        "{HEAD}network (x, t) -> (h, u): mlp(hidden = [4])\n\
         const delta = 0.5\nconst eps = 0.1\nzeta(x) = 0.2 * x\nh0(x) = x * (1 - x)\nk(v) = 1\n\
         equation mass: dt(h) + dx(h * u) = 0\n\
         equation momentum: dt(u) + u * dx(u) = sin(zeta(x)) - tan(delta) * cos(zeta(x)) - eps * k(dx(u)) * cos(zeta(x)) * dx(h)\n\
         data obs = csv(\"obs.csv\", columns = [t, x_front, x_rear])\n\
         loss fit on interior(10): mass^2 + momentum^2\n\
         evaluate {{\n{body}\n}}\n"
    )
}

#[test]
fn mlp_settings() {
    let cases = [
        ("unknown", with_net("mlp(hidden = [4], activaton = tanh)")),
        ("unknown_far", with_net("mlp(hidden = [4], depth = 3)")),
        ("positional", with_net("mlp([4], activation = sin)")),
        ("bad_word", with_net("mlp(hidden = [4], activation = relu)")),
        ("bad_init", with_net("mlp(hidden = [4], init = he)")),
        ("bad_count", with_net("mlp(hidden = [4.5, 2])")),
        ("zero_repeat", with_net("mlp(hidden = [4; 0])")),
        ("not_a_list", with_net("mlp(hidden = \"wide\")")),
        ("no_hidden", with_net("mlp(activation = softplus)")),
        (
            "hidden_twice_bad_last",
            with_net("mlp(hidden = [4], hidden = [x])"),
        ),
        ("hidden_twice", with_net("mlp(hidden = [x], hidden = [4])")),
        (
            "several",
            with_net("mlp(hiden = [4], activation = 3, [2], init = xavier, hidden = [0])"),
        ),
        ("unknown_kind", with_net("mlpp(hidden = [4])")),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn network_architecture_settings() {
    let cases = [
        (
            "fourier_zero",
            with_net("mlp(hidden = [4], features = fourier(0, 1))"),
        ),
        (
            "fourier_fraction",
            with_net("mlp(hidden = [4], features = fourier(2.5, 1))"),
        ),
        (
            "fourier_huge",
            with_net("mlp(hidden = [4], features = fourier(100000, 1))"),
        ),
        (
            "fourier_scale",
            with_net("mlp(hidden = [4], features = fourier(8, -1))"),
        ),
        (
            "fourier_one_arg",
            with_net("mlp(hidden = [4], features = fourier(8))"),
        ),
        (
            "not_fourier",
            with_net("mlp(hidden = [4], features = gauss(8, 1))"),
        ),
        (
            "residual_widths",
            with_net("mlp(hidden = [8, 4], connections = residual)"),
        ),
        (
            "modified_widths",
            with_net("mlp(hidden = [8, 8, 4], connections = modified)"),
        ),
        (
            "bad_connections",
            with_net("mlp(hidden = [4], connections = dense)"),
        ),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn csv_settings() {
    let rows = "loss data on rows(obs): (u(0.5, t) - x_front)^2\n";
    let cases = [
        ("unknown", with_data("csv(\"obs.csv\", colums = [t])", rows)),
        ("no_path", with_data("csv(columns = [t])", rows)),
        (
            "path_not_string",
            with_data("csv(obs, columns = [t])", rows),
        ),
        (
            "two_paths",
            with_data(
                "csv(\"obs.csv\", \"other.csv\", columns = [t, x_front])",
                rows,
            ),
        ),
        (
            "columns_not_names",
            with_data("csv(\"obs.csv\", columns = [t, 2])", rows),
        ),
        (
            "columns_twice_bad_last",
            with_data("csv(\"obs.csv\", columns = [t], columns = 3)", rows),
        ),
        (
            "several",
            with_data(
                "csv(cols = [t], \"obs.csv\", 4, columns = [t, x_mid])",
                rows,
            ),
        ),
        ("unknown_source", with_data("json(\"obs.csv\")", "")),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn phase_settings() {
    let adam = "adam(steps = 10, lr = 1e-3)";
    let cases = [
        (
            "unknown",
            with_train(&format!("phase a: {adam}, windw = 0.5")),
        ),
        // A value without a key is an optimiser (the grammar allows no other).
        (
            "positional_object",
            with_train(&format!("phase a: windows(3), {adam}")),
        ),
        (
            "two_optimisers",
            with_train(&format!("phase a: {adam}, {adam}")),
        ),
        ("no_optimiser", with_train("phase a: window = 0.5")),
        (
            "bad_values",
            with_train(&format!(
                "phase a: {adam}, window = x, windows = [a], split = [1.5], batch = random, warmup = -1, ramp = 0.5"
            )),
        ),
        (
            "losses",
            with_train(&format!("phase a: {adam}, losses = [fit, wal, 3]")),
        ),
        (
            "adam_fixed_batch",
            with_train(&format!("phase a: {adam}, batch = fixed")),
        ),
        (
            "lbfgs_resample",
            with_train("phase a: lbfgs(max_iter = 5), batch = resample"),
        ),
        (
            "losses_unknown_then_bad",
            with_train(&format!("phase a: {adam}, losses = [wal], warmup = -1")),
        ),
        (
            "window_twice_bad_last",
            with_train(&format!("phase a: {adam}, window = 9, window = x")),
        ),
        (
            "warmup_twice_bad_last",
            with_train(
                "phase a: lbfgs(max_iter = 5), warmup = 5, warmup = x, batch = fixed, batch = sometimes",
            ),
        ),
        (
            "balance",
            with_train(&format!(
                "phase a: {adam}, balance = grad_norm(every = 0, alpha = 1), balanse = 1"
            )),
        ),
        (
            "balance_kind",
            with_train(&format!("phase a: {adam}, balance = softmax(3)")),
        ),
        (
            "balance_keys",
            with_train(&format!(
                "phase a: {adam}, balance = grad_norm(evry = 10, alpha = [1], 3)"
            )),
        ),
        (
            "balance_unknown_first",
            with_train(&format!(
                "phase a: {adam}, balance = grad_norm(beta = 1, every = 0, alpha = 0.5)"
            )),
        ),
        (
            "balance_missing",
            with_train(&format!("phase a: {adam}, balance = grad_norm(every = 10)")),
        ),
        (
            "windows_and_split",
            with_train(
                "phase a: adam(steps = 10, lr = 1e-3), windows = [0.5, 2], split = [3, 3], ramp = 2",
            ),
        ),
        (
            "several_phases",
            with_train(&format!(
                "phase a: {adam}, windows = [0.5, 1], window = 1\nphase a: lbfgs(max_iter = 3), balance = grad_norm(every = 1, alpha = 0.5), ramp = 3"
            )),
        ),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn optimiser_settings() {
    let cases = [
        (
            "adam_unknown",
            with_train("phase a: adam(setps = 10, lr = 1e-3)"),
        ),
        (
            "adam_unknown_far",
            with_train("phase a: adam(steps = 10, momentum = 0.9)"),
        ),
        (
            "adam_positional",
            with_train("phase a: adam(10, lr = 1e-3)"),
        ),
        ("adam_no_steps", with_train("phase a: adam(lr = 1e-3)")),
        ("adam_bad_steps", with_train("phase a: adam(steps = 0)")),
        (
            "adam_unknown_after_bad_value",
            // Unknown keys are reported before any value is read.
            with_train("phase a: adam(lr = -1, steps = 1.5, bta = 2, 7)"),
        ),
        (
            "adam_bad_clip_stops",
            with_train("phase a: adam(clip = -1, steps = 0, lr = x)"),
        ),
        (
            "adam_lr_stops",
            with_train("phase a: adam(lr = cosine(1), steps = 0)"),
        ),
        (
            "adam_lr_kinds",
            with_train(
                "phase a: adam(steps = 3, lr = cosine(1e-3, x))\nphase b: adam(steps = 3, lr = 0)\nphase c: adam(steps = 3, lr = [1])",
            ),
        ),
        (
            "adam_steps_twice",
            with_train("phase a: adam(steps = 5, steps = 0)"),
        ),
        ("lbfgs_unknown", with_train("phase a: lbfgs(max_itr = 10)")),
        (
            "lbfgs_no_max_iter",
            with_train("phase a: lbfgs(history = 5)"),
        ),
        (
            "lbfgs_bad_values_stop",
            with_train("phase a: lbfgs(max_iter = 0, history = 0, line_search = armijo)"),
        ),
        (
            "lbfgs_line_search_stops",
            with_train("phase a: lbfgs(line_search = armijo, max_iter = 0)"),
        ),
        (
            "lbfgs_tolerances",
            with_train(
                "phase a: lbfgs(max_iter = 3, tolerance_grad = x)\nphase b: lbfgs(max_iter = 3, tolerance_change = [1])\nphase c: lbfgs(max_iter = 3, lr = t)",
            ),
        ),
        ("unknown_optimiser", with_train("phase a: sgd(steps = 10)")),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn guard_settings() {
    let monitor = "monitor top = max(u^2) on times(3) x grid(5)\n";
    let train = |guard: &str| {
        format!(
            "{HEAD}{NET}{LOSS}{monitor}train {{\nguard top >= 0.5{guard}\nphase a: adam(steps = 10, lr = 1e-3)\nphase b: lbfgs(max_iter = 5)\n}}\n"
        )
    };
    let cases = [
        ("unknown", train(", evry = 10")),
        ("unknown_far", train(", patience = 10")),
        (
            "bad_values",
            train(", every = 0, retries = -1, cooldown = 1.5, backoff = 2, phases = [3]"),
        ),
        ("phases", train(", phases = [a, b, c]")),
        ("per_not_a_stage", train(", retries = 2, per = window")),
        ("exhausted_not_stop", train(", exhausted = halt")),
        ("every_twice_bad_last", train(", every = 5, every = x")),
        (
            "several",
            train(", retries = 2, retry = 3, backoff = 0, every = 1.5"),
        ),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn term_option_settings() {
    let loss = |opts: &str| format!("{HEAD}{NET}loss fit on interior(10){opts}: u^2\n");
    let cases = [
        ("unknown", loss(", causal(slabs = 4, epsilon = 1)")),
        ("positional", loss(", causal(4, eps = 1)")),
        ("not_a_number", loss(", causal(slabs = [4], eps = 1)")),
        (
            "unknown_before_bad_shape",
            // Positional and non-number values are reported before unknown keys.
            loss(", causal(epsilon = 1, slabs = [4])"),
        ),
        (
            "bad_value_stops",
            loss(", causal(slabs = 0, eps = x, epsilon = 2)"),
        ),
        ("unknown_stops", loss(", causal(epsilon = 1, slabs = 0)")),
        ("missing", loss(", causal(slabs = 4)")),
        ("ranges", loss(", causal(slabs = 5000, eps = 1)")),
        (
            "option_twice",
            loss(", causal(slabs = 4, eps = 1), causal(slabs = 4, eps = 1)"),
        ),
        ("unknown_option", loss(", causel(slabs = 4, eps = 1)")),
        (
            "adaptive_positional",
            loss(", adaptive(10, pool = 100, k = 1, c = 1)"),
        ),
        (
            "adaptive_unknown",
            loss(", adaptive(every = 10, pool = 100, k = 1, c = 1, kappa = 2)"),
        ),
        (
            "adaptive_not_a_number",
            loss(", adaptive(every = 10, pool = 100, k = one, c = 1)"),
        ),
    ];
    insta::assert_snapshot!(render(&cases));
}

#[test]
fn evaluate_settings() {
    let sh = "bed_angle = zeta, initial_height = h0, earth_pressure = k, friction_angle = delta, aspect_ratio = eps";
    let cases = [
        ("unknown", with_evaluate("snapshot = [0, 1]")),
        (
            "shapes",
            with_evaluate("edges = 3\nholdout = obs\nreference = 1\nsnapshots = [x]"),
        ),
        (
            "edges",
            with_evaluate("edges = edges(u, treshold = 0.1, grid = 1.5, 3, u)"),
        ),
        ("edges_kind", with_evaluate("edges = fronts(u)")),
        ("holdout", with_evaluate("holdout = rows(obs, t = [0.25])")),
        (
            "reference",
            with_evaluate(&format!(
                "reference = savage_hutter({sh}, cells = 200, cfl = 0.4, friction = as_printed)"
            )),
        ),
        (
            "reference_unknown",
            with_evaluate(&format!("reference = savage_hutter({sh}, cell = 200)")),
        ),
        // What the spec itself rejects in a solver call: a coordinate, a list, a value
        // without a role. The solver's own checks (below) run once these pass.
        (
            "reference_values",
            with_evaluate(
                "reference = savage_hutter(bed_angle = zeta, friction_angle = x, aspect_ratio = [1], 5)",
            ),
        ),
        // What the solver rejects: roles of the wrong kind, a bad word, zero cells, a
        // required role written with a wrong value is not also reported missing.
        (
            "reference_roles",
            with_evaluate(
                "reference = savage_hutter(bed_angle = delta, initial_height = 3, earth_pressure = nope, friction_angle = zeta, aspect_ratio = 0.1, friction = dry, cells = 0, cells = 2.5)",
            ),
        ),
        // A misspelled function, and a constant where a function of u_x belongs (the help
        // names the role's own argument).
        (
            "reference_typo",
            with_evaluate(
                "reference = savage_hutter(bed_angle = zeta2, initial_height = h0, earth_pressure = eps, friction_angle = delta, aspect_ratio = eps)",
            ),
        ),
        (
            "reference_missing",
            with_evaluate("reference = savage_hutter(bed_angle = zeta, initial_velocity = h0)"),
        ),
        (
            "reference_kind",
            with_evaluate("reference = godunov(cells = 10)"),
        ),
        (
            "several",
            with_evaluate(
                "edges = edges(u, grid = 10)\nholdot = rows(obs)\nsnapshots = [0, 2]\nedges = edges(u, thresh = 1)",
            ),
        ),
    ];
    insta::assert_snapshot!(render(&cases));
}
