//! The errors of the path-dynamics core, one variant per kind of failure, so that a caller can
//! tell infeasible limits (a property of the problem, with the grid point where it shows) from a
//! solver that failed (with its name and status) and from bad data (with the sample).

/// A path-dynamics computation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PathError {
    /// A value of the problem or of a setting is out of its range.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// What it is (`torque_limit[2]`, `duration`).
        key: String,
        /// Its value.
        value: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The path data are not finite at a grid point: an inverse-dynamics call, say, returned NaN.
    #[error("{what} is not finite at sample {index} (s = {s})")]
    NonFinite {
        /// Which quantity (`a[1]`, `inverse dynamics`).
        what: String,
        /// The sample (grid point) index.
        index: usize,
        /// Its path parameter `s` (-).
        s: f64,
    },
    /// The robot's inverse dynamics failed at a point of the path.
    #[error("inverse dynamics failed at sample {index} (s = {s}): {message}")]
    Dynamics {
        /// The sample (grid point) index, or the index of the evaluation when it is between
        /// samples.
        index: usize,
        /// Its path parameter `s` (-).
        s: f64,
        /// What the dynamics said.
        message: String,
    },
    /// No re-timing within the duration keeps the limits: the first grid point where they
    /// cannot hold, and why.
    #[error("infeasible at grid point {index} (s = {s}): {reason}")]
    Infeasible {
        /// The grid point.
        index: usize,
        /// Its path parameter `s` (-).
        s: f64,
        /// Which limit, in the user's terms.
        reason: String,
    },
    /// A solver failed to return a solution it certifies.
    #[error("{solver} failed: {status}")]
    Solver {
        /// Which solver (`ipm`, `clarabel`, `reachability`).
        solver: &'static str,
        /// Its status, or what went wrong.
        status: String,
    },
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

/// `Err(Interrupted)` once a stop has been asked for ([`pmc_kin::interrupt::request`]): polled
/// by every long loop of the core.
pub(crate) fn check_interrupt() -> Result<(), PathError> {
    if pmc_kin::interrupt::requested() {
        Err(PathError::Interrupted)
    } else {
        Ok(())
    }
}
