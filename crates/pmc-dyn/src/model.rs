//! The PMC's dynamics by the natural orthogonal complement, eq. (4):
//!
//! `tau = I(Psi) Psi_ddot + C(Psi, Psi_dot) Psi_dot - gamma - eta - delta`, with
//! `I = sum T_i' M_i T_i`, `C Psi_dot = sum T_i' (M_i T_i_dot Psi_dot + W_i M_i t_i)`,
//! `gamma = sum T_i' w_i^G` (gravity), `eta = T_pm' w^E` (external wrench on the gripper) and
//! `delta = -D Psi_dot - tau_c(Psi_dot)` (viscous damping and, optionally, Coulomb friction at the
//! motors).
//!
//! The model works from motor angles: forward kinematics gives the configuration, so the same
//! code serves the inverse dynamics of a planned motion and the forward dynamics of a simulation.

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use pmc_kin::{Configuration, Joints, KinError, PmcParams};

use crate::bodies::{BodySet, N_BODIES};
use crate::error::DynError;

/// A wrench applied to the gripper at the payload's centre of mass (world frame).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wrench {
    /// Force (N).
    pub force: [f64; 3],
    /// Moment (N m).
    pub moment: [f64; 3],
}

/// Modelling options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynOptions {
    /// Include Coulomb friction `motor.coulomb_friction` at each motor (off by default).
    pub coulomb: bool,
    /// Speed (rad/s) over which Coulomb friction is smoothed, `tau_c tanh(psi_d / speed)`, so
    /// that forward dynamics stays smooth through zero speed.
    pub coulomb_smoothing: f64,
    /// Constant external wrench on the gripper (none by default).
    pub external_wrench: Option<Wrench>,
}

impl Default for DynOptions {
    fn default() -> Self {
        DynOptions {
            coulomb: false,
            coulomb_smoothing: 0.05,
            external_wrench: None,
        }
    }
}

/// Motor torques of one sample split by origin (N m): `total = inertial + velocity_product +
/// gravity + friction + external`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorqueBreakdown {
    /// `I Psi_ddot`.
    pub inertial: Joints,
    /// `C Psi_dot`: Coriolis and centrifugal.
    pub velocity_product: Joints,
    /// `-gamma`: what holds the robot against gravity.
    pub gravity: Joints,
    /// `-delta`: viscous damping and Coulomb friction at the motors.
    pub friction: Joints,
    /// `-eta`: what resists the external wrench.
    pub external: Joints,
    /// The motor torques `tau`.
    pub total: Joints,
}

/// The dynamic model of one PMC.
#[derive(Clone, Debug, PartialEq)]
pub struct Dynamics {
    /// Bodies and kinematics.
    pub bodies: BodySet,
    /// Gravity (m/s^2, world).
    pub gravity: Vector3<f64>,
    /// Viscous damping at each motor (N m s/rad).
    pub damping: f64,
    /// Coulomb friction at each motor (N m), used if `options.coulomb`.
    pub coulomb_friction: f64,
    /// Options.
    pub options: DynOptions,
}

impl Dynamics {
    /// The model of a (validated) robot with default options.
    pub fn new(params: &PmcParams) -> Self {
        Self::with_options(params, DynOptions::default())
    }

    /// The model with options.
    pub fn with_options(params: &PmcParams, options: DynOptions) -> Self {
        Dynamics {
            bodies: BodySet::new(params),
            gravity: Vector3::from(params.gravity),
            damping: params.motor.viscous_damping,
            coulomb_friction: params.motor.coulomb_friction,
            options,
        }
    }

    /// Configuration from motor angles (forward kinematics).
    pub fn configuration(&self, psi: &Joints) -> Result<Configuration, KinError> {
        self.bodies.kin.forward(psi)
    }

    /// Dissipative torque `-delta` the motors must supply at speed `psi_d` (N m).
    pub fn friction_torque(&self, psi_d: &Joints) -> Joints {
        let mut f = psi_d * self.damping;
        if self.options.coulomb {
            let s = self.options.coulomb_smoothing;
            f += psi_d.map(|w| self.coulomb_friction * (w / s).tanh());
        }
        f
    }

    /// Generalised external force `eta = T_pm' w^E` (N m) of the external wrench at a
    /// configuration (zero without one).
    fn external_force(&self, cfg: &Configuration) -> Joints {
        let mut eta = Joints::zeros();
        if let Some(w) = &self.options.external_wrench {
            let states = self.bodies.states(cfg);
            let pm = &states.body[N_BODIES - 1];
            let f = Vector3::from(w.force);
            // Moment about the body's centre of mass of the force applied at the payload.
            let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), cfg.pose[3]);
            let lever = rz * self.bodies.payload_com - pm.rho;
            let n = Vector3::from(w.moment) + lever.cross(&f);
            eta = pm.omega_row.transpose() * pm.axis.dot(&n) + pm.velocity.transpose() * f;
        }
        eta
    }

    /// Inverse dynamics, eq. (4), at a known configuration, with the split by origin.
    ///
    /// The mass matrix, velocity-product and gravity terms come from
    /// [`BodySet::dynamic_terms`].
    pub fn inverse_dynamics_at(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        psi_dd: &Joints,
    ) -> TorqueBreakdown {
        let terms = self.bodies.dynamic_terms(cfg, psi_d, &self.gravity);
        let inertial = terms.mass * psi_dd;
        let (velocity_product, gamma) = (terms.velocity_product, terms.gamma);
        let eta = self.external_force(cfg);
        let friction = self.friction_torque(psi_d);
        let gravity = -gamma;
        let external = -eta;
        let total = inertial + velocity_product + gravity + friction + external;
        TorqueBreakdown {
            inertial,
            velocity_product,
            gravity,
            friction,
            external,
            total,
        }
    }

    /// Inverse dynamics from motor angles, speeds and accelerations: motor torques (N m).
    pub fn inverse_dynamics(
        &self,
        psi: &Joints,
        psi_d: &Joints,
        psi_dd: &Joints,
    ) -> Result<TorqueBreakdown, DynError> {
        check_finite("psi_d", psi_d)?;
        check_finite("psi_dd", psi_dd)?;
        let cfg = self.configuration(psi)?;
        let tb = self.inverse_dynamics_at(&cfg, psi_d, psi_dd);
        check_result("motor torques", None, &tb)?;
        Ok(tb)
    }

    /// The mass matrix `I(Psi)` (kg m^2), symmetric positive definite.
    pub fn mass_matrix_at(&self, cfg: &Configuration) -> Matrix4<f64> {
        self.bodies
            .dynamic_terms(cfg, &Joints::zeros(), &self.gravity)
            .mass
    }

    /// The mass matrix at motor angles `psi`.
    pub fn mass_matrix(&self, psi: &Joints) -> Result<Matrix4<f64>, DynError> {
        Ok(self.mass_matrix_at(&self.configuration(psi)?))
    }

    /// The matrix `C(Psi, Psi_dot)` of eq. (4b), `sum T_i' (M_i T_i_dot + W_i M_i T_i)`, built
    /// from the full 6x4 `T_i` and `T_i_dot` with the world inertia tensors (the general formula,
    /// not the factored one of [`Dynamics::inverse_dynamics_at`]; the tests check they agree).
    pub fn coriolis_matrix_at(&self, cfg: &Configuration, psi_d: &Joints) -> Matrix4<f64> {
        let states = self.bodies.states(cfg);
        let tdot = self.bodies.twist_shaping_dot(cfg, &states, psi_d);
        let poses = self.bodies.poses(cfg);
        let mut c = Matrix4::zeros();
        for (((s, props), td), pose) in states
            .body
            .iter()
            .zip(&self.bodies.bodies)
            .zip(&tdot)
            .zip(&poses)
        {
            let t_shape = s.t_shape();
            let inertia = pose.rotation * props.inertia * pose.rotation.transpose();
            let t = t_shape * psi_d;
            let omega = Vector3::new(t[0], t[1], t[2]).cross_matrix();
            let tw = t_shape.fixed_view::<3, 4>(0, 0);
            let tv = t_shape.fixed_view::<3, 4>(3, 0);
            let tdw = td.fixed_view::<3, 4>(0, 0);
            let tdv = td.fixed_view::<3, 4>(3, 0);
            c += tw.transpose() * (inertia * tdw + omega * inertia * tw)
                + tv.transpose() * tdv * props.mass;
        }
        c
    }

    /// Forward dynamics at a configuration: `Psi_ddot = I^-1 (tau - bias)`, bias being the
    /// inverse dynamics at `Psi_ddot = 0`. Allocation-free (fixed-size Cholesky).
    pub fn forward_dynamics_at(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        tau: &Joints,
    ) -> Result<Joints, DynError> {
        let terms = self.bodies.dynamic_terms(cfg, psi_d, &self.gravity);
        let m = terms.mass;
        let mut h = terms.velocity_product - terms.gamma;
        h -= self.external_force(cfg);
        h += self.friction_torque(psi_d);
        let chol = m.cholesky().ok_or(DynError::MassMatrixNotPositive {
            psi: cfg.psi.into(),
        })?;
        let psi_dd = chol.solve(&(tau - h));
        if !psi_dd.iter().all(|v| v.is_finite()) {
            return Err(DynError::Overflow {
                what: "motor accelerations",
                index: None,
                values: psi_dd.into(),
            });
        }
        Ok(psi_dd)
    }

    /// Forward dynamics from motor angles, speeds and torques: motor accelerations (rad/s^2).
    pub fn forward_dynamics(
        &self,
        psi: &Joints,
        psi_d: &Joints,
        tau: &Joints,
    ) -> Result<Joints, DynError> {
        check_finite("psi_d", psi_d)?;
        check_finite("tau", tau)?;
        let cfg = self.configuration(psi)?;
        self.forward_dynamics_at(&cfg, psi_d, tau)
    }

    /// Kinetic energy `1/2 Psi_dot' I Psi_dot` (J) at a configuration.
    pub fn kinetic_energy_at(&self, cfg: &Configuration, psi_d: &Joints) -> f64 {
        0.5 * psi_d.dot(&(self.mass_matrix_at(cfg) * psi_d))
    }
}

/// [`DynError::Overflow`] unless every part of a torque breakdown is finite (finite speeds and
/// accelerations can overflow through the velocity-product and inertial terms). `index`: the
/// sample of a trajectory.
pub fn check_result(
    what: &'static str,
    index: Option<usize>,
    tb: &TorqueBreakdown,
) -> Result<(), DynError> {
    for v in [
        &tb.inertial,
        &tb.velocity_product,
        &tb.gravity,
        &tb.friction,
        &tb.external,
        &tb.total,
    ] {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(DynError::Overflow {
                what,
                index,
                values: (*v).into(),
            });
        }
    }
    Ok(())
}

pub(crate) fn check_finite(what: &'static str, v: &Joints) -> Result<(), DynError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(DynError::NonFinite {
            what,
            values: (*v).into(),
        })
    }
}
