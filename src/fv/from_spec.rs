//! Building the reference solver's problem from a checked spec. The spec's `evaluate` block
//! names a solver and its roles (`reference = savage_hutter(bed_angle = zeta, ...)`); `spec`
//! decodes them only as far as its own names go (a [`SolverCall`]: numbers, words, functions
//! of one argument), and [`decode`] here says which roles this solver has, which it needs and
//! what kind each is, with located diagnostics. `crate::load` runs [`check`] on every spec
//! the commands load, so a bad role fails before any training, not at the evaluation.
//!
//! Everything else (domain, output times) comes from the spec too. The closures evaluate the
//! spec's own expressions with the compiler's pointwise evaluator, so the solver and the PINN
//! solve literally the same model.

use std::sync::Mutex;

use super::config::SolverConfig;
use super::problem::{FrictionLaw, Problem, Profile};
use crate::expr::Id;
use crate::expr::eval::{Point, PointEval};
use crate::lang::Model;
use crate::lang::diag::{Diagnostic, suggest};
use crate::lang::model::{SolverArg, SolverCall, SolverValue};

/// Why a spec gives no reference problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecProblemError {
    /// The evaluate block has no `reference = ...`.
    #[error(
        "the spec names no reference solver: add `reference = savage_hutter(...)` or `shallow_water(...)` to its evaluate block"
    )]
    NoReference,
    /// The roles do not decode ([`check`] reports them located when the spec is loaded).
    #[error("the reference solver's settings are invalid: {0}")]
    Invalid(String),
    /// The domain is not one space coordinate and time.
    #[error("the reference solver is one-dimensional: {0}")]
    NotOneDimensional(String),
}

/// The model a reference solver integrates, with the spec's names for its parts.
#[derive(Clone, Debug, PartialEq)]
pub enum Physics {
    /// `savage_hutter(...)`: a granular layer on a curved bed.
    SavageHutter {
        /// ζ(x), the bed angle in radians.
        bed_angle: Id,
        /// k(u_x), the earth-pressure closure.
        earth_pressure: Id,
        /// δ in radians.
        friction_angle: f64,
        /// ε.
        aspect_ratio: f64,
        /// Friction law.
        friction: FrictionLaw,
    },
    /// `shallow_water(...)`: the Saint-Venant equations on a flat bed without friction, which
    /// the same scheme solves as Savage–Hutter with ζ = 0, δ = 0, k = 1 and ε = g.
    ShallowWater {
        /// g.
        gravity: f64,
    },
}

/// Which names of the spec play which role in a reference solver.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The model and its parts.
    pub physics: Physics,
    /// h0(x).
    pub initial_height: Id,
    /// u0(x) (zero when absent).
    pub initial_velocity: Option<Id>,
    /// Graph input index of the placeholder argument the functions are lowered at.
    pub argument: u32,
    /// Cells of the grid.
    pub cells: usize,
    /// CFL number (solver default when absent).
    pub cfl: Option<f64>,
}

impl Reference {
    /// ζ(x), when the bed is not flat.
    pub fn bed_angle(&self) -> Option<Id> {
        match self.physics {
            Physics::SavageHutter { bed_angle, .. } => Some(bed_angle),
            Physics::ShallowWater { .. } => None,
        }
    }

    /// The model in a few words, for the header of a twin record.
    pub fn describe(&self) -> String {
        match &self.physics {
            Physics::SavageHutter { friction, .. } => {
                format!("Savage-Hutter, friction {friction:?}")
            }
            Physics::ShallowWater { gravity } => format!("shallow water, g = {gravity}"),
        }
    }
}

/// The kind of value a role takes.
#[derive(Clone, Copy)]
enum RoleKind {
    /// A function of one argument of the spec: of what, and an example definition.
    Function(&'static str, &'static str),
    /// A finite number (the words are for diagnostics).
    Number(&'static str),
    /// A whole number within the bounds.
    Count(&'static str, usize, usize),
    /// One of these words.
    Word(&'static [&'static str]),
}

/// One role of the solver.
struct Role {
    name: &'static str,
    kind: RoleKind,
    required: bool,
}

const fn role(name: &'static str, kind: RoleKind, required: bool) -> Role {
    Role {
        name,
        kind,
        required,
    }
}

/// A solver a spec can name: its name and its roles.
struct Solver {
    name: &'static str,
    roles: &'static [Role],
}

const CELLS: Role = role(
    "cells",
    RoleKind::Count(
        "the number of cells",
        super::config::MIN_CELLS,
        super::config::MAX_CELLS,
    ),
    false,
);
const CFL: Role = role("cfl", RoleKind::Number("the CFL number"), false);
const INITIAL_HEIGHT: Role = role(
    "initial_height",
    RoleKind::Function("x", "h0(x) = ..."),
    true,
);
const INITIAL_VELOCITY: Role = role(
    "initial_velocity",
    RoleKind::Function("x", "u0(x) = ..."),
    false,
);

/// The solvers, by the name a spec calls them.
const SOLVERS: &[Solver] = &[
    Solver {
        name: "savage_hutter",
        roles: &[
            role("bed_angle", RoleKind::Function("x", "zeta(x) = ..."), true),
            INITIAL_HEIGHT,
            INITIAL_VELOCITY,
            role(
                "earth_pressure",
                RoleKind::Function("u_x", "k(ux) = ..."),
                true,
            ),
            role(
                "friction_angle",
                RoleKind::Number("the friction angle"),
                true,
            ),
            role("aspect_ratio", RoleKind::Number("the aspect ratio"), true),
            role(
                "friction",
                RoleKind::Word(&["coulomb", "as_printed"]),
                false,
            ),
            CELLS,
            CFL,
        ],
    },
    Solver {
        name: "shallow_water",
        roles: &[
            INITIAL_HEIGHT,
            INITIAL_VELOCITY,
            role("gravity", RoleKind::Number("the gravity g"), true),
            CELLS,
            CFL,
        ],
    },
];

/// Cells when the spec does not say.
const DEFAULT_CELLS: usize = 2200;

/// The diagnostics of the spec's reference roles, if it names a solver (empty when they
/// decode). Whether the solver solves the spec's equations is [`super::model_check`]'s.
pub fn check(m: &Model) -> Vec<Diagnostic> {
    match &m.evaluation.reference {
        Some(call) => decode(call, &m.param_values()).err().unwrap_or_default(),
        None => vec![],
    }
}

/// The spec's reference roles.
pub fn reference(m: &Model) -> Result<Reference, SpecProblemError> {
    let call = m
        .evaluation
        .reference
        .as_ref()
        .ok_or(SpecProblemError::NoReference)?;
    decode(call, &m.param_values()).map_err(|ds| {
        SpecProblemError::Invalid(
            ds.iter()
                .map(|d| d.message.clone())
                .collect::<Vec<_>>()
                .join("; "),
        )
    })
}

/// A solver call into its solver's roles; every problem is reported, in source order,
/// then the required roles not written at all. A role written twice: the later good value
/// decides (a bad value is reported and leaves the earlier one). A param's role takes its
/// value in `params` (by graph index).
pub fn decode(call: &SolverCall, params: &[f64]) -> Result<Reference, Vec<Diagnostic>> {
    let Some(solver) = SOLVERS.iter().find(|s| s.name == call.solver) else {
        let names: Vec<&str> = SOLVERS.iter().map(|s| s.name).collect();
        let mut d = Diagnostic::error(
            call.solver_span,
            format!("unknown reference solver `{}`", call.solver),
        )
        .label(format!("expected one of: {}", names.join(", ")));
        if let Some(s) = suggest(&call.solver, names.iter().copied()) {
            d = d.help(format!("did you mean `{s}`?"));
        }
        return Err(vec![d]);
    };
    let roles = solver.roles;
    let mut diags = vec![];
    let mut values: Vec<Option<&SolverValue>> = vec![None; roles.len()];
    let mut written = vec![false; roles.len()];
    for a in &call.args {
        let Some(i) = roles.iter().position(|r| r.name == a.key) else {
            diags.push(unknown_role(solver, a));
            continue;
        };
        written[i] = true;
        match role_problem(&roles[i], a, &call.functions) {
            None => values[i] = Some(&a.value),
            Some(d) => diags.push(d),
        }
    }
    let missing: Vec<&str> = roles
        .iter()
        .zip(&written)
        .filter(|(r, w)| r.required && !**w)
        .map(|(r, _)| r.name)
        .collect();
    if !missing.is_empty() {
        diags.push(
            Diagnostic::error(
                call.span,
                format!("the reference solver needs {}", missing.join(", ")),
            )
            .label("incomplete"),
        );
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let get = |name: &str| {
        roles
            .iter()
            .position(|r| r.name == name)
            .and_then(|i| values[i])
    };
    let function = |name| match get(name) {
        Some(SolverValue::Function(id)) => Some(*id),
        _ => None,
    };
    let number = |name| match get(name) {
        Some(SolverValue::Number(x)) => Some(*x),
        Some(SolverValue::Param(k)) => Some(params[*k]),
        _ => None,
    };
    let required = "checked above";
    let physics = match solver.name {
        "shallow_water" => Physics::ShallowWater {
            gravity: number("gravity").expect(required),
        },
        _ => Physics::SavageHutter {
            bed_angle: function("bed_angle").expect(required),
            earth_pressure: function("earth_pressure").expect(required),
            friction_angle: number("friction_angle").expect(required),
            aspect_ratio: number("aspect_ratio").expect(required),
            friction: match get("friction") {
                Some(SolverValue::Word(w)) if w == "as_printed" => FrictionLaw::AsPrinted,
                _ => FrictionLaw::Coulomb,
            },
        },
    };
    Ok(Reference {
        physics,
        initial_height: function("initial_height").expect(required),
        initial_velocity: function("initial_velocity"),
        argument: call.argument,
        cells: number("cells").map_or(DEFAULT_CELLS, |c| c as usize),
        cfl: number("cfl"),
    })
}

fn unknown_role(solver: &Solver, a: &SolverArg) -> Diagnostic {
    let known: Vec<&str> = solver.roles.iter().map(|r| r.name).collect();
    let mut d = Diagnostic::error(
        a.key_span,
        format!("unknown setting `{}` for {}", a.key, solver.name),
    )
    .label("not a setting here")
    .help(format!("expected one of: {}", known.join(", ")));
    if let Some(s) = suggest(&a.key, known.iter().copied()) {
        d = d.help(format!("did you mean `{s}`?"));
    }
    d
}

/// What is wrong with the value of role `r`, if anything; `functions` are the spec's
/// one-argument functions (for suggestions).
fn role_problem(r: &Role, a: &SolverArg, functions: &[String]) -> Option<Diagnostic> {
    let at = a.value_span;
    match (r.kind, &a.value) {
        (RoleKind::Function(..), SolverValue::Function(_)) => None,
        (RoleKind::Function(of, example), SolverValue::Word(w)) => {
            let mut d = Diagnostic::error(at, format!("undefined name `{w}`"))
                .label(format!("{} needs a function of {of}", r.name));
            match suggest(w, functions.iter().map(String::as_str)) {
                Some(s) => d = d.help(format!("did you mean `{s}`?")),
                None => d = d.help(format!("define it as e.g. `{example}` and name it here")),
            }
            Some(d)
        }
        (RoleKind::Function(of, example), SolverValue::Number(_) | SolverValue::Param(_)) => {
            let what = match &a.written_name {
                Some(n) => format!("`{n}` is a number, not a function of {of}"),
                None => format!("expected the name of a function of {of}"),
            };
            Some(
                Diagnostic::error(at, what)
                    .label(format!("{} needs a function of {of}", r.name))
                    .help(format!("define it as e.g. `{example}` and name it here")),
            )
        }
        (RoleKind::Number(_), SolverValue::Number(x)) if x.is_finite() => None,
        (RoleKind::Number(_), SolverValue::Param(_)) => None,
        (RoleKind::Count(what, ..), SolverValue::Param(_)) => Some(
            Diagnostic::error(at, format!("{what} cannot be a param"))
                .label("a trained value")
                .help("the solver's counts are fixed before it runs"),
        ),
        (RoleKind::Count(what, min, max), SolverValue::Number(x)) => {
            count_problem(*x, what, (min, max), at)
        }
        (RoleKind::Number(what) | RoleKind::Count(what, ..), _) => Some(
            Diagnostic::error(at, format!("expected a number for {what}")).label("not a number"),
        ),
        (RoleKind::Word(allowed), SolverValue::Word(w)) if allowed.contains(&w.as_str()) => None,
        (RoleKind::Word(allowed), v) => {
            let mut d = Diagnostic::error(at, format!("expected one of: {}", allowed.join(", ")))
                .label("not one of these");
            if let SolverValue::Word(w) = v
                && let Some(s) = suggest(w, allowed.iter().copied())
            {
                d = d.help(format!("did you mean `{s}`?"));
            }
            Some(d)
        }
    }
}

fn count_problem(
    x: f64,
    what: &str,
    (min, max): (usize, usize),
    at: crate::lang::ast::Span,
) -> Option<Diagnostic> {
    if x < 0.0 || x.fract() != 0.0 || x > 1e12 {
        return Some(
            Diagnostic::error(at, format!("expected a whole number for {what}"))
                .label(format!("{x} is not a count")),
        );
    }
    if x > max as f64 {
        return Some(
            Diagnostic::error(at, format!("{what} must be at most {max}"))
                .label(format!("{x}"))
                .help("the solver's time grows with the square of the cells"),
        );
    }
    (x < min as f64).then(|| {
        Diagnostic::error(at, format!("{what} must be at least {min}")).label(format!("{x}"))
    })
}

/// The spec's function `id` of the placeholder input `arg`, as the solver evaluates it.
pub(super) fn profile(m: &Model, id: Id, arg: u32) -> Profile {
    let eval =
        PointEval::new(&m.graph, &[id]).expect("reference roles are coordinate-free functions");
    let n_inputs = m.graph.input_names.len();
    let params = m.param_values();
    let cell = Mutex::new((eval, vec![0.0; n_inputs]));
    Box::new(move |x| {
        let mut guard = cell.lock().unwrap_or_else(|p| p.into_inner());
        let (eval, inputs) = &mut *guard;
        inputs[arg as usize] = x;
        eval.eval1(Point {
            coords: &[],
            window: 0.0,
            inputs,
            params: &params,
        })
    })
}

/// The problem and a solver configuration (cells, CFL, final time = end of the time domain).
pub fn problem(m: &Model) -> Result<(Problem, SolverConfig), SpecProblemError> {
    let r = reference(m)?;
    let (space, time) = m
        .space_time()
        .map_err(|e| SpecProblemError::NotOneDimensional(e.to_string()))?;
    let u0 = match r.initial_velocity {
        Some(id) => profile(m, id, r.argument),
        None => Box::new(|_| 0.0),
    };
    let h0 = profile(m, r.initial_height, r.argument);
    let (x_min, x_max) = (m.coords[space].lo, m.coords[space].hi);
    let problem = match r.physics {
        Physics::SavageHutter {
            bed_angle,
            earth_pressure,
            friction_angle,
            aspect_ratio,
            friction,
        } => Problem {
            x_min,
            x_max,
            bed_angle: profile(m, bed_angle, r.argument),
            h0,
            u0,
            earth_pressure: profile(m, earth_pressure, r.argument),
            tan_delta: friction_angle.tan(),
            epsilon: aspect_ratio,
            friction,
        },
        // h_t + (hu)_x = 0, u_t + u u_x = -g h_x: Savage–Hutter's pressure term β0 h_x with
        // β0 = ε k cos ζ = g, and no bed slope or friction.
        Physics::ShallowWater { gravity } => Problem {
            x_min,
            x_max,
            bed_angle: Box::new(|_| 0.0),
            h0,
            u0,
            earth_pressure: Box::new(|_| 1.0),
            tan_delta: 0.0,
            epsilon: gravity,
            friction: FrictionLaw::AsPrinted,
        },
    };
    let mut config = SolverConfig::new(r.cells, m.coords[time].hi);
    if let Some(cfl) = r.cfl {
        config.cfl = cfl;
    }
    Ok((problem, config))
}
