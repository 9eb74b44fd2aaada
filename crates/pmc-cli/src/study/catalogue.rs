//! The motor catalogue of a study: a TOML file of motors, one table each, by name.
//!
//! ```toml
//! ["400W"]
//! rated_torque = 1.27      # N m, continuous (the RMS limit)
//! peak_torque = 3.82       # N m, instantaneous
//! max_speed = 628.3        # rad/s
//! rotor_inertia = 3.4e-5   # kg m^2
//! viscous_damping = 2e-4   # optional, N m s/rad (default: the robot's)
//! coulomb_friction = 0.02  # optional, N m (default: the robot's)
//! ```
//!
//! A point with `motor = NAME` puts that motor at all four drives (`PmcParams::motor`).

use std::collections::BTreeMap;
use std::path::Path;

use pmc_kin::params::Motor;
use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// One motor of the catalogue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatalogueMotor {
    /// Continuous torque (N m).
    pub rated_torque: f64,
    /// Instantaneous maximum torque (N m).
    pub peak_torque: f64,
    /// Maximum speed (rad/s).
    pub max_speed: f64,
    /// Rotor inertia (kg m^2).
    pub rotor_inertia: f64,
    /// Viscous damping at the shaft (N m s/rad); `None`: the robot's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscous_damping: Option<f64>,
    /// Coulomb friction (N m); `None`: the robot's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coulomb_friction: Option<f64>,
}

impl CatalogueMotor {
    /// The robot's motor replaced by this one (damping and friction kept unless given).
    pub fn fitted(&self, robot: &Motor) -> Motor {
        Motor {
            rated_torque: self.rated_torque,
            peak_torque: self.peak_torque,
            max_speed: self.max_speed,
            rotor_inertia: self.rotor_inertia,
            viscous_damping: self.viscous_damping.unwrap_or(robot.viscous_damping),
            coulomb_friction: self.coulomb_friction.unwrap_or(robot.coulomb_friction),
        }
    }
}

/// The motors of a catalogue, by name.
pub type Catalogue = BTreeMap<String, CatalogueMotor>;

/// Read a catalogue; each motor is checked as a robot's motor would be (positive, finite, peak
/// at least rated), the error naming the file and the motor.
pub fn read_catalogue(path: &Path) -> Result<Catalogue, CliError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CliError::io(path, e))?;
    let catalogue: Catalogue = toml::from_str(&text)
        .map_err(|e| CliError::scenario(&origin, e.to_string().trim().replace('\n', " ")))?;
    if catalogue.is_empty() {
        return Err(CliError::scenario(&origin, "the catalogue has no motors"));
    }
    let mut robot = pmc_kin::PmcParams::default();
    for (name, m) in &catalogue {
        robot.motor = m.fitted(&robot.motor);
        robot
            .validate()
            .map_err(|e| CliError::scenario(&origin, format!("motor `{name}`: {e}")))?;
    }
    Ok(catalogue)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_catalogue_reads_and_bad_motors_are_named() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
        let c = read_catalogue(&dir.join("catalogue/motors.toml")).unwrap();
        assert!(c.len() >= 3, "{c:?}");
        let tmp = std::env::temp_dir().join(format!("pmc-cat-{}.toml", std::process::id()));
        std::fs::write(
            &tmp,
            "[bad]\nrated_torque = 1\npeak_torque = -3\nmax_speed = 600\nrotor_inertia = 1e-5\n",
        )
        .unwrap();
        let e = read_catalogue(&tmp).unwrap_err().to_string();
        assert!(
            e.contains("motor `bad`") && e.contains("peak_torque"),
            "{e}"
        );
        std::fs::write(&tmp, "[m]\nrated_torque = 1\n").unwrap();
        let e = read_catalogue(&tmp).unwrap_err().to_string();
        assert!(e.contains("missing field `peak_torque`"), "{e}");
        std::fs::remove_file(&tmp).ok();
    }
}
