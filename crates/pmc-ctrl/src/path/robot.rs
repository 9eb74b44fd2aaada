//! The standard [`PathSource`]: a joint path `q(s)` through given samples and a robot's
//! inverse dynamics, whose torque coefficients come from three inverse-dynamics calls per point,
//! as TOPP-RA's `JointTorqueConstraint` computes them. With `ID(q, qd, qdd) = M(q) qdd +
//! C(q, qd) qd + g(q)` (no friction; `C(q, qd) qd` quadratic in `qd`) and the original timing's
//! `qp = q'/T`, `qpp = q''/T^2`:
//! - `c = ID(q, 0, 0)`, gravity;
//! - `a = (ID(q, 0, qp) - c) / T = M qp / T`;
//! - `b = ID(q, qp, qpp) - c = M qpp + C(q, qp) qp`.
//!
//! The path through the samples is a cubic spline, C2: periodic where the path is a cycle
//! (`q` at `s = 1` equal to `q` at `s = 0`, and the spline's slope and curvature wrap), else
//! not-a-knot (scipy's `CubicSpline` default, TOPP-RA's `SplineInterpolator`).

use super::source::{PathSource, FIELDS};
use super::{Friction, PathError};

/// A robot's rigid-body inverse dynamics, in its joints (n of them).
pub trait RobotDynamics: Sync {
    /// Number of joints `n`.
    fn dof(&self) -> usize;
    /// `tau = M(q) qdd + C(q, qd) qd + g(q)` (N m) at joint positions `q` (rad), speeds `qd`
    /// (rad/s) and accelerations `qdd` (rad/s^2), into `tau`; friction is not included (it is
    /// [`Friction`]'s). An error message says why the dynamics cannot be evaluated there.
    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String>;
}

/// A C2 cubic spline `q(s)` through joint samples, `s` in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPath {
    /// The samples' `s_k`, from 0 to 1, strictly increasing.
    s: Vec<f64>,
    /// Number of joints.
    dof: usize,
    /// `q` at the samples, row-major `N x dof` (rad).
    q: Vec<f64>,
    /// `dq/ds` at the samples, row-major (rad): the spline's knot slopes.
    slope: Vec<f64>,
    /// Whether the spline is periodic.
    periodic: bool,
}

impl JointPath {
    /// The spline through `q` (row-major `N x dof`, rad) at `s` (from 0 to 1, strictly
    /// increasing, at least 4 points); `periodic`: a cycle (its last sample must equal its first).
    pub fn new(s: Vec<f64>, dof: usize, q: Vec<f64>, periodic: bool) -> Result<Self, PathError> {
        let n = s.len();
        if n < 4 {
            return Err(PathError::Invalid {
                key: "path samples".into(),
                value: n as f64,
                reason: "must be at least 4",
            });
        }
        if dof == 0 || q.len() != n * dof {
            return Err(PathError::Invalid {
                key: "q (length)".into(),
                value: q.len() as f64,
                reason: "must be the samples times the joints, at least one joint",
            });
        }
        if s[0] != 0.0 || s[n - 1] != 1.0 {
            return Err(PathError::Invalid {
                key: "s".into(),
                value: if s[0] != 0.0 { s[0] } else { s[n - 1] },
                reason: "must run from 0 to 1",
            });
        }
        if let Some(k) = s.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(PathError::Invalid {
                key: format!("s[{}]", k + 1),
                value: s[k + 1],
                reason: "must be strictly increasing",
            });
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(PathError::NonFinite {
                what: format!("q[{}]", i % dof),
                index: i / dof,
                s: s[i / dof],
            });
        }
        if periodic {
            let (first, last) = (&q[..dof], &q[(n - 1) * dof..]);
            let scale = q.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
            if let Some(m) = (0..dof).find(|&m| (first[m] - last[m]).abs() > 1e-9 * scale) {
                return Err(PathError::Invalid {
                    key: format!("q[{m}] at s = 1 (periodic path)"),
                    value: last[m],
                    reason: "must equal its value at s = 0",
                });
            }
        }
        let mut slope = vec![0.0; n * dof];
        let mut y = vec![0.0; n];
        let mut d = vec![0.0; n];
        for m in 0..dof {
            for k in 0..n {
                y[k] = q[k * dof + m];
            }
            if periodic {
                periodic_slopes(&s, &y, &mut d);
            } else {
                not_a_knot_slopes(&s, &y, &mut d);
            }
            for k in 0..n {
                slope[k * dof + m] = d[k];
            }
        }
        Ok(JointPath {
            s,
            dof,
            q,
            slope,
            periodic,
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The samples' `s_k`.
    pub fn samples(&self) -> &[f64] {
        &self.s
    }

    /// Whether the spline is periodic.
    pub fn periodic(&self) -> bool {
        self.periodic
    }

    /// `q`, `dq/ds`, `d2q/ds2` at `x` (clamped to `[0, 1]`) into the three slices.
    pub fn eval(&self, x: f64, q: &mut [f64], q1: &mut [f64], q2: &mut [f64]) {
        let s = &self.s;
        let x = x.clamp(0.0, 1.0);
        let k = s.partition_point(|&v| v <= x).clamp(1, s.len() - 1) - 1;
        let h = s[k + 1] - s[k];
        let t = (x - s[k]) / h;
        let (t2, t3) = (t * t, t * t * t);
        // Cubic Hermite basis and its first two derivatives in t.
        let h = [
            [
                2.0 * t3 - 3.0 * t2 + 1.0,
                6.0 * t2 - 6.0 * t,
                12.0 * t - 6.0,
            ],
            [
                (t3 - 2.0 * t2 + t) * h,
                (3.0 * t2 - 4.0 * t + 1.0) * h,
                (6.0 * t - 4.0) * h,
            ],
            [-2.0 * t3 + 3.0 * t2, -6.0 * t2 + 6.0 * t, -12.0 * t + 6.0],
            [(t3 - t2) * h, (3.0 * t2 - 2.0 * t) * h, (6.0 * t - 2.0) * h],
        ];
        let inv = 1.0 / (s[k + 1] - s[k]);
        let d = self.dof;
        for m in 0..d {
            let c = [
                self.q[k * d + m],
                self.slope[k * d + m],
                self.q[(k + 1) * d + m],
                self.slope[(k + 1) * d + m],
            ];
            let v = |j: usize| c.iter().zip(&h).map(|(c, h)| c * h[j]).sum::<f64>();
            q[m] = v(0);
            q1[m] = v(1) * inv;
            q2[m] = v(2) * inv * inv;
        }
    }
}

/// Knot slopes of the not-a-knot cubic spline through `(s, y)` (scipy's formulation: a
/// tridiagonal system in the slopes, the end rows eliminating the third derivative's jump at the
/// second and the last-but-one knots), solved by the Thomas algorithm.
fn not_a_knot_slopes(s: &[f64], y: &[f64], d: &mut [f64]) {
    let n = s.len();
    let dx: Vec<f64> = s.windows(2).map(|w| w[1] - w[0]).collect();
    let sl: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / dx[k]).collect();
    // Rows: lower l[k] d[k-1] + diag m[k] d[k] + upper u[k] d[k+1] = r[k].
    let (mut l, mut m, mut u, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 1..n - 1 {
        l[k] = dx[k];
        m[k] = 2.0 * (dx[k - 1] + dx[k]);
        u[k] = dx[k - 1];
        r[k] = 3.0 * (dx[k] * sl[k - 1] + dx[k - 1] * sl[k]);
    }
    let d0 = dx[0] + dx[1];
    m[0] = dx[1];
    u[0] = d0;
    r[0] = ((dx[0] + 2.0 * d0) * dx[1] * sl[0] + dx[0] * dx[0] * sl[1]) / d0;
    let dn = dx[n - 2] + dx[n - 3];
    l[n - 1] = dn;
    m[n - 1] = dx[n - 3];
    r[n - 1] =
        (dx[n - 2] * dx[n - 2] * sl[n - 3] + (2.0 * dn + dx[n - 2]) * dx[n - 3] * sl[n - 2]) / dn;
    thomas(&l, &mut m, &u, &mut r);
    d.copy_from_slice(&r);
}

/// Knot slopes of the periodic cubic spline through `(s, y)` (`y[n-1] = y[0]`): the cyclic
/// tridiagonal system of the `n - 1` distinct knots, by Sherman-Morrison on the Thomas
/// algorithm.
fn periodic_slopes(s: &[f64], y: &[f64], d: &mut [f64]) {
    let n = s.len() - 1; // distinct knots
    let dx: Vec<f64> = s.windows(2).map(|w| w[1] - w[0]).collect();
    let sl: Vec<f64> = (0..n).map(|k| (y[k + 1] - y[k]) / dx[k]).collect();
    let prev = |k: usize| (k + n - 1) % n;
    let (mut l, mut m, mut u, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        let (hp, hk) = (dx[prev(k)], dx[k]);
        l[k] = hk;
        m[k] = 2.0 * (hp + hk);
        u[k] = hp;
        r[k] = 3.0 * (hk * sl[prev(k)] + hp * sl[k]);
    }
    // Corners: row 0 has l[0] at column n-1, row n-1 has u[n-1] at column 0.
    let (alpha, beta) = (u[n - 1], l[0]);
    let gamma = -m[0];
    let mut mm = m.clone();
    mm[0] -= gamma;
    mm[n - 1] -= alpha * beta / gamma;
    let mut x = r.clone();
    let mut m1 = mm.clone();
    thomas(&l, &mut m1, &u, &mut x);
    let mut z = vec![0.0; n];
    z[0] = gamma;
    z[n - 1] = alpha;
    let mut m2 = mm;
    thomas(&l, &mut m2, &u, &mut z);
    let f = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
    for k in 0..n {
        d[k] = x[k] - f * z[k];
    }
    d[n] = d[0];
}

/// Solve the tridiagonal system (lower `l[k]` at column `k-1`, diagonal `m`, upper `u[k]` at
/// column `k+1`) in place: `r` becomes the solution, `m` is overwritten.
fn thomas(l: &[f64], m: &mut [f64], u: &[f64], r: &mut [f64]) {
    let n = m.len();
    for k in 1..n {
        let w = l[k] / m[k - 1];
        m[k] -= w * u[k - 1];
        r[k] -= w * r[k - 1];
    }
    r[n - 1] /= m[n - 1];
    for k in (0..n - 1).rev() {
        r[k] = (r[k] - u[k] * r[k + 1]) / m[k];
    }
}

/// A joint path with a robot's inverse dynamics: the [`PathSource`] of any robot.
pub struct RobotPath<'a, D: RobotDynamics> {
    path: &'a JointPath,
    dynamics: &'a D,
    duration: f64,
    friction: Friction,
}

impl<'a, D: RobotDynamics> RobotPath<'a, D> {
    /// `path` run in `duration` (s) on the original timing `s = t/T`, by a robot with
    /// `dynamics` and `friction`.
    pub fn new(
        path: &'a JointPath,
        dynamics: &'a D,
        duration: f64,
        friction: Friction,
    ) -> Result<Self, PathError> {
        if dynamics.dof() != path.dof() {
            return Err(PathError::Invalid {
                key: "inverse dynamics (joints)".into(),
                value: dynamics.dof() as f64,
                reason: "must match the path's joints",
            });
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(PathError::Invalid {
                key: "duration".into(),
                value: duration,
                reason: "must be positive and finite",
            });
        }
        friction.validate(path.dof())?;
        Ok(RobotPath {
            path,
            dynamics,
            duration,
            friction,
        })
    }
}

impl<D: RobotDynamics> PathSource for RobotPath<'_, D> {
    fn dof(&self) -> usize {
        self.path.dof()
    }

    fn duration(&self) -> f64 {
        self.duration
    }

    fn samples(&self) -> &[f64] {
        self.path.samples()
    }

    fn friction(&self) -> &Friction {
        &self.friction
    }

    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError> {
        let n = self.dof();
        debug_assert_eq!(out.len(), FIELDS * n);
        // out = [a | b | c | qp | qpp]; q in a scratch row, the torques into out's fields.
        let mut q = vec![0.0; 3 * n];
        let (q, rest) = q.split_at_mut(n);
        let (zero, tau) = rest.split_at_mut(n);
        let (abc, qpq) = out.split_at_mut(3 * n);
        let (qp, qpp) = qpq.split_at_mut(n);
        self.path.eval(s, q, qp, qpp);
        let t = self.duration;
        for m in 0..n {
            qp[m] /= t;
            qpp[m] /= t * t;
        }
        let (a, bc) = abc.split_at_mut(n);
        let (b, c) = bc.split_at_mut(n);
        let call = |qd: &[f64], qdd: &[f64], tau: &mut [f64]| {
            self.dynamics
                .inverse_dynamics(q, qd, qdd, tau)
                .map_err(|message| PathError::Dynamics { index, s, message })
        };
        call(zero, zero, c)?;
        call(zero, qp, tau)?;
        for m in 0..n {
            a[m] = (tau[m] - c[m]) / t;
        }
        call(qp, qpp, tau)?;
        for m in 0..n {
            b[m] = tau[m] - c[m];
        }
        Ok(())
    }
}
