//! Mass properties of the 11 bodies of the PMC model, each in its own frame: mass `m_i` (kg),
//! centre of mass `c_i` (m) and inertia tensor `I_i` about `c_i` (kg m^2), and the axial moment of
//! inertia `J_k = k' I_i k` (kg m^2) about the body's fixed rotation axis `k` through `c_i`.
//!
//! Lumped parts: each motor's rotor is part of its screw (coaxial, direct drive, inertia
//! `motor.rotor_inertia` about `e_i`); nuts, belt pulleys and the strain-wave gear's wave
//! generator turn together at `chi_i` and, with the carriage that only translates, form the nut
//! assembly; the strain-wave gear's output flange belongs to the arm; each collar (translates
//! with the forearm's distal end, does not turn with the peppermill) is part of its forearm; the
//! payload is rigidly attached to the peppermill (combined about their common centre of mass by
//! the parallel-axis theorem).

use nalgebra::{Matrix3, Vector3};

use pmc_kin::PmcParams;

use super::motion::limb_axes;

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

/// The mass properties of every body from (validated) parameters, in index order
/// ([`BODY_NAMES`]): the screws with their motor rotors, the peppermill with its payload. Also
/// the payload's centre of mass in the peppermill frame (m).
pub(super) fn lumped_mass_properties(
    params: &PmcParams,
) -> ([MassProperties; N_BODIES], Vector3<f64>) {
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
    (bodies, cl)
}

/// Axial moments of inertia `J_k = k' I k` (kg m^2) about the centre of mass, and whether the
/// centre of mass lies on the rotation axis (screws, nuts and the peppermill only: their `rho`
/// then does not depend on the rotation angle).
pub(super) fn axial_inertias(
    bodies: &[MassProperties; N_BODIES],
) -> ([f64; N_BODIES], [bool; N_BODIES]) {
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
    (axial, com_on_axis)
}
