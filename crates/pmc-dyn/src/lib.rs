//! `pmc-dyn`: the 11-body dynamics of the Peppermill Carrier by the natural orthogonal
//! complement (eq. 4-5 of the paper), its RK4 integrator, an uncontrolled forward simulation and
//! the motor checks.
//!
//! What is modelled: 11 rigid bodies (4 screws with their motor rotors, 2 nut assemblies, 2 arms,
//! 2 forearms with their collars, the peppermill with its payload), gravity, viscous damping and
//! (optionally) smoothed Coulomb friction at the motors, an optional constant external wrench on
//! the gripper. What is left out: joint friction other than at the motors, elasticity (belts,
//! strain-wave gear compliance, screw torsion), backlash, the nut/screw and collar/rod contact
//! dynamics, motor electrical dynamics and torque ripple.
#![warn(missing_docs)]

pub mod bodies;
pub mod error;
pub mod model;
pub mod rk4;
pub mod search;
pub mod simulate;
pub mod torques;

pub use bodies::{BodySet, BodyState, BodyStates, DynamicTerms, BODY_NAMES, N_BODIES};
pub use error::DynError;
pub use model::{DynOptions, Dynamics, TorqueBreakdown, Wrench};
pub use rk4::{rk4_step, rk4_step_from};
pub use search::{highest_frequency, lowest_search_frequency, SearchStart};
pub use simulate::{simulate_open_loop, OpenLoopRun, State};
pub use torques::{
    adept_check, adept_frequency_limit, sort_violations, torque_trajectory, FrequencyLimit, Limit,
    MotorCheck, Ratings, Violation, MOTOR_IDS,
};
