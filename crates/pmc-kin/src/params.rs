//! Robot parameters of the Peppermill Carrier (PMC), read from and written to TOML.
//!
//! The paper gives the architecture and the symbols (`r`, `l`, `p`, `q`, `G`) but no numbers.
//! The defaults ship as the commented file `robots/pmc.toml`, which is compiled into the crate
//! so that [`PmcParams::default`] and the file can never disagree. Every value there carries its
//! unit and whether it comes from the paper or is an assumption.
//!
//! Body frames (used by `pmc-dyn` for the centre of mass `com` and the inertia tensor `inertia`):
//! - *limb frame* of C-drive `i`: columns `(n_i, a_i, Z)` with `n_1 = +X, a_1 = +Y` and
//!   `n_2 = -Y, a_2 = +X` (both right-handed); the limb plane is spanned by `a_i` and `Z`.
//! - *screw* `iL`, `iR`: origin on the screw axis, turned by the motor angle `psi` about the
//!   drive axis (`+X` for drive 1, `+Y` for drive 2), axes parallel to the world axes at `psi = 0`.
//! - *nut assembly* `i`: origin on the drive axis, translates by `u_i`, turns by `chi_i` about the
//!   drive axis; world-aligned at `chi_i = 0`.
//! - *arm* `i` and *forearm* `i`: origin at the proximal joint, axes `(n_i, b, n_i x b)` with `b`
//!   the unit vector along the link towards its distal joint.
//! - *peppermill* and *payload*: origin at the pose point `(x_c, y_c, z_c)`, turned by `phi`
//!   about `+Z`, world-aligned at `phi = 0`.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::ParamError;

/// The default robot, the commented TOML file shipped in `robots/pmc.toml`.
pub const DEFAULT_ROBOT_TOML: &str = include_str!("../../../robots/pmc.toml");

/// Sign in front of `beta_i` in eq. (3b): `theta_1 = alpha_1 + s beta_1`,
/// `theta_2 = 2 pi - alpha_2 - s beta_2`, i.e. on which side of the line from the drive axis to
/// the collar the elbow lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssemblyMode {
    /// `s = +1`, the paper's eq. (3b).
    Positive,
    /// `s = -1`, the mirrored elbow.
    Negative,
}

impl AssemblyMode {
    /// The sign `s` (+1 or -1).
    pub fn sign(self) -> f64 {
        match self {
            AssemblyMode::Positive => 1.0,
            AssemblyMode::Negative => -1.0,
        }
    }
}

/// A rigid body: mass, centre of mass and inertia tensor about the centre of mass, both in the
/// body frame described in the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass, in the body frame (kg m^2), row-major 3x3.
    pub inertia: [[f64; 3]; 3],
}

/// The main dimensions of the PMC (eq. 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Arm length `r` (m).
    pub r: f64,
    /// Forearm length `l` (m).
    pub l: f64,
    /// Lead `p` of the C-drive screws (m per revolution; the two screws are `+p` and `-p`).
    pub p: f64,
    /// Lead `q` of the peppermill screws (m per revolution; `+q` and `-q`).
    pub q: f64,
    /// Total gear reduction `G` from the nuts to the arm (belt and strain-wave gear), dimensionless.
    pub gear_ratio: f64,
}

/// One limb: a C-drive (two screws with their motors, the nut assembly), an arm and a forearm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limb {
    /// Elbow branch of eq. (3b).
    pub assembly_mode: AssemblyMode,
    /// Height of this C-drive's axis above the world origin (m); 0 in eq. (3).
    pub axis_height: f64,
    /// Position of this limb's collar joint relative to the pose point at `phi = 0`, in the limb
    /// plane: `[along a_i, along Z]` (m); `[0, 0]` in eq. (3).
    pub collar_offset: [f64; 2],
    /// Left-hand screw with its motor's shaft (the rotor inertia is in [`Motor`]).
    pub screw_left: Body,
    /// Right-hand screw with its motor's shaft.
    pub screw_right: Body,
    /// Nut assembly: both nuts, belt pulleys and the strain-wave gear's input turn at `chi_i`;
    /// the carriage that only translates is lumped in its mass.
    pub nut: Body,
    /// Arm, from the C-drive output to the elbow (strain-wave gear's output flange lumped in).
    pub arm: Body,
    /// Forearm, from the elbow to the collar (the collar, which translates with the forearm's
    /// distal end and does not turn with the peppermill, is lumped in).
    pub forearm: Body,
}

/// Data of one servomotor (all four are alike).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Continuous (rated) torque (N m).
    pub rated_torque: f64,
    /// Peak (instantaneous maximum) torque (N m).
    pub peak_torque: f64,
    /// Maximum speed (rad/s).
    pub max_speed: f64,
    /// Rotor inertia about the motor axis (kg m^2).
    pub rotor_inertia: f64,
    /// Viscous damping at the motor shaft, motor and screw bearings together (N m s/rad).
    pub viscous_damping: f64,
    /// Coulomb friction torque at the motor shaft (N m); used only where friction is switched on.
    pub coulomb_friction: f64,
}

/// What the gripper carries: attached rigidly to the peppermill, frame as the peppermill's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass (kg); may be zero.
    pub mass: f64,
    /// Centre of mass in the peppermill frame (m).
    pub com: [f64; 3],
    /// Inertia tensor about its centre of mass (kg m^2); may be zero with a zero mass.
    pub inertia: [[f64; 3]; 3],
}

/// All parameters of a PMC: geometry, the 11 bodies, motors, payload and gravity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PmcParams {
    /// Free-form name of this robot.
    pub name: String,
    /// Lengths, leads and gear ratio.
    pub geometry: Geometry,
    /// Limb 1 (C-drive along +X) and limb 2 (C-drive along +Y), in that order.
    #[serde(deserialize_with = "exactly_two_limbs")]
    pub limb: [Limb; 2],
    /// The gripper-carrying rod with its two coaxial screws (collars excluded).
    pub peppermill: Body,
    /// What the gripper carries.
    pub payload: Payload,
    /// Servomotor data (all four alike).
    pub motor: Motor,
    /// Gravitational acceleration (m/s^2), world frame; `[0, 0, -9.81]` with Z up.
    pub gravity: [f64; 3],
}

impl Default for PmcParams {
    fn default() -> Self {
        PmcParams::from_toml_str(DEFAULT_ROBOT_TOML)
            .expect("robots/pmc.toml, compiled into pmc-kin, is a valid robot")
    }
}

impl PmcParams {
    /// Parse and validate TOML text. Unknown and missing keys, wrong types, non-finite numbers,
    /// non-positive lengths or masses and inertia tensors that are not symmetric positive
    /// definite are errors naming the key and the value.
    pub fn from_toml_str(text: &str) -> Result<Self, ParamError> {
        let params: PmcParams =
            toml::from_str(text).map_err(|e| ParamError::Toml(e.to_string().trim().to_string()))?;
        params.validate()?;
        Ok(params)
    }

    /// Read and validate a TOML file.
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ParamError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ParamError::Toml(m) => ParamError::Toml(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Serialise to TOML (lossless: `from_toml_str(to_toml_string())` gives the same values).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("PmcParams always serialises")
    }

    /// Check every value; the error names the dotted key and the value.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = &self.geometry;
        positive("geometry.r", g.r)?;
        positive("geometry.l", g.l)?;
        positive("geometry.p", g.p)?;
        positive("geometry.q", g.q)?;
        positive("geometry.gear_ratio", g.gear_ratio)?;
        for (i, limb) in self.limb.iter().enumerate() {
            let k = format!("limb[{}]", i + 1);
            finite(&format!("{k}.axis_height"), limb.axis_height)?;
            for (j, v) in limb.collar_offset.iter().enumerate() {
                finite(&format!("{k}.collar_offset[{j}]"), *v)?;
            }
            body(&format!("{k}.screw_left"), &limb.screw_left)?;
            body(&format!("{k}.screw_right"), &limb.screw_right)?;
            body(&format!("{k}.nut"), &limb.nut)?;
            body(&format!("{k}.arm"), &limb.arm)?;
            body(&format!("{k}.forearm"), &limb.forearm)?;
        }
        body("peppermill", &self.peppermill)?;
        let pl = &self.payload;
        non_negative("payload.mass", pl.mass)?;
        for (j, v) in pl.com.iter().enumerate() {
            finite(&format!("payload.com[{j}]"), *v)?;
        }
        inertia_tensor("payload.inertia", &pl.inertia, true)?; // a point mass is allowed
        let m = &self.motor;
        positive("motor.rated_torque", m.rated_torque)?;
        positive("motor.peak_torque", m.peak_torque)?;
        if m.peak_torque < m.rated_torque {
            return Err(ParamError::Invalid {
                key: "motor.peak_torque".into(),
                value: m.peak_torque.to_string(),
                reason: format!("is below motor.rated_torque = {}", m.rated_torque),
            });
        }
        positive("motor.max_speed", m.max_speed)?;
        positive("motor.rotor_inertia", m.rotor_inertia)?;
        non_negative("motor.viscous_damping", m.viscous_damping)?;
        non_negative("motor.coulomb_friction", m.coulomb_friction)?;
        for (j, v) in self.gravity.iter().enumerate() {
            finite(&format!("gravity[{j}]"), *v)?;
        }
        Ok(())
    }
}

/// `[[limb]]` must appear exactly twice: serde's `[T; 2]` reads two elements and the TOML reader
/// then ignores any further ones, so a third limb would be dropped silently.
fn exactly_two_limbs<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[Limb; 2], D::Error> {
    let limbs = Vec::<Limb>::deserialize(d)?;
    let n = limbs.len();
    <[Limb; 2]>::try_from(limbs).map_err(|_| {
        serde::de::Error::invalid_length(
            n,
            &"exactly two [[limb]] tables (limb 1 on +X, limb 2 on +Y)",
        )
    })
}

fn finite(key: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ParamError::Invalid {
            key: key.into(),
            value: v.to_string(),
            reason: "is not finite".into(),
        })
    }
}

fn positive(key: &str, v: f64) -> Result<(), ParamError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::Invalid {
            key: key.into(),
            value: v.to_string(),
            reason: "must be positive".into(),
        })
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ParamError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::Invalid {
            key: key.into(),
            value: v.to_string(),
            reason: "must not be negative".into(),
        })
    }
}

fn body(key: &str, b: &Body) -> Result<(), ParamError> {
    positive(&format!("{key}.mass"), b.mass)?;
    for (j, v) in b.com.iter().enumerate() {
        finite(&format!("{key}.com[{j}]"), *v)?;
    }
    inertia_tensor(&format!("{key}.inertia"), &b.inertia, false)
}

/// Symmetric (to 1e-12 relative) and positive definite (positive semi-definite if
/// `allow_zero`), checked through the leading principal minors (Sylvester's criterion).
fn inertia_tensor(key: &str, t: &[[f64; 3]; 3], allow_zero: bool) -> Result<(), ParamError> {
    let value = format!("{t:?}");
    for (i, row) in t.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            finite(&format!("{key}[{i}][{j}]"), *v)?;
        }
    }
    let scale = t.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
    if allow_zero && scale == 0.0 {
        return Ok(());
    }
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if (t[i][j] - t[j][i]).abs() > 1e-12 * scale {
            return Err(ParamError::Invalid {
                key: key.into(),
                value,
                reason: format!(
                    "is not symmetric: [{i}][{j}] = {} but [{j}][{i}] = {}",
                    t[i][j], t[j][i]
                ),
            });
        }
    }
    let m = nalgebra::Matrix3::from_fn(|i, j| t[i][j]);
    let ok = match m.symmetric_eigen().eigenvalues.min() {
        lo if allow_zero => lo >= -1e-12 * scale,
        lo => lo > 1e-12 * scale,
    };
    if ok {
        Ok(())
    } else {
        Err(ParamError::Invalid {
            key: key.into(),
            value,
            reason: if allow_zero {
                "is not positive semi-definite".into()
            } else {
                "is not positive definite".into()
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_is_valid_and_round_trips() {
        let p = PmcParams::default();
        let text = p.to_toml_string();
        let q = PmcParams::from_toml_str(&text).unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn unknown_key_is_named() {
        let text = DEFAULT_ROBOT_TOML.replace("gear_ratio =", "bogus_key = 1.0\ngear_ratio =");
        let e = PmcParams::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains("bogus_key"), "{e}");
    }

    #[test]
    fn missing_key_is_named() {
        let mut p: toml::Table = toml::from_str(DEFAULT_ROBOT_TOML).unwrap();
        p.get_mut("geometry")
            .unwrap()
            .as_table_mut()
            .unwrap()
            .remove("q");
        let e = PmcParams::from_toml_str(&toml::to_string(&p).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `q`"), "{e}");
    }

    #[test]
    fn bad_values_are_named() {
        let mut p = PmcParams::default();
        p.geometry.l = -0.1;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("geometry.l") && e.contains("-0.1"), "{e}");

        let mut p = PmcParams::default();
        p.limb[1].arm.mass = 0.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("limb[2].arm.mass") && e.contains('0'), "{e}");

        let mut p = PmcParams::default();
        p.limb[0].forearm.inertia[0][1] = 0.5;
        let e = p.validate().unwrap_err().to_string();
        assert!(
            e.contains("limb[1].forearm.inertia") && e.contains("not symmetric"),
            "{e}"
        );

        let mut p = PmcParams::default();
        p.peppermill.inertia = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]];
        let e = p.validate().unwrap_err().to_string();
        assert!(
            e.contains("peppermill.inertia") && e.contains("positive definite"),
            "{e}"
        );

        let mut p = PmcParams::default();
        p.gravity[2] = f64::NAN;
        assert!(p.validate().unwrap_err().to_string().contains("gravity[2]"));
    }
}
