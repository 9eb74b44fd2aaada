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
//!
//! **Time law.** The spline is the geometric path `q(p)` over the samples' parameter `p` in
//! `[0, 1]`; the original timing advances `p` with the normalised time `sigma = t/T` of the
//! original motion by a [`TimeLaw`], and the core's path parameter is `sigma` itself: the path
//! the algorithms read is `q(p(sigma))`, with, by the chain rule (`'` is `d/dsigma`, subscripts
//! `d/dp`),
//! - `q' = q_p p'`,
//! - `q'' = q_pp p'^2 + q_p p''`.
//!
//! [`TimeLaw::Uniform`] is `p = sigma` (the samples' own timing). [`TimeLaw::Quintic`] is the
//! rest-to-rest quintic `p(sigma) = 10 sigma^3 - 15 sigma^4 + 6 sigma^5`, with
//! `p' = 30 sigma^2 (1 - sigma)^2` and `p'' = 60 sigma (1 - sigma) (1 - 2 sigma)`: `p'` and `p''`
//! vanish at `sigma = 0` and `1`, so the original timing rests at both ends (`q' = q'' = 0`) and
//! the path speed there is free for a re-timing. Its grid (the path's samples, as the algorithms
//! start from) is uniform in `sigma`, as many points as the path has samples.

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
    /// The original timing: `p(sigma)`.
    law: TimeLaw,
    /// The grid in `sigma` the algorithms start from: `s` for the uniform law, uniform for the
    /// quintic.
    grid: Vec<f64>,
}

/// How the original timing advances the spline's parameter `p` with normalised time `sigma`
/// (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TimeLaw {
    /// `p = sigma`: the samples' own timing.
    #[default]
    Uniform,
    /// `p = 10 sigma^3 - 15 sigma^4 + 6 sigma^5`: rest to rest.
    Quintic,
}

impl TimeLaw {
    /// `(p, dp/dsigma, d2p/dsigma2)` at `sigma` in `[0, 1]`.
    #[inline]
    pub fn at(self, sigma: f64) -> (f64, f64, f64) {
        match self {
            TimeLaw::Uniform => (sigma, 1.0, 0.0),
            TimeLaw::Quintic => {
                let (x, y) = (sigma, 1.0 - sigma);
                let p = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                (p, 30.0 * x * x * y * y, 60.0 * x * y * (y - x))
            }
        }
    }

    /// The normalised time `sigma` in `[0, 1]` at which the law reaches `p` in `[0, 1]` (the
    /// law increases; bisection to rounding).
    pub fn inverse(self, p: f64) -> f64 {
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.at(mid).0 < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// The samples' shape and values: at least 4 points, `s` a grid from 0 to 1, `q` of
/// `N x dof` finite values, at least one joint.
fn check_samples(s: &[f64], dof: usize, q: &[f64]) -> Result<(), PathError> {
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
    super::problem::check_grid(s)?;
    if let Some(i) = q.iter().position(|x| !x.is_finite()) {
        return Err(PathError::NonFinite {
            what: format!("q[{}]", i % dof),
            index: i / dof,
            s: s[i / dof],
        });
    }
    Ok(())
}

/// A cycle's last sample equals its first, each joint to `1e-9` of the largest `|q|` (at least
/// 1 rad).
fn check_closed(dof: usize, q: &[f64]) -> Result<(), PathError> {
    let n = q.len() / dof;
    let (first, last) = (&q[..dof], &q[(n - 1) * dof..]);
    let scale = q.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    match (0..dof).find(|&m| (first[m] - last[m]).abs() > 1e-9 * scale) {
        Some(m) => Err(PathError::Invalid {
            key: format!("q[{m}] at s = 1 (periodic path)"),
            value: last[m],
            reason: "must equal its value at s = 0",
        }),
        None => Ok(()),
    }
}

/// The spline's knot slopes `dq/ds`, row-major `N x dof`: each joint's periodic or not-a-knot
/// cubic spline through its samples.
fn knot_slopes(s: &[f64], dof: usize, q: &[f64], periodic: bool) -> Vec<f64> {
    let n = s.len();
    let mut slope = vec![0.0; n * dof];
    let mut y = vec![0.0; n];
    let mut d = vec![0.0; n];
    for m in 0..dof {
        for k in 0..n {
            y[k] = q[k * dof + m];
        }
        if periodic {
            periodic_slopes(s, &y, &mut d);
        } else {
            not_a_knot_slopes(s, &y, &mut d);
        }
        for k in 0..n {
            slope[k * dof + m] = d[k];
        }
    }
    slope
}

impl JointPath {
    /// The spline through `q` (row-major `N x dof`, rad) at `s` (from 0 to 1, strictly
    /// increasing, at least 4 points); `periodic`: a cycle (its last sample must equal its first).
    pub fn new(s: Vec<f64>, dof: usize, q: Vec<f64>, periodic: bool) -> Result<Self, PathError> {
        check_samples(&s, dof, &q)?;
        if periodic {
            check_closed(dof, &q)?;
        }
        let slope = knot_slopes(&s, dof, &q, periodic);
        Ok(JointPath {
            grid: s.clone(),
            s,
            dof,
            q,
            slope,
            periodic,
            law: TimeLaw::Uniform,
        })
    }

    /// The same path on the original timing `law` (its grid: the samples' `s` for the uniform
    /// law, `sigma_k = k / (N - 1)` for the quintic).
    pub fn with_time_law(mut self, law: TimeLaw) -> Self {
        let n = self.s.len();
        self.grid = match law {
            TimeLaw::Uniform => self.s.clone(),
            TimeLaw::Quintic => (0..n).map(|k| k as f64 / (n - 1) as f64).collect(),
        };
        self.law = law;
        self
    }

    /// The algorithms' grid ([`Self::samples`]) with the original timing's `sigma` at every
    /// knot of the spline added: between two of its points the path is one cubic piece, so
    /// that coefficients sampled there interpolate to `O(h^3)` even where the samples turn
    /// sharply (a dwell at a pick: `q'` from its speed to 0 within a sample interval), which the
    /// uniform grid of the quintic law straddles. For the uniform law it is the knots.
    pub fn knot_grid(&self) -> Vec<f64> {
        let n = self.s.len();
        let mut g = self.grid.clone();
        if self.law != TimeLaw::Uniform {
            g.extend(self.s[1..n - 1].iter().map(|&p| self.law.inverse(p)));
            g.sort_by(f64::total_cmp);
            // Points within a thousandth of a grid step are one.
            let h = 1e-3 / (n - 1) as f64;
            g.dedup_by(|a, b| (*a - *b).abs() < h);
        }
        g
    }

    /// The original timing.
    pub fn time_law(&self) -> TimeLaw {
        self.law
    }

    /// The spline's knots `p_k` (the samples' parameters).
    pub fn knots(&self) -> &[f64] {
        &self.s
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The grid `sigma_k` of the original timing that the algorithms start from (the samples'
    /// `s_k` on the uniform law).
    pub fn samples(&self) -> &[f64] {
        &self.grid
    }

    /// Whether the spline is periodic.
    pub fn periodic(&self) -> bool {
        self.periodic
    }

    /// `q`, `dq/dsigma`, `d2q/dsigma2` at `sigma` (clamped to `[0, 1]`) on the original timing,
    /// into the three slices (`q' = q_p p'`, `q'' = q_pp p'^2 + q_p p''`).
    pub fn eval(&self, sigma: f64, q: &mut [f64], q1: &mut [f64], q2: &mut [f64]) {
        let sigma = sigma.clamp(0.0, 1.0);
        if self.law == TimeLaw::Uniform {
            return self.eval_geometric(sigma, q, q1, q2);
        }
        let (p, dp, ddp) = self.law.at(sigma);
        self.eval_geometric(p, q, q1, q2);
        for m in 0..self.dof {
            let (qp, qpp) = (q1[m], q2[m]);
            q1[m] = qp * dp;
            q2[m] = qpp * dp * dp + qp * ddp;
        }
    }

    /// `q`, `dq/dp`, `d2q/dp2` of the spline at `x` (clamped to `[0, 1]`) into the three slices.
    pub fn eval_geometric(&self, x: f64, q: &mut [f64], q1: &mut [f64], q2: &mut [f64]) {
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
pub struct RobotPath<'a, D: RobotDynamics + ?Sized> {
    path: &'a JointPath,
    dynamics: &'a D,
    duration: f64,
    friction: Friction,
}

impl<'a, D: RobotDynamics + ?Sized> RobotPath<'a, D> {
    /// `path` run in `duration` (s) on its time law (the core's parameter `s` is the original
    /// timing's normalised time `t/T`), by a robot with `dynamics` and `friction`.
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

/// Joints up to which a point's scratch space is on the stack.
const STACK_JOINTS: usize = 32;

impl<D: RobotDynamics + ?Sized> PathSource for RobotPath<'_, D> {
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

    fn periodic(&self) -> bool {
        self.path.periodic()
    }

    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError> {
        let n = self.dof();
        debug_assert_eq!(out.len(), FIELDS * n);
        // out = [a | b | c | qp | qpp]; q in a scratch row, the torques into out's fields. The
        // scratch row is on the stack up to STACK_JOINTS joints (no allocation per point).
        let mut stack = [0.0; 3 * STACK_JOINTS];
        let mut heap = Vec::new();
        let scratch = if n <= STACK_JOINTS {
            &mut stack[..3 * n]
        } else {
            heap.resize(3 * n, 0.0);
            &mut heap[..]
        };
        let (q, rest) = scratch.split_at_mut(n);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth path through 41 samples of two joints (not a cubic: the spline only
    /// approximates it, but exactly the same spline is read both ways below).
    fn path() -> JointPath {
        let n = 41;
        let s: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
        let q = s
            .iter()
            .flat_map(|&x| [0.4 + 1.3 * x - 0.7 * x * x, (2.0 * x).sin()])
            .collect();
        JointPath::new(s, 2, q, false).expect("the path")
    }

    #[test]
    fn quintic_law_and_its_derivatives() {
        let law = TimeLaw::Quintic;
        assert_eq!(law.at(0.0), (0.0, 0.0, 0.0));
        assert_eq!(law.at(1.0).0, 1.0);
        assert_eq!((law.at(1.0).1, law.at(1.0).2), (0.0, 0.0));
        assert_eq!(law.at(0.5).0, 0.5);
        // p' and p'' against central differences of p and p'.
        let h = 1e-5;
        for i in 1..20 {
            let x = i as f64 / 20.0;
            let (_, dp, ddp) = law.at(x);
            let fd1 = (law.at(x + h).0 - law.at(x - h).0) / (2.0 * h);
            let fd2 = (law.at(x + h).1 - law.at(x - h).1) / (2.0 * h);
            assert!((dp - fd1).abs() < 1e-8, "p' at {x}: {dp} vs {fd1}");
            assert!((ddp - fd2).abs() < 1e-7, "p'' at {x}: {ddp} vs {fd2}");
        }
    }

    #[test]
    fn quintic_timing_is_the_chain_rule_and_rests_at_both_ends() {
        let uniform = path();
        let quintic = path().with_time_law(TimeLaw::Quintic);
        assert_eq!(quintic.samples().len(), uniform.samples().len());
        assert_eq!(quintic.samples()[1], 1.0 / 40.0);
        let (mut q, mut q1, mut q2) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        let (mut g, mut g1, mut g2) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for i in 0..=50 {
            let sigma = i as f64 / 50.0;
            quintic.eval(sigma, &mut q, &mut q1, &mut q2);
            let p = 10.0 * sigma.powi(3) - 15.0 * sigma.powi(4) + 6.0 * sigma.powi(5);
            let dp = 30.0 * sigma.powi(2) - 60.0 * sigma.powi(3) + 30.0 * sigma.powi(4);
            let ddp = 60.0 * sigma - 180.0 * sigma.powi(2) + 120.0 * sigma.powi(3);
            uniform.eval(p, &mut g, &mut g1, &mut g2);
            for m in 0..2 {
                assert!((q[m] - g[m]).abs() < 1e-12);
                assert!((q1[m] - g1[m] * dp).abs() < 1e-10);
                assert!((q2[m] - (g2[m] * dp * dp + g1[m] * ddp)).abs() < 1e-9);
            }
        }
        for end in [0.0, 1.0] {
            quintic.eval(end, &mut q, &mut q1, &mut q2);
            assert_eq!(q1, [0.0; 2]);
            assert_eq!(q2, [0.0; 2]);
        }
        // The same through a robot: the original timing's qp and qpp vanish at the ends.
        struct Unit;
        impl RobotDynamics for Unit {
            fn dof(&self) -> usize {
                2
            }
            fn inverse_dynamics(
                &self,
                _q: &[f64],
                _qd: &[f64],
                qdd: &[f64],
                tau: &mut [f64],
            ) -> Result<(), String> {
                tau.copy_from_slice(qdd);
                Ok(())
            }
        }
        let robot = RobotPath::new(&quintic, &Unit, 2.0, Friction::none()).expect("source");
        let mut out = vec![0.0; FIELDS * 2];
        robot.point(0.0, 0, &mut out).expect("point");
        assert!(out[6..].iter().all(|&v| v == 0.0), "{out:?}");
    }
}
