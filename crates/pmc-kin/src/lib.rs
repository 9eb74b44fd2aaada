//! `pmc-kin`: the Peppermill Carrier's parameters, exact kinematics, trajectories, the Adept test
//! cycle and the pure time-scaling of a trajectory.
//!
//! Layering: `pmc-kin` <- `pmc-dyn` <- `pmc-ctrl` <- (`pmc-cli`, `pmc-py`). This crate knows
//! nothing of masses in motion; it is geometry and time.
#![warn(missing_docs)]

pub mod adept;
pub mod error;
pub mod interrupt;
pub mod io;
pub mod kinematics;
pub mod motion;
pub mod params;
pub mod placement;
pub mod spline;
pub mod timescale;
pub mod trajectory;

pub use adept::{AdeptCycle, TimeLaw};
pub use error::{KinError, ParamError, Singularity, TrajectoryError};
pub use kinematics::{Configuration, JointState, Joints, Kinematics, LimbConfig, Pose};
pub use motion::{Clock, ClockPoint, Hint, Motion, Retimed, SpeedProfile};
pub use params::{AssemblyMode, Body, Geometry, Limb, Motor, Payload, PmcParams};
pub use placement::{place_cycle, NoPlacement, Placement};
pub use timescale::{GaussianRegion, ScalingError, TimeScaling};
pub use trajectory::{CartesianTrajectory, JointTrajectory};
