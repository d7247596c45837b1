//! The reference solver must solve the spec's equations: its own equations are built from the
//! roles the reference block names and compared with the spec's, at load time. Each case
//! below edits the reference spec's text and checks what `talus check` would say.

use std::path::PathBuf;

use talus::lang::Source;
use talus::lang::diag::render_all;
use talus::load::check_source;

const SPEC: &str = "specs/savage_hutter_curved.pinn";
const MASS: &str = "equation mass:     dt(h) + dx(h * u) = 0";
const MOMENTUM: &str =
    "dt(u) + u * dx(u) = sin(zeta(x)) - tan(delta) * cos(zeta(x)) - beta0 * dx(h)";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The reference spec with `from` replaced by `to` (which must occur), checked.
fn edited(from: &str, to: &str) -> (Option<talus::lang::Model>, String) {
    let text = std::fs::read_to_string(root().join(SPEC)).unwrap();
    assert!(
        text.contains(from),
        "the reference spec no longer says {from:?}"
    );
    let src = Source::new(SPEC, text.replacen(from, to, 1));
    let (model, diags) = check_source(&src, &root().join("specs"));
    (model, render_all(&diags, &src))
}

fn agreement(from: &str, to: &str) -> talus::fv::model_check::Agreement {
    let (model, shown) = edited(from, to);
    let model = model.unwrap_or_else(|| panic!("refused:\n{shown}"));
    talus::fv::model_check::agreement(&model).expect("a reference that checks")
}

#[test]
fn the_reference_spec_agrees_with_its_solver_and_says_how_its_friction_differs() {
    let a = agreement(MASS, MASS);
    assert_eq!(a.equations, ["mass", "momentum"]);
    // The spec's momentum has the friction of a downslope flow; its solver's is Coulomb.
    let note = a.note.expect("the friction difference is stated");
    assert!(note.contains("Coulomb") && note.contains("u > 0"), "{note}");
    // With the paper's friction as printed the two are the same model, and nothing is noted.
    let a = agreement("friction = coulomb", "friction = as_printed");
    assert_eq!(a.note, None);
}

#[test]
fn equal_residuals_match_whatever_their_form() {
    // Expanded, scaled, and with the sides swapped.
    let a = agreement(
        MASS,
        "equation mass: 0 = -2 * (dt(h) + u * dx(h) + h * dx(u))",
    );
    assert_eq!(a.equations, ["mass", "momentum"]);
    // The equations in the other order, under other names.
    let text = std::fs::read_to_string(root().join(SPEC)).unwrap();
    let momentum_line = text
        .lines()
        .find(|l| l.starts_with("equation momentum:"))
        .unwrap()
        .to_string();
    let swapped = text
        .replacen(&momentum_line, "", 1)
        .replacen(
            MASS,
            &format!("{}\n{MASS}", momentum_line.replace("momentum:", "balance:")),
            1,
        )
        .replace("momentum^2", "balance^2");
    let src = Source::new(SPEC, swapped);
    let (model, diags) = check_source(&src, &root().join("specs"));
    let model = model.unwrap_or_else(|| panic!("{}", render_all(&diags, &src)));
    let a = talus::fv::model_check::agreement(&model).unwrap();
    assert_eq!(a.equations, ["mass", "balance"]);
    // Coulomb's sign written out: the solver's model exactly, nothing to note.
    let a = agreement(
        "- tan(delta) * cos(zeta(x)) - beta0",
        "- tan(delta) * cos(zeta(x)) * ([u > 0] - [u < 0]) - beta0",
    );
    assert_eq!(a.note, None);
}

#[test]
fn a_spec_without_friction_is_refused_with_both_forms() {
    let (model, shown) = edited(MOMENTUM, "dt(u) + u * dx(u) = sin(zeta(x)) - beta0 * dx(h)");
    assert!(model.is_none());
    assert!(
        shown.contains("the reference solver's momentum equation is not one of the spec's"),
        "{shown}"
    );
    assert!(
        shown.contains("the spec's equation `momentum` differs from it"),
        "{shown}"
    );
    assert!(
        shown.contains("the solver solves  dt(u) + u * dx(u) = sin(zeta(x)) - tan(delta)"),
        "{shown}"
    );
    insta::assert_snapshot!(shown);
}

#[test]
fn small_changes_are_seen() {
    for (from, to) in [
        // A different aspect ratio in the pressure term than the solver's.
        (
            "beta0 = eps * k * cos(zeta(x))",
            "beta0 = 1.01 * eps * k * cos(zeta(x))",
        ),
        // The pressure coefficient of u_t, not of u_x.
        ("k = k_switch(dx(u))", "k = k_switch(dt(u))"),
        // A different bed angle in the equations than the solver's.
        (
            "- tan(delta) * cos(zeta(x))",
            "- tan(delta) * cos(1.001 * zeta(x))",
        ),
        // A source term in the mass balance.
        (MASS, "equation mass: dt(h) + dx(h * u) = 1e-4 * h"),
    ] {
        let (model, shown) = edited(from, to);
        assert!(model.is_none(), "{to}: accepted");
        assert!(shown.contains("is not one of the spec's"), "{to}:\n{shown}");
    }
}

#[test]
fn an_equation_the_solver_does_not_solve_is_refused() {
    let (model, shown) = edited(MASS, &format!("{MASS}\nequation extra: dt(u) = 0"));
    assert!(model.is_none());
    assert!(
        shown.contains("the reference solver does not solve `extra`"),
        "{shown}"
    );
}

#[test]
fn a_solver_in_one_space_coordinate_is_refused_for_two_at_check() {
    let text = "domain x in [0, 2], y in [0, 1], time t in [0, 1]
zeta(x) = 0.5
h0(x) = max(0, 1 - x^2)
k(ux) = 1
network (x, y, t) -> (h, u): mlp(hidden = [8], activation = tanh, init = xavier)
equation mass: dt(h) + dx(h * u) = 0
loss pde on interior(100): mass^2
train {
    phase fit: adam(steps = 10, lr = 1e-3), window = 1, losses = [pde]
}
evaluate {
    reference = savage_hutter(bed_angle = zeta, initial_height = h0, earth_pressure = k,
                              friction_angle = 0.5, aspect_ratio = 1)
}
";
    let src = Source::new("plane.pinn", text);
    let (model, diags) = check_source(&src, &root());
    let shown = render_all(&diags, &src);
    assert!(model.is_none(), "accepted:\n{shown}");
    assert!(
        shown.contains("`savage_hutter` is a solver in one space coordinate and time"),
        "{shown}"
    );
    assert!(shown.contains("plane.pinn:12:17"), "{shown}");
    // Without the reference block the same spec checks: the refusal is the solver's.
    let without = text
        .replace("reference", "# reference")
        .replace("friction_angle", "# ");
    let src = Source::new("plane.pinn", without);
    let (model, diags) = check_source(&src, &root());
    assert!(model.is_some(), "{}", render_all(&diags, &src));
}

/// The dam-break example with `from` replaced by `to`, checked.
fn dam_break_edited(from: &str, to: &str) -> (Option<talus::lang::Model>, String) {
    let path = "specs/examples/dam_break.pinn";
    let text = std::fs::read_to_string(root().join(path)).unwrap();
    assert!(text.contains(from), "the example no longer says {from:?}");
    let src = Source::new(path, text.replacen(from, to, 1));
    let (model, diags) = check_source(&src, &root().join("specs/examples"));
    (model, render_all(&diags, &src))
}

#[test]
fn shallow_water_compares_its_own_equations() {
    let (model, shown) = dam_break_edited("x", "x");
    let a = talus::fv::model_check::agreement(&model.expect(&shown)).unwrap();
    assert_eq!((a.equations.len(), a.note), (2, None));
    let (model, shown) = dam_break_edited("= -g * dx(h)", "= -0.5 * g * dx(h)");
    assert!(model.is_none());
    assert!(
        shown.contains("the solver solves  dt(u) + u * dx(u) = -g * dx(h)"),
        "{shown}"
    );
    // A Savage–Hutter spec is not shallow water.
    let (model, shown) = edited(
        "reference = savage_hutter(bed_angle = zeta, initial_height = h0, earth_pressure = k_switch,\n                              friction_angle = delta, aspect_ratio = eps, friction = coulomb,\n                              cells = 2200)",
        "reference = shallow_water(initial_height = h0, gravity = 1)",
    );
    assert!(model.is_none());
    assert!(
        shown.contains("momentum equation is not one of the spec's"),
        "{shown}"
    );
    let (model, shown) = dam_break_edited("shallow_water(", "shallow_watr(");
    assert!(model.is_none());
    assert!(shown.contains("did you mean `shallow_water`?"), "{shown}");
}

/// The dam break in (h, q = h u) form: its momentum balance is the solver's in conservative
/// form (h × momentum + u × mass), and the refusal says so and what differs, instead of
/// "a different model".
#[test]
fn a_conservative_momentum_balance_is_named_as_such() {
    let (model, shown) = dam_break_edited(
        "network (x, t) -> (zh, u): mlp(hidden = [32; 3], activation = tanh, init = xavier)\n\n\
         # h >= 0 by construction.\nh = softplus(zh, 3)^2\n\n\
         equation mass:     dt(h) + dx(h * u) = 0\n\
         equation momentum: dt(u) + u * dx(u) = -g * dx(h)",
        "network (x, t) -> (zh, q): mlp(hidden = [32; 3], activation = tanh, init = xavier)\n\
         h = softplus(zh, 3)^2\nu = q / h\n\
         equation mass:     dt(h) + dx(q) = 0\n\
         equation momentum: dt(q) + dx(q^2 / h + 0.5 * g * h^2) = 0",
    );
    assert!(model.is_none());
    assert!(
        shown.contains("is the solver's momentum balance in conservative form"),
        "{shown}"
    );
    assert!(!shown.contains("a different model"), "{shown}");
    insta::assert_snapshot!(shown);
    // A conservative form that is not the solver's balance (a wrong pressure) is a different
    // model.
    let (model, shown) = dam_break_edited(
        "equation momentum: dt(u) + u * dx(u) = -g * dx(h)",
        "equation momentum: dt(h * u) + dx(h * u^2 + g * h^2) = 0",
    );
    assert!(model.is_none());
    assert!(shown.contains("a different model"), "{shown}");
    assert!(!shown.contains("conservative form"), "{shown}");
}
