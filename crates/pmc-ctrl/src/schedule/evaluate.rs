//! A Cartesian trajectory evaluated on the PMC: its motor motion (inverse kinematics), torques
//! (inverse dynamics) and effort against the motors, on its own samples or as run.

use serde::{Deserialize, Serialize};

use pmc_dyn::{Dynamics, MotorCheck};
use pmc_kin::motion::resample;
use pmc_kin::{CartesianTrajectory, JointTrajectory, Joints, Motion, Motor, TrajectoryError};

use super::ScheduleError;

/// Effort of a trajectory: per motor (1L, 1R, 2L, 2R).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    /// Peak `|tau|` (N m).
    pub peak_torque: [f64; 4],
    /// RMS torque (N m).
    pub rms_torque: [f64; 4],
    /// Peak `|psi_dd|` (rad/s^2).
    pub peak_acceleration: [f64; 4],
    /// RMS acceleration (rad/s^2).
    pub rms_acceleration: [f64; 4],
    /// Peak `|psi_d|` (rad/s).
    pub peak_speed: [f64; 4],
    /// Peak motor jerk `|d psi_dd / dt|` (rad/s^3), as the drive sees it: the change of the
    /// commanded acceleration over one sample period of the trajectory.
    pub peak_jerk: [f64; 4],
    /// Peak torque rate `|d tau / dt|` (N m/s), the change of the torque over one sample period.
    pub peak_torque_rate: [f64; 4],
    /// Largest peak torque over the motors' peak rating (-).
    pub peak_torque_ratio: f64,
    /// Largest peak speed over the motors' maximum speed (-).
    pub speed_ratio: f64,
}

/// A trajectory with its motor-space motion, torques and effort.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    /// The Cartesian trajectory.
    pub cartesian: CartesianTrajectory,
    /// The motor trajectory.
    pub joint: JointTrajectory,
    /// Motor torques per sample (N m).
    pub torque: Vec<Joints>,
    /// The effort.
    pub effort: Effort,
}

/// Samples per parallel task of [`evaluate`]: a fixed size, so that the work split does not
/// depend on the number of threads.
const EVALUATE_CHUNK: usize = 1024;

/// Inverse kinematics and dynamics along a trajectory, and its effort against the motors.
pub fn evaluate(
    dynamics: &Dynamics,
    motor: &Motor,
    cartesian: CartesianTrajectory,
) -> Result<Evaluated, ScheduleError> {
    let (psi, psi_d, psi_dd, torque) = motor_motion(dynamics, &cartesian)?;
    let joint = JointTrajectory::new(cartesian.t().to_vec(), psi, psi_d, psi_dd)?;
    let effort = effort(motor, &joint, &torque);
    Ok(Evaluated {
        cartesian,
        joint,
        torque,
        effort,
    })
}

/// The motor motion `(psi, psi_d, psi_dd)` and torques per sample of a trajectory.
type MotorMotion = (Vec<Joints>, Vec<Joints>, Vec<Joints>, Vec<Joints>);

/// The motor positions, speeds, accelerations and torques at every sample of `cartesian`: one
/// inverse-kinematics pass gives both the motor motion and the configuration for the inverse
/// dynamics (no forward kinematics needed). Samples are independent: chunks of
/// [`EVALUATE_CHUNK`] samples in parallel (rayon), the same result whatever the thread count;
/// the error is the first failing sample's, as a sequential pass would report it.
fn motor_motion(
    dynamics: &Dynamics,
    cartesian: &CartesianTrajectory,
) -> Result<MotorMotion, ScheduleError> {
    use rayon::prelude::*;
    let kin = &dynamics.bodies.kin;
    let n = cartesian.len();
    let zero = Joints::zeros();
    let (mut psi, mut psi_d, mut psi_dd, mut torque) =
        (vec![zero; n], vec![zero; n], vec![zero; n], vec![zero; n]);
    let sample = |k: usize| -> Result<[Joints; 4], ScheduleError> {
        let (x, xd, xdd) = (&cartesian.x()[k], &cartesian.xd()[k], &cartesian.xdd()[k]);
        let cfg = kin
            .configuration(x)
            .map_err(|source| TrajectoryError::Kinematics {
                index: k,
                t: cartesian.t()[k],
                source,
            })?;
        let js = kin.joint_state_at(&cfg, xd, xdd);
        let tb = dynamics.inverse_dynamics_at(&cfg, &js.psi_d, &js.psi_dd);
        pmc_dyn::model::check_result("motor torques", Some(k), &tb)?;
        Ok([js.psi, js.psi_d, js.psi_dd, tb.total])
    };
    let chunks: Vec<Result<(), ScheduleError>> = psi
        .par_chunks_mut(EVALUATE_CHUNK)
        .zip(psi_d.par_chunks_mut(EVALUATE_CHUNK))
        .zip(psi_dd.par_chunks_mut(EVALUATE_CHUNK))
        .zip(torque.par_chunks_mut(EVALUATE_CHUNK))
        .enumerate()
        .map(|(c, (((q, qd), qdd), tau))| {
            for i in 0..q.len() {
                [q[i], qd[i], qdd[i], tau[i]] = sample(c * EVALUATE_CHUNK + i)?;
            }
            Ok(())
        })
        .collect();
    chunks.into_iter().collect::<Result<(), _>>()?;
    Ok((psi, psi_d, psi_dd, torque))
}

/// The effort of a motor motion with its torques, against the motors' ratings.
fn effort(motor: &Motor, joint: &JointTrajectory, torque: &[Joints]) -> Effort {
    let check = MotorCheck::new(motor, joint.t(), joint.psi_d(), torque);
    Effort {
        peak_torque: check.peak_torque,
        rms_torque: check.rms_torque,
        peak_acceleration: JointTrajectory::peak(joint.psi_dd()).into(),
        rms_acceleration: pmc_dyn::torques::rms(joint.t(), joint.psi_dd()).into(),
        peak_speed: check.peak_speed,
        peak_jerk: peak_rate(joint.t(), joint.psi_dd()),
        peak_torque_rate: peak_rate(joint.t(), torque),
        peak_torque_ratio: check
            .peak_torque_ratio
            .iter()
            .fold(0.0_f64, |m, &v| m.max(v)),
        speed_ratio: check.speed_ratio.iter().fold(0.0_f64, |m, &v| m.max(v)),
    }
}

/// The path's torque coefficients at one configuration, shared by `optimal` and `smooth`: along
/// any re-timing with `beta = s_dot^2` and `u = s_ddot` in normalised time (cycle = 1), from the
/// original motor speed `qp` (rad/s) and acceleration `qpp` (rad/s^2) over a cycle of `period`
/// seconds, `tau = a u + b beta + c` with `a = I qp / T`, `b = I qpp + C(q, qp) qp` and `c` the
/// gravity and external-wrench torque (N m; friction apart).
pub(crate) fn torque_coefficients(
    dynamics: &Dynamics,
    cfg: &pmc_kin::Configuration,
    qp: &Joints,
    qpp: &Joints,
    period: f64,
) -> (Joints, Joints, Joints) {
    let tb = dynamics.inverse_dynamics_at(cfg, qp, qpp);
    (
        dynamics.mass_matrix_at(cfg) * qp / period,
        tb.inertial + tb.velocity_product,
        tb.gravity + tb.external,
    )
}

/// Largest `|y_{k+1} - y_k| / (t_{k+1} - t_k)` per motor.
fn peak_rate(t: &[f64], y: &[Joints]) -> [f64; 4] {
    let mut peak = Joints::zeros();
    for k in 1..t.len() {
        let r = (y[k] - y[k - 1]).abs() / (t[k] - t[k - 1]);
        peak = peak.sup(&r);
    }
    peak.into()
}

/// A motion evaluated as run: sampled uniformly at `rate` Hz (exact at every sample), then
/// inverse kinematics and dynamics at every sample.
pub fn evaluate_as_run(
    dynamics: &Dynamics,
    motor: &Motor,
    motion: &dyn Motion,
    rate: f64,
) -> Result<Evaluated, ScheduleError> {
    evaluate(dynamics, motor, resample(motion, rate)?)
}
