//! Whether the reference solver solves the spec's equations. A comparison with a solver that
//! integrates a different model would be silently wrong, so the solver's own equations are
//! built in a copy of the spec's graph from the names the reference block gives it (ζ, k, δ,
//! ε, and the spec's `h` and `u` as its state), and every equation of the spec must be one of
//! them: the same residual up to a constant factor (`2 * (dt(h) + dx(h * u)) = 0` is the
//! solver's mass balance too).
//!
//! Hash-consing makes identical expressions one node, but equal ones can be written in many
//! forms (`dx(h * u)` or `u * dx(h) + h * dx(u)`), so the residuals are compared as functions:
//! every network jet, coordinate and input becomes a free variable, and both residuals are
//! evaluated at random values of all of them. A residual is a smooth function of those
//! variables away from kinks, so two different ones differ at almost every random point, and
//! equal ones agree to rounding. Independent jet values are stricter than a network would be
//! (a network's jets are tied to one function), so this is an identity in the jets.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::from_spec::{Physics, Reference, decode};
use super::problem::FrictionLaw;
use crate::expr::eval::{Point, PointEval};
use crate::expr::{CmpOp, Deriv, Fun, Graph, Id, Node};
use crate::lang::Model;
use crate::lang::diag::Diagnostic;
use crate::lang::model::SolverCall;

/// Random points the residuals are compared at.
const SAMPLES: usize = 48;
/// Largest difference, relative to the residuals' size, that counts as equal (rounding in
/// f64 is ~1e-15 of the terms; a missing term of size 1e-6 of the rest would still show).
const TOLERANCE: f64 = 1e-9;

/// What the check found when the equations agree.
#[derive(Clone, Debug, PartialEq)]
pub struct Agreement {
    /// The spec's equation names, in the solver's order (mass, momentum).
    pub equations: Vec<String>,
    /// A difference the spec chose with a solver setting, in words (Coulomb friction where
    /// the spec's equation has the friction of a downslope flow).
    pub note: Option<String>,
}

/// One equation of the solver: a name, its residual in the spec's graph and its text.
struct SolverEquation {
    name: &'static str,
    residual: Id,
    text: String,
}

/// The diagnostics of a spec whose reference solver does not solve its equations (empty
/// when it does, when it names none, or when its roles do not decode: `from_spec::check`
/// reports those).
pub fn check(m: &Model) -> Vec<Diagnostic> {
    let Some(call) = &m.evaluation.reference else {
        return vec![];
    };
    match decode(call, &m.param_values()) {
        Ok(r) => compare(m, call, &r).err().unwrap_or_default(),
        Err(_) => vec![],
    }
}

/// What the solver's equations agreed with, for a spec whose reference block checks (`None`
/// without a reference block).
pub fn agreement(m: &Model) -> Option<Agreement> {
    let call = m.evaluation.reference.as_ref()?;
    compare(m, call, &decode(call, &m.param_values()).ok()?).ok()
}

/// The diagnostics of a solver that does not solve the spec's equations, or what agreed.
pub fn compare(m: &Model, call: &SolverCall, r: &Reference) -> Result<Agreement, Vec<Diagnostic>> {
    let (space, time) = m.space_time().map_err(|e| {
        vec![
            Diagnostic::error(
                call.solver_span,
                format!(
                    "`{}` is a solver in one space coordinate and time",
                    call.solver
                ),
            )
            .label(e.to_string())
            .help("leave `reference` out of a spec it does not fit; `talus eval` scores the rest"),
        ]
    })?;
    let mut g = m.graph.clone();
    let names = RoleNames::of(call, &g, space);
    let state = |g: &mut Graph, name: &str| state_expr(m, g, name);
    let (Some(h), Some(u)) = (state(&mut g, "h"), state(&mut g, "u")) else {
        let named = |n: &str| m.field(n).is_some() || g.output_names.iter().any(|o| o == n);
        let missing = ["h", "u"]
            .into_iter()
            .filter(|n| !named(n))
            .collect::<Vec<_>>()
            .join(" and ");
        return Err(vec![
            Diagnostic::error(call.solver_span, format!("the spec has no `{missing}`"))
                .label("the solver's state is the spec's `h` and `u`")
                .help(
                    "name the height `h` and the velocity `u` (a field or a network output each)",
                ),
        ]);
    };
    let eqs =
        |g: &mut Graph, friction| solver_equations(g, r, &names, h, u, (space, time), friction);
    let friction = match r.physics {
        Physics::SavageHutter { friction, .. } => friction,
        Physics::ShallowWater { .. } => FrictionLaw::AsPrinted,
    };
    let solver = eqs(&mut g, friction);
    let spec: Vec<Id> = m.equations.iter().map(|e| e.residual).collect();
    let matched = match_equations(&Sampler::new(&mut g, m, &spec, &solver), &spec, &solver);
    if let Some(order) = matched.complete() {
        return Ok(agreed(m, &order, None));
    }
    // Coulomb friction on a spec written for a downslope flow (u > 0): the same model there.
    if friction == FrictionLaw::Coulomb {
        let printed = eqs(&mut g, FrictionLaw::AsPrinted);
        let sampler = Sampler::new(&mut g, m, &spec, &printed);
        if let Some(order) = match_equations(&sampler, &spec, &printed).complete() {
            let note = format!(
                "the solver's friction is Coulomb, -tan({δ}) cos({ζ}) sgn(u), where equation \
                 `{}` has -tan({δ}) cos({ζ}): the same model where u > 0",
                m.equations[order[1]].name,
                δ = names.delta,
                ζ = names.zeta_at_x,
            );
            return Ok(agreed(m, &order, Some(note)));
        }
    }
    let conservative = conservative_momentum(&mut g, m, &spec, &solver, h, u);
    Err(matched.diagnostics(m, call, &solver, conservative))
}

/// The spec equation that is the solver's momentum balance in conservative form,
/// `h × momentum + u × mass` (`dt(h u) + dx(h u² + ...) = ...`), if one is: the same model
/// for smooth flow, but not the residual the solver's is compared as, so it is named.
fn conservative_momentum(
    g: &mut Graph,
    m: &Model,
    spec: &[Id],
    solver: &[SolverEquation],
    h: Id,
    u: Id,
) -> Option<usize> {
    let (mass, momentum) = (solver[0].residual, solver[1].residual);
    let (h_mom, u_mass) = (g.mul(h, momentum), g.mul(u, mass));
    let combined = SolverEquation {
        name: "conservative momentum",
        residual: g.add(h_mom, u_mass),
        text: String::new(),
    };
    let sampler = Sampler::new(g, m, spec, std::slice::from_ref(&combined));
    (0..spec.len()).find(|&i| sampler.distance(i, spec.len()) <= TOLERANCE)
}

fn agreed(m: &Model, order: &[usize], note: Option<String>) -> Agreement {
    Agreement {
        equations: order.iter().map(|&i| m.equations[i].name.clone()).collect(),
        note,
    }
}

/// The spec's name `name` as an expression: a field, or a network output's value.
fn state_expr(m: &Model, g: &mut Graph, name: &str) -> Option<Id> {
    if let Some(id) = m.field(name) {
        return Some(id);
    }
    let j = g.output_names.iter().position(|n| n == name)?;
    Some(g.leaf(j, Deriv::VALUE, 0))
}

/// How the spec writes the solver's roles, for the text of its equations.
struct RoleNames {
    x: String,
    t: String,
    zeta_at_x: String,
    k: String,
    delta: String,
    eps: String,
    gravity: String,
}

impl RoleNames {
    fn of(call: &SolverCall, g: &Graph, space: usize) -> RoleNames {
        let written = |key: &str| {
            call.args
                .iter()
                .rev()
                .find(|a| a.key == key)
                .and_then(|a| a.written_name.clone())
                .unwrap_or_else(|| key.to_string())
        };
        let x = g.coord_names[space].clone();
        let t = g.coord_names[1 - space].clone();
        RoleNames {
            zeta_at_x: format!("{}({x})", written("bed_angle")),
            k: written("earth_pressure"),
            delta: written("friction_angle"),
            eps: written("aspect_ratio"),
            gravity: written("gravity"),
            x,
            t,
        }
    }
}

/// The solver's equations (`fv::problem::Problem`) as residuals in the spec's graph: mass,
/// `h_t + (h u)_x = 0`, and a momentum balance by the physics.
fn solver_equations(
    g: &mut Graph,
    r: &Reference,
    n: &RoleNames,
    h: Id,
    u: Id,
    (space, time): (usize, usize),
    friction: FrictionLaw,
) -> Vec<SolverEquation> {
    let hu = g.mul(h, u);
    let (h_t, hu_x) = (d(g, h, time), d(g, hu, space));
    let mass = g.add(h_t, hu_x);
    // Both momentum balances start `u_t + u u_x`; the rest is moved to the same side.
    let (u_t, u_x, h_x) = (d(g, u, time), d(g, u, space), d(g, h, space));
    let advect = g.mul(u, u_x);
    let lhs = g.add(u_t, advect);
    let (xn, tn) = (&n.x, &n.t);
    let (rhs, rhs_text) = match r.physics {
        Physics::SavageHutter {
            bed_angle,
            earth_pressure,
            friction_angle,
            aspect_ratio,
            ..
        } => {
            let at = |g: &mut Graph, f: Id, arg: Id| {
                g.rewrite(f, &mut |_, node| match node {
                    Node::Input(i) if i == r.argument => Some(arg),
                    _ => None,
                })
            };
            let x = g.coord(space);
            let zeta = at(g, bed_angle, x);
            let k = at(g, earth_pressure, u_x);
            let (sin_z, cos_z) = (g.call(Fun::Sin, &[zeta]), g.call(Fun::Cos, &[zeta]));
            let tan_d = g.constant(friction_angle.tan());
            let mut friction_term = g.mul(tan_d, cos_z);
            let mut sgn = "";
            if friction == FrictionLaw::Coulomb {
                let zero = g.constant(0.0);
                let (pos, neg) = (g.cmp(CmpOp::Gt, u, zero), g.cmp(CmpOp::Lt, u, zero));
                let sign = g.sub(pos, neg);
                friction_term = g.mul(friction_term, sign);
                sgn = " * ([u > 0] - [u < 0])";
            }
            let eps = g.constant(aspect_ratio);
            let beta0 = g.mul(eps, k);
            let beta0 = g.mul(beta0, cos_z);
            let pressure = g.mul(beta0, h_x);
            let rhs = g.sub(sin_z, friction_term);
            let z = &n.zeta_at_x;
            (
                g.sub(rhs, pressure),
                format!(
                    "sin({z}) - tan({}) * cos({z}){sgn} - {} * {}(d{xn}(u)) * cos({z}) * d{xn}(h)",
                    n.delta, n.eps, n.k
                ),
            )
        }
        Physics::ShallowWater { gravity } => {
            let minus_g = g.constant(-gravity);
            (g.mul(minus_g, h_x), format!("-{} * d{xn}(h)", n.gravity))
        }
    };
    vec![
        SolverEquation {
            name: "mass",
            residual: mass,
            text: format!("d{tn}(h) + d{xn}(h * u) = 0"),
        },
        SolverEquation {
            name: "momentum",
            residual: g.sub(lhs, rhs),
            text: format!("d{tn}(u) + u * d{xn}(u) = {rhs_text}"),
        },
    ]
}

/// ∂e/∂(coordinate c).
fn d(g: &mut Graph, e: Id, c: usize) -> Id {
    crate::expr::diff::derivative(g, e, c).expect("the spec's own fields differentiate")
}

/// Values of the residuals at random points, every jet, coordinate and input free.
struct Sampler {
    /// One row per residual (the spec's, then the solver's), one column per sample; `None`
    /// when a residual could not be evaluated pointwise (an integral).
    values: Vec<Option<Vec<f64>>>,
}

impl Sampler {
    fn new(g: &mut Graph, m: &Model, spec: &[Id], solver: &[SolverEquation]) -> Sampler {
        let roots: Vec<Id> = spec
            .iter()
            .copied()
            .chain(solver.iter().map(|e| e.residual))
            .collect();
        let free: Vec<Id> = roots.iter().map(|&r| jets_as_inputs(g, r)).collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x7a15);
        let mut unit = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let n_inputs = g.input_names.len();
        let params = m.param_values();
        let mut evals: Vec<Option<PointEval>> =
            free.iter().map(|&r| PointEval::new(g, &[r]).ok()).collect();
        let mut values: Vec<Option<Vec<f64>>> = evals
            .iter()
            .map(|e| e.as_ref().map(|_| Vec::with_capacity(SAMPLES)))
            .collect();
        for _ in 0..SAMPLES {
            let coords: Vec<f64> = m
                .coords
                .iter()
                .map(|c| c.lo + (c.hi - c.lo) * unit())
                .collect();
            let inputs: Vec<f64> = (0..n_inputs).map(|_| 4.0 * unit() - 2.0).collect();
            let p = Point {
                coords: &coords,
                window: unit(),
                inputs: &inputs,
                params: &params,
            };
            for (v, e) in values.iter_mut().zip(&mut evals) {
                if let (Some(v), Some(e)) = (v, e) {
                    v.push(e.eval1(p));
                }
            }
        }
        Sampler { values }
    }

    /// How far residual `a` is from c × residual `b` for the best constant c (0: the same up
    /// to a nonzero factor; infinite when either could not be evaluated or `b` vanishes).
    fn distance(&self, a: usize, b: usize) -> f64 {
        let (Some(a), Some(b)) = (&self.values[a], &self.values[b]) else {
            return f64::INFINITY;
        };
        let bb: f64 = b.iter().map(|y| y * y).sum();
        let c = a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / bb;
        if !(c.is_finite() && c != 0.0) {
            return f64::INFINITY;
        }
        let (mut diff, mut size) = (0.0f64, 0.0f64);
        for (x, y) in a.iter().zip(b) {
            diff = diff.max((x - c * y).abs());
            size = size.max(x.abs()).max((c * y).abs());
        }
        if diff.is_nan() {
            f64::INFINITY
        } else {
            diff / size
        }
    }
}

/// `root` with every network jet replaced by an input of its own.
fn jets_as_inputs(g: &mut Graph, root: Id) -> Id {
    g.rewrite(root, &mut |g, node| match node {
        Node::Leaf(l) => Some(g.input(&format!("\0jet {} {:?} {}", l.output, l.deriv, l.site))),
        _ => None,
    })
}

/// Which spec equation is which solver equation.
struct Matching {
    /// For each solver equation, the spec equation that matches it.
    of_solver: Vec<Option<usize>>,
    /// For each solver equation without a match, the nearest unmatched spec equation.
    nearest: Vec<Option<usize>>,
    /// Spec equations no solver equation matched.
    extra: Vec<usize>,
}

fn match_equations(s: &Sampler, spec: &[Id], solver: &[SolverEquation]) -> Matching {
    let n = spec.len();
    let mut taken = vec![false; n];
    let mut of_solver = vec![None; solver.len()];
    for (j, slot) in of_solver.iter_mut().enumerate() {
        let hit = (0..n).find(|&i| !taken[i] && s.distance(i, n + j) <= TOLERANCE);
        if let Some(i) = hit {
            taken[i] = true;
            *slot = Some(i);
        }
    }
    let nearest = (0..solver.len())
        .map(|j| {
            of_solver[j].is_none().then(|| {
                (0..n)
                    .filter(|&i| !taken[i])
                    .min_by(|&a, &b| s.distance(a, n + j).total_cmp(&s.distance(b, n + j)))
            })?
        })
        .collect();
    Matching {
        of_solver,
        nearest,
        extra: (0..n).filter(|&i| !taken[i]).collect(),
    }
}

impl Matching {
    /// The spec equations in solver order, when every equation on both sides is matched.
    fn complete(&self) -> Option<Vec<usize>> {
        if !self.extra.is_empty() {
            return None;
        }
        self.of_solver.iter().copied().collect()
    }

    fn diagnostics(
        &self,
        m: &Model,
        call: &SolverCall,
        solver: &[SolverEquation],
        conservative: Option<usize>,
    ) -> Vec<Diagnostic> {
        let mut out = vec![];
        let mut extra = self.extra.clone();
        for (j, eq) in solver.iter().enumerate() {
            if self.of_solver[j].is_some() {
                continue;
            }
            let cons = conservative.filter(|_| eq.name == "momentum");
            let nearest = cons.or(self.nearest[j]);
            extra.retain(|&k| Some(k) != nearest);
            out.push(unmatched(m, call, eq, nearest, cons.is_some()));
        }
        for i in extra {
            let e = &m.equations[i];
            out.push(
                Diagnostic::error(
                    e.span,
                    format!("the reference solver does not solve `{}`", e.name),
                )
                .label("an equation the solver knows nothing of")
                .note(call.solver_span, "the solver")
                .help("leave `reference` out, or this equation"),
            );
        }
        out
    }
}

/// The error for solver equation `eq`, which no spec equation matches; `nearest` is the spec
/// equation closest to it, `conservative` when that one is its conservative form.
fn unmatched(
    m: &Model,
    call: &SolverCall,
    eq: &SolverEquation,
    nearest: Option<usize>,
    conservative: bool,
) -> Diagnostic {
    let title = format!(
        "the reference solver's {} equation is not one of the spec's",
        eq.name
    );
    let label = if conservative {
        format!("`{}` solves this balance in another form", call.solver)
    } else {
        format!("`{}` would be compared with a different model", call.solver)
    };
    let mut d = Diagnostic::error(call.solver_span, title).label(label);
    if let Some(i) = nearest {
        let name = &m.equations[i].name;
        let note = if conservative {
            format!(
                "`{name}` is the solver's momentum balance in conservative form: h × its momentum equation + u × its mass equation"
            )
        } else {
            format!("the spec's equation `{name}` differs from it")
        };
        d = d.note(m.equations[i].span, note);
    }
    if conservative {
        d = d.help(
            "the forms are one model where h > 0 and the flow is smooth; they differ where \
             h = 0 (the conservative form leaves u free there) and across a shock, so the \
             solver is not the spec's: write the balance as the solver does, for u (divided \
             by h), or leave `reference` out",
        );
    }
    d = d.help(format!("the solver solves  {}", eq.text));
    if eq.text.contains("[u > 0]") {
        d = d.help(
            "with friction = coulomb the spec may also write the friction without the sign, \
             as for a flow downslope (the same model where u > 0)",
        );
    }
    d
}
