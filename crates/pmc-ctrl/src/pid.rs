//! The PID baseline: an independent PID per motor on its angle `psi` (rad), as servo drives run
//! it, torque out (N m). Not in the paper beyond "the standard PID controller"; the structure,
//! tuning rule and defaults here are this crate's choices.
//!
//! # Control law (continuous)
//! `tau = K_p e + K_i int e dt + K_d e_dot (+ tau_d)`, `e = psi_ref - psi` (rad), where `e_dot` is
//! - [`DerivativeMode::MeasuredSpeed`] (default): `psi_d_ref - psi_d`, the speed error from the
//!   encoder speed the drive measures (no differentiation of the position error), or
//! - [`DerivativeMode::FilteredError`]: the error differentiated through a first-order filter,
//!   `K_d s / (1 + T_f s)`, with `T_f = 1 / (filter_ratio * omega_c)`.
//!
//! The feed-forward `tau_d` (inverse dynamics) is added if `feed_forward` is set (off by default:
//! the classic decentralised loop, whose integrator takes out gravity and the steady part of the
//! coupling).
//!
//! # Tuning rule
//! Each motor sees the reflected inertia `J_m` = its diagonal entry of the drive model `M`
//! ([`crate::drive::DriveModel::motor_inertia`], kg m^2) and its viscous damping `c` (N m s/rad).
//! Placing the three closed-loop poles of `J s^3 + (c + K_d) s^2 + K_p s + K_i` at `-omega_c`
//! (`(s + omega_c)^3`) gives
//! `K_p = 3 J omega_c^2` (N m/rad), `K_i = J omega_c^3` (N m/(rad s)), `K_d = 3 J omega_c - c`
//! (N m s/rad), with `omega_c = 2 pi bandwidth_hz` (default 30 Hz). The coupling through the
//! off-diagonal inertia and the rest of the robot is a disturbance to this loop.
//!
//! # Discrete form at `f_s` (`h = 1/f_s`)
//! - integrator: `I_k = I_k-1 + h e_k` (backward Euler), with anti-windup: `K_i I` is clamped to
//!   `+-integrator_limit` (N m) and the integration is skipped while the output is saturated in
//!   the direction of the error (conditional integration);
//! - filtered derivative: backward Euler, `d_k = (T_f d_k-1 + K_d (e_k - e_k-1)) / (T_f + h)`;
//! - output: `tau_k = K_p e_k + K_i I_k + d_k (+ tau_d)`, clamped to `+-output_limit` if set.
//!
//! Per-sample [`JointPid::step`] uses fixed-size arrays only.

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use pmc_kin::{Joints, PmcParams};

use crate::drive::{DriveModels, DriveOptions};
use crate::error::CtrlError;

/// Source of the derivative term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DerivativeMode {
    /// `psi_d_ref - psi_d` from the measured motor speed.
    MeasuredSpeed,
    /// Error differentiated through `1 / (1 + T_f s)`, `T_f = 1 / (filter_ratio omega_c)`.
    FilteredError {
        /// `omega_f / omega_c` (e.g. 10).
        filter_ratio: f64,
    },
}

/// Configuration of the PID baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Triple-pole bandwidth `omega_c / 2 pi` (Hz).
    pub bandwidth_hz: f64,
    /// Sample rate `f_s` (Hz).
    pub sample_rate: f64,
    /// Derivative term.
    pub derivative: DerivativeMode,
    /// Clamp on the integral action `|K_i I|` (N m); `None`: no clamp (conditional integration
    /// still applies when the output saturates).
    pub integrator_limit: Option<f64>,
    /// Output saturation (N m); `None`: none.
    pub output_limit: Option<f64>,
    /// Add the inverse-dynamics feed-forward `tau_d`.
    pub feed_forward: bool,
}

impl Default for PidConfig {
    fn default() -> Self {
        PidConfig {
            bandwidth_hz: 30.0,
            sample_rate: 4000.0,
            derivative: DerivativeMode::MeasuredSpeed,
            integrator_limit: None,
            output_limit: None,
            feed_forward: false,
        }
    }
}

impl PidConfig {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), CtrlError> {
        if !(self.bandwidth_hz.is_finite() && self.bandwidth_hz > 0.0) {
            return Err(CtrlError::invalid(
                "pid.bandwidth_hz",
                self.bandwidth_hz,
                "must be positive",
            ));
        }
        if !(self.sample_rate.is_finite() && self.sample_rate > 0.0) {
            return Err(CtrlError::invalid(
                "pid.sample_rate",
                self.sample_rate,
                "must be positive",
            ));
        }
        if let DerivativeMode::FilteredError { filter_ratio } = self.derivative {
            if !(filter_ratio.is_finite() && filter_ratio > 0.0) {
                return Err(CtrlError::invalid(
                    "pid.derivative.filter_ratio",
                    filter_ratio,
                    "must be positive",
                ));
            }
        }
        for (k, v) in [
            ("pid.integrator_limit", self.integrator_limit),
            ("pid.output_limit", self.output_limit),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(CtrlError::invalid(
                        k,
                        v,
                        "must be positive and finite (leave it out for no limit)",
                    ));
                }
            }
        }
        Ok(())
    }

    /// `omega_c = 2 pi bandwidth_hz` (rad/s).
    pub fn omega_c(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.bandwidth_hz
    }
}

/// Gains of one motor's PID.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// `K_p` (N m/rad).
    pub kp: f64,
    /// `K_i` (N m/(rad s)).
    pub ki: f64,
    /// `K_d` (N m s/rad).
    pub kd: f64,
}

impl PidGains {
    /// Triple pole at `-omega_c` (rad/s) for inertia `j` (kg m^2) and viscous damping `c`
    /// (N m s/rad): `K_p = 3 J w^2`, `K_i = J w^3`, `K_d = max(3 J w - c, 0)`.
    pub fn triple_pole(j: f64, c: f64, omega_c: f64) -> Self {
        PidGains {
            kp: 3.0 * j * omega_c * omega_c,
            ki: j * omega_c.powi(3),
            kd: (3.0 * j * omega_c - c).max(0.0),
        }
    }
}

/// Four independent motor PIDs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointPid {
    /// Gains of motors 1L, 1R, 2L, 2R.
    pub gains: [PidGains; 4],
    /// Configuration.
    pub config: PidConfig,
    integral: [f64; 4],
    prev_error: [f64; 4],
    deriv: [f64; 4],
    started: bool,
}

impl JointPid {
    /// With given gains.
    pub fn new(gains: [PidGains; 4], config: PidConfig) -> Result<Self, CtrlError> {
        config.validate()?;
        Ok(JointPid {
            gains,
            config,
            integral: [0.0; 4],
            prev_error: [0.0; 4],
            deriv: [0.0; 4],
            started: false,
        })
    }

    /// Gains by the triple-pole rule on the reflected inertia of each motor (diagonal of the drive
    /// model `M` built with `options`) and the motor's viscous damping.
    pub fn design(
        params: &PmcParams,
        options: &DriveOptions,
        config: PidConfig,
    ) -> Result<Self, CtrlError> {
        config.validate()?;
        let models = DriveModels::new(params, options)?;
        let j = models.motor_inertia();
        let c = params.motor.viscous_damping;
        let w = config.omega_c();
        let gains = [0, 1, 2, 3].map(|i| PidGains::triple_pole(j[i], c, w));
        Self::new(gains, config)
    }

    /// Clear the integrators and the derivative filter.
    pub fn reset(&mut self) {
        self.integral = [0.0; 4];
        self.prev_error = [0.0; 4];
        self.deriv = [0.0; 4];
        self.started = false;
    }

    /// The integrator states `int e dt` (rad s).
    pub fn integral(&self) -> [f64; 4] {
        self.integral
    }

    /// One sample: measured `psi` (rad) and `psi_d` (rad/s), reference `psi_ref`, `psi_d_ref`,
    /// feed-forward `tau_d` (used if `config.feed_forward`). Returns the motor torques (N m).
    pub fn step(
        &mut self,
        psi: &Joints,
        psi_d: &Joints,
        psi_ref: &Joints,
        psi_d_ref: &Joints,
        tau_d: &Joints,
    ) -> Joints {
        let h = 1.0 / self.config.sample_rate;
        let tf = match self.config.derivative {
            DerivativeMode::FilteredError { filter_ratio } => {
                1.0 / (filter_ratio * self.config.omega_c())
            }
            DerivativeMode::MeasuredSpeed => 0.0,
        };
        let mut tau = Vector4::zeros();
        for i in 0..4 {
            let g = &self.gains[i];
            let e = psi_ref[i] - psi[i];
            let d = match self.config.derivative {
                DerivativeMode::MeasuredSpeed => g.kd * (psi_d_ref[i] - psi_d[i]),
                DerivativeMode::FilteredError { .. } => {
                    let de = if self.started {
                        e - self.prev_error[i]
                    } else {
                        0.0
                    };
                    self.deriv[i] = (tf * self.deriv[i] + g.kd * de) / (tf + h);
                    self.deriv[i]
                }
            };
            self.prev_error[i] = e;
            let ff = if self.config.feed_forward {
                tau_d[i]
            } else {
                0.0
            };
            // Tentative integration, then anti-windup.
            let mut integ = self.integral[i] + h * e;
            if let Some(lim) = self.config.integrator_limit {
                if g.ki > 0.0 {
                    let imax = lim / g.ki;
                    integ = integ.clamp(-imax, imax);
                }
            }
            let mut out = g.kp * e + g.ki * integ + d + ff;
            if let Some(lim) = self.config.output_limit {
                if out.abs() > lim && out.signum() == e.signum() {
                    // Saturated in the direction of the error: do not integrate further.
                    integ = self.integral[i];
                    out = g.kp * e + g.ki * integ + d + ff;
                }
                out = out.clamp(-lim, lim);
            }
            self.integral[i] = integ;
            tau[i] = out;
        }
        self.started = true;
        tau
    }
}
