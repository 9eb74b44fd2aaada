//! [`SimError`]: why a closed-loop run (or its settings) failed.

use pmc_dyn::DynError;
use pmc_kin::KinError;

use crate::error::CtrlError;

/// A simulation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    /// The reference is not reachable.
    #[error("reference at t = {t:.6} s: {source}")]
    Reference {
        /// Time (s).
        t: f64,
        /// The kinematic error.
        #[source]
        source: KinError,
    },
    /// Controller design failed.
    #[error(transparent)]
    Control(#[from] CtrlError),
    /// Dynamics failed, or the run diverged ([`DynError::Diverged`]: time and state).
    #[error(transparent)]
    Dynamics(#[from] DynError),
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("simulation: interrupted")]
    Interrupted,
    /// A setting is invalid.
    #[error("simulation: {key} = {} {reason}", pmc_kin::error::short(*value))]
    Invalid {
        /// Which setting.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}
