//! Inverse dynamics along a whole trajectory and the motor checks (peak and RMS torque against
//! the motor ratings, peak speed against the maximum), and the search for the highest cycle
//! frequency the motors can take.

use serde::Serialize;

use pmc_kin::{AdeptCycle, JointTrajectory, Joints, Kinematics, Motor};

use crate::error::DynError;
use crate::model::{Dynamics, TorqueBreakdown};

/// Inverse dynamics at every sample of a joint trajectory (configuration by forward kinematics).
pub fn torque_trajectory(
    dynamics: &Dynamics,
    traj: &JointTrajectory,
) -> Result<Vec<TorqueBreakdown>, DynError> {
    let mut out = Vec::with_capacity(traj.len());
    for k in 0..traj.len() {
        let cfg = dynamics
            .configuration(&traj.psi()[k])
            .map_err(|source| DynError::AtSample {
                index: k,
                t: traj.t()[k],
                source,
            })?;
        out.push(dynamics.inverse_dynamics_at(&cfg, &traj.psi_d()[k], &traj.psi_dd()[k]));
    }
    Ok(out)
}

/// Time-weighted RMS (trapezoidal rule) of a per-motor quantity over a trajectory.
pub fn rms(t: &[f64], values: &[Joints]) -> Joints {
    let mut acc = Joints::zeros();
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        acc += (values[k].component_mul(&values[k]) + values[k - 1].component_mul(&values[k - 1]))
            * (0.5 * dt);
    }
    (acc / (t[t.len() - 1] - t[0])).map(f64::sqrt)
}

/// Motor checks along one trajectory (all arrays per motor: 1L, 1R, 2L, 2R).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotorCheck {
    /// Peak `|tau|` (N m).
    pub peak_torque: [f64; 4],
    /// Time of the peak torque (s).
    pub peak_torque_time: [f64; 4],
    /// RMS torque over the trajectory (N m).
    pub rms_torque: [f64; 4],
    /// Peak `|psi_dot|` (rad/s).
    pub peak_speed: [f64; 4],
    /// Peak torque over the motor's peak rating (-).
    pub peak_torque_ratio: [f64; 4],
    /// RMS torque over the motor's rated (continuous) torque (-).
    pub rms_torque_ratio: [f64; 4],
    /// Peak speed over the motor's maximum speed (-).
    pub speed_ratio: [f64; 4],
    /// Index (0-3) of the motor working hardest (highest peak-torque ratio).
    pub hardest_motor: usize,
    /// Every motor within its peak torque, rated RMS torque and maximum speed.
    pub within_limits: bool,
}

impl MotorCheck {
    /// Evaluate a trajectory and its torques against the motor data.
    pub fn new(motor: &Motor, t: &[f64], psi_d: &[Joints], tau: &[Joints]) -> Self {
        let mut peak = [0.0; 4];
        let mut when = [t[0]; 4];
        for (k, v) in tau.iter().enumerate() {
            for m in 0..4 {
                if v[m].abs() > peak[m] {
                    peak[m] = v[m].abs();
                    when[m] = t[k];
                }
            }
        }
        let rms_t: [f64; 4] = rms(t, tau).into();
        let speed: [f64; 4] = JointTrajectory::peak(psi_d).into();
        let ratio = |v: [f64; 4], lim: f64| v.map(|x| x / lim);
        let ptr = ratio(peak, motor.peak_torque);
        let rtr = ratio(rms_t, motor.rated_torque);
        let sr = ratio(speed, motor.max_speed);
        let hardest = (0..4)
            .max_by(|&a, &b| ptr[a].total_cmp(&ptr[b]))
            .unwrap_or(0);
        let within = (0..4).all(|m| ptr[m] <= 1.0 && rtr[m] <= 1.0 && sr[m] <= 1.0);
        MotorCheck {
            peak_torque: peak,
            peak_torque_time: when,
            rms_torque: rms_t,
            peak_speed: speed,
            peak_torque_ratio: ptr,
            rms_torque_ratio: rtr,
            speed_ratio: sr,
            hardest_motor: hardest,
            within_limits: within,
        }
    }

    /// The largest of the peak-torque and speed ratios: above 1, some motor is out of its
    /// instantaneous limits.
    pub fn peak_ratio(&self) -> f64 {
        self.peak_torque_ratio
            .iter()
            .chain(&self.speed_ratio)
            .fold(0.0_f64, |m, &v| m.max(v))
    }
}

/// The highest frequency `f` in `(0, f_max]` with `ratio(f) <= 1`, for a ratio that grows with
/// `f` (peak torque or speed over its limit): a geometric scan brackets the crossing, bisection
/// refines it to `tol` (Hz). `None` if even the lowest frequency tried (`f_max / 1024`) is over
/// the limit; `f_max` if the limit is never reached.
pub fn highest_frequency<E>(
    mut ratio: impl FnMut(f64) -> Result<f64, E>,
    f_max: f64,
    tol: f64,
) -> Result<Option<f64>, E> {
    let mut lo = f_max / 1024.0;
    if ratio(lo)? > 1.0 {
        return Ok(None);
    }
    let mut hi = lo;
    loop {
        hi = (hi * 1.5).min(f_max);
        if ratio(hi)? > 1.0 {
            break;
        }
        if hi >= f_max {
            return Ok(Some(f_max));
        }
        lo = hi;
    }
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if ratio(mid)? > 1.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(lo))
}

/// Motor checks of the Adept cycle `template` run at frequency `f`, sampled at `samples` points.
pub fn adept_check(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    f: f64,
    samples: usize,
) -> Result<MotorCheck, DynError> {
    let kin: &Kinematics = &dynamics.bodies.kin;
    let cycle = AdeptCycle {
        frequency: f,
        ..template.clone()
    };
    let traj = cycle.sample(samples)?.to_joint(kin)?;
    let tau: Vec<Joints> = torque_trajectory(dynamics, &traj)?
        .iter()
        .map(|b| b.total)
        .collect();
    Ok(MotorCheck::new(motor, traj.t(), traj.psi_d(), &tau))
}

/// Which limit is reached first as the cycle frequency rises.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrequencyLimit {
    /// The highest frequency (Hz) with every motor within its peak torque.
    pub peak_torque_frequency: Option<f64>,
    /// The highest frequency (Hz) with every motor within its maximum speed.
    pub speed_frequency: Option<f64>,
    /// The motor (0-3) that first exceeds its peak torque.
    pub first_motor: Option<usize>,
}

/// Search the Adept-cycle frequency at which the first motor exceeds its peak torque, and the
/// one at which the first exceeds its maximum speed (up to `f_max`, to 1e-3 Hz).
pub fn adept_frequency_limit(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    f_max: f64,
) -> Result<FrequencyLimit, DynError> {
    let torque = |f: f64| {
        adept_check(dynamics, motor, template, f, samples)
            .map(|c| c.peak_torque_ratio.iter().fold(0.0_f64, |m, &v| m.max(v)))
    };
    let speed = |f: f64| {
        adept_check(dynamics, motor, template, f, samples)
            .map(|c| c.speed_ratio.iter().fold(0.0_f64, |m, &v| m.max(v)))
    };
    let ft = highest_frequency(torque, f_max, 1e-3)?;
    let fs = highest_frequency(speed, f_max, 1e-3)?;
    let first_motor = match ft {
        Some(f) if f < f_max => {
            Some(adept_check(dynamics, motor, template, f + 2e-3, samples)?.hardest_motor)
        }
        _ => None,
    };
    Ok(FrequencyLimit {
        peak_torque_frequency: ft,
        speed_frequency: fs,
        first_motor,
    })
}
