//! Diagnostics for bad specs, as a user reads them.
//!
//! Each case is one small file in tests/bad_specs/ (a minimal valid spec with one thing
//! broken, or several for the multi-error case). The full rendered text is an insta
//! snapshot; independently of the snapshot, the code asserts every error's location and the
//! gist of its message, so a snapshot accepted by mistake cannot hide a regression.

use std::path::PathBuf;

use talus::lang::Source;
use talus::lang::diag::render_all;
use talus::load::check_source;

const DIR: &str = "tests/bad_specs";

/// Grammar rule names: none may reach a user.
const RULE_NAMES: &[&str] = &[
    "op_or",
    "op_and",
    "op_le",
    "op_ge",
    "op_ne",
    "op_eq",
    "op_lt",
    "op_gt",
    "op_add",
    "op_sub",
    "op_mul",
    "op_div",
    "op_pow",
    "op_neg",
    "op_not",
    "svalue",
    "sobject",
    "sarg",
    "slist",
    "srepeat",
    "ident",
    "ident_char",
    "ident_list",
    "EOI",
    "SOI",
    "expr",
    "expr_only",
    "svalue_only",
    "infix",
    "prefix",
    "postfix",
    "primary",
    "slice_pts",
    "slice_at",
    "coord_decl",
    "data_decl",
    "phase_entry",
    "string_body",
    "kw_domain",
    "kw_const",
    "kw_param",
    "kw_network",
    "kw_equation",
    "kw_loss",
    "kw_data",
    "kw_train",
    "kw_evaluate",
    "kw_phase",
    "kw_on",
    "kw_where",
    "kw_weight",
    "kw_in",
    "kw_times",
    "kw_grid",
    "kw_time",
    "BUILTIN_RULE",
    "WHITESPACE",
    "COMMENT",
];

/// One expected error: 1-based line and column of its primary span, and a fragment of its
/// headline.
type Want = (usize, usize, &'static str);

/// Checks `tests/bad_specs/{name}.pinn` and returns the rendered diagnostics after asserting
/// that the errors are exactly `want` (in source order) and that each renders as promised.
fn check(name: &str, want: &[Want]) -> String {
    let rel = format!("{DIR}/{name}.pinn");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join(&rel)).expect("read bad spec");
    let src = Source::new(rel.clone(), text);
    // An absolute base directory: messages must not depend on it.
    let (model, diags) = check_source(&src, &root.join(DIR));
    assert!(model.is_none(), "{name}: a bad spec must not yield a model");

    let mut errors: Vec<_> = diags.iter().filter(|d| d.is_error()).collect();
    errors.sort_by_key(|d| (d.span.start, d.span.end));
    assert!(!errors.is_empty(), "{name}: no error reported");
    let got: Vec<(usize, usize, &str)> = errors
        .iter()
        .map(|d| {
            let (l, c) = src.line_col(d.span.start);
            (l, c, d.message.as_str())
        })
        .collect();
    assert_eq!(
        got.len(),
        want.len(),
        "{name}: expected {} errors, got {got:#?}",
        want.len()
    );
    for (g, w) in got.iter().zip(want) {
        assert_eq!(
            (g.0, g.1),
            (w.0, w.1),
            "{name}: error at the wrong place: {g:?}"
        );
        assert!(
            g.2.contains(w.2),
            "{name}: message {:?} does not say {:?}",
            g.2,
            w.2
        );
    }

    let rendered = render_all(&diags, &src);
    for d in &diags {
        assert!(d.span.start <= d.span.end && d.span.end <= src.text.len());
        let one = d.render(&src);
        let (l, c) = src.line_col(d.span.start);
        assert!(
            one.contains(&format!("--> {rel}:{l}:{c}\n")),
            "{name}: no location line in\n{one}"
        );
        // The source line, then a caret line under it.
        let lines: Vec<&str> = one.lines().collect();
        let at = lines
            .iter()
            .position(|s| s.starts_with(&format!("{l} | ")))
            .unwrap_or_else(|| panic!("{name}: source line {l} not shown in\n{one}"));
        assert_eq!(&lines[at][format!("{l} | ").len()..], src.line(l));
        let marks = lines.get(at + 1).copied().unwrap_or("");
        assert!(
            marks.contains('^'),
            "{name}: no caret under the line in\n{one}"
        );
    }
    for word in rendered.split(|c: char| !(c.is_alphanumeric() || c == '_')) {
        assert!(
            !RULE_NAMES.contains(&word),
            "{name}: grammar rule name `{word}` in\n{rendered}"
        );
    }
    assert!(
        !rendered.contains(env!("CARGO_MANIFEST_DIR")),
        "{name}: machine-dependent path in\n{rendered}"
    );
    assert!(
        rendered.ends_with(&format!(
            "error: {rel} could not be checked: {} error{} found\n",
            want.len(),
            if want.len() == 1 { "" } else { "s" }
        )),
        "{name}: no closing count in\n{rendered}"
    );
    rendered
}

/// A syntax error: exactly one, and it says what was expected in words.
fn check_syntax(name: &str, want: Want) -> String {
    let rendered = check(name, &[want]);
    assert!(
        rendered.contains("expected "),
        "{name}: does not say what was expected:\n{rendered}"
    );
    rendered
}

macro_rules! cases {
    ($( $name:ident => [ $( ($l:expr, $c:expr, $msg:expr) ),+ $(,)? ] ),+ $(,)?) => {
        $(
            #[test]
            fn $name() {
                let rendered = check(stringify!($name), &[$(($l, $c, $msg)),+]);
                insta::assert_snapshot!(stringify!($name), rendered);
            }
        )+
        const CASES: &[&str] = &[$(stringify!($name)),+];
    };
}

macro_rules! syntax_cases {
    ($( $name:ident => ($l:expr, $c:expr, $msg:expr) ),+ $(,)?) => {
        $(
            #[test]
            fn $name() {
                let rendered = check_syntax(stringify!($name), ($l, $c, $msg));
                insta::assert_snapshot!(stringify!($name), rendered);
            }
        )+
        const SYNTAX_CASES: &[&str] = &[$(stringify!($name)),+];
    };
}

cases! {
    undefined_name => [(4, 24, "undefined name `alpah`")],
    duplicate_const => [(4, 7, "`c` is defined twice")],
    duplicate_field => [(4, 1, "`flux` is defined twice")],
    duplicate_equation => [(4, 10, "`heat` is defined twice")],
    duplicate_loss => [(5, 6, "loss term `pde` is defined twice")],
    arity_builtin => [(3, 37, "`sin` takes 1 argument, but 2 were given")],
    arity_function => [(4, 37, "`source` takes 1 argument, but 2 were given")],
    arity_field => [(5, 26, "`u` takes 2 coordinates (x, t), but 1 was given")],
    deriv_d_not_coord => [(3, 29, "derivative with respect to `y`, which is not a coordinate")],
    deriv_shorthand_not_coord => [(3, 24, "derivative with respect to `y`, which is not a coordinate")],
    dxx_shorthand => [(3, 24, "`dxx` is not a derivative operator")],
    cycle_fields => [(4, 9, "`a` is defined in terms of itself")],
    cycle_consts => [(4, 12, "`c1` is defined in terms of itself")],
    cycle_function => [(3, 15, "function `fact` calls itself")],
    function_doubling => [(18, 1, "function `q15` would expand to about 1.31e5 expression nodes")],
    failed_const_used => [(3, 16, "undefined name `nn`")],
    const_not_finite => [(3, 11, "constant `c` is not finite")],
    data_missing_column => [(3, 50, "data column `x_mid` is not in obs.csv")],
    rows_no_match => [(6, 35, "no row of `obs` has t = 0.75")],
    no_points_interior => [(4, 22, "loss term `pde` has no points")],
    no_points_slice => [(5, 19, "loss term `ic` has no points")],
    unit_in_count => [(4, 26, "a unit is not allowed here")],
    unit_in_setting => [(6, 45, "a unit is not allowed here")],
    unit_after_expr => [(4, 23, "a unit must follow a number literal")],
    coord_in_const => [(3, 15, "coordinate `x` cannot appear in a constant")],
    param_in_const => [(4, 15, "param `kappa` cannot appear in a constant")],
    param_in_setting => [(5, 22, "param `n` cannot appear in a setting")],
    param_at_site => [(6, 25, "must not depend on a param")],
    param_init_outside => [(3, 15, "the initial value of param `delta` is outside its bounds")],
    param_empty_interval => [(3, 23, "param `kappa` has an empty interval")],
    builtin_redefined => [(3, 1, "`sin` is a built-in function")],
    edge_field_order3 => [(3, 6, "needs the derivative u_xxx of order 3")],
    shorthand_redefined => [(3, 1, "`dx` is reserved"), (4, 1, "`integral` is reserved")],
    window_in_equation => [(3, 37, "`window` cannot appear in an equation")],
    window_in_steady => [(4, 35, "`window` needs a time coordinate")],
    truth_csv_unknown_field => [(6, 17, "truth column `v` is not a field of the spec")],
    truth_csv_missing => [(6, 17, "cannot read the truth table: no_such_truth.csv does not exist")],
    truth_csv_no_time => [(6, 17, "truth_no_time.csv has no column `t`")],
    truth_csv_outside => [(6, 17, "truth_outside.csv:3: x = 2 is outside the domain's [0, 1]")],
    bed_in_degree_numbers => [(10, 43, "bed_angle `zeta` is 29.975 at x = 0.05")],
    initial_height_negative => [(10, 66, "initial_height `h0` is -0.1025 at x = 1.05")],
    syntax_reserved_name => [(2, 7, "expected a name, found `weight`")],
    syntax_unknown_unit => [(2, 18, "`degrees` is not a unit")],
    comparison_as_number => [(4, 38, "a comparison is a truth value, not a number")],
    network_in_weight => [(4, 39, "a network output `u` cannot appear in a loss weight")],
    integral_outside_grid => [(5, 30, "`integral` is only available in a `times(n) x grid(m)` term")],
    missing_domain => [(1, 1, "the spec has no `domain`")],
    missing_network => [(1, 1, "the spec has no `network`")],
    unknown_setting => [(6, 22, "unknown setting `setps` for adam")],
    unknown_optimiser => [(6, 17, "unknown optimiser `adma`")],
    windows_decreasing => [(6, 67, "curriculum windows must increase")],
    split_sum => [(6, 75, "the split must give one step count per window (2)")],
    lbfgs_windows => [(6, 51, "L-BFGS runs on one fixed batch")],
    slice_outside => [(5, 18, "x = 2 is outside the domain")],
    guard_unknown_name => [(7, 11, "no monitor or loss term named `tpo`")],
    guard_not_comparison => [(7, 11, "a guard is comparisons joined by `and`")],
    monitor_not_grid => [
        (5, 27, "a monitor is evaluated on `times(n) x grid(m)`"),
        (6, 15, "unknown reduction `smallest`"),
    ],
    causal_misused => [
        (4, 43, "a number of slabs must be at least 1"),
        (5, 24, "causal weights need points drawn over the window"),
        (6, 44, "unknown setting `epsilon` for causal(...)"),
        (7, 23, "unknown way to draw times `evenly`"),
    ],
    adaptive_misused => [
        (4, 48, "the steps between redraws must be at least 1"),
        (5, 58, "a pool of 50 for 100 points"),
        (6, 64, "k = 0"),
        (7, 73, "c = -1"),
        (8, 24, "residual-based sampling redraws interior points"),
        (9, 29, "adaptive(...) needs `every`, `pool`, `k` and `c`"),
        (10, 30, "unknown term option `rard`"),
        (11, 82, "adding 500 points from a pool of 400"),
        (12, 83, "the points added per redraw must be at least 1"),
    ],
    grid_axes => [
        (6, 11, "`times(n) x grid(m)` needs a time coordinate"),
        (7, 11, "`rows(...) x grid(m)` needs a time coordinate"),
    ],
    grid_two_spaces => [
        (5, 11, "`times(n) x grid(m)` needs exactly one space coordinate besides time"),
    ],
    phase_no_losses => [(6, 54, "a phase needs at least one loss term")],
    rows_grid_misused => [
        (7, 11, "`interior x grid(m)` is not a point set"),
        (8, 11, "`edges` has no column `t` for the rows' times"),
        (9, 28, "a grid needs at least 2 points"),
        (10, 37, "`x_frnt` is not a column of `obs`"),
    ],
    rows_outside_domain => [(6, 26, "obs_outside.csv:5: `x_front` = 1.6 lies outside the domain of x, [0, 1]")],
    rows_grid_outside => [(6, 34, "obs_outside.csv:5: `t` = 1 lies outside the domain of t, [0, 0.8]")],
    rows_key_conflict => [
        (3, 79, "obs_key_conflict.csv:4 and obs_key_conflict.csv:6 both have t = 0.5 but give x_front = 0.4 and 0.45"),
        (4, 47, "key column `tau` is not in obs_key_conflict.csv"),
    ],
    rows_conflict => [(6, 26, "obs_conflict.csv:4 and obs_conflict.csv:6 conflict: both put the network at t = 0.2, x_obs = 0.5 but give u_obs = 0.479426 and 0.5")],
    evaluate_values => [
        (6, 34, "the edge threshold must be positive"),
        (6, 45, "the edge grid needs 2 to 10000000 points"),
        (7, 17, "snapshot time 2 is outside the time domain [0, 1]"),
    ],
    no_hidden_layers => [(2, 37, "the network needs at least one hidden layer")],
    several_errors => [
        (4, 24, "undefined name `k`"),
        (6, 31, "a network output `u` cannot appear in a loss weight"),
        (8, 46, "unknown setting `beta` for adam"),
    ],
}

syntax_cases! {
    syntax_missing_paren => (3, 21, "expected `)`, `,` or an operator, found `=`"),
    syntax_unclosed_bracket => (1, 18, "expected `]` or an operator, found `,`"),
    syntax_missing_colon => (4, 27, "expected `:`, `x grid(m)`, `where` or `, weight`, found `heat`"),
    syntax_stray_token => (4, 1, "expected an operator or a new item, found `}`"),
    syntax_unterminated_string => (3, 16, "unterminated string"),
    syntax_operator_eof => (4, 36, "expected an expression after `+`, found the end of the file"),
    syntax_bad_number => (3, 11, "invalid number `1.5.2`"),
    syntax_equation_colon => (3, 15, "expected `:`, found `dt`"),
    syntax_keyword_typo => (4, 6, "expected `=` or `(`, found `pde`"),
}

/// Help lines are part of the promise too: the did-you-mean suggestions the cases exist for.
#[test]
fn suggestions_are_offered() {
    for (name, help) in [
        ("undefined_name", "did you mean `alpha`?"),
        ("unknown_setting", "did you mean `steps`?"),
        ("unknown_optimiser", "did you mean `adam`?"),
        (
            "missing_network",
            "`u` is used but not defined: declare it as a network output",
        ),
        ("rows_no_match", "the values of t in obs.csv are: 0, 0.5, 1"),
    ] {
        let rel = format!("{DIR}/{name}.pinn");
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let src = Source::new(
            rel,
            std::fs::read_to_string(root.join(DIR).join(format!("{name}.pinn"))).unwrap(),
        );
        let (_, diags) = check_source(&src, &root.join(DIR));
        assert!(
            diags.iter().any(|d| d.help.iter().any(|h| h == help)),
            "{name}: no help {help:?} in {diags:#?}"
        );
    }
}

/// Every file in tests/bad_specs/ is a case, and every case has its file.
#[test]
fn every_bad_spec_is_a_case() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(DIR);
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "pinn")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    files.sort();
    let mut cases: Vec<String> = CASES
        .iter()
        .chain(SYNTAX_CASES)
        .map(|s| s.to_string())
        .collect();
    cases.sort();
    assert_eq!(files, cases);
    assert!(cases.len() >= 25);
}

/// The bad specs are each one edit away from valid: the same minimal spec without the
/// breakage checks cleanly, so the errors above are caused by the breakage alone. (Its
/// domain is bounded by a constant, which was once an undefined name: the bounds were
/// evaluated before constants were declared.)
#[test]
fn the_minimal_spec_they_break_is_valid() {
    let text = "const one = 1\n\
                domain x in [0, one], time t in [0, one]\n\
                network (x, t) -> (u): mlp(hidden = [8; 2])\n\
                data obs = csv(\"obs.csv\", columns = [t, x_front, x_rear])\n\
                equation heat: dt(u) = d(u, x, 2)\n\
                loss pde on interior(100): heat^2\n\
                loss front on rows(obs, t = [0.5, 1]): u(x_front, t)^2\n\
                train {\n    phase main: adam(steps = 300, lr = 1e-3), windows = [0.5, 1], split = [100, 200]\n}\n";
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let src = Source::new("minimal.pinn", text);
    let (model, diags) = check_source(&src, &root.join(DIR));
    assert!(model.is_some(), "{}", render_all(&diags, &src));
    assert!(diags.is_empty(), "{}", render_all(&diags, &src));
}

/// An equation no loss term names is checked but never trained: the spec loads, with a
/// warning at the equation.
#[test]
fn an_equation_no_loss_uses_is_a_warning() {
    let text = "domain x in [0, 1], time t in [0, 1]\n\
                network (x, t) -> (u): mlp(hidden = [4])\n\
                equation heat: dt(u) = d(u, x, 2)\n\
                equation spare: dx(u) = 0\n\
                loss pde on interior(10): heat^2\n";
    let src = Source::new("unused.pinn", text);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    assert!(model.is_some(), "{}", render_all(&diags, &src));
    let shown = render_all(&diags, &src);
    assert_eq!(diags.len(), 1, "{shown}");
    assert!(!diags[0].is_error());
    assert_eq!(src.line_col(diags[0].span.start), (4, 10), "{shown}");
    assert!(
        shown.contains("no loss term uses equation `spare`"),
        "{shown}"
    );
}

/// A loss term no phase lists is never trained: the spec loads, with a warning at the term's
/// name (it once printed `right 0.0000e0`, which reads as a perfect fit).
#[test]
fn a_loss_term_no_phase_trains_is_a_warning() {
    let text = "domain x in [0, 1], time t in [0, 1]\n\
                network (x, t) -> (u): mlp(hidden = [4])\n\
                equation heat: dt(u) = d(u, x, 2)\n\
                loss pde on interior(10): heat^2\n\
                loss right on x = 1 (5): u^2\n\
                train {\n    phase fit: adam(steps = 10, lr = 1e-3), window = 1, losses = [pde]\n}\n";
    let src = Source::new("untrained.pinn", text);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    assert!(model.is_some(), "{}", render_all(&diags, &src));
    let shown = render_all(&diags, &src);
    assert_eq!(diags.len(), 1, "{shown}");
    assert!(!diags[0].is_error());
    assert_eq!(src.line_col(diags[0].span.start), (5, 6), "{shown}");
    assert!(
        shown.contains("no phase trains loss term `right`"),
        "{shown}"
    );
    // Listed, or a phase without `losses`: no warning.
    for fixed in [
        text.replace("losses = [pde]", "losses = [pde, right]"),
        text.replace(", losses = [pde]", ""),
    ] {
        let src = Source::new("trained.pinn", &fixed);
        let (_, diags) = check_source(&src, std::path::Path::new("."));
        assert!(diags.is_empty(), "{}", render_all(&diags, &src));
    }
}

/// A network output no loss term reaches is never trained: a warning at the output.
#[test]
fn a_network_output_no_term_uses_is_a_warning() {
    let text = "domain x in [0, 1], time t in [0, 1]\n\
                network (x, t) -> (u, v): mlp(hidden = [4])\n\
                w = v * 2\n\
                equation heat: dt(u) = d(u, x, 2)\n\
                loss pde on interior(10): heat^2\n";
    let src = Source::new("unused_output.pinn", text);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    assert!(model.is_some(), "{}", render_all(&diags, &src));
    let shown = render_all(&diags, &src);
    assert_eq!(diags.len(), 1, "{shown}");
    assert_eq!(src.line_col(diags[0].span.start), (2, 23), "{shown}");
    assert!(
        shown.contains("no loss term uses network output `v`"),
        "{shown}"
    );
    // Used through a field in a term: no warning.
    let used = text.replace("heat^2", "heat^2 + w^2");
    let src = Source::new("used.pinn", &used);
    let (_, diags) = check_source(&src, std::path::Path::new("."));
    assert!(diags.is_empty(), "{}", render_all(&diags, &src));
}

/// A coordinate that reads like time but is not marked `time` is space: a warning says so;
/// marked, or named `t`, no warning.
#[test]
fn a_time_lookalike_coordinate_is_warned_of() {
    let text = "domain x in [0, 1], tau in [0, 1]\n\
                network (x, tau) -> (u): mlp(hidden = [4])\n\
                loss a on interior(10): (u - x)^2\n";
    let src = Source::new("tau.pinn", text);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    let shown = render_all(&diags, &src);
    assert!(model.unwrap().time.is_none());
    assert_eq!(diags.len(), 1, "{shown}");
    assert_eq!(src.line_col(diags[0].span.start), (1, 21), "{shown}");
    assert!(shown.contains("`tau` is a space coordinate"), "{shown}");
    let marked = text.replace(", tau in", ", time tau in");
    let src = Source::new("time_tau.pinn", &marked);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    assert!(diags.is_empty(), "{}", render_all(&diags, &src));
    assert_eq!(model.unwrap().time, Some(1));
}

/// A spec past the engine's fixed-width handles is refused with a diagnostic at the first
/// thing too many: a network output or an evaluation site past 256 once wrapped silently to
/// another (300 outputs compiled `o299^2` as `o43^2`).
#[test]
fn outputs_and_sites_past_their_limits_are_refused_where_they_start() {
    let check = |text: String| {
        let src = Source::new("limits.pinn", text);
        let (model, diags) = check_source(&src, std::path::Path::new("."));
        (model.is_some(), render_all(&diags, &src))
    };
    let head = "domain x in [0, 1], time t in [0, 1]\n";
    let tail = "equation e: dt(o0) = 0\nloss pde on interior(100): e^2\n";

    let outputs: Vec<String> = (0..300).map(|j| format!("o{j}")).collect();
    let at_limit = outputs[..256].join(", ");
    let (ok, text) = check(format!(
        "{head}network (x, t) -> ({at_limit}): mlp(hidden = [8; 2])\n{tail}"
    ));
    assert!(ok, "{text}");
    let net = format!(
        "network (x, t) -> ({}): mlp(hidden = [8; 2])\n",
        outputs.join(", ")
    );
    let col = net.find("o256").unwrap() + 1;
    let (ok, text) = check(format!("{head}{net}{tail}"));
    assert!(!ok);
    assert!(
        text.contains("at most 256 network outputs are supported"),
        "{text}"
    );
    assert!(text.contains(&format!("limits.pinn:2:{col}")), "{text}");

    // Sites: the term's own points plus one per explicit evaluation point.
    // (Thirty to a term: one expression may nest at most 256 levels.)
    let sites = |n: usize| {
        let mut text = format!(
            "{head}network (x, t) -> (u): mlp(hidden = [8; 2])\nequation e: dt(u) = 0\n\
             loss pde on interior(100): e^2\n"
        );
        let points: Vec<String> = (1..=n)
            .map(|k| format!("u({}, t)^2", k as f64 / 1000.0))
            .collect();
        for (i, chunk) in points.chunks(30).enumerate() {
            text.push_str(&format!("loss s{i} on t = 0 (10): {}\n", chunk.join(" + ")));
        }
        text
    };
    let (ok, text) = check(sites(255));
    assert!(ok, "{text}");
    let (ok, text) = check(sites(300));
    assert!(!ok);
    assert!(
        text.contains("at most 256 evaluation sites are supported"),
        "{text}"
    );
    assert_eq!(
        text.matches("error: at most 256 evaluation sites").count(),
        1,
        "{text}"
    );
}

/// Suggestions prefer a name that fits the use: `uo(x)` (one argument) suggests the function
/// `u0`, not the output `u` (which takes two); `tahn(x)` suggests `tanh` (a transposition),
/// not `tan` (a deletion, and shorter); a bare name suggests a value, not a function.
#[test]
fn suggestions_keep_arity_and_kind() {
    let cases = [
        (
            "loss l on interior(10): (u - uo(x))^2",
            "did you mean `u0`?",
        ),
        ("loss l on interior(10): tahn(u)^2", "did you mean `tanh`?"),
        ("loss l on interior(10): (u - uu)^2", "did you mean `u`?"),
    ];
    for (line, help) in cases {
        let text = format!(
            "domain x in [0, 1], time t in [0, 1]\nnetwork (x, t) -> (u): mlp(hidden = [4])\nu0(x) = x\nu1(x) = 2 * x\n{line}\n"
        );
        let src = Source::new("s.pinn", text);
        let (model, diags) = check_source(&src, std::path::Path::new("."));
        assert!(model.is_none());
        let rendered = talus::lang::diag::render_all(&diags, &src);
        assert!(rendered.contains(help), "{line}: {rendered}");
    }
}

/// Mistakes a newcomer makes, each reported where it is with what to write instead: `==`
/// in an equation (the parser only fails at the next item), a `//` comment, and a third
/// argument of `d` that is a coordinate.
#[test]
fn newcomer_mistakes_point_at_themselves() {
    let head = "domain x in [0, 1], time t in [0, 1]\nnetwork (x, t) -> (u): mlp(hidden = [4])\n";
    let cases = [
        (
            "equation e: dt(u) == 0\nloss l on interior(10): e^2\n",
            "s.pinn:3:19",
            "an equation is written with one `=`",
        ),
        (
            "// about u\nloss l on interior(10): u^2\n",
            "s.pinn:3:1",
            "comments start with `#`",
        ),
        (
            "loss l on interior(10): d(u, x, t)^2\n",
            "s.pinn:3:33",
            "a mixed one nests: d(d(u, x), t)",
        ),
        (
            "equation e: u * [x == 0] = 0\nloss l on interior(10): e^2 +\n",
            "s.pinn:4:",
            "expected an expression",
        ),
    ];
    for (rest, at, message) in cases {
        let src = Source::new("s.pinn", format!("{head}{rest}"));
        let (model, diags) = check_source(&src, std::path::Path::new("."));
        assert!(model.is_none());
        let rendered = talus::lang::diag::render_all(&diags, &src);
        assert!(
            rendered.contains(at) && rendered.contains(message),
            "{rest}: {rendered}"
        );
    }
}

/// A UTF-8 byte-order mark (Windows editors, Excel's "CSV UTF-8") is accepted before a spec
/// and before a CSV header, and is not part of the first column's name.
#[test]
fn a_byte_order_mark_is_accepted() {
    let text = "\u{feff}domain x in [0, 1], time t in [0, 1]\nnetwork (x, t) -> (u): mlp(hidden = [4])\nloss l on interior(10): u^2\n";
    let src = Source::new("bom.pinn", text);
    let (model, diags) = check_source(&src, std::path::Path::new("."));
    assert!(
        model.is_some(),
        "{}",
        talus::lang::diag::render_all(&diags, &src)
    );
    let table = talus::lang::data::Table::parse("bom.csv", "\u{feff}t,x_front\n1,2\n").unwrap();
    assert_eq!(table.columns, ["t", "x_front"]);
    assert_eq!(table.rows, [vec![1.0, 2.0]]);
}
