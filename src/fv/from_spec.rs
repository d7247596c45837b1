//! Building the reference solver's problem from a checked spec: the spec's `evaluate`
//! block names which function is the bed angle, the initial height, the earth-pressure
//! closure, and which constants are δ and ε; everything else (domain, output times) comes
//! from the spec too. The closures evaluate the spec's own expressions with the compiler's
//! pointwise evaluator, so the solver and the PINN solve literally the same model.

use std::sync::Mutex;

use super::config::SolverConfig;
use super::problem::{FrictionLaw, Problem, Profile};
use crate::expr::Id;
use crate::expr::eval::{Point, PointEval};
use crate::spec::Model;
use crate::spec::model::{Reference, ReferenceFriction};

/// Why a spec gives no reference problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecProblemError {
    /// The evaluate block has no `reference = ...`.
    #[error(
        "the spec names no reference solver: add `reference = savage_hutter(...)` to its evaluate block"
    )]
    NoReference,
    /// The domain is not one space coordinate and time.
    #[error("the reference solver is one-dimensional: {0}")]
    NotOneDimensional(String),
}

/// The spec's reference roles.
pub fn reference(m: &Model) -> Result<&Reference, SpecProblemError> {
    m.evaluation
        .reference
        .as_ref()
        .ok_or(SpecProblemError::NoReference)
}

fn profile(m: &Model, id: Id, arg: u32) -> Profile {
    let eval =
        PointEval::new(&m.graph, &[id]).expect("reference roles are coordinate-free functions");
    let n_inputs = m.graph.input_names.len();
    let cell = Mutex::new((eval, vec![0.0; n_inputs]));
    Box::new(move |x| {
        let mut guard = cell.lock().unwrap_or_else(|p| p.into_inner());
        let (eval, inputs) = &mut *guard;
        inputs[arg as usize] = x;
        eval.eval1(Point {
            coords: &[],
            window: 0.0,
            inputs,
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
    let problem = Problem {
        x_min: m.coords[space].lo,
        x_max: m.coords[space].hi,
        bed_angle: profile(m, r.bed_angle, r.argument),
        h0: profile(m, r.initial_height, r.argument),
        u0,
        earth_pressure: profile(m, r.earth_pressure, r.argument),
        tan_delta: r.friction_angle.tan(),
        epsilon: r.aspect_ratio,
        friction: match r.friction {
            ReferenceFriction::AsPrinted => FrictionLaw::AsPrinted,
            ReferenceFriction::Coulomb => FrictionLaw::Coulomb,
        },
    };
    let mut config = SolverConfig::new(r.cells, m.coords[time].hi);
    if let Some(cfl) = r.cfl {
        config.cfl = cfl;
    }
    Ok((problem, config))
}
