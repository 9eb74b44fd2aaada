//! Robots the integration tests write themselves, shared by `tests/path.rs`,
//! `tests/retime.rs` and `tests/smooth_core.rs`.

#![allow(dead_code)]

use pmc_ctrl::path::RobotDynamics;

/// Gravity (m/s^2).
pub const G: f64 = 9.81;

/// One rigid inertia `J` (kg m^2), no gravity: `tau = J qdd`.
pub struct Inertia(pub f64);

impl RobotDynamics for Inertia {
    fn dof(&self) -> usize {
        1
    }
    fn inverse_dynamics(
        &self,
        _q: &[f64],
        _qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        tau[0] = self.0 * qdd[0];
        Ok(())
    }
}

/// A planar two-link arm in a vertical plane, point masses at the link ends, angles from the
/// horizontal: the textbook model.
pub struct TwoLink {
    /// Masses at the link ends (kg).
    pub m: [f64; 2],
    /// Link lengths (m).
    pub l: [f64; 2],
}

impl TwoLink {
    /// `M(q)`.
    pub fn mass(&self, q: &[f64]) -> [[f64; 2]; 2] {
        let ([m1, m2], [l1, l2]) = (self.m, self.l);
        let c2 = q[1].cos();
        let m11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2;
        let m12 = m2 * l2 * l2 + m2 * l1 * l2 * c2;
        [[m11, m12], [m12, m2 * l2 * l2]]
    }
    /// `C(q, qd) qd`.
    pub fn coriolis(&self, q: &[f64], qd: &[f64]) -> [f64; 2] {
        let h = self.m[1] * self.l[0] * self.l[1] * q[1].sin();
        [
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        ]
    }
    /// `g(q)`.
    pub fn gravity(&self, q: &[f64]) -> [f64; 2] {
        let ([m1, m2], [l1, l2]) = (self.m, self.l);
        let c12 = (q[0] + q[1]).cos();
        [
            (m1 + m2) * G * l1 * q[0].cos() + m2 * G * l2 * c12,
            m2 * G * l2 * c12,
        ]
    }
    /// `M qdd + C qd + g`.
    pub fn torque(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> [f64; 2] {
        let (m, c, g) = (self.mass(q), self.coriolis(q, qd), self.gravity(q));
        [0, 1].map(|i| m[i][0] * qdd[0] + m[i][1] * qdd[1] + c[i] + g[i])
    }
}

impl RobotDynamics for TwoLink {
    fn dof(&self) -> usize {
        2
    }
    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        tau.copy_from_slice(&self.torque(q, qd, qdd));
        Ok(())
    }
}
