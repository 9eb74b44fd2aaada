//! Body kinematics of the 11-body PMC model: pose, twist and twist-shaping matrix of each body.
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
//! Lumped parts: each motor's rotor is part of its screw (coaxial, direct drive, inertia
//! `motor.rotor_inertia` about `e_i`); nuts, belt pulleys and the strain-wave gear's wave
//! generator turn together at `chi_i` and, with the carriage that only translates, form the nut
//! assembly; the strain-wave gear's output flange belongs to the arm; each collar (translates
//! with the forearm's distal end, does not turn with the peppermill) is part of its forearm; the
//! payload is rigidly attached to the peppermill.
//!
//! Each body's twist is the time derivative of a pose that depends on `Psi` alone (one angle
//! about a fixed axis, one centre of mass), so `T_i = d t_i / d Psi_dot` is a Jacobian and the
//! bilinear map `T_i_dot(Psi_dot_a) Psi_dot_b` is symmetric. [`BodySet::twist_rate_bias`] gives
//! `T_i_dot Psi_dot` in closed form; [`BodySet::twist_shaping_dot`] assembles the full `T_i_dot`
//! from it exactly by polarisation.

use nalgebra::{
    Matrix3, Matrix3x4, Matrix4, Matrix4x3, Matrix6x4, Rotation3, RowVector4, Unit, Vector2,
    Vector3, Vector6,
};
use std::f64::consts::PI;

use pmc_kin::{Configuration, Joints, Kinematics, PmcParams, Pose};

/// Number of rigid bodies in the model.
pub const N_BODIES: usize = 11;

/// Names of the bodies, in index order.
pub const BODY_NAMES: [&str; N_BODIES] = [
    "screw_1L",
    "screw_1R",
    "screw_2L",
    "screw_2R",
    "nut_1",
    "nut_2",
    "arm_1",
    "arm_2",
    "forearm_1",
    "forearm_2",
    "peppermill",
];

/// Mass properties of one body in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass in the body frame (kg m^2).
    pub inertia: Matrix3<f64>,
}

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

/// The terms of eq. (4) at one state ([`BodySet::dynamic_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicTerms {
    /// Mass matrix `I(Psi)` (kg m^2).
    pub mass: Matrix4<f64>,
    /// Velocity-product (Coriolis and centrifugal) force `C(Psi, Psi_dot) Psi_dot` (N m).
    pub velocity_product: Joints,
    /// Generalised weight `gamma` (N m): the motors hold the robot with `-gamma`.
    pub gamma: Joints,
}

/// All 11 bodies at one configuration, with the inverse Jacobian they were built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyStates {
    /// The bodies, in index order ([`BODY_NAMES`]).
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

/// The 11 bodies of a PMC: mass properties and the geometry to place them.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySet {
    /// Kinematic model.
    pub kin: Kinematics,
    /// Mass properties, in index order ([`BODY_NAMES`]); the screws include their motor rotors,
    /// the peppermill its payload.
    pub bodies: [MassProperties; N_BODIES],
    /// Centre of the payload in the peppermill frame (m): where an external wrench acts.
    pub payload_com: Vector3<f64>,
    /// Screws, nuts and the peppermill when their centre of mass lies on their rotation axis:
    /// their `rho` does not depend on the rotation angle, which saves the trigonometry in the hot
    /// path.
    com_on_axis: [bool; N_BODIES],
    /// Axial moments of inertia `k' I k` (kg m^2), constant for a body turning about fixed `k`.
    axial: [f64; N_BODIES],
    /// Bodies whose twist-shaping matrix does not depend on the configuration: screws and nut
    /// assemblies with their centre of mass on their axis (`T_i = [k chi_row; k u_row]`). Their
    /// accelerations with `Psi_ddot = 0` vanish, so they add only a constant `fixed_mass` to `I`
    /// and `fixed_weight g` to `gamma`.
    fixed: [bool; N_BODIES],
    /// The `fixed` bodies' states (other entries unused).
    fixed_states: [BodyState; N_BODIES],
    /// `sum T_i' M_i T_i` over the `fixed` bodies (kg m^2).
    fixed_mass: Matrix4<f64>,
    /// `sum m_i V_i'` over the `fixed` bodies (kg m/rad): their `gamma` is this times the
    /// gravity vector.
    fixed_weight: Matrix4x3<f64>,
}

fn mass_props(b: &pmc_kin::Body) -> MassProperties {
    MassProperties {
        mass: b.mass,
        com: Vector3::from(b.com),
        inertia: Matrix3::from_fn(|i, j| b.inertia[i][j]),
    }
}

/// Inertia of a point-mass offset `d` about the reference (parallel-axis term), kg m^2.
fn parallel_axis(m: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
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

/// What [`BodySet::body_bias`] and [`BodySet::add_body`] need besides the body.
struct BiasContext<'a> {
    cfg: &'a Configuration,
    v: &'a Rates<f64>,
    a: &'a Rates<f64>,
    psi_d: &'a Joints,
    gravity: &'a Vector3<f64>,
}

/// Rate rows of the drives that do not depend on the configuration.
struct DriveRows {
    u: [RowVector4<f64>; 2],
    chi: [RowVector4<f64>; 2],
    vartheta: [RowVector4<f64>; 2],
}

/// Rates of the intermediate coordinates, as rows acting on `Psi_dot` (gradients) or as values.
struct Rates<T> {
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
    /// Mass properties and geometry from (validated) parameters.
    pub fn new(params: &PmcParams) -> Self {
        let kin = Kinematics::new(params);
        let mut bodies = [MassProperties {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }; N_BODIES];
        for i in 0..2 {
            let limb = &params.limb[i];
            let (e, _, _) = limb_axes(i);
            let rotor = e * e.transpose() * params.motor.rotor_inertia;
            for (j, s) in [&limb.screw_left, &limb.screw_right]
                .into_iter()
                .enumerate()
            {
                let mut b = mass_props(s);
                b.inertia += rotor;
                bodies[2 * i + j] = b;
            }
            bodies[4 + i] = mass_props(&limb.nut);
            bodies[6 + i] = mass_props(&limb.arm);
            bodies[8 + i] = mass_props(&limb.forearm);
        }
        // Peppermill and payload combined about their common centre of mass.
        let pm = mass_props(&params.peppermill);
        let pl = &params.payload;
        let (ml, cl) = (pl.mass, Vector3::from(pl.com));
        let m = pm.mass + ml;
        let c = (pm.com * pm.mass + cl * ml) / m;
        let inertia = pm.inertia
            + parallel_axis(pm.mass, &(pm.com - c))
            + Matrix3::from_fn(|i, j| pl.inertia[i][j])
            + parallel_axis(ml, &(cl - c));
        bodies[10] = MassProperties {
            mass: m,
            com: c,
            inertia,
        };
        let mut com_on_axis = [false; N_BODIES];
        let mut axial = [0.0; N_BODIES];
        for b in 0..N_BODIES {
            // Axis in the body's own frame: the drive axis for screws and nuts (world-aligned
            // frames), the first frame axis for arms and forearms, Z for the peppermill.
            let k = match b {
                0..=3 => limb_axes(b / 2).0,
                4 | 5 => limb_axes(b - 4).0,
                6..=9 => Vector3::x(),
                _ => Vector3::z(),
            };
            axial[b] = k.dot(&(bodies[b].inertia * k));
            com_on_axis[b] = (b < 6 || b == 10) && bodies[b].com.cross(&k).norm() == 0.0;
        }
        let zero = BodyState {
            axis: Vector3::zeros(),
            rho: Vector3::zeros(),
            axial_inertia: 0.0,
            omega_row: RowVector4::zeros(),
            velocity: Matrix3x4::zeros(),
        };
        let mut set = BodySet {
            kin,
            bodies,
            payload_com: cl,
            com_on_axis,
            axial,
            fixed: [false; N_BODIES],
            fixed_states: [zero; N_BODIES],
            fixed_mass: Matrix4::zeros(),
            fixed_weight: Matrix4x3::zeros(),
        };
        let drive = set.drive_rows();
        for b in 0..6 {
            if !com_on_axis[b] {
                continue;
            }
            // Screw: [e_b; 0]; nut assembly: [e chi_row; e u_row] (k x rho = 0).
            let (axis, omega_row, velocity) = if b < 4 {
                let mut w = RowVector4::zeros();
                w[b] = 1.0;
                (limb_axes(b / 2).0, w, Matrix3x4::zeros())
            } else {
                let e = limb_axes(b - 4).0;
                (e, drive.chi[b - 4], e * drive.u[b - 4])
            };
            let st = BodyState {
                axis,
                rho: set.bodies[b].com,
                axial_inertia: axial[b],
                omega_row,
                velocity,
            };
            let m = set.bodies[b].mass;
            set.fixed[b] = true;
            set.fixed_states[b] = st;
            set.fixed_mass +=
                omega_row.transpose() * omega_row * axial[b] + velocity.tr_mul(&velocity) * m;
            set.fixed_weight += velocity.transpose() * m;
        }
        set
    }

    /// The configuration-independent rate rows of each limb's drive: `u_i` (m/rad), `chi_i`
    /// and `vartheta_i` (rad/rad) as rows acting on `Psi_dot`.
    fn drive_rows(&self) -> DriveRows {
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
    fn rate_rows(&self, cfg: &Configuration, jinv: &Matrix4<f64>) -> Rates<RowVector4<f64>> {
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
    fn rate_bias(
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
    fn body_state(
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
    fn body_bias(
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

    /// The configuration- and speed-dependent terms of eq. (4) in one pass over the bodies:
    /// the mass matrix `I = sum T_i' M_i T_i` (kg m^2), the velocity-product force
    /// `C Psi_dot = sum omega_row' J_k omega_dot_b + m V' a_b` and the generalised weight
    /// `gamma = sum m V' g` (N m), with `T_i = [k omega_row; V]` and `(omega_dot_b, a_b) =
    /// T_i_dot Psi_dot` ([`BodySet::acceleration_bias`]).
    ///
    /// Nothing is stored per body: this is the hot path of inverse and forward dynamics. The
    /// `fixed` bodies add the constant `fixed_mass` and `fixed_weight g`; the screws, nuts and
    /// arms of limb `i` move with its two motors only (their rows vanish outside columns
    /// `2i, 2i+1`) and add to that 2x2 diagonal block; forearms and peppermill couple all four.
    pub fn dynamic_terms(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the one feature `dynamic_terms_avx2` is compiled for.
            return unsafe { self.dynamic_terms_avx2(cfg, psi_d, gravity) };
        }
        self.dynamic_terms_portable(cfg, psi_d, gravity)
    }

    /// [`BodySet::dynamic_terms`] compiled for AVX2 (wider vectors for the small matrix
    /// products), chosen at run time. No fused multiply-add and no reassociation: the results
    /// are bit for bit those of the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn dynamic_terms_avx2(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        self.dynamic_terms_portable(cfg, psi_d, gravity)
    }

    #[inline(always)]
    fn dynamic_terms_portable(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        let jinv = self.kin.jacobian_inverse(cfg);
        let r = self.rate_rows(cfg, &jinv);
        let (v, a) = self.rate_bias(cfg, &jinv, psi_d);
        let mut t = DynamicTerms {
            mass: self.fixed_mass,
            velocity_product: Joints::zeros(),
            gamma: self.fixed_weight * gravity,
        };
        let at = BiasContext {
            cfg,
            v: &v,
            a: &a,
            psi_d,
            gravity,
        };
        self.for_each_moving_body(
            &r,
            #[inline(always)]
            |b, omega, origin| {
                if b < 8 {
                    self.add_body::<2>(&mut t, &at, b, omega, origin)
                } else {
                    self.add_body::<4>(&mut t, &at, b, omega, origin)
                }
            },
        );
        t
    }

    /// Call `f(b, omega_row, origin)` for every body `b` that is not `fixed`, with its rate
    /// rows from `r`: the angular rate row and the rows of its frame origin's velocity. The one
    /// enumeration of the bodies behind [`BodySet::states`] and [`BodySet::dynamic_terms`];
    /// inlined with the body index a constant at every call, so that each body's columns are
    /// known at compile time.
    #[inline(always)]
    fn for_each_moving_body(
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

    /// Add body `b` (rate rows `omega`, `origin`) to `t` over its motor columns (`N = 2`: the
    /// two of its limb; `N = 4`: all): `J_k omega_row' omega_row + m V' V`,
    /// `omega_row' J_k omega_dot + m V' a` and `m V' g`.
    #[inline(always)]
    fn add_body<const N: usize>(
        &self,
        t: &mut DynamicTerms,
        at: &BiasContext,
        b: usize,
        omega: RowVector4<f64>,
        origin: Matrix3x4<f64>,
    ) {
        let s = self.body_state(at.cfg, b, omega, origin);
        let (wd, acc) = Self::body_bias(b, &s, at.v, at.a, at.psi_d);
        let m = self.bodies[b].mass;
        let c = if N == 4 { 0 } else { 2 * Self::drive_of(b) };
        let w = s.omega_row.fixed_columns::<N>(c);
        let vel = s.velocity.fixed_columns::<N>(c);
        let mut mass = t.mass.fixed_view_mut::<N, N>(c, c);
        mass += w.tr_mul(&w) * s.axial_inertia + vel.tr_mul(&vel) * m;
        let mut vp = t.velocity_product.fixed_rows_mut::<N>(c);
        vp += w.transpose() * (s.axial_inertia * wd) + vel.tr_mul(&(acc * m));
        let mut g = t.gamma.fixed_rows_mut::<N>(c);
        g += vel.tr_mul(&(at.gravity * m));
    }

    /// The limb (0, 1) whose motors alone move body `b` (0-7: screws, nuts, arms).
    #[inline(always)]
    pub(crate) fn drive_of(b: usize) -> usize {
        match b {
            0..=3 => b / 2,
            _ => b % 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_kin::{AdeptCycle, PmcParams};

    /// The AVX2 build of `dynamic_terms` gives exactly the portable build's numbers.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_build_is_bit_identical() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let set = BodySet::new(&PmcParams::default());
        let g = Vector3::new(0.0, 0.0, -9.80665);
        let cycle = AdeptCycle::at_frequency(3.0);
        for k in 0..50 {
            let (x, xd, xdd) = cycle.pose(cycle.period() * k as f64 / 50.0);
            let js = set.kin.joint_state(&x, &xd, &xdd).unwrap();
            let cfg = set.kin.configuration(&x).unwrap();
            // SAFETY: AVX2 checked above.
            let fast = unsafe { set.dynamic_terms_avx2(&cfg, &js.psi_d, &g) };
            assert_eq!(
                fast,
                set.dynamic_terms_portable(&cfg, &js.psi_d, &g),
                "sample {k}"
            );
        }
    }
}
