//! Minimum-order (Luenberger) observer of `sigma_v` from the measured `sigma_p`, eq. (20-23), per
//! C-drive, and its exact sampled-data form.
//!
//! # Continuous observer (eq. 20-23)
//! With the drive's `A = [[0, A12], [0, A22]]`, `B = [[0], [B2]]` (eq. 19; `A11 = 0`, `A21 = 0`,
//! `B1 = 0`) and `kappa = sigma_v - L sigma_p`:
//! `kappa_dot = sigma_v_dot - L sigma_p_dot = A22 sigma_v + B2 tau - L A12 sigma_v
//!            = (A22 - L A12) kappa + (A22 - L A12) L sigma_p + B2 tau`,
//! i.e. `kappa_dot = U kappa + V sigma_p + Z tau` with `U = A22 - L A12`, `V = U L`, `Z = B2` — the
//! paper's eq. (21), and the general reduced observer
//! `(A22 - L A12) kappa + ((A22 - L A12) L + A21 - L A11) x1 + (B2 - L B1) u` with the zero blocks.
//! The estimate is `sigma_v_hat = kappa_hat + L sigma_p` (eq. 22-23:
//! `sigma_hat = Phi kappa_hat + Lambda sigma_p`, `Phi = [0; I]`, `Lambda = [I; L]`). The
//! estimation error `kappa - kappa_hat` obeys `e_dot = U e`, whatever `tau` and `sigma_p` do.
//!
//! # Gain by pole placement
//! `A12 = 2 pi f I` is invertible, so `U` can be assigned any matrix: `L = (A22 - U_des) A12^-1`
//! gives `U = U_des = diag(lambda_1, lambda_2)` (1/s), the error of each component decaying like
//! `exp(lambda_j t)`. Default poles ([`ObserverConfig`]): both at
//! `-min(speed_factor * |fastest controller pole|, 2 pi f_s * max_fraction)` with
//! `speed_factor = 5` and `max_fraction = 0.1` (a tenth of the sampling rate, well below the
//! Nyquist limit `pi f_s`), so the observer is 5x faster than the LQR unless the sampling rate
//! forbids it.
//!
//! # Sampled-data form
//! At sample rate `f_s` (`h = 1 / f_s`) the observer ODE is integrated exactly over each interval,
//! `tau` being held (zero-order hold, as a digital controller applies it) and `sigma_p` either
//! - held at the previous sample ([`MeasurementHold::Zero`]: the exact ZOH discretisation of
//!   `[U, [V Z]]`), or
//! - interpolated linearly between the previous and the current sample
//!   ([`MeasurementHold::FirstOrder`], the default), exact for a linearly varying `sigma_p`.
//!
//! The discrete matrices come from one matrix exponential of an augmented matrix
//! ([`crate::linalg::expm`], Padé 13 with scaling and squaring):
//! ZOH `expm(h [[U, V, Z], [0, 0, 0], [0, 0, 0]]) = [[Phi, G0, Gz], [0, I, 0], [0, 0, I]]`;
//! FOH `expm(h [[U, V, 0, Z], [0, 0, I/h, 0], [0, 0, 0, 0], [0, 0, 0, 0]])` gives `Phi, G0, G1, Gz`
//! in its first block row; the update is
//! `kappa_k = Phi kappa_k-1 + G0 sp_k-1 + G1 (sp_k - sp_k-1) + Gz tau_k-1`
//! (`G1 = 0` for ZOH). `Phi = diag(exp(lambda_j h))`, so the sampled error decays exactly like the
//! continuous one when `sigma_p` is constant.
//!
//! Why first-order hold by default: `sigma_p` is not piecewise constant, and holding it acts as a
//! half-sample delay of the measurement, which the gain `|L| ~ |lambda| / (2 pi f)` amplifies into
//! a bias of about `|lambda| h / 2` of `|sigma_v|` (measured in `tests/linear.rs`: 8% at
//! `lambda = -600/s`, `f_s = 4 kHz`; 0.8% at 40 kHz). The first-order hold brings it to
//! `O((lambda h)^2)` (below 1e-4 of the initial error in the same test) at no runtime cost.
//!
//! # Use per sample
//! `sv = obs.step(&sigma_p_k, &tau_prev)`: `tau_prev` is the torque that was applied over the
//! interval that has just ended (from sample k-1 to k); the call advances `kappa` to sample k and
//! returns `sigma_v_hat_k = kappa_k + L sigma_p_k`. The controller then computes `tau_k` from
//! `sigma_p_k` and `sv`, and passes it at the next call. No allocation per step.

use nalgebra::{Matrix2, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use faer::Mat;

use crate::drive::{DriveStateSpace, RobotStateSpace, Sigma};
use crate::error::CtrlError;
use crate::linalg::expm;

/// How `sigma_p` is taken between samples in the discretisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasurementHold {
    /// Held at the previous sample (ZOH of `[U, [V Z]]`).
    Zero,
    /// Linear between the previous and the current sample (first-order hold; default).
    #[default]
    FirstOrder,
}

/// Design of the observers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Sample rate `f_s` (Hz).
    pub sample_rate: f64,
    /// Observer poles (1/s, negative); `None`: from `speed_factor` and `max_fraction`.
    pub poles: Option<[f64; 2]>,
    /// Observer poles at this multiple of the fastest controller pole's magnitude.
    pub speed_factor: f64,
    /// ... but no faster than this fraction of `2 pi f_s` (rad/s).
    pub max_fraction: f64,
    /// Treatment of `sigma_p` between samples.
    pub hold: MeasurementHold,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            sample_rate: 4000.0,
            poles: None,
            speed_factor: 5.0,
            max_fraction: 0.1,
            hold: MeasurementHold::FirstOrder,
        }
    }
}

impl ObserverConfig {
    /// Checks every setting, those that the given `poles` make unused included (a scenario's
    /// values must all be valid), naming the first invalid one.
    pub fn validate(&self) -> Result<(), CtrlError> {
        if !(self.sample_rate.is_finite() && self.sample_rate > 0.0) {
            return Err(CtrlError::invalid(
                "observer.sample_rate",
                self.sample_rate,
                "must be positive",
            ));
        }
        if let Some(p) = self.poles {
            for (j, v) in p.iter().enumerate() {
                if !(v.is_finite() && *v < 0.0) {
                    return Err(CtrlError::invalid(
                        format!("observer.poles[{j}]"),
                        *v,
                        "must be negative (1/s)",
                    ));
                }
            }
        }
        if !(self.speed_factor.is_finite() && self.speed_factor > 0.0) {
            return Err(CtrlError::invalid(
                "observer.speed_factor",
                self.speed_factor,
                "must be positive",
            ));
        }
        if !(self.max_fraction.is_finite() && self.max_fraction > 0.0 && self.max_fraction < 0.5) {
            return Err(CtrlError::invalid(
                "observer.max_fraction",
                self.max_fraction,
                "must be in (0, 0.5): below Nyquist",
            ));
        }
        Ok(())
    }

    /// Given poles must be realisable at the sample rate `fs` (Hz) the observer runs at: each at
    /// most `pi fs` (1/s) in magnitude, i.e. `fs` at least twice its frequency `|p| / 2 pi`
    /// (Nyquist), the bound the closed-loop poles have too. A faster observer is refused here,
    /// naming the key, instead of leaving the run to diverge. (The default poles are at most
    /// `2 pi fs max_fraction` with `max_fraction < 0.5`, so they always pass.)
    pub fn check_poles_at(&self, fs: f64) -> Result<(), CtrlError> {
        let Some(p) = self.poles else {
            return Ok(());
        };
        let limit = std::f64::consts::PI * fs;
        for (j, v) in p.iter().enumerate() {
            if !(v.abs() <= limit) {
                return Err(CtrlError::invalid(
                    format!("observer.poles[{j}]"),
                    *v,
                    format!(
                        "is faster than the sample rate {fs} Hz can realise: |p| must be at most pi f_s = {limit:.6e} 1/s (f_s at least twice the pole's frequency |p| / 2 pi)"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The poles to place (1/s) given the magnitude of the fastest controller pole (rad/s).
    pub fn poles_for(&self, fastest_controller_pole: f64) -> Result<[f64; 2], CtrlError> {
        self.validate()?;
        if let Some(p) = self.poles {
            self.check_poles_at(self.sample_rate)?;
            return Ok(p);
        }
        let w = (self.speed_factor * fastest_controller_pole)
            .min(2.0 * std::f64::consts::PI * self.sample_rate * self.max_fraction);
        if !(w.is_finite() && w > 0.0) {
            return Err(CtrlError::invalid(
                "fastest controller pole",
                fastest_controller_pole,
                "must be positive (rad/s)",
            ));
        }
        Ok([-w, -w])
    }
}

/// The minimum-order observer of one drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveObserver {
    /// Observer gain `L` (2x2, dimensionless).
    pub l: Matrix2<f64>,
    /// `U = A22 - L A12` (1/s).
    pub u: Matrix2<f64>,
    /// `V = U L` (1/s).
    pub v: Matrix2<f64>,
    /// `Z = B2` (m/s^2 per N m).
    pub z: Matrix2<f64>,
    /// Placed poles (1/s).
    pub poles: [f64; 2],
    /// Sample time `h` (s).
    pub sample_time: f64,
    /// Measurement hold of the discretisation.
    pub hold: MeasurementHold,
    /// Discrete `Phi = e^(U h)`.
    pub phi: Matrix2<f64>,
    /// Discrete input matrix of `sigma_p` at the previous sample.
    pub gamma0: Matrix2<f64>,
    /// Discrete input matrix of the change `sigma_p,k - sigma_p,k-1` (zero for ZOH).
    pub gamma1: Matrix2<f64>,
    /// Discrete input matrix of the held torque.
    pub gamma_z: Matrix2<f64>,
    kappa: Vector2<f64>,
    sp_prev: Vector2<f64>,
    sv_hat: Vector2<f64>,
    initialised: bool,
}

fn block(m: &Mat<f64>, r: usize, c: usize) -> Matrix2<f64> {
    Matrix2::from_fn(|i, j| m[(r + i, c + j)])
}

impl DriveObserver {
    /// Place the poles `poles` (1/s, negative) for a drive's system and discretise at
    /// `sample_rate` (Hz).
    pub fn new(
        system: &DriveStateSpace,
        poles: [f64; 2],
        sample_rate: f64,
        hold: MeasurementHold,
    ) -> Result<Self, CtrlError> {
        if !(sample_rate.is_finite() && sample_rate > 0.0) {
            return Err(CtrlError::invalid(
                "sample_rate",
                sample_rate,
                "must be positive (Hz)",
            ));
        }
        for (j, v) in poles.iter().enumerate() {
            if !(v.is_finite() && *v < 0.0) {
                return Err(CtrlError::invalid(
                    format!("poles[{j}]"),
                    *v,
                    "must be negative (1/s)",
                ));
            }
        }
        let a12_inv = system
            .a12
            .try_inverse()
            .ok_or(CtrlError::Singular { what: "A12" })?;
        let u_des = Matrix2::new(poles[0], 0.0, 0.0, poles[1]);
        let l = (system.a22 - u_des) * a12_inv;
        let u = system.a22 - l * system.a12;
        let v = u * l;
        let z = system.b2;
        let h = 1.0 / sample_rate;
        let (phi, gamma0, gamma1, gamma_z) = match hold {
            MeasurementHold::Zero => {
                let mut f = Mat::<f64>::zeros(6, 6);
                for i in 0..2 {
                    for j in 0..2 {
                        f[(i, j)] = u[(i, j)] * h;
                        f[(i, 2 + j)] = v[(i, j)] * h;
                        f[(i, 4 + j)] = z[(i, j)] * h;
                    }
                }
                let e = expm(f.as_ref());
                (
                    block(&e, 0, 0),
                    block(&e, 0, 2),
                    Matrix2::zeros(),
                    block(&e, 0, 4),
                )
            }
            MeasurementHold::FirstOrder => {
                let mut f = Mat::<f64>::zeros(8, 8);
                for i in 0..2 {
                    for j in 0..2 {
                        f[(i, j)] = u[(i, j)] * h;
                        f[(i, 2 + j)] = v[(i, j)] * h;
                        f[(i, 6 + j)] = z[(i, j)] * h;
                    }
                    f[(2 + i, 4 + i)] = 1.0;
                }
                let e = expm(f.as_ref());
                (
                    block(&e, 0, 0),
                    block(&e, 0, 2),
                    block(&e, 0, 4),
                    block(&e, 0, 6),
                )
            }
        };
        if ![l, u, v, phi, gamma0, gamma1, gamma_z]
            .iter()
            .all(|m| m.iter().all(|x| x.is_finite()))
        {
            return Err(CtrlError::invalid(
                "sample_rate",
                sample_rate,
                format!(
                    "with observer poles {poles:?} 1/s gives a non-finite observer (its gain or e^(U h) overflows)"
                ),
            ));
        }
        Ok(DriveObserver {
            l,
            u,
            v,
            z,
            poles,
            sample_time: h,
            hold,
            phi,
            gamma0,
            gamma1,
            gamma_z,
            kappa: Vector2::zeros(),
            sp_prev: Vector2::zeros(),
            sv_hat: Vector2::zeros(),
            initialised: false,
        })
    }

    /// Start from a known (or guessed) state: `kappa = sigma_v - L sigma_p`.
    pub fn reset(&mut self, sigma_p: &Vector2<f64>, sigma_v: &Vector2<f64>) {
        self.kappa = sigma_v - self.l * sigma_p;
        self.sp_prev = *sigma_p;
        self.sv_hat = *sigma_v;
        self.initialised = true;
    }

    /// One sample: `sigma_p` measured now (m/s), `tau_prev` the torque held over the interval that
    /// has just ended (N m). Returns `sigma_v_hat` now (m/s). The first call after construction
    /// (without [`DriveObserver::reset`]) initialises with `sigma_v_hat = 0`.
    pub fn step(&mut self, sigma_p: &Vector2<f64>, tau_prev: &Vector2<f64>) -> Vector2<f64> {
        if !self.initialised {
            self.reset(sigma_p, &Vector2::zeros());
            return self.sv_hat;
        }
        self.kappa = self.phi * self.kappa
            + self.gamma0 * self.sp_prev
            + self.gamma1 * (sigma_p - self.sp_prev)
            + self.gamma_z * tau_prev;
        self.sp_prev = *sigma_p;
        self.sv_hat = self.kappa + self.l * sigma_p;
        self.sv_hat
    }

    /// The latest `sigma_v_hat` (m/s).
    pub fn sigma_v(&self) -> Vector2<f64> {
        self.sv_hat
    }

    /// The latest full estimate `[sigma_p; sigma_v_hat]` (eq. 22).
    pub fn estimate(&self) -> Vector4<f64> {
        Vector4::new(
            self.sp_prev[0],
            self.sp_prev[1],
            self.sv_hat[0],
            self.sv_hat[1],
        )
    }

    /// The observer state `kappa_hat` (m/s).
    pub fn kappa(&self) -> Vector2<f64> {
        self.kappa
    }

    /// Continuous-time `kappa_dot = U kappa + V sigma_p + Z tau` (eq. 20b).
    pub fn kappa_dot(
        &self,
        kappa: &Vector2<f64>,
        sigma_p: &Vector2<f64>,
        tau: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.u * kappa + self.v * sigma_p + self.z * tau
    }
}

/// The observers of both drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotObserver {
    /// Drive 1 and drive 2.
    pub drives: [DriveObserver; 2],
}

impl RobotObserver {
    /// Design both from the robot's system, the fastest controller pole (rad/s, for the default
    /// poles) and the configuration.
    pub fn new(
        system: &RobotStateSpace,
        fastest_controller_pole: f64,
        config: &ObserverConfig,
    ) -> Result<Self, CtrlError> {
        let poles = config.poles_for(fastest_controller_pole)?;
        Ok(RobotObserver {
            drives: [
                DriveObserver::new(&system.drives[0], poles, config.sample_rate, config.hold)?,
                DriveObserver::new(&system.drives[1], poles, config.sample_rate, config.hold)?,
            ],
        })
    }

    /// Start both from `sigma` (paper order).
    pub fn reset(&mut self, sigma: &Sigma) {
        for i in 0..2 {
            let sp = Vector2::new(sigma[2 * i], sigma[2 * i + 1]);
            let sv = Vector2::new(sigma[4 + 2 * i], sigma[5 + 2 * i]);
            self.drives[i].reset(&sp, &sv);
        }
    }

    /// One sample for both drives: `sigma_p` (4) measured now, `tau_prev` (4) held over the last
    /// interval. Returns `sigma_v_hat` (4).
    pub fn step(&mut self, sigma_p: &Vector4<f64>, tau_prev: &Vector4<f64>) -> Vector4<f64> {
        let mut out = Vector4::zeros();
        for i in 0..2 {
            let sp = Vector2::new(sigma_p[2 * i], sigma_p[2 * i + 1]);
            let tau = Vector2::new(tau_prev[2 * i], tau_prev[2 * i + 1]);
            let sv = self.drives[i].step(&sp, &tau);
            out[2 * i] = sv[0];
            out[2 * i + 1] = sv[1];
        }
        out
    }

    /// The latest estimate `sigma_hat = [sigma_p; sigma_v_hat]` in paper order (eq. 22).
    pub fn estimate(&self) -> Sigma {
        let mut s = Sigma::zeros();
        for i in 0..2 {
            let e = self.drives[i].estimate();
            s[2 * i] = e[0];
            s[2 * i + 1] = e[1];
            s[4 + 2 * i] = e[2];
            s[5 + 2 * i] = e[3];
        }
        s
    }
}
