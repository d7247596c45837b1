//! Errors a caller of the reference solver can cause: bad problem data, a bad configuration,
//! or a run that leaves the range where the scheme is meaningful.

/// What went wrong setting up or running a finite-volume simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FvError {
    /// Edge extraction rejected the sampled profile.
    #[error("edge extraction: {0}")]
    Edges(String),
    /// The domain is empty, reversed or not finite.
    #[error("domain must satisfy x_min < x_max with finite ends, got [{x_min}, {x_max}]")]
    BadDomain {
        /// Given lower end.
        x_min: f64,
        /// Given upper end.
        x_max: f64,
    },
    /// A scalar parameter (of the problem or the solver) is outside its allowed range.
    #[error("{name} must be {requirement}, got {value}")]
    BadParameter {
        /// Parameter name as the user knows it.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// The allowed range, in words.
        requirement: &'static str,
    },
    /// A profile returned a value outside its range at some x (h0 < 0, ζ beyond ±90°, NaN...).
    #[error("{name}({x}) = {value}, but it must be {requirement}")]
    BadProfile {
        /// Which profile: "h0", "u0" or "zeta".
        name: &'static str,
        /// Where it was evaluated.
        x: f64,
        /// What it returned.
        value: f64,
        /// The allowed range, in words.
        requirement: &'static str,
    },
    /// The earth-pressure closure returned a negative or non-finite coefficient.
    #[error("earth-pressure closure k({u_x}) = {value} at t = {t}, but it must be finite and >= 0")]
    BadClosure {
        /// Strain rate it was evaluated at.
        u_x: f64,
        /// What it returned.
        value: f64,
        /// Simulation time.
        t: f64,
    },
    /// Output times must lie in [0, t_final].
    #[error("output time {t} is outside [0, {t_final}] or not finite")]
    BadOutputTime {
        /// Offending time.
        t: f64,
        /// Final time of the run.
        t_final: f64,
    },
    /// The state became NaN or infinite (a scheme failure, reported rather than hidden).
    #[error("the state became non-finite at t = {t} in cell {cell}")]
    NonFinite {
        /// Time of the failed step.
        t: f64,
        /// Cell index.
        cell: usize,
    },
    /// The run needed more steps than the configured limit.
    #[error("reached the step limit ({max_steps}) at t = {t} before t_final")]
    TooManySteps {
        /// The configured limit.
        max_steps: usize,
        /// Time reached.
        t: f64,
    },
}
