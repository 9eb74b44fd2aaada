//! Body motion of the 11-body PMC model: pose, twist `t_i` and twist-shaping matrix
//! `T_i = d t_i / d Psi_dot` of each body, and `T_i_dot Psi_dot`, all from the configuration
//! (motor angles `Psi`, rad) and the motor speeds `Psi_dot` (rad/s).
//!
//! Every body of the PMC turns about an axis of fixed direction `k` while its frame origin
//! translates, so its twist at the centre of mass is `t = [omega k; v]` with
//! `v = o_dot + omega k x rho`, `rho = R c` (centre of mass `c` in the body frame):
//!
//! | # | body | turns about | by | origin moves with |
//! |---|------|-------------|----|-------------------|
//! | 0-3 | screws 1L, 1R, 2L, 2R with motor rotors | drive axis `e_i` (+X, +Y) | `psi` | fixed |
//! | 4, 5 | nut assemblies 1, 2 | `e_i` | `chi_i = (psi_iL + psi_iR)/2` | `u_i e_i` |
//! | 6, 7 | arms 1, 2 | limb normal `n_i` (+X, -Y) | `vartheta_i` | `u_i e_i` |
//! | 8, 9 | forearms 1, 2 | `n_i` | forearm angle `gamma_i` in the limb plane | elbow |
//! | 10 | peppermill with payload | +Z | `phi` | pose point |
//!
//! Each body's twist is the time derivative of a pose that depends on `Psi` alone (one angle
//! about a fixed axis, one centre of mass), so `T_i = d t_i / d Psi_dot` is a Jacobian and the
//! bilinear map `T_i_dot(Psi_dot_a) Psi_dot_b` is symmetric. [`BodySet::twist_rate_bias`] gives
//! `T_i_dot Psi_dot` in closed form; [`BodySet::twist_shaping_dot`] assembles the full `T_i_dot`
//! from it exactly by polarisation.

use nalgebra::{
    Matrix3, Matrix3x4, Matrix4, Matrix6x4, Rotation3, RowVector4, Unit, Vector2, Vector3, Vector6,
};
use std::f64::consts::PI;

use pmc_kin::{Configuration, Joints, Pose};

use super::mass::N_BODIES;
use super::BodySet;

/// Position and orientation of one body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Frame origin (m, world).
    pub origin: Vector3<f64>,
    /// Orientation of the body frame in the world.
    pub rotation: Matrix3<f64>,
    /// Fixed world direction of the body's rotation axis.
    pub axis: Vector3<f64>,
    /// Rotation angle about `axis` (rad).
    pub angle: f64,
    /// Centre of mass (m, world).
    pub com: Vector3<f64>,
}

/// One body at one configuration: what the dynamics needs, in factored form.
///
/// The twist-shaping matrix is `T_i = [k omega_row; velocity]` (6x4): the angular velocity is
/// `k (omega_row . Psi_dot)` about the fixed axis `k`, the centre-of-mass velocity
/// `velocity Psi_dot`. Because `k` is fixed, the angular part of `T_i' M_i t_dot_i` reduces to
/// `omega_row' J_k omega_dot` with the axial moment of inertia `J_k = k' I_i k` (constant), and
/// the gyroscopic term `T_i' W_i M_i t_i` vanishes (`k . (omega x I omega) = 0`): the bearings
/// take it, it does no work.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyState {
    /// Rotation axis `k` (world, unit).
    pub axis: Vector3<f64>,
    /// `rho = R c`, centre of mass relative to the frame origin (m, world).
    pub rho: Vector3<f64>,
    /// Moment of inertia about the axis through the centre of mass, `k' I k` (kg m^2).
    pub axial_inertia: f64,
    /// Angular rate per motor speed: `omega = omega_row . Psi_dot` (rad/rad).
    pub omega_row: RowVector4<f64>,
    /// Centre-of-mass velocity per motor speed, `v = velocity Psi_dot` (m/rad).
    pub velocity: Matrix3x4<f64>,
}

impl BodyState {
    /// The twist-shaping matrix `T_i` (6x4): `[omega; v] = T_i Psi_dot` at the centre of mass.
    pub fn t_shape(&self) -> Matrix6x4<f64> {
        let mut t = Matrix6x4::zeros();
        t.fixed_view_mut::<3, 4>(0, 0)
            .copy_from(&(self.axis * self.omega_row));
        t.fixed_view_mut::<3, 4>(3, 0).copy_from(&self.velocity);
        t
    }
}

/// All 11 bodies at one configuration, with the inverse Jacobian they were built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyStates {
    /// The bodies, in index order ([`BODY_NAMES`](super::BODY_NAMES)).
    pub body: [BodyState; N_BODIES],
    /// `J^-1` at this configuration (`x_dot = J^-1 Psi_dot`).
    pub jacobian_inverse: Matrix4<f64>,
}

impl std::ops::Index<usize> for BodyStates {
    type Output = BodyState;
    fn index(&self, i: usize) -> &BodyState {
        &self.body[i]
    }
}

/// Drive axis `e_i` (+X, +Y), limb normal `n_i` (+X, -Y) and in-plane direction `a_i` (+Y, +X).
#[inline]
pub fn limb_axes(i: usize) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    if i == 0 {
        (Vector3::x(), Vector3::x(), Vector3::y())
    } else {
        (Vector3::y(), -Vector3::y(), Vector3::x())
    }
}

/// Rate rows of the drives that do not depend on the configuration.
pub(super) struct DriveRows {
    pub(super) u: [RowVector4<f64>; 2],
    pub(super) chi: [RowVector4<f64>; 2],
    vartheta: [RowVector4<f64>; 2],
}

/// Rates of the intermediate coordinates, as rows acting on `Psi_dot` (gradients) or as values.
pub(super) struct Rates<T> {
    /// `u_i` rates.
    u: [T; 2],
    /// `chi_i` rates.
    chi: [T; 2],
    /// `vartheta_i` rates.
    vartheta: [T; 2],
    /// Elbow rate in the limb plane, `(a, h)` components.
    elbow: [[T; 2]; 2],
    /// Forearm angle rates `gamma_i`.
    gamma: [T; 2],
    /// Pose rates `[x, y, z, phi]`.
    pose: [T; 4],
}

impl BodySet {
    /// The configuration-independent rate rows of each limb's drive: `u_i` (m/rad), `chi_i`
    /// and `vartheta_i` (rad/rad) as rows acting on `Psi_dot`.
    pub(super) fn drive_rows(&self) -> DriveRows {
        let ku = self.kin.p / (4.0 * PI);
        let kt = 0.5 / self.kin.gear_ratio;
        DriveRows {
            u: [
                RowVector4::new(ku, -ku, 0.0, 0.0),
                RowVector4::new(0.0, 0.0, ku, -ku),
            ],
            chi: [
                RowVector4::new(0.5, 0.5, 0.0, 0.0),
                RowVector4::new(0.0, 0.0, 0.5, 0.5),
            ],
            vartheta: [
                RowVector4::new(kt, kt, 0.0, 0.0),
                -RowVector4::new(0.0, 0.0, kt, kt),
            ],
        }
    }

    /// Forearm angle `gamma_i` of limb `i` in its plane (rad): `w = l (cos gamma, sin gamma)`.
    fn gamma(cfg: &Configuration, i: usize) -> f64 {
        let w = cfg.limbs[i].forearm();
        w.y.atan2(w.x)
    }

    /// World point of the limb-plane point `(a, h)` of limb `i` (relative to its drive axis).
    fn limb_point(&self, cfg: &Configuration, i: usize, p: &Vector2<f64>) -> Vector3<f64> {
        let ax = self.kin.limbs[i].axis_height;
        if i == 0 {
            Vector3::new(cfg.d[0], p.x, p.y + ax)
        } else {
            Vector3::new(p.x, cfg.d[2], p.y + ax)
        }
    }

    /// Frame origin, rotation axis, angle and rotation of every body at a configuration.
    pub fn poses(&self, cfg: &Configuration) -> [BodyPose; N_BODIES] {
        let mut out = [BodyPose {
            origin: Vector3::zeros(),
            rotation: Matrix3::identity(),
            axis: Vector3::z(),
            angle: 0.0,
            com: Vector3::zeros(),
        }; N_BODIES];
        let psi = &cfg.psi;
        for i in 0..2 {
            let (e, n, a) = limb_axes(i);
            let u = cfg.d[2 * i];
            let pivot = self.limb_point(cfg, i, &Vector2::zeros());
            let vt = cfg.limbs[i].vartheta;
            let gm = Self::gamma(cfg, i);
            let link_frame = |ang: f64| {
                let b = a * ang.cos() + Vector3::z() * ang.sin();
                Matrix3::from_columns(&[n, b, n.cross(&b)])
            };
            let about =
                |ang: f64| *Rotation3::from_axis_angle(&Unit::new_unchecked(e), ang).matrix();
            let chi = 0.5 * (psi[2 * i] + psi[2 * i + 1]);
            out[2 * i] = BodyPose {
                origin: Vector3::zeros(),
                rotation: about(psi[2 * i]),
                axis: e,
                angle: psi[2 * i],
                com: Vector3::zeros(),
            };
            out[2 * i + 1] = BodyPose {
                origin: Vector3::zeros(),
                rotation: about(psi[2 * i + 1]),
                axis: e,
                angle: psi[2 * i + 1],
                com: Vector3::zeros(),
            };
            out[4 + i] = BodyPose {
                origin: e * u,
                rotation: about(chi),
                axis: e,
                angle: chi,
                com: Vector3::zeros(),
            };
            out[6 + i] = BodyPose {
                origin: pivot,
                rotation: link_frame(vt),
                axis: n,
                angle: vt,
                com: Vector3::zeros(),
            };
            let elbow = self.limb_point(cfg, i, &cfg.limbs[i].elbow);
            out[8 + i] = BodyPose {
                origin: elbow,
                rotation: link_frame(gm),
                axis: n,
                angle: gm,
                com: Vector3::zeros(),
            };
        }
        let x = &cfg.pose;
        let rz = *Rotation3::from_axis_angle(&Vector3::z_axis(), x[3]).matrix();
        out[10] = BodyPose {
            origin: Vector3::new(x[0], x[1], x[2]),
            rotation: rz,
            axis: Vector3::z(),
            angle: x[3],
            com: Vector3::zeros(),
        };
        for (pose, body) in out.iter_mut().zip(&self.bodies) {
            pose.com = pose.origin + pose.rotation * body.com;
        }
        out
    }

    /// Rate gradients: every intermediate rate as a row acting on `Psi_dot`.
    pub(super) fn rate_rows(
        &self,
        cfg: &Configuration,
        jinv: &Matrix4<f64>,
    ) -> Rates<RowVector4<f64>> {
        let k = &self.kin;
        let row =
            |r: usize| RowVector4::new(jinv[(r, 0)], jinv[(r, 1)], jinv[(r, 2)], jinv[(r, 3)]);
        let pose = [row(0), row(1), row(2), row(3)];
        let c = k.c();
        let DriveRows { u, chi, vartheta } = self.drive_rows();
        let collar = [
            [pose[1], pose[2] - pose[3] * c],
            [pose[0], pose[2] + pose[3] * c],
        ];
        let mut elbow = [[RowVector4::zeros(); 2]; 2];
        let mut gamma = [RowVector4::zeros(); 2];
        let l2 = k.l * k.l;
        for i in 0..2 {
            let e = &cfg.limbs[i].elbow;
            let w = cfg.limbs[i].forearm();
            elbow[i] = [vartheta[i] * -e.y, vartheta[i] * e.x];
            let wd = [collar[i][0] - elbow[i][0], collar[i][1] - elbow[i][1]];
            gamma[i] = (wd[1] * w.x - wd[0] * w.y) / l2;
        }
        Rates {
            u,
            chi,
            vartheta,
            elbow,
            gamma,
            pose,
        }
    }

    /// Intermediate rates (values) and their accelerations with `Psi_ddot = 0`, i.e. the
    /// velocity-product parts of the accelerations, in closed form.
    pub(super) fn rate_bias(
        &self,
        cfg: &Configuration,
        jinv: &Matrix4<f64>,
        psi_d: &Joints,
    ) -> (Rates<f64>, Rates<f64>) {
        let k = &self.kin;
        let d_d = k.drive_outputs(psi_d);
        let xd = jinv * psi_d;
        // x_ddot with Psi_ddot = 0: -J^-1 J_dot x_dot.
        let xdd = self.pose_acceleration_bias(cfg, &xd);
        let mut vals = Rates {
            u: [d_d[0], d_d[2]],
            chi: [0.0; 2],
            vartheta: [d_d[1], -d_d[3]],
            elbow: [[0.0; 2]; 2],
            gamma: [0.0; 2],
            pose: xd.into(),
        };
        let mut bias = Rates {
            u: [0.0; 2],
            chi: [0.0; 2],
            vartheta: [0.0; 2],
            elbow: [[0.0; 2]; 2],
            gamma: [0.0; 2],
            pose: xdd.into(),
        };
        let l2 = k.l * k.l;
        for i in 0..2 {
            vals.chi[i] = 0.5 * (psi_d[2 * i] + psi_d[2 * i + 1]);
            let lc = &cfg.limbs[i];
            let vd = vals.vartheta[i];
            let e = lc.elbow;
            let ed = Vector2::new(-e.y, e.x) * vd;
            let edd = -e * (vd * vd); // vartheta_ddot = 0 here
            let pd = k.collar_rate(i, &xd);
            let pdd = k.collar_rate(i, &xdd);
            let w = lc.forearm();
            let (wd, wdd) = (pd - ed, pdd - edd);
            vals.elbow[i] = [ed.x, ed.y];
            bias.elbow[i] = [edd.x, edd.y];
            vals.gamma[i] = (w.x * wd.y - w.y * wd.x) / l2;
            bias.gamma[i] = (w.x * wdd.y - w.y * wdd.x) / l2;
        }
        (vals, bias)
    }

    /// The pose acceleration with `Psi_ddot = 0`, `-J^-1 J_dot x_dot`, in closed form: with
    /// `u_ddot = 0` and `vartheta_ddot = 0`, `x_ddot = y_ddot = 0` and the loop closure gives
    /// each collar's vertical acceleration, `w_h h_ddot = -(vartheta_dot^2 w . E + |w_dot|^2)`.
    fn pose_acceleration_bias(&self, cfg: &Configuration, xd: &Pose) -> Pose {
        let k = &self.kin;
        let mut hdd = [0.0; 2];
        for (i, h) in hdd.iter_mut().enumerate() {
            let lc = &cfg.limbs[i];
            let w = lc.forearm();
            let pd = k.collar_rate(i, xd);
            let vd = w.dot(&pd) / lc.cross;
            let wd = pd - Vector2::new(-lc.elbow.y, lc.elbow.x) * vd;
            *h = -(vd * vd * w.dot(&lc.elbow) + wd.norm_squared()) / w.y;
        }
        Pose::new(
            0.0,
            0.0,
            0.5 * (hdd[0] + hdd[1]),
            (hdd[1] - hdd[0]) / (2.0 * k.c()),
        )
    }

    /// World vector of a limb-plane vector `(a, h)` of limb `i`.
    fn plane_vector(i: usize, v: [f64; 2]) -> Vector3<f64> {
        let (_, _, a) = limb_axes(i);
        a * v[0] + Vector3::z() * v[1]
    }

    /// Rotation axis `k` of body `b` (world, unit) and `rho = R c`, its centre of mass relative
    /// to its frame origin (m, world). Arm and forearm frames come from the limb geometry without
    /// trigonometry; bodies whose centre of mass is on their axis need no rotation at all.
    #[inline(always)]
    fn axis_and_rho(&self, cfg: &Configuration, b: usize) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.bodies[b].com;
        let about = |e: Vector3<f64>, ang: f64| {
            if self.com_on_axis[b] {
                *c
            } else {
                Rotation3::from_axis_angle(&Unit::new_unchecked(e), ang) * c
            }
        };
        match b {
            0..=5 => {
                let i = if b < 4 { b / 2 } else { b - 4 };
                let e = limb_axes(i).0;
                let ang = if b < 4 {
                    cfg.psi[b]
                } else {
                    0.5 * (cfg.psi[2 * i] + cfg.psi[2 * i + 1])
                };
                (e, about(e, ang))
            }
            6..=9 => {
                let i = (b - 6) % 2;
                let (_, n, a) = limb_axes(i);
                let lc = &cfg.limbs[i];
                let dir = if b < 8 {
                    lc.elbow / self.kin.r
                } else {
                    lc.forearm() / self.kin.l
                };
                // Frame columns [n, d, n x d], d the link direction in the limb plane.
                let d = a * dir.x + Vector3::z() * dir.y;
                (n, n * c.x + d * c.y + n.cross(&d) * c.z)
            }
            _ => (Vector3::z(), about(Vector3::z(), cfg.pose[3])),
        }
    }

    /// Body `b` from its rate rows: axis, `rho`, axial inertia, `omega_row` and the
    /// centre-of-mass velocity rows `origin + (k x rho) omega_row`.
    #[inline(always)]
    pub(super) fn body_state(
        &self,
        cfg: &Configuration,
        b: usize,
        omega: RowVector4<f64>,
        origin: Matrix3x4<f64>,
    ) -> BodyState {
        let (k, rho) = self.axis_and_rho(cfg, b);
        BodyState {
            axis: k,
            rho,
            axial_inertia: self.axial[b],
            omega_row: omega,
            velocity: origin + k.cross(&rho) * omega,
        }
    }

    /// Axis, `rho`, world inertia and twist-shaping matrix `T_i` of every body.
    ///
    /// Written out body by body (this is the hot path of every inverse- and forward-dynamics
    /// call).
    pub fn states(&self, cfg: &Configuration) -> BodyStates {
        let jinv = self.kin.jacobian_inverse(cfg);
        let r = self.rate_rows(cfg, &jinv);
        let mut out = BodyStates {
            body: self.fixed_states,
            jacobian_inverse: jinv,
        };
        self.for_each_moving_body(
            &r,
            #[inline(always)]
            |b, omega, origin| out.body[b] = self.body_state(cfg, b, omega, origin),
        );
        out
    }

    /// `T_i_dot Psi_dot` of every body in factored form: the angular and centre-of-mass
    /// accelerations with `Psi_ddot = 0`, `(omega_dot about k, a)` (rad/s^2, m/s^2), closed form.
    pub fn acceleration_bias(
        &self,
        cfg: &Configuration,
        states: &BodyStates,
        psi_d: &Joints,
    ) -> [(f64, Vector3<f64>); N_BODIES] {
        let (v, a) = self.rate_bias(cfg, &states.jacobian_inverse, psi_d);
        let mut out = [(0.0, Vector3::zeros()); N_BODIES];
        for b in 0..N_BODIES {
            if !self.fixed[b] {
                out[b] = Self::body_bias(b, &states.body[b], &v, &a, psi_d);
            }
        }
        out
    }

    /// `(omega_dot, a)` of body `b` with `Psi_ddot = 0` from the intermediate rates `v` and
    /// their accelerations `a` ([`BodySet::rate_bias`]): `a = o_ddot + (k x rho) omega_dot +
    /// k x (k x rho) omega^2`. Zero for the `fixed` bodies.
    #[inline(always)]
    pub(super) fn body_bias(
        b: usize,
        s: &BodyState,
        v: &Rates<f64>,
        a: &Rates<f64>,
        psi_d: &Joints,
    ) -> (f64, Vector3<f64>) {
        // (omega, omega_dot, o_ddot) with Psi_ddot = 0.
        let (w, wd, odd) = match b {
            0..=3 => (psi_d[b], 0.0, Vector3::zeros()),
            4 | 5 => (v.chi[b - 4], 0.0, Vector3::zeros()),
            6 | 7 => (v.vartheta[b - 6], 0.0, Vector3::zeros()),
            8 | 9 => {
                let i = b - 8;
                (v.gamma[i], a.gamma[i], Self::plane_vector(i, a.elbow[i]))
            }
            _ => (
                v.pose[3],
                a.pose[3],
                Vector3::new(a.pose[0], a.pose[1], a.pose[2]),
            ),
        };
        let k = &s.axis;
        let kr = k.cross(&s.rho);
        (wd, odd + kr * wd + k.cross(&kr) * (w * w))
    }

    /// `T_i_dot Psi_dot` of every body: the twist rate `[omega_dot; a]` with `Psi_ddot = 0`.
    pub fn twist_rate_bias(
        &self,
        cfg: &Configuration,
        states: &BodyStates,
        psi_d: &Joints,
    ) -> [Vector6<f64>; N_BODIES] {
        let parts = self.acceleration_bias(cfg, states, psi_d);
        let mut out = [Vector6::zeros(); N_BODIES];
        for ((o, s), (wd, acc)) in out.iter_mut().zip(&states.body).zip(&parts) {
            let k = s.axis * *wd;
            *o = Vector6::new(k.x, k.y, k.z, acc.x, acc.y, acc.z);
        }
        out
    }

    /// The full `T_i_dot` (6x4) of every body along `Psi_dot`, by polarisation of the symmetric
    /// bilinear map `B(a, b) = T_dot(a) b`: `T_dot(psi_d) e_k = (B(psi_d + e_k) - B(psi_d) - B(e_k)) / 2`
    /// with `B(v) = T_dot(v) v` from [`BodySet::twist_rate_bias`]. Exact (quadratic identity).
    pub fn twist_shaping_dot(
        &self,
        cfg: &Configuration,
        states: &BodyStates,
        psi_d: &Joints,
    ) -> [Matrix6x4<f64>; N_BODIES] {
        let b0 = self.twist_rate_bias(cfg, states, psi_d);
        let mut out = [Matrix6x4::zeros(); N_BODIES];
        for c in 0..4 {
            let mut e = Joints::zeros();
            e[c] = 1.0;
            let bs = self.twist_rate_bias(cfg, states, &(psi_d + e));
            let be = self.twist_rate_bias(cfg, states, &e);
            for b in 0..N_BODIES {
                out[b].set_column(c, &((bs[b] - b0[b] - be[b]) * 0.5));
            }
        }
        out
    }

    /// Call `f(b, omega_row, origin)` for every body `b` that is not `fixed`, with its rate
    /// rows from `r`: the angular rate row and the rows of its frame origin's velocity. The one
    /// enumeration of the bodies behind [`BodySet::states`] and [`BodySet::dynamic_terms`];
    /// inlined with the body index a constant at every call, so that each body's columns are
    /// known at compile time.
    #[inline(always)]
    pub(super) fn for_each_moving_body(
        &self,
        r: &Rates<RowVector4<f64>>,
        mut f: impl FnMut(usize, RowVector4<f64>, Matrix3x4<f64>),
    ) {
        for b in 0..4 {
            if !self.fixed[b] {
                let mut w = RowVector4::zeros();
                w[b] = 1.0;
                f(b, w, Matrix3x4::zeros());
            }
        }
        self.limb_bodies::<0>(r, &mut f);
        self.limb_bodies::<1>(r, &mut f);
        let p = &r.pose;
        f(10, p[3], Matrix3x4::from_rows(&[p[0], p[1], p[2]]));
    }

    /// [`BodySet::for_each_moving_body`] for the nut assembly, arm and forearm of limb `I`.
    #[inline(always)]
    fn limb_bodies<const I: usize>(
        &self,
        r: &Rates<RowVector4<f64>>,
        f: &mut impl FnMut(usize, RowVector4<f64>, Matrix3x4<f64>),
    ) {
        let (e, _, ax) = limb_axes(I);
        let slide = e * r.u[I];
        if !self.fixed[4 + I] {
            f(4 + I, r.chi[I], slide);
        }
        f(6 + I, r.vartheta[I], slide);
        f(
            8 + I,
            r.gamma[I],
            slide + ax * r.elbow[I][0] + Vector3::z() * r.elbow[I][1],
        );
    }
}
