//! The limits a re-timing is held to, per joint, in SI units. Each is checked once here
//! ([`Limits::validate`]); the algorithms then trust them.

use super::PathError;

/// The joints' limits. `torque` is the peak torque each joint may supply; the algorithms that
/// minimise the peak report it as the fraction `lambda` of these (`|tau_m| <= lambda torque_m`).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Limits {
    /// Peak torque `tau_peak,m` (N m) per joint.
    pub torque: Vec<f64>,
    /// Speed `qdot_max,m` (rad/s) per joint, if bounded.
    pub speed: Option<Vec<f64>>,
    /// Acceleration `qddot_max,m` (rad/s^2) per joint, if bounded.
    pub acceleration: Option<Vec<f64>>,
}

impl Limits {
    /// The same peak torque and speed at each of `dof` joints.
    pub fn uniform(dof: usize, torque: f64, speed: Option<f64>) -> Self {
        Limits {
            torque: vec![torque; dof],
            speed: speed.map(|w| vec![w; dof]),
            acceleration: None,
        }
    }

    /// Check them against `dof` joints: one positive finite value per joint each.
    pub fn validate(&self, dof: usize) -> Result<(), PathError> {
        per_joint("torque_limit", Some(&self.torque), dof)?;
        per_joint("velocity_limit", self.speed.as_deref(), dof)?;
        per_joint("acceleration_limit", self.acceleration.as_deref(), dof)
    }

    /// The speed limit of joint `m` (rad/s), infinite if unbounded.
    #[inline]
    pub fn speed_of(&self, m: usize) -> f64 {
        self.speed.as_ref().map_or(f64::INFINITY, |w| w[m])
    }
}

/// A per-joint bound named `key`, if given: one positive finite value per joint (the error names
/// the length or the joint: `key (length)`, `key[m]`).
pub fn per_joint(key: &str, v: Option<&[f64]>, dof: usize) -> Result<(), PathError> {
    let Some(v) = v else { return Ok(()) };
    if v.len() != dof {
        return Err(PathError::Invalid {
            key: format!("{key} (length)"),
            value: v.len() as f64,
            reason: "must have one value per joint",
        });
    }
    match v
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && **x > 0.0))
    {
        Some((m, &x)) => Err(PathError::Invalid {
            key: format!("{key}[{m}]"),
            value: x,
            reason: "must be positive and finite",
        }),
        None => Ok(()),
    }
}
