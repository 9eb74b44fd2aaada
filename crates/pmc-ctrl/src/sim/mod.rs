//! Closed-loop simulation: the full 11-body plant of `pmc-dyn` integrated by its RK4, a digital
//! controller (LQR with the minimum-order observer, or the joint PID) sampled at `f_s` with a
//! zero-order hold on the torque, encoder angles as the only measurement.
//!
//! Per control period `h = 1/f_s`, at `t_k = k h`:
//! 1. measure the motor angles (optionally quantised to the encoder's counts per turn);
//! 2. take the reference at `t_k` (quintic Hermite interpolation of the Cartesian reference,
//!    inverse kinematics, and the inverse dynamics for the feed-forward `tau_d`). It does not
//!    depend on the plant, so when a cycle holds a whole number of control periods it is
//!    evaluated for one cycle before the run, in parallel, and reused every cycle (an
//!    unreachable reference fails before the run starts); otherwise it is evaluated as the run
//!    reaches each instant;
//! 3. LQR: `sigma_p = J_p psi_m`, `sigma_v` from the observer, `tau = K (sigma_d - sigma) + tau_d`
//!    (eq. 17); the observer runs on the error model of eq. (13) (`e = sigma - sigma_d`, input
//!    `v = tau - tau_d`), which the feed-forward makes accurate, rather than on the drive model
//!    alone, whose mismatch with the coupled robot would bias the speed estimate;
//!    PID: `tau = PID(psi_ref - psi_m, psi_d_ref - psi_d_m) (+ tau_d)` with the speed from the
//!    encoder's backward difference, as a servo drive measures it;
//! 4. saturate at the motors' peak torque (unless `saturate = false`); hold over `[t_k, t_k + h]`;
//! 5. integrate the plant by `substeps` RK4 steps; the first stage reuses the configuration
//!    (forward kinematics) that also gives the gripper's tracking error.
//!
//! The limits are checked on what the controller commands and applies at its rate: the commanded
//! torque (before saturation) against the peak torque and the plant's speed against the maximum
//! speed at every control instant of the run, the RMS of the applied torque over the last cycle
//! against the rated torque ([`SimulationSummary::violations`]).
//!
//! A run whose motor-angle error exceeds `max_tracking_error`, that leaves the workspace, or
//! produces a non-finite value stops with [`DynError::Diverged`](pmc_dyn::DynError::Diverged)
//! (time and state), wrapped in [`SimError::Dynamics`].
//!
//! One job per file:
//! - `settings.rs`: what to run ([`ControllerSettings`], [`SimulationSettings`]);
//! - `reference.rs`: the reference (pose, `psi`, `psi_d`, `tau_d`) at the control instants;
//! - `controller.rs`: the encoder and the control law, measurement in, torque command out (the
//!   glue of eq. 13, 17 and 22 for the LQR);
//! - `run.rs`: the run loop ([`simulate`]): saturate, record, integrate by RK4;
//! - `stats.rs`: the statistics of a run, its summary and the limit check;
//! - `result.rs`: what a run gives ([`SimulationResult`]);
//! - `sweep.rs`: every configuration at every frequency ([`sweep()`], [`SweepSettings`]);
//! - `error.rs`: [`SimError`].

mod controller;
mod error;
mod reference;
mod result;
mod run;
mod settings;
mod stats;
mod sweep;

pub use error::SimError;
pub use result::{SimulationHistory, SimulationResult, SimulationSummary, TrackingError};
pub use run::{
    check_run_size, check_run_size_recording_every, control_periods, simulate,
    simulate_recording_every, MAX_PERIODS, MAX_RECORDED_PERIODS,
};
pub use settings::{ControllerKind, ControllerSettings, SimulationSettings};
pub use sweep::{
    frequencies_problem, sweep, SweepConfig, SweepError, SweepPoint, SweepSettings,
    MAX_SWEEP_FREQUENCIES,
};
