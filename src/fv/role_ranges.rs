//! The reference's function roles checked over the domain when the spec is loaded, as the
//! solver will evaluate them: a bed angle in degree numbers (`zeta(x) = 25 + ...`, radians
//! to the solver) or a negative initial height would otherwise pass `check` and `train`
//! and fail only at `simulate` or `eval`.

use super::from_spec::{Physics, Reference, decode, profile};
use super::solution::Grid;
use crate::expr::print::fmt_num;
use crate::lang::Model;
use crate::lang::diag::Diagnostic;
use crate::lang::model::SolverCall;

/// What a role's values must satisfy.
#[derive(Clone, Copy)]
enum Range {
    /// An angle in radians inside (−π/2, π/2).
    Angle,
    /// A height, finite and ≥ 0.
    Height,
    /// Any finite value.
    Finite,
}

impl Range {
    fn admits(self, v: f64) -> bool {
        match self {
            Range::Angle => v.is_finite() && v.abs() < std::f64::consts::FRAC_PI_2,
            Range::Height => v.is_finite() && v >= 0.0,
            Range::Finite => v.is_finite(),
        }
    }

    fn requirement(self) -> &'static str {
        match self {
            Range::Angle => "an angle in radians inside (-pi/2, pi/2)",
            Range::Height => "a height, finite and >= 0",
            Range::Finite => "finite",
        }
    }
}

/// A diagnostic for each function role of the spec's reference that leaves its range at one
/// of the cell centres of the reference's grid (where the solver evaluates them); none when
/// there is no reference or its roles do not decode ([`super::from_spec::check`] reports
/// those).
pub fn check(m: &Model) -> Vec<Diagnostic> {
    let Some(call) = &m.evaluation.reference else {
        return vec![];
    };
    match decode(call, &m.param_values()) {
        Ok(r) => check_reference(m, call, &r),
        Err(_) => vec![],
    }
}

fn check_reference(m: &Model, call: &SolverCall, r: &Reference) -> Vec<Diagnostic> {
    let Ok((space, _)) = m.space_time() else {
        return vec![]; // `model_check` reports a domain the solver does not fit
    };
    let grid = Grid {
        x_min: m.coords[space].lo,
        x_max: m.coords[space].hi,
        cells: r.cells.clamp(1, super::MAX_CELLS),
    };
    let mut roles = vec![("initial_height", r.initial_height, Range::Height)];
    if let Some(u0) = r.initial_velocity {
        roles.push(("initial_velocity", u0, Range::Finite));
    }
    if let Physics::SavageHutter { bed_angle, .. } = r.physics {
        roles.push(("bed_angle", bed_angle, Range::Angle));
    }
    let mut out = vec![];
    for (role, id, range) in roles {
        let Some(arg) = call.args.iter().rev().find(|a| a.key == role) else {
            continue;
        };
        let f = profile(m, id, call.argument);
        let values: Vec<(f64, f64)> = grid.centres().into_iter().map(|x| (x, f(x))).collect();
        let Some(&(x, v)) = values.iter().find(|(_, v)| !range.admits(*v)) else {
            continue;
        };
        let name = arg.written_name.as_deref().unwrap_or(role);
        let mut d = Diagnostic::error(
            arg.value_span,
            format!(
                "{role} `{name}` is {} at {} = {}",
                fmt_num(v),
                m.coords[space].name,
                fmt_num(x)
            ),
        )
        .label(format!("must be {}", range.requirement()));
        if matches!(range, Range::Angle) && values.iter().all(|(_, v)| v.abs() < 90.0) {
            d = d.help(format!(
                "did you forget `deg`? An angle without a unit is in radians: `{name}(x) = 25 deg + ...`"
            ));
        }
        out.push(d);
    }
    out
}
