//! The C-drive model of the controller, eq. (10), the normalised variables of eq. (6-9, 18) and the
//! state-space form of eq. (12b)/(19).
//!
//! # C-drive model (eq. 10)
//! `M psi_dd + D psi_d = tau` per C-drive `i`, with `psi = [psi_iL, psi_iR]` (rad), `tau` (N m),
//! `M` (kg m^2) and `D` (N m s/rad) 2x2. Coulomb friction, gravity and the velocity-product terms
//! are left to the feed-forward `tau_d` of eq. (17).
//!
//! `M` is derived from the kinetic energy of the drive's own bodies, the same bodies and
//! parameters as `pmc-dyn` (bodies 0-7 of `pmc_dyn::bodies`), written in the drive outputs of
//! eq. (3b), `u = p (psi_L - psi_R) / (4 pi)` (m) and `chi = (psi_L + psi_R) / 2` (rad), with the
//! arm angle `theta = chi / G`:
//!
//! | body | motion | inertia | enters `M` as |
//! |------|--------|---------|----------------|
//! | screw L, R with motor rotor | turns at `psi_L`, `psi_R` about the drive axis | `J_s = k'I k + m |k x c|^2 + J_rotor` | `diag(J_sL, J_sR)` (not reflected) |
//! | nut assembly | translates `u`, turns `chi` | mass `m_n`; `J_n = k'I k + m_n |k x c|^2` | `m_n a_u a_u' + J_n a_chi a_chi'` |
//! | arm | translates `u`, turns `theta = chi / G` | mass `m_a`; `J_a = n'I n + m_a |n x c|^2` about the drive axis | `m_a a_u a_u' + J_a a_th a_th'` |
//!
//! with the rows of `d = J_C^-1 psi`: `a_u = (p / 4 pi) [1, -1]` (m/rad), `a_chi = [1/2, 1/2]`,
//! `a_th = a_chi / G`. Translation and rotation do not couple (the rotation axis is the direction of
//! translation, so `e . (k x rho) = 0`). In the drive outputs `d = [u, theta]` the same inertia
//! reads `J_C' M J_C = J_C' diag(J_s) J_C + diag(m_n + m_a, J_a + G^2 J_n)` ([`DriveModel::m_outputs`]):
//! the translating masses appear as they are, the screws' inertia is reflected through the lead
//! (`(2 pi / p)^2` per kg m^2 along `u`), the nut's through the gear (`G^2` along `theta`).
//!
//! With [`DriveOptions::limb_inertia_at`] set to a nominal pose, the rest of the robot (forearms,
//! peppermill with payload, and the other limb's bodies as far as they move with this drive) is
//! added as the 2x2 diagonal block of the full mass matrix `pmc_dyn::Dynamics::mass_matrix` at
//! that pose minus the drive's own `M`, so that `M` equals that block; the off-diagonal 2x2 blocks
//! (coupling between the drives) are dropped, as in the paper's two independent controllers.
//!
//! `D = c I` with `c = motor.viscous_damping` (N m s/rad) at each motor.
//!
//! # Normalised variables (eq. 6-9, 18)
//! Per drive `sigma_p = J_p psi = [2 pi f u, G p f theta]`, `J_p = (p f / 2) [[1, -1], [1, 1]]`,
//! and `sigma_v = J_v psi_d = sigma_p_dot / (2 pi f)`, `J_v = (p / 4 pi) [[1, -1], [1, 1]]`; both
//! `sigma_p` and `sigma_v` are in m/s (angles in rad, `p` in m per revolution, the cycle frequency
//! `f` in Hz), which is what makes the state dimensionally homogeneous. `J_p` and `J_v` are
//! isotropic (`sqrt 2` times a scaled rotation), so their weighted Frobenius condition number is 1
//! ([`crate::linalg::kappa_frobenius`]), whereas `J_C` of eq. (3b) mixes m and rad and
//! has `kappa_F(J_C) = ((2 pi)^2 + (p G)^2) / (4 pi p G)` per drive (2.3 for the default robot,
//! and it grows without bound as `p G` departs from `2 pi` m: it depends on the choice of units).
//!
//! # State space (eq. 12b / 19)
//! Per drive, state `x_i = [sigma_p,i (2); sigma_v,i (2)]` and input `tau_i = [tau_iL, tau_iR]`:
//! `A = T [[0, I], [0, -M^-1 D]] T^-1`, `B = T [[0], [M^-1]]`, `T = blockdiag(J_p, J_v)`, i.e.
//! `A = [[0, A12], [0, A22]]`, `B = [[0], [B2]]` with `A12 = J_p J_v^-1 = 2 pi f I` (1/s),
//! `A22 = -J_v M^-1 D J_v^-1` (1/s) and `B2 = J_v M^-1` (m/s^2 per N m).
//!
//! For both drives the paper's 8-state vector (eq. 8a) is ordered
//! `sigma = [sigma_p (4); sigma_v (4)] = [sp_1u, sp_1th, sp_2u, sp_2th, sv_1u, sv_1th, sv_2u, sv_2th]`
//! ("paper order"); stacking the per-drive states gives
//! `[x_1; x_2] = [sp_1u, sp_1th, sv_1u, sv_1th, sp_2u, sp_2th, sv_2u, sv_2th]` ("drive order").
//! [`RobotStateSpace`] is in paper order; [`to_paper_order`]/[`to_drive_order`] convert.

use std::f64::consts::PI;

use nalgebra::{Matrix2, Matrix4, Matrix4x2, SMatrix, SVector, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{Joints, Kinematics, PmcParams, Pose};

use crate::error::CtrlError;

/// 8-vector of the normalised state of both drives.
pub type Sigma = SVector<f64, 8>;

/// Options of the C-drive model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveOptions {
    /// Nominal pose `[x_c, y_c, z_c, phi]` (m, rad) at which the rest of the robot's inertia is
    /// reflected into each drive (the drive's diagonal block of the full mass matrix); `None`: the
    /// drive's own bodies only.
    pub limb_inertia_at: Option<[f64; 4]>,
}

impl DriveOptions {
    /// The drive's own bodies only.
    pub fn own_bodies() -> Self {
        DriveOptions {
            limb_inertia_at: None,
        }
    }
    /// Add the rest of the robot reflected at pose `x`.
    pub fn with_limb_inertia_at(x: Pose) -> Self {
        DriveOptions {
            limb_inertia_at: Some(x.into()),
        }
    }
}

/// The scalar inertias the own-body model of one drive is built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveInertia {
    /// Left screw with its motor's rotor, about the screw axis (kg m^2).
    pub screw_left: f64,
    /// Right screw with its motor's rotor (kg m^2).
    pub screw_right: f64,
    /// Mass translating with `u`: nut assembly and arm (kg).
    pub translating_mass: f64,
    /// Nut assembly about the drive axis, turning at `chi` (kg m^2).
    pub nut: f64,
    /// Arm about the drive axis, turning at `theta = chi / G` (kg m^2).
    pub arm: f64,
}

/// The model `M psi_dd + D psi_d = tau` of one C-drive (eq. 10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveModel {
    /// Drive index: 0 (C-drive 1, along +X) or 1 (C-drive 2, along +Y).
    pub drive: usize,
    /// Screw lead `p` (m/rev).
    pub p: f64,
    /// Gear ratio `G` (-).
    pub gear_ratio: f64,
    /// The inertias of the own-body model.
    pub inertia: DriveInertia,
    /// The drive's own bodies, `M_own` (kg m^2).
    pub m_own: Matrix2<f64>,
    /// The rest of the robot reflected at the nominal pose (zero without it) (kg m^2).
    pub m_limb: Matrix2<f64>,
    /// `M = M_own + M_limb` (kg m^2), symmetric positive definite.
    pub m: Matrix2<f64>,
    /// `D` (N m s/rad), diagonal.
    pub d: Matrix2<f64>,
}

/// Axial moment of inertia of a body turning about the fixed unit axis `k` (body frame) through
/// its frame origin: `k' I k + m |k x c|^2` (kg m^2).
fn axial(b: &pmc_kin::Body, k: [f64; 3]) -> f64 {
    let i = &b.inertia;
    let kk = nalgebra::Vector3::from(k);
    let im = nalgebra::Matrix3::from_fn(|r, c| i[r][c]);
    let c = nalgebra::Vector3::from(b.com);
    kk.dot(&(im * kk)) + b.mass * kk.cross(&c).norm_squared()
}

impl DriveModel {
    /// The model of drive `drive` (0 or 1) of a (validated) robot.
    pub fn new(
        params: &PmcParams,
        drive: usize,
        options: &DriveOptions,
    ) -> Result<Self, CtrlError> {
        if drive > 1 {
            return Err(CtrlError::invalid(
                "drive",
                drive as f64,
                "must be 0 (C-drive 1) or 1 (C-drive 2)",
            ));
        }
        let g = &params.geometry;
        let limb = &params.limb[drive];
        // Drive axis in the screw and nut frames (world-aligned): +X or +Y; arm axis: first frame axis.
        let e = if drive == 0 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let rotor = params.motor.rotor_inertia;
        let inertia = DriveInertia {
            screw_left: axial(&limb.screw_left, e) + rotor,
            screw_right: axial(&limb.screw_right, e) + rotor,
            translating_mass: limb.nut.mass + limb.arm.mass,
            nut: axial(&limb.nut, e),
            arm: axial(&limb.arm, [1.0, 0.0, 0.0]),
        };
        let m_own = own_mass_matrix(g.p, g.gear_ratio, &inertia);
        let mut m_limb = Matrix2::zeros();
        if let Some(x) = options.limb_inertia_at {
            let x = Pose::from(x);
            let kin = Kinematics::new(params);
            let cfg = kin.configuration(&x)?;
            let full = Dynamics::new(params).mass_matrix_at(&cfg);
            let block: Matrix2<f64> = full.fixed_view::<2, 2>(2 * drive, 2 * drive).into_owned();
            m_limb = block - m_own;
            m_limb = (m_limb + m_limb.transpose()) * 0.5;
        }
        let m = m_own + m_limb;
        let c = params.motor.viscous_damping;
        Ok(DriveModel {
            drive,
            p: g.p,
            gear_ratio: g.gear_ratio,
            inertia,
            m_own,
            m_limb,
            m,
            d: Matrix2::new(c, 0.0, 0.0, c),
        })
    }

    /// `J_C` of this drive (eq. 3b), `psi = J_C [u, theta]`: `[[2 pi / p, G], [-2 pi / p, G]]`
    /// ([`pmc_kin::kinematics::drive_j_c`]).
    pub fn j_c(&self) -> Matrix2<f64> {
        pmc_kin::kinematics::drive_j_c(self.p, self.gear_ratio)
    }

    /// The inertia in the drive outputs `d = [u, theta]`, `J_C' M J_C`: `[kg, kg m; kg m, kg m^2]`.
    pub fn m_outputs(&self) -> Matrix2<f64> {
        let j = self.j_c();
        j.transpose() * self.m * j
    }

    /// Inertia reflected at each motor, the diagonal of `M` (kg m^2): `J_m` of the PID tuning.
    pub fn motor_inertia(&self) -> Vector2<f64> {
        self.m.diagonal()
    }

    /// State-space form (eq. 12b) at cycle frequency `f` (Hz).
    pub fn state_space(&self, f: f64) -> Result<DriveStateSpace, CtrlError> {
        DriveStateSpace::new(&self.m, &self.d, self.p, f)
    }
}

/// `M_own` from the scalar inertias (see the module table).
fn own_mass_matrix(p: f64, gear: f64, i: &DriveInertia) -> Matrix2<f64> {
    let ku = p / (4.0 * PI);
    let a_u = Vector2::new(ku, -ku);
    let a_chi = Vector2::new(0.5, 0.5);
    let a_th = a_chi / gear;
    Matrix2::new(i.screw_left, 0.0, 0.0, i.screw_right)
        + a_u * a_u.transpose() * i.translating_mass
        + a_chi * a_chi.transpose() * i.nut
        + a_th * a_th.transpose() * i.arm
}

/// Both C-drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveModels {
    /// Drive 1 and drive 2.
    pub drives: [DriveModel; 2],
}

impl DriveModels {
    /// Both drive models of a (validated) robot.
    pub fn new(params: &PmcParams, options: &DriveOptions) -> Result<Self, CtrlError> {
        Ok(DriveModels {
            drives: [
                DriveModel::new(params, 0, options)?,
                DriveModel::new(params, 1, options)?,
            ],
        })
    }

    /// `blockdiag(M_1, M_2)` (kg m^2), acting on `Psi = [psi_1L, psi_1R, psi_2L, psi_2R]`.
    pub fn m(&self) -> Matrix4<f64> {
        blockdiag2(&self.drives[0].m, &self.drives[1].m)
    }

    /// `blockdiag(D_1, D_2)` (N m s/rad).
    pub fn d(&self) -> Matrix4<f64> {
        blockdiag2(&self.drives[0].d, &self.drives[1].d)
    }

    /// Reflected inertia at each of the four motors, the diagonal of `M` (kg m^2).
    pub fn motor_inertia(&self) -> Vector4<f64> {
        self.m().diagonal()
    }

    /// State-space form of both drives in paper order at cycle frequency `f` (Hz).
    pub fn state_space(&self, f: f64) -> Result<RobotStateSpace, CtrlError> {
        Ok(RobotStateSpace::from_drives(&[
            self.drives[0].state_space(f)?,
            self.drives[1].state_space(f)?,
        ]))
    }
}

/// `blockdiag(a, b)` of two 2x2 blocks.
pub fn blockdiag2(a: &Matrix2<f64>, b: &Matrix2<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<2, 2>(0, 0).copy_from(a);
    m.fixed_view_mut::<2, 2>(2, 2).copy_from(b);
    m
}

/// `J_p(p, f) = (p f / 2) [[1, -1], [1, 1]]` (m/s per rad), eq. (7) per drive: `sigma_p = J_p psi`.
pub fn j_p(p: f64, f: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, -1.0, 1.0, 1.0) * (p * f / 2.0)
}

/// `J_v(p) = (p / 4 pi) [[1, -1], [1, 1]]` (m/rad), eq. (8b) per drive: `sigma_v = J_v psi_d`.
pub fn j_v(p: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, -1.0, 1.0, 1.0) * (p / (4.0 * PI))
}

/// `J_p` for both drives, `blockdiag(J_p, J_p)` (eq. 7).
pub fn j_p4(p: f64, f: f64) -> Matrix4<f64> {
    let j = j_p(p, f);
    blockdiag2(&j, &j)
}

/// `J_v` for both drives, `blockdiag(J_v, J_v)` (eq. 8b).
pub fn j_v4(p: f64) -> Matrix4<f64> {
    let j = j_v(p);
    blockdiag2(&j, &j)
}

/// The normalisation of eq. (6-9) for both drives: lead `p` (m/rev) and cycle frequency `f` (Hz).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalisation {
    /// Screw lead `p` (m/rev).
    pub p: f64,
    /// Cycle frequency `f` (Hz).
    pub f: f64,
    jp: Matrix2<f64>,
    jv: Matrix2<f64>,
    jp_inv: Matrix2<f64>,
    jv_inv: Matrix2<f64>,
}

impl Normalisation {
    /// For lead `p` (m/rev) and cycle frequency `f` (Hz), both positive.
    pub fn new(p: f64, f: f64) -> Result<Self, CtrlError> {
        if !(p.is_finite() && p > 0.0) {
            return Err(CtrlError::invalid("p", p, "must be positive"));
        }
        if !(f.is_finite() && f > 0.0) {
            return Err(CtrlError::invalid(
                "f",
                f,
                "(cycle frequency, Hz) must be positive",
            ));
        }
        let (jp, jv) = (j_p(p, f), j_v(p));
        // `(k [[1, -1], [1, 1]])^-1 = [[1, 1], [-1, 1]] / (2 k)`: in closed form, refused when
        // `k` is so small or large (outside [1e-100, 1e100]; physical values are 1e-4 to 1e2)
        // that the matrix, its inverse or a product with them under- or overflows, e.g. for
        // `p f = 1e-300`, where the inverse does not exist in floating point.
        let inverse = |m: &Matrix2<f64>, key: &'static str, value: f64| {
            let k = m[(0, 0)];
            let inv = Matrix2::new(1.0, 1.0, -1.0, 1.0) / (2.0 * k);
            if (1e-100..=1e100).contains(&k) {
                Ok(inv)
            } else {
                Err(CtrlError::invalid(
                    key,
                    value,
                    "is out of the floating-point range of the normalisation (J_p, J_v or their inverses under- or overflow)",
                ))
            }
        };
        Ok(Normalisation {
            p,
            f,
            jp,
            jv,
            jp_inv: inverse(&jp, "p * f", p * f)?,
            jv_inv: inverse(&jv, "p", p)?,
        })
    }

    /// `J_p` per drive.
    pub fn j_p(&self) -> Matrix2<f64> {
        self.jp
    }
    /// `J_v` per drive.
    pub fn j_v(&self) -> Matrix2<f64> {
        self.jv
    }

    /// `sigma_p = J_p Psi` (m/s) for both drives, `[sp_1u, sp_1th, sp_2u, sp_2th]`.
    pub fn sigma_p(&self, psi: &Joints) -> Vector4<f64> {
        let a = self.jp * Vector2::new(psi[0], psi[1]);
        let b = self.jp * Vector2::new(psi[2], psi[3]);
        Vector4::new(a[0], a[1], b[0], b[1])
    }

    /// `sigma_v = J_v Psi_dot` (m/s) for both drives.
    pub fn sigma_v(&self, psi_d: &Joints) -> Vector4<f64> {
        let a = self.jv * Vector2::new(psi_d[0], psi_d[1]);
        let b = self.jv * Vector2::new(psi_d[2], psi_d[3]);
        Vector4::new(a[0], a[1], b[0], b[1])
    }

    /// `sigma = [sigma_p; sigma_v]` in paper order (eq. 9).
    pub fn sigma(&self, psi: &Joints, psi_d: &Joints) -> Sigma {
        stack(&self.sigma_p(psi), &self.sigma_v(psi_d))
    }

    /// Per-drive state `[sigma_p,i; sigma_v,i]` of drive `i` (0 or 1).
    pub fn drive_state(&self, i: usize, psi: &Joints, psi_d: &Joints) -> Vector4<f64> {
        let sp = self.jp * Vector2::new(psi[2 * i], psi[2 * i + 1]);
        let sv = self.jv * Vector2::new(psi_d[2 * i], psi_d[2 * i + 1]);
        Vector4::new(sp[0], sp[1], sv[0], sv[1])
    }

    /// Motor angles from `sigma_p` (rad).
    pub fn psi_from_sigma_p(&self, sp: &Vector4<f64>) -> Joints {
        let a = self.jp_inv * Vector2::new(sp[0], sp[1]);
        let b = self.jp_inv * Vector2::new(sp[2], sp[3]);
        Joints::new(a[0], a[1], b[0], b[1])
    }

    /// Motor speeds from `sigma_v` (rad/s).
    pub fn psi_d_from_sigma_v(&self, sv: &Vector4<f64>) -> Joints {
        let a = self.jv_inv * Vector2::new(sv[0], sv[1]);
        let b = self.jv_inv * Vector2::new(sv[2], sv[3]);
        Joints::new(a[0], a[1], b[0], b[1])
    }
}

/// Paper-order index of each drive-order index: `paper[PAPER_FROM_DRIVE[k]] = drive[k]`.
/// Drive order `[sp_1 (2), sv_1 (2), sp_2 (2), sv_2 (2)]`, paper order `[sp_1, sp_2, sv_1, sv_2]`.
pub const PAPER_FROM_DRIVE: [usize; 8] = [0, 1, 4, 5, 2, 3, 6, 7];

/// Drive order `[x_1; x_2]` to paper order `[sigma_p; sigma_v]`.
pub fn to_paper_order(x: &Sigma) -> Sigma {
    let mut s = Sigma::zeros();
    for (k, &p) in PAPER_FROM_DRIVE.iter().enumerate() {
        s[p] = x[k];
    }
    s
}

/// Paper order `[sigma_p; sigma_v]` to drive order `[x_1; x_2]`.
pub fn to_drive_order(s: &Sigma) -> Sigma {
    let mut x = Sigma::zeros();
    for (k, &p) in PAPER_FROM_DRIVE.iter().enumerate() {
        x[k] = s[p];
    }
    x
}

/// State-space form of one drive, eq. (12b)/(19): `x_dot = A x + B tau`,
/// `x = [sigma_p (2); sigma_v (2)]` (m/s), `tau` (N m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveStateSpace {
    /// Cycle frequency `f` (Hz).
    pub f: f64,
    /// Screw lead `p` (m/rev).
    pub p: f64,
    /// `A = [[0, A12], [0, A22]]` (1/s).
    pub a: Matrix4<f64>,
    /// `B = [[0], [B2]]` (m/s^2 per N m).
    pub b: Matrix4x2<f64>,
    /// `A12 = 2 pi f I` (1/s).
    pub a12: Matrix2<f64>,
    /// `A22 = -J_v M^-1 D J_v^-1` (1/s).
    pub a22: Matrix2<f64>,
    /// `B2 = J_v M^-1` (m/s^2 per N m).
    pub b2: Matrix2<f64>,
}

impl DriveStateSpace {
    /// From the drive's `M`, `D`, lead `p` (m/rev) and cycle frequency `f` (Hz), by the definition
    /// `A = T [[0, I], [0, -M^-1 D]] T^-1`, `B = T [[0], [M^-1]]`, `T = blockdiag(J_p, J_v)`.
    pub fn new(m: &Matrix2<f64>, d: &Matrix2<f64>, p: f64, f: f64) -> Result<Self, CtrlError> {
        let norm = Normalisation::new(p, f)?;
        let minv = m.try_inverse().ok_or(CtrlError::Singular {
            what: "drive inertia M",
        })?;
        // `J^*` of eq. (18), `[sigma_p; sigma_v] = J^* [psi; psi_d]`.
        let t = blockdiag2(&norm.jp, &norm.jv);
        let t_inv = t.try_inverse().ok_or(CtrlError::Singular {
            what: "blockdiag(J_p, J_v)",
        })?;
        let mut a0 = Matrix4::zeros();
        a0.fixed_view_mut::<2, 2>(0, 2)
            .copy_from(&Matrix2::identity());
        a0.fixed_view_mut::<2, 2>(2, 2).copy_from(&(-minv * d));
        let mut b0 = Matrix4x2::zeros();
        b0.fixed_view_mut::<2, 2>(2, 0).copy_from(&minv);
        let a = t * a0 * t_inv;
        let b = t * b0;
        Ok(DriveStateSpace {
            f,
            p,
            a,
            b,
            a12: a.fixed_view::<2, 2>(0, 2).into_owned(),
            a22: a.fixed_view::<2, 2>(2, 2).into_owned(),
            b2: b.fixed_view::<2, 2>(2, 0).into_owned(),
        })
    }
}

/// State-space form of both drives in paper order (eq. 12b): `sigma_dot = A sigma + B tau`,
/// `sigma = [sigma_p (4); sigma_v (4)]`, `tau = [tau_1L, tau_1R, tau_2L, tau_2R]`;
/// `A = [[0, 2 pi f I], [0, blockdiag(A22_1, A22_2)]]`, `B = [[0], [blockdiag(B2_1, B2_2)]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotStateSpace {
    /// `A` (8x8, 1/s), paper order.
    pub a: SMatrix<f64, 8, 8>,
    /// `B` (8x4, m/s^2 per N m), paper order.
    pub b: SMatrix<f64, 8, 4>,
    /// The two per-drive systems.
    pub drives: [DriveStateSpace; 2],
}

impl RobotStateSpace {
    /// Assemble from the per-drive systems.
    pub fn from_drives(drives: &[DriveStateSpace; 2]) -> Self {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SMatrix::<f64, 8, 4>::zeros();
        for (i, ds) in drives.iter().enumerate() {
            a.fixed_view_mut::<2, 2>(2 * i, 4 + 2 * i)
                .copy_from(&ds.a12);
            a.fixed_view_mut::<2, 2>(4 + 2 * i, 4 + 2 * i)
                .copy_from(&ds.a22);
            b.fixed_view_mut::<2, 2>(4 + 2 * i, 2 * i).copy_from(&ds.b2);
        }
        RobotStateSpace {
            a,
            b,
            drives: *drives,
        }
    }

    /// `A` in drive order, `blockdiag(A_1, A_2)`.
    pub fn a_drive_order(&self) -> SMatrix<f64, 8, 8> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        a.fixed_view_mut::<4, 4>(0, 0).copy_from(&self.drives[0].a);
        a.fixed_view_mut::<4, 4>(4, 4).copy_from(&self.drives[1].a);
        a
    }

    /// `B` in drive order, `blockdiag(B_1, B_2)`.
    pub fn b_drive_order(&self) -> SMatrix<f64, 8, 4> {
        let mut b = SMatrix::<f64, 8, 4>::zeros();
        b.fixed_view_mut::<4, 2>(0, 0).copy_from(&self.drives[0].b);
        b.fixed_view_mut::<4, 2>(4, 2).copy_from(&self.drives[1].b);
        b
    }
}

/// `[sigma_p; sigma_v]` (eq. 9) from its two halves.
pub fn stack(sigma_p: &Vector4<f64>, sigma_v: &Vector4<f64>) -> Sigma {
    let mut s = Sigma::zeros();
    s.fixed_rows_mut::<4>(0).copy_from(sigma_p);
    s.fixed_rows_mut::<4>(4).copy_from(sigma_v);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_model_matches_pmc_dyn_bodies() {
        let params = PmcParams::default();
        let dynm = Dynamics::new(&params);
        let kin = Kinematics::new(&params);
        let cfg = kin
            .configuration(&Pose::new(0.30, 0.30, -0.42, 1.0))
            .unwrap();
        let states = dynm.bodies.states(&cfg);
        for i in 0..2 {
            let dm = DriveModel::new(&params, i, &DriveOptions::own_bodies()).unwrap();
            let mut m = Matrix4::zeros();
            for b in [2 * i, 2 * i + 1, 4 + i, 6 + i] {
                let s = &states.body[b];
                m += s.omega_row.transpose() * s.omega_row * s.axial_inertia
                    + s.velocity.transpose() * s.velocity * dynm.bodies.bodies[b].mass;
            }
            let block: Matrix2<f64> = m.fixed_view::<2, 2>(2 * i, 2 * i).into_owned();
            assert!(
                (block - dm.m_own).norm() <= 1e-13 * dm.m_own.norm(),
                "{block} vs {}",
                dm.m_own
            );
            // The drive's own bodies do not reach the other drive's block.
            assert!(m.fixed_view::<2, 2>(2 - 2 * i, 2 - 2 * i).norm() < 1e-15);
        }
    }
}
