//! The paper's normalised-variable LQR (section 5, eq. 13-17): "two identical independent LQR
//! controllers", one per C-drive, designed on the drive model of [`crate::drive`] in the
//! normalised state `x_i = [sigma_p,i; sigma_v,i]` (m/s) and assembled block-diagonally for the
//! robot.
//!
//! On the error `e = sigma - sigma_d` with `v = tau - tau_d` the drive obeys `e_dot = A e + B v`
//! (eq. 13); the gain minimises `J = int (e' Q e + v' R v + 2 e' N v) dt` (eq. 14), `K = R^-1 (B' P + N')`
//! (eq. 15) with `P` the stabilising solution of the CARE (eq. 16, [`crate::riccati::care`]), and
//! the control law is eq. (17): `tau = K (sigma_d - sigma) + tau_d`.
//!
//! # Weights
//! `Q = diag(q_p I, q_v I)` on `[sigma_p; sigma_v]` ((m/s)^-2), `R = r I` on the two motor torques
//! ((N m)^-2), `N` = 0 unless given. Because `J_p`, `J_v` are isotropic, equal weights on the two
//! components of `sigma_p` mean equal weights on the two motor angles: `|sigma_p|^2 = (p f)^2 / 2 |psi|^2`.
//! The defaults follow Bryson's rule, `q = 1 / (acceptable value)^2`, used as a tuning dial:
//!
//! - `r = 1 / (1.27 N m)^2`: the default motor's rated torque;
//! - `q_p = 1 / (0.01 m/s)^2`: at `f = 1 Hz`, 0.01 m/s of `sigma_p` is 1.6 mm of `u`
//!   (`sigma_p,u = 2 pi f u`) or 0.24 rad at the motors (`|sigma_p| = (p f / sqrt 2) |psi|`);
//! - `q_v = 1 / (0.3 m/s)^2`: a light weight on `sigma_v`, which adds damping.
//!
//! Closed-loop poles of each drive on the default robot (own bodies; in brackets with the rest of
//! the robot reflected at the middle of the Adept cycle): `|s| / 2 pi` = 29-37 Hz (25-30 Hz) at
//! `f = 1 Hz`, 58-73 Hz (50-60 Hz) at 4 Hz, damping ratios 0.75-0.94. The bandwidth grows like
//! `sqrt f` because fixed weights on `sigma_p = 2 pi f u` tighten the physical tolerance as `1/f`:
//! the LQR stiffens at the faster cycles. This is comparable to the PID baseline's default 30 Hz
//! triple pole ([`crate::pid`]); [`LqrController::closed_loop_poles`] reports the poles. Change
//! them through [`LqrWeights`] (serde).

use faer::c64;
use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, SMatrix, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use pmc_kin::{Joints, PmcParams};

use crate::drive::{DriveModels, DriveOptions, DriveStateSpace, Normalisation, Sigma};
use crate::error::CtrlError;
use crate::linalg::{to_faer, to_smatrix};
use crate::riccati::care;

/// LQR weights in normalised units, per drive (both drives use the same weights).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrWeights {
    /// Weight on each component of `sigma_p` ((m/s)^-2).
    pub q_p: f64,
    /// Weight on each component of `sigma_v` ((m/s)^-2).
    pub q_v: f64,
    /// Weight on each motor torque ((N m)^-2).
    pub r: f64,
    /// Cross weight `N` (4x2, rows `[sp_u, sp_th, sv_u, sv_th]`, columns `[tau_L, tau_R]`,
    /// (m/s)^-1 (N m)^-1); `None` for zero. `[[Q, N], [N', R]]` should be positive semi-definite.
    pub n: Option<[[f64; 2]; 4]>,
}

impl Default for LqrWeights {
    fn default() -> Self {
        LqrWeights {
            q_p: 1.0 / (1.0e-2f64).powi(2),
            q_v: 1.0 / (0.3f64).powi(2),
            r: 1.0 / (1.27f64).powi(2),
            n: None,
        }
    }
}

impl LqrWeights {
    /// Check that the weights are finite and positive (`q_v` may be zero).
    pub fn validate(&self) -> Result<(), CtrlError> {
        for (k, v, allow_zero) in [
            ("q_p", self.q_p, false),
            ("q_v", self.q_v, true),
            ("r", self.r, false),
        ] {
            if !v.is_finite() || v < 0.0 || (!allow_zero && v == 0.0) {
                return Err(CtrlError::invalid(
                    format!("lqr.{k}"),
                    v,
                    if allow_zero {
                        "must be finite and >= 0"
                    } else {
                        "must be finite and > 0"
                    },
                ));
            }
        }
        if let Some(n) = &self.n {
            for (i, row) in n.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(CtrlError::invalid(
                            format!("lqr.n[{i}][{j}]"),
                            *v,
                            "must be finite",
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// `Q = diag(q_p, q_p, q_v, q_v)`.
    pub fn q(&self) -> Matrix4<f64> {
        Matrix4::from_diagonal(&Vector4::new(self.q_p, self.q_p, self.q_v, self.q_v))
    }

    /// `R = r I`.
    pub fn r(&self) -> Matrix2<f64> {
        Matrix2::identity() * self.r
    }

    /// `N` (zero if not given).
    pub fn n(&self) -> Matrix4x2<f64> {
        match &self.n {
            Some(n) => Matrix4x2::from_fn(|i, j| n[i][j]),
            None => Matrix4x2::zeros(),
        }
    }
}

/// The LQR of one C-drive.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveLqr {
    /// The drive's system (eq. 12b).
    pub system: DriveStateSpace,
    /// `Q` (4x4).
    pub q: Matrix4<f64>,
    /// `R` (2x2).
    pub r: Matrix2<f64>,
    /// `N` (4x2).
    pub n: Matrix4x2<f64>,
    /// `K = R^-1 (B' P + N')` (2x4, N m per m/s).
    pub k: Matrix2x4<f64>,
    /// The Riccati solution `P` (4x4).
    pub p: Matrix4<f64>,
    /// Eigenvalues of `A - B K` (1/s).
    pub poles: Vec<c64>,
    /// Relative residual of the CARE solution.
    pub residual: f64,
}

impl DriveLqr {
    /// Design on a drive's state-space model.
    pub fn design(system: &DriveStateSpace, weights: &LqrWeights) -> Result<Self, CtrlError> {
        weights.validate()?;
        let (q, r, n) = (weights.q(), weights.r(), weights.n());
        let nf = to_faer(&n);
        let sol = care(
            to_faer(&system.a).as_ref(),
            to_faer(&system.b).as_ref(),
            to_faer(&q).as_ref(),
            to_faer(&r).as_ref(),
            weights.n.as_ref().map(|_| nf.as_ref()),
        )?;
        // `care` of a 4x4 `A` and a 4x2 `B` gives a 2x4 `K` and a 4x4 `P`.
        let shape =
            |matrix, m: faer::MatRef<'_, f64>, expected: &str| CtrlError::DimensionMismatch {
                matrix,
                rows: m.nrows(),
                cols: m.ncols(),
                expected: expected.into(),
            };
        let k =
            to_smatrix::<2, 4>(sol.k.as_ref()).ok_or_else(|| shape("K", sol.k.as_ref(), "2x4"))?;
        let p =
            to_smatrix::<4, 4>(sol.p.as_ref()).ok_or_else(|| shape("P", sol.p.as_ref(), "4x4"))?;
        Ok(DriveLqr {
            system: *system,
            q,
            r,
            n,
            k,
            p,
            poles: sol.closed_loop_poles,
            residual: sol.residual,
        })
    }

    /// Eq. (17) for this drive: `tau = K (x_d - x) + tau_d` (N m), with `x = [sigma_p; sigma_v]`.
    pub fn torque(
        &self,
        x: &Vector4<f64>,
        x_d: &Vector4<f64>,
        tau_d: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.k * (x_d - x) + tau_d
    }
}

/// The robot's LQR: two independent drive designs, gain block-diagonal.
#[derive(Clone, Debug, PartialEq)]
pub struct LqrController {
    /// Normalisation (lead and cycle frequency).
    pub norm: Normalisation,
    /// The two drive designs.
    pub drives: [DriveLqr; 2],
    /// The gain in paper order (4x8): `tau = K (sigma_d - sigma) + tau_d` with
    /// `sigma = [sigma_p (4); sigma_v (4)]`, i.e. `K = [[Kp_1, 0, Kv_1, 0], [0, Kp_2, 0, Kv_2]]`.
    pub k: SMatrix<f64, 4, 8>,
}

impl LqrController {
    /// Design for a robot at cycle frequency `f` (Hz).
    pub fn design(
        params: &PmcParams,
        f: f64,
        weights: &LqrWeights,
        options: &DriveOptions,
    ) -> Result<Self, CtrlError> {
        let models = DriveModels::new(params, options)?;
        Self::from_models(&models, f, weights)
    }

    /// Design from given drive models at cycle frequency `f` (Hz).
    pub fn from_models(
        models: &DriveModels,
        f: f64,
        weights: &LqrWeights,
    ) -> Result<Self, CtrlError> {
        let norm = Normalisation::new(models.drives[0].p, f)?;
        let d0 = DriveLqr::design(&models.drives[0].state_space(f)?, weights)?;
        let d1 = DriveLqr::design(&models.drives[1].state_space(f)?, weights)?;
        let mut k = SMatrix::<f64, 4, 8>::zeros();
        for (i, d) in [&d0, &d1].into_iter().enumerate() {
            k.fixed_view_mut::<2, 2>(2 * i, 2 * i)
                .copy_from(&d.k.fixed_view::<2, 2>(0, 0));
            k.fixed_view_mut::<2, 2>(2 * i, 4 + 2 * i)
                .copy_from(&d.k.fixed_view::<2, 2>(0, 2));
        }
        Ok(LqrController {
            norm,
            drives: [d0, d1],
            k,
        })
    }

    /// Eq. (17): `tau = K (sigma_d - sigma) + tau_d` (N m), `sigma` and `sigma_d` in paper order.
    pub fn torque(&self, sigma: &Sigma, sigma_d: &Sigma, tau_d: &Vector4<f64>) -> Vector4<f64> {
        self.k * (sigma_d - sigma) + tau_d
    }

    /// Eq. (17) from motor angles and speeds: measured `psi`, `psi_d` (rad, rad/s), reference
    /// `psi_ref`, `psi_d_ref` and feed-forward `tau_d` (N m).
    pub fn torque_from_joints(
        &self,
        psi: &Joints,
        psi_d: &Joints,
        psi_ref: &Joints,
        psi_d_ref: &Joints,
        tau_d: &Joints,
    ) -> Joints {
        self.torque(
            &self.norm.sigma(psi, psi_d),
            &self.norm.sigma(psi_ref, psi_d_ref),
            tau_d,
        )
    }

    /// Eq. (17) with measured `sigma_p` and an estimated `sigma_v` (e.g. from the observer).
    pub fn torque_split(
        &self,
        sigma_p: &Vector4<f64>,
        sigma_v: &Vector4<f64>,
        sigma_d: &Sigma,
        tau_d: &Vector4<f64>,
    ) -> Vector4<f64> {
        self.torque(&crate::drive::stack(sigma_p, sigma_v), sigma_d, tau_d)
    }

    /// Closed-loop poles of both drives (1/s), drive 1 first.
    pub fn closed_loop_poles(&self) -> Vec<c64> {
        self.drives
            .iter()
            .flat_map(|d| d.poles.iter().copied())
            .collect()
    }

    /// Largest `|pole|` (rad/s) of both drives.
    pub fn fastest_pole(&self) -> f64 {
        self.closed_loop_poles()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max)
    }
}
