//! The HLL approximate Riemann solver at one face, with the momentum flux split into an
//! advective part and the "½h²" part the earth pressure multiplies, so that each of the two
//! neighbouring cells can apply its own β0 (see the module docs of `fv` for why).

/// Numerical flux through a face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FaceFlux {
    /// Mass flux (identical for both neighbours: mass is conserved exactly).
    pub mass: f64,
    /// Advective momentum flux `h u²` plus the HLL dissipation of momentum.
    pub advect: f64,
    /// HLL average of `½ h²`; a cell with coefficient β adds `β · pressure` to its momentum flux.
    pub pressure: f64,
    /// Largest |signal speed| at this face (for the CFL condition).
    pub speed: f64,
}

impl FaceFlux {
    const ZERO: FaceFlux = FaceFlux {
        mass: 0.0,
        advect: 0.0,
        pressure: 0.0,
        speed: 0.0,
    };

    /// Flux between two motionless cells that friction holds (or dry ones): the HLL flux
    /// of the u = 0 states with its mass and momentum parts dropped, keeping the pressure
    /// (which decides whether friction keeps holding them).
    pub(crate) fn at_rest(hl: f64, hr: f64, beta: f64, dry: f64) -> FaceFlux {
        FaceFlux {
            mass: 0.0,
            advect: 0.0,
            ..hll(hl, 0.0, hr, 0.0, beta, dry)
        }
    }
}

/// HLL flux between left state (hl, ul) and right state (hr, ur). `beta` sets the sound
/// speed c = sqrt(β h) of both states (the caller passes the larger β of the two cells so the
/// signal speeds bound both). States with h ≤ `dry` are dry: then the wet side's front speed
/// u ± 2c (exact for a dam break into a dry bed) bounds the fan, which keeps the flux
/// positivity preserving.
#[inline]
pub(crate) fn hll(hl: f64, ul: f64, hr: f64, ur: f64, beta: f64, dry: f64) -> FaceFlux {
    let left_wet = hl > dry;
    let right_wet = hr > dry;
    let (hl, ul) = if left_wet { (hl, ul) } else { (0.0, 0.0) };
    let (hr, ur) = if right_wet { (hr, ur) } else { (0.0, 0.0) };
    let cl = (beta * hl).sqrt();
    let cr = (beta * hr).sqrt();
    let (sl, sr) = match (left_wet, right_wet) {
        (false, false) => return FaceFlux::ZERO,
        (true, false) => (ul - cl, ul + 2.0 * cl),
        (false, true) => (ur - 2.0 * cr, ur + cr),
        (true, true) => ((ul - cl).min(ur - cr), (ul + cl).max(ur + cr)),
    };
    let speed = sl.abs().max(sr.abs());
    let (ql, qr) = (hl * ul, hr * ur);
    if sl >= 0.0 {
        FaceFlux {
            mass: ql,
            advect: ql * ul,
            pressure: 0.5 * hl * hl,
            speed,
        }
    } else if sr <= 0.0 {
        FaceFlux {
            mass: qr,
            advect: qr * ur,
            pressure: 0.5 * hr * hr,
            speed,
        }
    } else {
        let inv = 1.0 / (sr - sl);
        FaceFlux {
            mass: (sr * ql - sl * qr + sl * sr * (hr - hl)) * inv,
            advect: (sr * ql * ul - sl * qr * ur + sl * sr * (qr - ql)) * inv,
            pressure: 0.5 * (sr * hl * hl - sl * hr * hr) * inv,
            speed,
        }
    }
}
