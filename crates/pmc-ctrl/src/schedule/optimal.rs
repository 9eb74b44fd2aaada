//! The PMC's optimal re-timing: its trajectory and dynamics as a [`PathSource`] of the
//! path-dynamics core, solved by [`fn@crate::path::optimal`] (the lowest peak torque reachable by
//! any monotone re-parameterisation of the path with the same cycle time; the algorithm, its
//! rows and its tolerances are documented there).
//!
//! The path is the original trajectory with `s = t/T` in `[0, 1]`: the PMC's joints, for the
//! core, are its four motors, and a point of the path is the Cartesian pose at `t = sT` through
//! the inverse kinematics. The torque coefficients come from the PMC's own dynamics in closed
//! form, `a = I(q) psi_d_0 / T`, `b = I(q) psi_dd_0 + C(q, psi_d_0) psi_d_0`, `c` gravity and
//! external wrench (`torque_coefficients`), which are the three-call split of
//! [`crate::path::robot`] on the PMC's inverse dynamics; friction is the motors' (viscous and
//! optionally smoothed Coulomb), the same at each motor.

use pmc_dyn::Dynamics;
use pmc_kin::{CartesianTrajectory, Hint, Motion, Motor, TrajectoryError};

use super::ScheduleError;
use crate::path::source::FIELDS;
use crate::path::{
    optimal, Friction, Limits, OptimalSettings, PathError, PathSource, RobotDynamics,
};

pub use crate::path::optimal::{
    OptimalRetiming, BISECTION_TOLERANCE, MAX_REFINEMENTS, REFINE_TOLERANCE,
};

/// A PMC trajectory with the robot's dynamics, as the core reads it.
pub struct PmcPath<'a> {
    dynamics: &'a Dynamics,
    path: &'a CartesianTrajectory,
    /// The trajectory's sample times over its duration.
    samples: Vec<f64>,
    friction: Friction,
    /// The trajectory is a closed cycle ([`CartesianTrajectory::is_closed`]).
    closed: bool,
}

impl<'a> PmcPath<'a> {
    /// The path of `path` (spanning `[0, T]`) with `dynamics`.
    pub fn new(dynamics: &'a Dynamics, path: &'a CartesianTrajectory) -> Self {
        let period = path.duration();
        let mut samples: Vec<f64> = path.t().iter().map(|t| t / period).collect();
        if let Some(last) = samples.last_mut() {
            *last = 1.0;
        }
        let coulomb = if dynamics.options.coulomb {
            dynamics.coulomb_friction
        } else {
            0.0
        };
        PmcPath {
            dynamics,
            path,
            samples,
            friction: Friction::uniform(
                4,
                dynamics.damping,
                coulomb,
                dynamics.options.coulomb_smoothing,
            ),
            closed: path.is_closed(),
        }
    }
}

impl PathSource for PmcPath<'_> {
    fn dof(&self) -> usize {
        4
    }

    fn duration(&self) -> f64 {
        self.path.duration()
    }

    fn samples(&self) -> &[f64] {
        &self.samples
    }

    fn friction(&self) -> &Friction {
        &self.friction
    }

    /// A closed trajectory (its last sample's pose, rate and acceleration its first's) is a
    /// cycle run over and over: a re-timing moving through its ends keeps its path speed there.
    fn periodic(&self) -> bool {
        self.closed
    }

    /// The torque coefficients at `s` (normalised time, cycle = 1): `Psi_dot = psi_d_0
    /// sqrt(beta)`, `Psi_ddot = psi_dd_0 beta + psi_d_0 u / T`, so `tau = (I psi_dd_0 + C
    /// psi_d_0) beta + (I psi_d_0 / T) u + gravity`.
    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError> {
        let period = self.path.duration();
        let t = s * period;
        let (x, xd, xdd) = self.path.state_at(t, &mut Hint::default());
        let kin = &self.dynamics.bodies.kin;
        let cfg = kin.configuration(&x).map_err(|e| PathError::Dynamics {
            index,
            s,
            message: TrajectoryError::Kinematics {
                index,
                t,
                source: e,
            }
            .to_string(),
        })?;
        let js = kin.joint_state_at(&cfg, &xd, &xdd);
        let (a, b, c) =
            super::torque_coefficients(self.dynamics, &cfg, &js.psi_d, &js.psi_dd, period);
        for (f, v) in [a, b, c, js.psi_d, js.psi_dd].iter().enumerate() {
            out[f * 4..(f + 1) * 4].copy_from_slice(v.as_slice());
        }
        debug_assert_eq!(out.len(), FIELDS * 4);
        Ok(())
    }
}

/// The PMC's rigid-body inverse dynamics in its motor angles, as the core's [`RobotDynamics`]:
/// the configuration from the forward kinematics of `q = Psi`, then `I Psi_ddot + C Psi_dot +
/// gravity + external wrench` (no friction: the core adds [`Friction`]). A robot like any other
/// for [`crate::path::RobotPath`]; [`PmcPath`] reads the same torques from the Cartesian path
/// through the inverse kinematics, without a forward-kinematics solve per call.
pub struct PmcDynamics<'a>(pub &'a Dynamics);

impl RobotDynamics for PmcDynamics<'_> {
    fn dof(&self) -> usize {
        4
    }

    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        let v = |x: &[f64]| pmc_kin::Joints::from_column_slice(x);
        let cfg = self.0.configuration(&v(q)).map_err(|e| e.to_string())?;
        let t = self.0.inverse_dynamics_at(&cfg, &v(qd), &v(qdd));
        tau.copy_from_slice((t.total - t.friction).as_slice());
        Ok(())
    }
}

/// The optimal re-timing of a trajectory's path (see [`mod@crate::path::optimal`]), each motor
/// within `lambda` of its peak torque and within its maximum speed, on the grid of the
/// trajectory's samples refined where the realising motion exceeds the bound between them.
pub fn optimal_retiming(
    dynamics: &Dynamics,
    motor: &Motor,
    path: &CartesianTrajectory,
    iterations: u32,
    max_speedup: f64,
) -> Result<OptimalRetiming, ScheduleError> {
    let source = PmcPath::new(dynamics, path);
    let limits = Limits::uniform(4, motor.peak_torque, Some(motor.max_speed));
    let settings = OptimalSettings {
        iterations,
        max_speedup,
    };
    optimal(&source, &limits, &settings).map_err(ScheduleError::from)
}
