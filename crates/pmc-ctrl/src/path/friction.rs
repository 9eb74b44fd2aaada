//! Joint friction, the part of the torque that depends on the joint speed itself and so is not
//! linear in the path-speed variables: viscous `D_m w` plus smoothed Coulomb
//! `tau_c,m tanh(w / w_c)`, per joint `m`, at joint speed `w` (rad/s).

use super::PathError;

/// The friction at each joint.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Friction {
    /// Viscous damping `D_m` (N m s/rad) per joint; empty for none.
    pub viscous: Vec<f64>,
    /// Coulomb friction torque `tau_c,m` (N m) per joint; empty for none.
    pub coulomb: Vec<f64>,
    /// Coulomb smoothing speed `w_c` (rad/s): `tanh(w / w_c)` in place of `sign(w)`; positive
    /// where any `coulomb` is not 0.
    pub coulomb_smoothing: f64,
}

impl Friction {
    /// No friction.
    pub fn none() -> Self {
        Friction::default()
    }

    /// The same viscous damping and Coulomb torque at each of `dof` joints (`coulomb` 0: off).
    pub fn uniform(dof: usize, viscous: f64, coulomb: f64, coulomb_smoothing: f64) -> Self {
        Friction {
            viscous: vec![viscous; dof],
            coulomb: if coulomb != 0.0 {
                vec![coulomb; dof]
            } else {
                Vec::new()
            },
            coulomb_smoothing,
        }
    }

    /// Whether it is zero at every speed.
    pub fn is_none(&self) -> bool {
        self.viscous.iter().all(|&d| d == 0.0) && self.coulomb.iter().all(|&c| c == 0.0)
    }

    /// Check it against `dof` joints.
    pub fn validate(&self, dof: usize) -> Result<(), PathError> {
        for (name, v) in [
            ("friction.viscous", &self.viscous),
            ("friction.coulomb", &self.coulomb),
        ] {
            if !v.is_empty() && v.len() != dof {
                return Err(PathError::Invalid {
                    key: format!("{name} (length)"),
                    value: v.len() as f64,
                    reason: "must have one value per joint, or none",
                });
            }
            if let Some((m, &x)) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !(x.is_finite() && **x >= 0.0))
            {
                return Err(PathError::Invalid {
                    key: format!("{name}[{m}]"),
                    value: x,
                    reason: "must be finite and at least 0",
                });
            }
        }
        let w = self.coulomb_smoothing;
        if self.coulomb.iter().any(|&c| c != 0.0) && !(w.is_finite() && w > 0.0) {
            return Err(PathError::Invalid {
                key: "friction.coulomb_smoothing".into(),
                value: w,
                reason: "must be positive and finite where Coulomb friction is on",
            });
        }
        Ok(())
    }

    /// The friction torque (N m) of joint `m` at joint speed `w` (rad/s).
    #[inline]
    pub fn torque(&self, m: usize, w: f64) -> f64 {
        let mut f = w * self.viscous.get(m).copied().unwrap_or(0.0);
        if let Some(&c) = self.coulomb.get(m) {
            if c != 0.0 {
                f += c * (w / self.coulomb_smoothing).tanh();
            }
        }
        f
    }

    /// `d torque / d w` (N m s/rad) of joint `m` at joint speed `w` (rad/s).
    #[inline]
    pub fn slope(&self, m: usize, w: f64) -> f64 {
        let mut d = self.viscous.get(m).copied().unwrap_or(0.0);
        if let Some(&c) = self.coulomb.get(m) {
            if c != 0.0 {
                let th = (w / self.coulomb_smoothing).tanh();
                d += c / self.coulomb_smoothing * (1.0 - th * th);
            }
        }
        d
    }
}
