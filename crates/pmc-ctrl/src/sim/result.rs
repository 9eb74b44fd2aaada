//! What a run gives: the [`SimulationHistory`] (one entry per recorded control period),
//! the [`SimulationSummary`] of the steady-state cycle with its [`TrackingError`], and both
//! together as the [`SimulationResult`].

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use pmc_dyn::Violation;
use pmc_kin::{Joints, Pose};

use super::ControllerKind;

/// Time histories of a run: one entry per recorded control period (every one with
/// [`simulate`](super::simulate), every `every`-th with
/// [`simulate_recording_every`](super::simulate_recording_every)).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimulationHistory {
    /// Control instants (s).
    pub t: Vec<f64>,
    /// Motor angles (rad), true.
    pub psi: Vec<Joints>,
    /// Motor speeds (rad/s), true.
    pub psi_d: Vec<Joints>,
    /// Reference motor angles (rad).
    pub psi_ref: Vec<Joints>,
    /// Feed-forward torque (N m).
    pub tau_ff: Vec<Joints>,
    /// Feedback torque, applied minus feed-forward (N m).
    pub tau_fb: Vec<Joints>,
    /// Commanded torque, before saturation (N m).
    pub tau_commanded: Vec<Joints>,
    /// Applied torque after saturation (N m).
    pub tau: Vec<Joints>,
    /// Observer estimate of `sigma_v` (m/s; LQR only, else zeros).
    pub sigma_v_hat: Vec<Vector4<f64>>,
    /// True `sigma_v` (m/s).
    pub sigma_v: Vec<Vector4<f64>>,
    /// Gripper position error (mm) through forward kinematics.
    pub position_error_mm: Vec<f64>,
    /// Gripper orientation error (deg).
    pub orientation_error_deg: Vec<f64>,
    /// Pose of the plant (m, rad).
    pub pose: Vec<Pose>,
    /// Reference pose (m, rad).
    pub pose_ref: Vec<Pose>,
}

impl SimulationHistory {
    /// Empty histories with room for `n` control periods.
    pub(super) fn with_capacity(n: usize) -> Self {
        SimulationHistory {
            t: Vec::with_capacity(n),
            psi: Vec::with_capacity(n),
            psi_d: Vec::with_capacity(n),
            psi_ref: Vec::with_capacity(n),
            tau_ff: Vec::with_capacity(n),
            tau_fb: Vec::with_capacity(n),
            tau_commanded: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            sigma_v_hat: Vec::with_capacity(n),
            sigma_v: Vec::with_capacity(n),
            position_error_mm: Vec::with_capacity(n),
            orientation_error_deg: Vec::with_capacity(n),
            pose: Vec::with_capacity(n),
            pose_ref: Vec::with_capacity(n),
        }
    }

    /// Append one control period (`sigma_v` zeros unless LQR, `tau_fb = tau - tau_ff`).
    pub(super) fn push(&mut self, s: &Sample) {
        self.t.push(s.t);
        self.psi.push(s.psi);
        self.psi_d.push(s.psi_d);
        self.psi_ref.push(s.psi_ref);
        self.tau_ff.push(s.tau_ff);
        self.tau_fb.push(s.tau - s.tau_ff);
        self.tau_commanded.push(s.tau_commanded);
        self.tau.push(s.tau);
        self.sigma_v_hat.push(s.sigma_v_hat);
        self.sigma_v.push(s.sigma_v.unwrap_or_else(Vector4::zeros));
        self.position_error_mm.push(s.position_error_mm);
        self.orientation_error_deg.push(s.orientation_error_deg);
        self.pose.push(s.pose);
        self.pose_ref.push(s.pose_ref);
    }
}

/// One control period at `t_k`: one entry of each history, and what the statistics take in.
pub(super) struct Sample {
    /// Control instant `t_k` (s).
    pub t: f64,
    /// True motor angles `psi` (rad).
    pub psi: Joints,
    /// True motor speeds `psi_d` (rad/s).
    pub psi_d: Joints,
    /// Reference motor angles (rad).
    pub psi_ref: Joints,
    /// Feed-forward torque (N m; `tau_d` or zeros).
    pub tau_ff: Joints,
    /// Commanded torque, before saturation (N m).
    pub tau_commanded: Joints,
    /// Applied torque after saturation (N m).
    pub tau: Joints,
    /// Observer estimate of `sigma_v` (m/s; LQR only, else zeros).
    pub sigma_v_hat: Vector4<f64>,
    /// True `sigma_v = J_v psi_d` (m/s; LQR only).
    pub sigma_v: Option<Vector4<f64>>,
    /// Gripper position error (mm) through forward kinematics.
    pub position_error_mm: f64,
    /// Gripper orientation error (deg).
    pub orientation_error_deg: f64,
    /// Pose of the plant (m, rad).
    pub pose: Pose,
    /// Reference pose (m, rad).
    pub pose_ref: Pose,
}

/// Tracking error at the gripper over the steady-state cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    /// Largest position error (mm).
    pub position_max_mm: f64,
    /// RMS position error (mm).
    pub position_rms_mm: f64,
    /// Largest orientation error (deg).
    pub orientation_max_deg: f64,
    /// RMS orientation error (deg).
    pub orientation_rms_deg: f64,
    /// Largest motor-angle error per motor (rad).
    pub joint_max_rad: [f64; 4],
}

/// Summary of a run (steady state: the last cycle). Serialised (the `pmc` summary's
/// `simulation`) with the unit in every key that has one: `sample_rate_hz`, `cycle_time_s`,
/// `max_torque_nm`, `rms_torque_nm`, `max_speed_rad_s`, `observer_error_max_m_s`,
/// `closed_loop_poles_per_s`; the fractions (`torque_limit_fraction`, ...) are dimensionless.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationSummary {
    /// Controller used.
    pub controller: ControllerKind,
    /// Sample rate (Hz).
    #[serde(rename = "sample_rate_hz")]
    pub sample_rate: f64,
    /// Cycle time of the reference (s).
    #[serde(rename = "cycle_time_s")]
    pub cycle_time: f64,
    /// Cycles run.
    pub cycles: usize,
    /// Largest applied `|tau|` per motor (N m).
    #[serde(rename = "max_torque_nm")]
    pub max_torque: [f64; 4],
    /// RMS applied torque per motor (N m).
    #[serde(rename = "rms_torque_nm")]
    pub rms_torque: [f64; 4],
    /// Largest `|psi_d|` per motor (rad/s).
    #[serde(rename = "max_speed_rad_s")]
    pub max_speed: [f64; 4],
    /// Tracking error at the gripper.
    pub tracking_error: TrackingError,
    /// Fraction of control periods with some motor commanded beyond its peak torque (before
    /// saturation; last cycle).
    pub torque_limit_fraction: f64,
    /// Fraction of control periods with some motor beyond its maximum speed (last cycle).
    pub speed_limit_fraction: f64,
    /// Whether the applied torque was clipped at the motors' peak torque.
    pub saturate: bool,
    /// No motor over any limit (`violations` is empty).
    pub limits_ok: bool,
    /// Every motor over a limit, worst first: the commanded torque (before saturation) over the
    /// peak torque and the speed over the maximum speed at any control instant of the run; the
    /// RMS of the applied torque over the last cycle over the rated torque.
    pub violations: Vec<Violation>,
    /// Largest observer error `|sigma_v_hat - sigma_v|` (m/s; LQR only).
    #[serde(rename = "observer_error_max_m_s")]
    pub observer_error_max: f64,
    /// Closed-loop poles of the LQR design (1/s, `[re, im]`), or the PID's placed pole.
    #[serde(rename = "closed_loop_poles_per_s")]
    pub closed_loop_poles: Vec<[f64; 2]>,
}

/// Result of a closed-loop run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationResult {
    /// Time histories (empty unless `record`).
    pub history: SimulationHistory,
    /// The summary.
    pub summary: SimulationSummary,
}
