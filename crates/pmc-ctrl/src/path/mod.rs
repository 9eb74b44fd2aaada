//! The path-dynamics core: re-timing a fixed path of any robot, with any number of joints,
//! within its duration, kept apart as TOPP-RA keeps them:
//! - the **path and its dynamics** ([`source`]: the torque coefficients `a`, `b`, `c` and the
//!   joint speeds of the original timing at any `s`, from a [`PathSource`]; [`robot`]: the
//!   standard source, a joint path with a robot's inverse dynamics);
//! - the **limits** ([`limits`], [`friction`]);
//! - the **algorithms** ([`mod@optimal`]: the lowest peak torque reachable within the duration;
//!   [`smooth`]: the lowest peak torque over smooth re-timings, with rate and RMS bounds);
//! - the **solvers** ([`solver`]: the [`solver::ConvexSolver`] trait, a banded interior point
//!   and clarabel);
//! - the **entry point** ([`mod@retime`]: joint samples, a duration, dynamics, limits and a method
//!   to a re-timed motion, exact at any time, with its figures as run);
//! - the **errors** ([`error`]): infeasible (where), solver failure (which, status), bad data
//!   (which sample).
//!
//! Nothing here knows the PMC: `crate::schedule` builds a [`PathSource`] from a PMC trajectory
//! and its dynamics.

pub mod error;
pub mod friction;
pub mod limits;
pub mod optimal;
pub mod problem;
pub mod retime;
pub mod robot;
pub mod smooth;
pub mod solver;
pub mod source;

pub use error::PathError;
pub use friction::Friction;
pub use limits::Limits;
pub use optimal::{minimum_time, optimal, MinimumTime, OptimalRetiming, OptimalSettings};
pub use problem::{Fields, PathProblem};
pub use retime::{retime, BatchDynamics, Dynamics, Method, Request, Retiming};
pub use robot::{JointPath, RobotDynamics, RobotPath, TimeLaw};
pub use source::{PathSource, Points};
