//! The 11 rigid bodies of the PMC model ([`BodySet`]) and what eq. (4) of the paper needs of them,
//! one job a module:
//!
//! - [`mass`]: mass properties `m_i`, `c_i`, `I_i` of each body, with the lumped parts (motor
//!   rotors in the screws, payload in the peppermill);
//! - [`motion`]: where each body is and how it moves: pose, twist `t_i = T_i Psi_dot`, the
//!   twist-shaping matrix `T_i` and `T_i_dot Psi_dot`;
//! - [`terms`]: the terms of eq. (4) summed over the bodies, `I(Psi)`, `C(Psi, Psi_dot) Psi_dot`
//!   and `gamma` (the hot path of inverse and forward dynamics).
//!
//! Bodies in index order ([`BODY_NAMES`]): 0-3 screws 1L, 1R, 2L, 2R; 4, 5 nut assemblies; 6, 7
//! arms; 8, 9 forearms; 10 the peppermill.

pub mod mass;
pub mod motion;
pub mod terms;

use nalgebra::{Matrix3x4, Matrix4, Matrix4x3, RowVector4, Vector3};

use pmc_kin::{Kinematics, PmcParams};

pub use mass::{MassProperties, BODY_NAMES, N_BODIES};
pub use motion::{limb_axes, BodyPose, BodyState, BodyStates};
pub use terms::DynamicTerms;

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

impl BodySet {
    /// Mass properties and geometry from (validated) parameters.
    pub fn new(params: &PmcParams) -> Self {
        let kin = Kinematics::new(params);
        let (bodies, payload_com) = mass::lumped_mass_properties(params);
        let (axial, com_on_axis) = mass::axial_inertias(&bodies);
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
            payload_com,
            com_on_axis,
            axial,
            fixed: [false; N_BODIES],
            fixed_states: [zero; N_BODIES],
            fixed_mass: Matrix4::zeros(),
            fixed_weight: Matrix4x3::zeros(),
        };
        set.add_fixed_bodies();
        set
    }
}
