//! `pmc-ctrl`: the layer above the dynamics: velocity scheduling at fixed cycle time, the
//! normalised-variable LQR with its own Riccati solver, the minimum-order observer, the PID
//! baseline and the closed-loop simulation.
#![warn(missing_docs)]

pub mod drive;
pub mod error;
pub mod linalg;
pub mod lqr;
pub mod observer;
pub mod path;
pub mod pid;
pub mod riccati;
pub mod schedule;
pub mod sim;

pub use drive::{
    DriveModel, DriveModels, DriveOptions, DriveStateSpace, Normalisation, RobotStateSpace, Sigma,
};
pub use error::CtrlError;
pub use lqr::{DriveLqr, LqrController, LqrWeights};
pub use observer::{DriveObserver, MeasurementHold, ObserverConfig, RobotObserver};
pub use pid::{DerivativeMode, JointPid, PidConfig, PidGains};
pub use riccati::{care, lqr, CareOptions, CareSolution};
