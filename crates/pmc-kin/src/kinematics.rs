//! Exact kinematics of the PMC, eq. (3) of the paper (`docs/theory.md`, *Kinematics*).
//!
//! Symbols:
//! - pose `x = [x_c, y_c, z_c, phi]` (m, m, m, rad): the gripper reference point and the
//!   peppermill's turn about +Z;
//! - C-drive outputs `d = [u_1, theta_1, u_2, theta_2]` (m, rad, m, rad);
//! - motor angles `Psi = [psi_1L, psi_1R, psi_2L, psi_2R]` (rad), `Psi = J_C d` (eq. 3a-b).
//!
//! Limb `i` is a planar 2R chain in the plane normal to its drive axis. In that plane the
//! collar sits at `P_i = (a_i, h_i)` relative to the drive axis, with `a_1 = y_c`, `a_2 = x_c`
//! (plus the collar's lateral offset) and `h_i = z_c + (-1)^i q phi / (2 pi)` (plus the collar's
//! vertical offset, minus the axis height), eq. (3d). The arm of length `r` points at the
//! in-plane angle `vartheta_i = alpha_i + s_i beta_i` (eq. 3c), the elbow is
//! `E_i = r (cos vartheta_i, sin vartheta_i)` and the forearm is `w_i = P_i - E_i`, `|w_i| = l`.
//! The drive rotations are `theta_1 = vartheta_1` and `theta_2 = 2 pi - vartheta_2` (eq. 3b),
//! since limb 2's in-plane angle turns about `-Y`.
//!
//! Rates follow from the loop-closure `|P - E|^2 = l^2` rather than from differentiating
//! `atan2`/`acos`: with `D = E x P` (planar cross product, m^2),
//! `vartheta_dot = (w . P_dot) / D` and
//! `vartheta_ddot = (w . P_ddot + vartheta_dot^2 (w . E) + |P_dot - E_dot|^2) / D`.

use nalgebra::{Matrix2, Matrix4, RowVector4, Vector2, Vector4};
use std::f64::consts::PI;

use crate::error::{KinError, Singularity};
use crate::params::PmcParams;

/// Pose `[x_c, y_c, z_c, phi]` (m, m, m, rad).
pub type Pose = Vector4<f64>;
/// Motor angles `[psi_1L, psi_1R, psi_2L, psi_2R]` (rad), or their rates and accelerations.
pub type Joints = Vector4<f64>;

/// `J_C` of one C-drive (eq. 3b), `[psi_iL, psi_iR] = J_C [u_i, theta_i]`:
/// `[[2 pi / p, G], [-2 pi / p, G]]` (rad/m, -), with the screw lead `p` (m/rev) and the gear
/// ratio `G` (-). The one definition of `J_C`: [`Kinematics::j_c`] stacks it for both drives,
/// the controller's drive model (`pmc_ctrl::DriveModel::j_c`) uses it per drive.
pub fn drive_j_c(p: f64, gear_ratio: f64) -> Matrix2<f64> {
    let a = 2.0 * PI / p;
    Matrix2::new(a, gear_ratio, -a, gear_ratio)
}

/// Poses closer to a singularity than this (sine of the relevant angle) are rejected.
pub const SINGULARITY_TOLERANCE: f64 = 1e-6;

/// Geometry of one limb as kinematics needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimbGeometry {
    /// Assembly-mode sign `s_i` (+1 or -1) in front of `beta_i`.
    pub sign: f64,
    /// Height of the drive axis (m).
    pub axis_height: f64,
    /// Collar offset in the limb plane `[along a_i, along Z]` (m).
    pub collar_offset: [f64; 2],
}

/// The PMC's kinematic model: the constants of eq. (3), taken from [`PmcParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Arm length `r` (m).
    pub r: f64,
    /// Forearm length `l` (m).
    pub l: f64,
    /// C-drive screw lead `p` (m/rev).
    pub p: f64,
    /// Peppermill screw lead `q` (m/rev).
    pub q: f64,
    /// Gear ratio `G` (-).
    pub gear_ratio: f64,
    /// Limb 1 and limb 2.
    pub limbs: [LimbGeometry; 2],
}

/// Planar geometry of one limb at one pose, in its limb plane relative to the drive axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimbConfig {
    /// Collar position `P = (a, h)` (m).
    pub collar: Vector2<f64>,
    /// Elbow position `E = r (cos vartheta, sin vartheta)` (m).
    pub elbow: Vector2<f64>,
    /// In-plane arm angle `vartheta` (rad), measured from `a_i` towards `Z`.
    pub vartheta: f64,
    /// `D = E x P` (m^2); zero at the workspace boundary.
    pub cross: f64,
}

impl LimbConfig {
    /// Forearm vector `w = P - E` (m), of length `l`.
    pub fn forearm(&self) -> Vector2<f64> {
        self.collar - self.elbow
    }
    /// Gradient of `vartheta` with respect to the collar position, `w / D` (rad/m).
    pub fn gradient(&self) -> Vector2<f64> {
        self.forearm() / self.cross
    }
}

/// The full kinematic configuration at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Configuration {
    /// Pose `[x_c, y_c, z_c, phi]` (m, rad).
    pub pose: Pose,
    /// C-drive outputs `d = [u_1, theta_1, u_2, theta_2]` (m, rad).
    pub d: Vector4<f64>,
    /// Motor angles `Psi` (rad).
    pub psi: Joints,
    /// Limb 1 and limb 2 in their planes.
    pub limbs: [LimbConfig; 2],
}

/// Motor angles, speeds and accelerations at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    /// `Psi` (rad).
    pub psi: Joints,
    /// `Psi_dot` (rad/s).
    pub psi_d: Joints,
    /// `Psi_ddot` (rad/s^2).
    pub psi_dd: Joints,
}

/// Which of the two forward-kinematics candidates of a limb to take.
#[derive(Clone, Copy, Debug)]
enum Branch {
    /// The one of the robot's assembly mode (collar below the elbow if both are).
    Mode,
    /// The one of the robot's assembly mode nearest these collar heights `[h_1, h_2]` (m).
    Near([f64; 2]),
}

/// `+1` for limb 1 (`theta_1 = vartheta_1`), `-1` for limb 2 (`theta_2 = 2 pi - vartheta_2`).
const THETA_SIGN: [f64; 2] = [1.0, -1.0];
const THETA_OFFSET: [f64; 2] = [0.0, 2.0 * PI];

/// [`KinError::Overflow`] unless every value of a result is finite.
fn check_result(
    what: &'static str,
    at: &Vector4<f64>,
    values: &Vector4<f64>,
) -> Result<(), KinError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(KinError::Overflow {
            what,
            at: (*at).into(),
        })
    }
}

/// [`KinError::Overflow`] unless both limbs' geometry (elbow, collar, `D`, the Jacobian's
/// gradient `w / D`) is finite.
fn check_limbs(at: &Vector4<f64>, limbs: &[LimbConfig; 2]) -> Result<(), KinError> {
    for l in limbs {
        let g = l.gradient();
        let v = Vector4::new(l.elbow.x, l.elbow.y, g.x, g.y);
        check_result("limb geometry (elbow, w / D)", at, &v)?;
    }
    Ok(())
}

fn planar_cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

impl Kinematics {
    /// The kinematic constants of a (validated) parameter set.
    pub fn new(params: &PmcParams) -> Self {
        let g = &params.geometry;
        let limb = |i: usize| LimbGeometry {
            sign: params.limb[i].assembly_mode.sign(),
            axis_height: params.limb[i].axis_height,
            collar_offset: params.limb[i].collar_offset,
        };
        Kinematics {
            r: g.r,
            l: g.l,
            p: g.p,
            q: g.q,
            gear_ratio: g.gear_ratio,
            limbs: [limb(0), limb(1)],
        }
    }

    /// `q / (2 pi)`: collar height change per radian of `phi` (m/rad).
    pub fn c(&self) -> f64 {
        self.q / (2.0 * PI)
    }

    /// Collar position of limb `i` (0 or 1) in its plane at pose `x` (m).
    pub fn collar(&self, i: usize, x: &Pose) -> Vector2<f64> {
        let g = &self.limbs[i];
        let (a, sign) = if i == 0 { (x[1], -1.0) } else { (x[0], 1.0) };
        Vector2::new(
            a + g.collar_offset[0],
            x[2] + g.collar_offset[1] + sign * self.c() * x[3] - g.axis_height,
        )
    }

    /// Rate of the collar position of limb `i` for a pose rate `xd` (eq. 3d differentiated).
    pub fn collar_rate(&self, i: usize, xd: &Pose) -> Vector2<f64> {
        if i == 0 {
            Vector2::new(xd[1], xd[2] - self.c() * xd[3])
        } else {
            Vector2::new(xd[0], xd[2] + self.c() * xd[3])
        }
    }

    /// `J_C` of eq. (3b) for both drives, `Psi = J_C d`: `blockdiag(J_C,1, J_C,2)` of
    /// [`drive_j_c`] (the two drives share `p` and `G`).
    pub fn j_c(&self) -> Matrix4<f64> {
        let j = drive_j_c(self.p, self.gear_ratio);
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&j);
        m.fixed_view_mut::<2, 2>(2, 2).copy_from(&j);
        m
    }

    /// `d = J_C^-1 Psi`: `u_i = p (psi_iL - psi_iR) / (4 pi)`, `theta_i = (psi_iL + psi_iR) / (2 G)`.
    pub fn drive_outputs(&self, psi: &Joints) -> Vector4<f64> {
        let k = self.p / (4.0 * PI);
        let g = 2.0 * self.gear_ratio;
        Vector4::new(
            k * (psi[0] - psi[1]),
            (psi[0] + psi[1]) / g,
            k * (psi[2] - psi[3]),
            (psi[2] + psi[3]) / g,
        )
    }

    /// Motor angles from the drive outputs, `Psi = J_C d`.
    pub fn motor_angles(&self, d: &Vector4<f64>) -> Joints {
        self.j_c() * d
    }

    /// Inverse kinematics, eq. (3): the full configuration at pose `x`.
    ///
    /// Errors: a non-finite pose, a collar out of reach ([`KinError::Unreachable`]), a pose within
    /// [`SINGULARITY_TOLERANCE`] of a singularity ([`KinError::Singular`]).
    pub fn configuration(&self, x: &Pose) -> Result<Configuration, KinError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(KinError::NonFinite {
                what: "pose",
                values: (*x).into(),
            });
        }
        let limbs = [self.limb_ik(0, x)?, self.limb_ik(1, x)?];
        let d = Vector4::new(
            x[0],
            THETA_OFFSET[0] + THETA_SIGN[0] * limbs[0].vartheta,
            x[1],
            THETA_OFFSET[1] + THETA_SIGN[1] * limbs[1].vartheta,
        );
        let psi = self.motor_angles(&d);
        // Finite for a reachable pose of a robot of sensible size; a backstop for extreme
        // constants (any finite value is a valid parameter).
        check_result("motor angles", x, &psi)?;
        check_limbs(x, &limbs)?;
        Ok(Configuration {
            pose: *x,
            d,
            psi,
            limbs,
        })
    }

    fn limb_ik(&self, i: usize, x: &Pose) -> Result<LimbConfig, KinError> {
        let (r, l) = (self.r, self.l);
        let p = self.collar(i, x);
        let k = p.norm();
        let (k_min, k_max) = ((r - l).abs(), r + l);
        if !(k > k_min && k < k_max) {
            return Err(KinError::Unreachable {
                limb: i + 1,
                pose: (*x).into(),
                k,
                k_min,
                k_max,
            });
        }
        let cos_beta = ((r * r - l * l + k * k) / (2.0 * r * k)).clamp(-1.0, 1.0);
        let beta = cos_beta.acos();
        let singular = |kind| KinError::Singular {
            limb: i + 1,
            pose: (*x).into(),
            kind,
        };
        if beta.sin() < SINGULARITY_TOLERANCE {
            return Err(singular(Singularity::Boundary));
        }
        let vartheta = p.y.atan2(p.x) + self.limbs[i].sign * beta;
        let elbow = Vector2::new(r * vartheta.cos(), r * vartheta.sin());
        let w = p - elbow;
        if w.y.abs() < SINGULARITY_TOLERANCE * l {
            return Err(singular(Singularity::Parallel));
        }
        Ok(LimbConfig {
            collar: p,
            elbow,
            vartheta,
            cross: planar_cross(&elbow, &p),
        })
    }

    /// Inverse kinematics: motor angles at pose `x` (rad).
    pub fn inverse(&self, x: &Pose) -> Result<Joints, KinError> {
        self.configuration(x).map(|c| c.psi)
    }

    /// Closed-form forward kinematics: the pose with motor angles `psi`, in the robot's assembly
    /// mode. Per limb, the collar lies on a vertical line of the limb plane (`a_i` is known from
    /// the other drive's translation) and on the circle of radius `l` about the elbow; of the two
    /// intersections the one of the assembly mode is taken (the one below the elbow if both are of
    /// that mode, as for a hanging peppermill; use [`Kinematics::forward_near`] to choose by
    /// continuity instead).
    pub fn forward(&self, psi: &Joints) -> Result<Configuration, KinError> {
        self.forward_branch(psi, Branch::Mode)
    }

    /// Forward kinematics choosing, per limb, the intersection of the robot's assembly mode
    /// nearest to the collar heights of a reference pose `x_ref` (for tracking a motion by
    /// continuity); an intersection of the other mode is never taken, as its pose would not have
    /// these motor angles in this robot's assembly mode.
    pub fn forward_near(&self, psi: &Joints, x_ref: &Pose) -> Result<Configuration, KinError> {
        let h = [self.collar(0, x_ref).y, self.collar(1, x_ref).y];
        self.forward_branch(psi, Branch::Near(h))
    }

    fn forward_branch(&self, psi: &Joints, branch: Branch) -> Result<Configuration, KinError> {
        if !psi.iter().all(|v| v.is_finite()) {
            return Err(KinError::NonFinite {
                what: "motor angles",
                values: (*psi).into(),
            });
        }
        let d = self.drive_outputs(psi);
        let (x_c, y_c) = (d[0], d[2]);
        let mut heights = [0.0; 2];
        let mut elbows = [(0.0, Vector2::zeros()); 2];
        for (i, height) in heights.iter_mut().enumerate() {
            let g = &self.limbs[i];
            let vartheta = (d[1 + 2 * i] - THETA_OFFSET[i]) * THETA_SIGN[i];
            let e = Vector2::new(self.r * vartheta.cos(), self.r * vartheta.sin());
            elbows[i] = (vartheta, e);
            let a = if i == 0 { y_c } else { x_c } + g.collar_offset[0];
            let disc = self.l * self.l - (a - e.x).powi(2);
            let err = |reason| KinError::NotAssemblable {
                limb: i + 1,
                psi: (*psi).into(),
                reason,
            };
            if !(disc > 0.0) {
                return Err(err("the forearm cannot reach the collar's vertical line"));
            }
            let s = disc.sqrt();
            let of_mode = |h: f64| -(e.x * h - e.y * a).signum() == g.sign;
            let (below, above) = (e.y - s, e.y + s);
            *height = match branch {
                Branch::Mode => match (of_mode(below), of_mode(above)) {
                    (true, _) => below,
                    (false, true) => above,
                    (false, false) => {
                        return Err(err("both intersections belong to the other assembly mode"))
                    }
                },
                // Only intersections of the assembly mode have these motor angles once
                // `configuration` recomputes the IK in that mode; of those, the nearest.
                Branch::Near(h_ref) => match (of_mode(below), of_mode(above)) {
                    (true, true) if (below - h_ref[i]).abs() <= (above - h_ref[i]).abs() => below,
                    (true, true) => above,
                    (true, false) => below,
                    (false, true) => above,
                    (false, false) => {
                        return Err(err("both intersections belong to the other assembly mode"))
                    }
                },
            };
        }
        // h_1 = z - c phi + off_1 - ax_1, h_2 = z + c phi + off_2 - ax_2.
        let g = &self.limbs;
        let h1 = heights[0] - g[0].collar_offset[1] + g[0].axis_height;
        let h2 = heights[1] - g[1].collar_offset[1] + g[1].axis_height;
        let pose = Pose::new(x_c, y_c, 0.5 * (h1 + h2), (h2 - h1) / (2.0 * self.c()));
        // Assemble the configuration directly (no second, inverse pass): the motor angles are
        // kept exactly as given, multi-turn included.
        let mut limbs = [LimbConfig {
            collar: Vector2::zeros(),
            elbow: Vector2::zeros(),
            vartheta: 0.0,
            cross: 0.0,
        }; 2];
        for (i, limb) in limbs.iter_mut().enumerate() {
            let (vartheta, elbow) = elbows[i];
            let collar = self.collar(i, &pose);
            let cross = planar_cross(&elbow, &collar);
            let singular = |kind| KinError::Singular {
                limb: i + 1,
                pose: pose.into(),
                kind,
            };
            // sin(beta) = |E x P| / (r k).
            if cross.abs() < SINGULARITY_TOLERANCE * self.r * collar.norm() {
                return Err(singular(Singularity::Boundary));
            }
            if (collar.y - elbow.y).abs() < SINGULARITY_TOLERANCE * self.l {
                return Err(singular(Singularity::Parallel));
            }
            *limb = LimbConfig {
                collar,
                elbow,
                vartheta,
                cross,
            };
        }
        check_result("pose", psi, &pose)?;
        check_limbs(psi, &limbs)?;
        Ok(Configuration {
            pose,
            d,
            psi: *psi,
            limbs,
        })
    }

    /// Row of `d vartheta_i / d x` (rad/m, rad/rad).
    fn vartheta_row(&self, i: usize, limb: &LimbConfig) -> RowVector4<f64> {
        let g = limb.gradient();
        let c = self.c();
        if i == 0 {
            RowVector4::new(0.0, g.x, g.y, -c * g.y)
        } else {
            RowVector4::new(g.x, 0.0, g.y, c * g.y)
        }
    }

    /// Jacobian of the drive outputs `d` with respect to the pose, `J_d = d d / d x`.
    pub fn drive_jacobian(&self, cfg: &Configuration) -> Matrix4<f64> {
        let mut j = Matrix4::zeros();
        j[(0, 0)] = 1.0;
        j[(2, 1)] = 1.0;
        j.set_row(1, &(self.vartheta_row(0, &cfg.limbs[0]) * THETA_SIGN[0]));
        j.set_row(3, &(self.vartheta_row(1, &cfg.limbs[1]) * THETA_SIGN[1]));
        j
    }

    /// The Jacobian `J = d Psi / d x = J_C J_d` (rad/m in the first three columns, rad/rad in the
    /// last), so that `Psi_dot = J x_dot`.
    pub fn jacobian(&self, cfg: &Configuration) -> Matrix4<f64> {
        self.j_c() * self.drive_jacobian(cfg)
    }

    /// `J^-1` in closed form: `x_dot = J^-1 Psi_dot`.
    pub fn jacobian_inverse(&self, cfg: &Configuration) -> Matrix4<f64> {
        // Inverse of J_d: x = u_1, y = u_2; h_i from vartheta_i and a_i; then z and phi.
        let [g1, g2] = [cfg.limbs[0].gradient(), cfg.limbs[1].gradient()];
        // dh_1/dd and dh_2/dd, with d = [u1, theta1, u2, theta2].
        let dh1 = RowVector4::new(0.0, THETA_SIGN[0] / g1.y, -g1.x / g1.y, 0.0);
        let dh2 = RowVector4::new(-g2.x / g2.y, 0.0, 0.0, THETA_SIGN[1] / g2.y);
        let mut jd_inv = Matrix4::zeros();
        jd_inv[(0, 0)] = 1.0;
        jd_inv[(1, 2)] = 1.0;
        jd_inv.set_row(2, &((dh1 + dh2) * 0.5));
        jd_inv.set_row(3, &((dh2 - dh1) / (2.0 * self.c())));
        let k = self.p / (4.0 * PI);
        let g = 0.5 / self.gear_ratio;
        let jc_inv = Matrix4::new(
            k, -k, 0.0, 0.0, g, g, 0.0, 0.0, 0.0, 0.0, k, -k, 0.0, 0.0, g, g,
        );
        jd_inv * jc_inv
    }

    /// Time derivative of the Jacobian, `J_dot` along the pose rate `xd`, in closed form.
    pub fn jacobian_dot(&self, cfg: &Configuration, xd: &Pose) -> Matrix4<f64> {
        let mut jd_dot = Matrix4::zeros();
        let c = self.c();
        for i in 0..2 {
            let limb = &cfg.limbs[i];
            let pd = self.collar_rate(i, xd);
            let w = limb.forearm();
            let vd = limb.gradient().dot(&pd);
            let ed = perp(&limb.elbow) * vd;
            let wd = pd - ed;
            let dd = planar_cross(&ed, &limb.collar) + planar_cross(&limb.elbow, &pd);
            let gd = (wd * limb.cross - w * dd) / (limb.cross * limb.cross);
            let row = if i == 0 {
                RowVector4::new(0.0, gd.x, gd.y, -c * gd.y)
            } else {
                RowVector4::new(gd.x, 0.0, gd.y, c * gd.y)
            };
            jd_dot.set_row(1 + 2 * i, &(row * THETA_SIGN[i]));
        }
        self.j_c() * jd_dot
    }

    /// In-plane arm rates and accelerations `(vartheta_dot, vartheta_ddot)` of limb `i` for pose
    /// rate and acceleration `xd`, `xdd` (exact, from the loop closure).
    pub fn arm_rates(&self, i: usize, cfg: &Configuration, xd: &Pose, xdd: &Pose) -> (f64, f64) {
        let limb = &cfg.limbs[i];
        let (pd, pdd) = (self.collar_rate(i, xd), self.collar_rate(i, xdd));
        let w = limb.forearm();
        let vd = w.dot(&pd) / limb.cross;
        let wd = pd - perp(&limb.elbow) * vd;
        let vdd = (w.dot(&pdd) + vd * vd * w.dot(&limb.elbow) + wd.norm_squared()) / limb.cross;
        (vd, vdd)
    }

    /// Velocity and acceleration maps: motor angles, speeds and accelerations for a pose, its
    /// rate and its acceleration (`Psi_dot = J x_dot`, `Psi_ddot = J x_ddot + J_dot x_dot`,
    /// evaluated through the loop closure).
    pub fn joint_state(&self, x: &Pose, xd: &Pose, xdd: &Pose) -> Result<JointState, KinError> {
        for (what, v) in [("pose rate", xd), ("pose acceleration", xdd)] {
            if !v.iter().all(|v| v.is_finite()) {
                return Err(KinError::NonFinite {
                    what,
                    values: (*v).into(),
                });
            }
        }
        let cfg = self.configuration(x)?;
        let js = self.joint_state_at(&cfg, xd, xdd);
        // Finite rates can overflow through the velocity maps (near a singularity, or rates
        // too large by orders of magnitude).
        check_result("motor speeds", x, &js.psi_d)?;
        check_result("motor accelerations", x, &js.psi_dd)?;
        Ok(js)
    }

    /// The velocity and acceleration maps at a known configuration (no inverse kinematics).
    pub fn joint_state_at(&self, cfg: &Configuration, xd: &Pose, xdd: &Pose) -> JointState {
        let (v1, a1) = self.arm_rates(0, cfg, xd, xdd);
        let (v2, a2) = self.arm_rates(1, cfg, xd, xdd);
        let d_d = Vector4::new(xd[0], THETA_SIGN[0] * v1, xd[1], THETA_SIGN[1] * v2);
        let d_dd = Vector4::new(xdd[0], THETA_SIGN[0] * a1, xdd[1], THETA_SIGN[1] * a2);
        let jc = self.j_c();
        JointState {
            psi: cfg.psi,
            psi_d: jc * d_d,
            psi_dd: jc * d_dd,
        }
    }

    /// Pose rate from motor speeds, `x_dot = J^-1 Psi_dot`.
    pub fn pose_rate(&self, cfg: &Configuration, psi_d: &Joints) -> Pose {
        self.jacobian_inverse(cfg) * psi_d
    }

    /// Pose acceleration from motor accelerations, `x_ddot = J^-1 (Psi_ddot - J_dot x_dot)`.
    pub fn pose_acceleration(&self, cfg: &Configuration, xd: &Pose, psi_dd: &Joints) -> Pose {
        self.jacobian_inverse(cfg) * (psi_dd - self.jacobian_dot(cfg, xd) * xd)
    }

    /// 2-norm condition number of `J` (pose in SI units: m and rad). Grows without bound
    /// towards either singularity.
    pub fn condition_number(&self, cfg: &Configuration) -> f64 {
        let s = self
            .jacobian(cfg)
            .svd_unordered(false, false)
            .singular_values;
        s.max() / s.min()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kin() -> Kinematics {
        Kinematics::new(&PmcParams::default())
    }

    #[test]
    fn j_c_matches_its_inverse() {
        let k = kin();
        let psi = Joints::new(0.3, -1.2, 2.0, 0.7);
        let back = k.motor_angles(&k.drive_outputs(&psi));
        assert!((back - psi).norm() < 1e-12);
    }

    #[test]
    fn jacobian_inverse_is_inverse() {
        let k = kin();
        let x = crate::adept::AdeptCycle::default().pose(0.1).0;
        let cfg = k.configuration(&x).unwrap();
        let e = k.jacobian(&cfg) * k.jacobian_inverse(&cfg) - Matrix4::identity();
        assert!(e.norm() < 1e-10, "{e}");
    }
}
