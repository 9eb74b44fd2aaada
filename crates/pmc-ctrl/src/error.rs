//! Errors of `pmc-ctrl`'s linear-control layer: every failure names the matrix, the shape or the
//! parameter at fault.

use pmc_dyn::DynError;
use pmc_kin::KinError;
use thiserror::Error;

/// A control-design or linear-algebra computation failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CtrlError {
    /// A matrix has the wrong shape.
    #[error("{matrix} is {rows}x{cols}, expected {expected}")]
    DimensionMismatch {
        /// Which matrix (e.g. `"B"`, `"R"`).
        matrix: &'static str,
        /// Its number of rows.
        rows: usize,
        /// Its number of columns.
        cols: usize,
        /// The expected shape, e.g. `"4x2 (n x m, n = 4 from A, m = 2 from R)"`.
        expected: String,
    },
    /// A matrix contains NaN or infinite entries.
    #[error("{matrix} has a non-finite entry at ({row}, {col}): {value}")]
    NonFinite {
        /// Which matrix.
        matrix: &'static str,
        /// Row of the first offending entry.
        row: usize,
        /// Column of the first offending entry.
        col: usize,
        /// The entry.
        value: f64,
    },
    /// The state weight `Q` (or, with a cross weight `N`, `Q - N R^-1 N'`, so that the cost
    /// `[[Q, N], [N', R]]` is positive semi-definite) is not symmetric positive semi-definite;
    /// checked before the Riccati equation is solved.
    #[error("{matrix} must be symmetric positive semi-definite: {reason}")]
    QNotPositiveSemidefinite {
        /// `"Q"`, or `"Q - N R^-1 N'"` with a cross weight.
        matrix: &'static str,
        /// What failed (asymmetry, the smallest eigenvalue).
        reason: String,
    },
    /// The control weight `R` is not symmetric positive definite.
    #[error("R must be symmetric positive definite: {reason}")]
    RNotPositiveDefinite {
        /// What failed (Cholesky factorisation, symmetry).
        reason: String,
    },
    /// `(A, B)` is not stabilisable: a mode of `A` with real part `>= 0` is not reached by `B`
    /// (Popov-Belevitch-Hautus test: `[A - lambda I, B]` loses rank at that eigenvalue), so no
    /// feedback can stabilise it and the Riccati equation has no stabilising solution.
    #[error("(A, B) is not stabilisable: the mode of A at eigenvalue {eigenvalue} (real part >= 0) is not reached by B (smallest singular value of [A - lambda I, B] is {margin:.1e} of |[A, B]|)")]
    NotStabilisable {
        /// The unreachable eigenvalue of `A - B R^-1 N'`, formatted `re+imi`.
        eigenvalue: String,
        /// The smallest singular value of `[A - lambda I, B]` relative to `|[A, B]|_F`.
        margin: f64,
    },
    /// `(Q, A)` has an undetectable mode on the imaginary axis: the cost does not see it
    /// (`[A - lambda I; Q]` loses rank at that eigenvalue; with a cross weight, of `A - B R^-1 N'`
    /// and `Q - N R^-1 N'`), so the Hamiltonian has an eigenvalue on the imaginary axis and no
    /// stabilising solution exists.
    #[error("(Q, A) is not detectable: the mode of A at eigenvalue {eigenvalue} (on the imaginary axis) does not enter the state weight {matrix} (smallest singular value of [A - lambda I; Q] is {margin:.1e} of |[A; Q]|)")]
    NotDetectable {
        /// `"Q"`, or `"Q - N R^-1 N'"` with a cross weight.
        matrix: &'static str,
        /// The unseen eigenvalue, formatted `re+imi`.
        eigenvalue: String,
        /// The smallest singular value of `[A - lambda I; Q]` relative to `|[A; Q]|_F`.
        margin: f64,
    },
    /// The Riccati equation has no stabilising solution: `(A, B)` not stabilisable or `(Q, A)`
    /// not detectable, i.e. the Hamiltonian has eigenvalues on (or numerically at) the imaginary
    /// axis, the sign iteration did not converge, or the computed solution does not stabilise.
    #[error(
        "no stabilising Riccati solution (is (A, B) stabilisable and (Q, A) detectable?): {reason}"
    )]
    NoStabilisingSolution {
        /// What was observed.
        reason: String,
    },
    /// The solution's relative residual exceeds the tolerance.
    #[error("Riccati residual {residual:.3e} exceeds the tolerance {tolerance:.1e}")]
    ResidualTooLarge {
        /// Relative Frobenius residual (see [`crate::riccati::CareSolution::residual`]).
        residual: f64,
        /// Tolerance.
        tolerance: f64,
    },
    /// The Riccati solution is not positive semi-definite although `Q - N R^-1 N'` is.
    #[error("Riccati solution P is not positive semi-definite: smallest eigenvalue {min_eigenvalue:.3e} (|P|_F = {norm:.3e})")]
    NotPositiveSemidefinite {
        /// Smallest eigenvalue of `P`.
        min_eigenvalue: f64,
        /// Frobenius norm of `P`.
        norm: f64,
    },
    /// A linear system that must be solved is singular.
    #[error("{what} is singular")]
    Singular {
        /// Which system.
        what: &'static str,
    },
    /// A numerical routine failed to converge.
    #[error("{what} did not converge: {reason}")]
    NoConvergence {
        /// Which routine.
        what: &'static str,
        /// Details.
        reason: String,
    },
    /// A design parameter is out of range.
    #[error("{key} = {} {reason}", pmc_kin::error::short(*value))]
    Invalid {
        /// Which parameter.
        key: String,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: String,
    },
    /// Kinematics failed (e.g. the nominal pose is unreachable).
    #[error(transparent)]
    Kinematics(#[from] KinError),
    /// Dynamics failed.
    #[error(transparent)]
    Dynamics(#[from] DynError),
}

impl CtrlError {
    /// Shorthand for [`CtrlError::Invalid`].
    pub fn invalid(key: impl Into<String>, value: f64, reason: impl Into<String>) -> Self {
        CtrlError::Invalid {
            key: key.into(),
            value,
            reason: reason.into(),
        }
    }
}
