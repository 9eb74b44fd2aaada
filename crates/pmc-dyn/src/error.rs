//! Errors of `pmc-dyn`.

use pmc_kin::{KinError, TrajectoryError};
use thiserror::Error;

/// A dynamics computation failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DynError {
    /// Kinematics failed (unreachable, singular, not assemblable, NaN).
    #[error(transparent)]
    Kinematics(#[from] KinError),
    /// A trajectory is malformed.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A kinematic failure at one sample of a trajectory.
    #[error("sample {index} (t = {t} s): {source}")]
    AtSample {
        /// Sample index.
        index: usize,
        /// Time (s).
        t: f64,
        /// The error.
        #[source]
        source: KinError,
    },
    /// An input is NaN or infinite.
    #[error("{what} is not finite: {values:?}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Its values.
        values: [f64; 4],
    },
    /// Wrong number of samples.
    #[error("{what} has {got} samples, expected {expected}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// The mass matrix lost positive definiteness (a degenerate parameter set).
    #[error("mass matrix is not positive definite at psi = {psi:?} rad")]
    MassMatrixNotPositive {
        /// Motor angles (rad).
        psi: [f64; 4],
    },
    /// A simulation left the workspace or produced non-finite values.
    #[error("simulation diverged at t = {t:.4} s: {reason}")]
    Diverged {
        /// Time (s).
        t: f64,
        /// Motor angles at the last good step (rad).
        psi: [f64; 4],
        /// Motor speeds at the last good step (rad/s).
        psi_d: [f64; 4],
        /// What happened.
        reason: String,
    },
    /// Finite inputs whose result overflows in floating point (speeds or torques too large by
    /// orders of magnitude).
    #[error("{what} is not finite (overflow){}: {values:?}", index.map_or(String::new(), |k| format!(" at sample {k}")))]
    Overflow {
        /// Which result.
        what: &'static str,
        /// The sample of a trajectory, if any.
        index: Option<usize>,
        /// Its values.
        values: [f64; 4],
    },
    /// A parameter of a computation is invalid.
    #[error("{key} = {} {reason}", pmc_kin::error::short(*value))]
    Invalid {
        /// Which parameter.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}
