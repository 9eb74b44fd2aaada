//! `smooth`: the deployable optimum. The lowest peak torque over *smooth* re-timings of a fixed
//! path at exactly the cycle time, optionally with a bound on the torque rate (N m/s) or on the
//! motor jerk (rad/s^3) and the motors' speed limit: a convex program, solved by the
//! structured interior-point method of [`super::ipm`] (the cycle time a convex sum, a banded
//! Newton system), or, where that does not converge (an infeasible program, say), as the
//! second-order cone program below by `clarabel`, which certifies infeasibility.
//!
//! # Path dynamics
//!
//! The path is the original trajectory with `s = t/T` in `[0, 1]` (as in [`super::optimal`]).
//! A re-timing is `s(sigma)` in normalised time `sigma = t/T` (cycle = 1), described by
//! `beta(s) = (ds/dsigma)^2` (1 on the original timing) and `u = d2s/dsigma2 = beta'(s)/2`
//! (`'` is `d/ds`). With the original motor speed `qp(s) = Psi_dot_0(sT)` (rad/s) and
//! acceleration `qpp(s) = Psi_ddot_0(sT)` (rad/s^2), the chain rule gives, per motor `m`:
//! - motor speed `Psi_dot_m = qp_m sqrt(beta)` (rad/s);
//! - motor acceleration `Psi_ddot_m = qpp_m beta + qp_m u / T` (rad/s^2);
//! - motor torque `tau_m = a_m u + b_m beta + c_m + f_m(Psi_dot_m)` (N m), with
//!   `a = I(q) qp / T`, `b = I(q) qpp + C(q, qp) qp`, `c` gravity and external wrench, and `f`
//!   the friction at the motors (viscous `D Psi_dot`, plus smoothed Coulomb
//!   `tau_c tanh(Psi_dot / w_c)` where the dynamics switch it on);
//! - time `t(s) = T int_0^s beta^(-1/2) ds` (s), so the cycle time is `T int_0^1 beta^(-1/2) ds`.
//!
//! `a`, `b`, `c`, `qp`, `qpp` are known on the trajectory's samples ([`PathCoefficients`]);
//! between samples they are interpolated by cubic Hermite polynomials with second-order
//! finite-difference slopes (error O(h^3) for a smooth path, h the sample spacing), both in the
//! solver and in the dense check.
//!
//! # The program
//!
//! `beta(s)` is a periodic uniform cubic B-spline (C2 across the wrap) with `K` coefficients
//! `c_i` ([`PeriodicBSpline`]): `beta` and `beta'` are linear in `c`, so is each motor's torque
//! except for friction. The `M + 1` collocation points are `s_j = j / M`, `M = K *
//! collocation` (several per knot span, both ends included). Variables: `c` (K), `t_j` and `r_j`
//! (M + 1 each), `lambda`, and an elastic slack `e >= 0` of the rate rows. Minimise
//! `lambda + rho e` (`rho` = [`ELASTIC_WEIGHT`]) subject to
//! 1. torque: `|tau_m(s_j)| <= lambda tau_peak` at every collocation point and motor, friction
//!    linearised about the previous iterate's `beta` (tangent of `f(qp sqrt(beta))` in `beta`);
//! 2. cycle time: `t_j >= beta_j^(-1/2)` through two rotated second-order cones per point,
//!    `r_j^2 <= beta_j` and `t_j r_j >= 1`, and the trapezoidal rule `sum_j w_j t_j <= 1`
//!    (weights `1/M`, half at both ends: the periodic trapezoidal rule, spectrally accurate for
//!    a smooth periodic integrand);
//! 3. floor: every coefficient `c_i >= min_beta`, so `beta(s) >= min_beta` everywhere (a
//!    B-spline lies in the convex hull of its coefficients);
//! 4. speed (optional): `max_m qp_m(s_j)^2 beta_j <= omega_max^2` (linear);
//! 5. torque rate (optional, `R` N m/s): on every collocation interval,
//!    `|tau_m(s_{j+1}) - tau_m(s_j)| <= R dt_j + e R dt_j^0`, where `dt_j = T h (beta_j^(-1/2) +
//!    beta_{j+1}^(-1/2)) / 2` (trapezoid, `h = 1/M`) is replaced by its tangent at the previous
//!    iterate `beta^0`: `g(beta) ~ g0 (3/2 - beta / (2 beta^0))`, `g0 = beta^0^(-1/2)`. `g` is
//!    convex, so the tangent lies below it: a solution of the linearised program meets the rate
//!    bound of its own `dt_j` (a convex-concave procedure; with `dt_j` simply frozen, as a
//!    zero-order scheme would, this is not so). The mean rate over each collocation interval is
//!    what is bounded (on the collocation intervals, and on the dense intervals that refinement
//!    adds where the dense check sees more); the dense check measures it on intervals ten times
//!    finer;
//! 6. motor jerk (optional, `J` rad/s^3): the same with `Psi_ddot_m` in place of `tau_m`
//!    (`Psi_ddot` is linear in `c` too).
//! 7. RMS torque (optional, `rms_torque_limit`, the rated torque `tau_rms`): the mean square
//!    over the cycle, `(1/T) int_0^T tau_m^2 dt = int_0^1 tau_m(s)^2 beta(s)^(-1/2) ds`
//!    (normalised time), at most `tau_rms^2` per motor. `tau^2 / r` is jointly convex in
//!    `(tau, r)` for `r > 0` and decreasing in `r`, and `sqrt(beta)` is concave, so
//!    `tau^2 beta^(-1/2)` is jointly convex in `(tau, beta)`: the constraint is convex, no
//!    linearisation needed (friction aside, as in 1.). In the program: `v_mj r_j >=
//!    (tau_mj / tau_rms)^2` (a rotated cone `(v + r, v - r, 2 tau / tau_rms)` in SOC(3)) with the
//!    same `r_j <= beta_j^(1/2)` as the cycle time, and the periodic trapezoid `sum_j w_j v_mj
//!    <= 1`. Sharing `r_j` is exact: both uses only want `r_j` larger, so at the optimum
//!    `r_j = beta_j^(1/2)` can always be taken, and `v >= tau^2 / r >= tau^2 beta^(-1/2)`
//!    makes the rows conservative, never optimistic. What is approximate is the trapezoid on
//!    the collocation points (against the dense grid's) and friction's linearisation; the dense
//!    check measures the RMS with the exact friction, and the bound given to the program is
//!    rescaled as the rate bounds are until the dense RMS is within [`RMS_TOLERANCE`].
//!
//! The elastic slack `e` keeps a linearisation that cannot meet the rate bound (the first one,
//! about the original timing, far from the answer) solvable; it is zero once the bound is met.
//!
//! # Iterations and exactness
//!
//! The program is solved repeatedly, each time linearising friction and the rate bounds about
//! the previous solution (the first about `beta = 1`). After each solve the exact cycle time of
//! the spline, `int_0^1 beta^(-1/2) ds` by adaptive Gauss-Legendre quadrature per knot span, is
//! computed and `beta` is scaled by its square, so that the cycle time is 1 (normalised; T in
//! seconds) to rounding (checked to 1e-9); all reported figures are after that scaling. Then
//! the solution is checked on a dense uniform grid of `dense_factor * M` intervals
//! ([`check_dense`]): peak `|tau_m| / tau_peak` with the exact (not linearised) friction, the
//! mean torque rate and jerk over each dense interval (its time from 3-point Gauss quadrature
//! of `beta^(-1/2)`), and the speed ratio. Where a dense point's torque ratio exceeds the
//! program's `lambda` by more than [`REFINE_TOLERANCE`] (the spline moving between collocation
//! points), every dense point of that collocation interval is added as a torque (and speed)
//! collocation point for the next solve (adding only the largest lets the bulge move to the next
//! dense point, a solve per move). Where a dense rate exceeds its limit by more than half the
//! tolerance (on the Adept cycle next to the rest points), a rate row is added on every dense
//! interval of that collocation interval, its time the trapezoid of the tangent of
//! `beta^(-1/2)` as above. No refinement is made while the friction linearisation error is
//! above [`REFINE_TOLERANCE`] of the bound (the excess then says as much about the
//! linearisation), and at most [`MAX_REFINEMENT_POINTS`] points are added in all. If the dense
//! rate still differs from its limit by more than half the tolerance when no rate row was
//! added and the program met its own bound (elastic slack zero), the bound given to the program
//! is rescaled by `limit / dense rate`, never above the limit. The iterations stop when nothing
//! was refined, the friction linearisation error at the new solution is below
//! [`FRICTION_TOLERANCE`] of the bound, with rate bounds the tangent of `beta^(-1/2)` is within
//! [`TANGENT_TOLERANCE`] of its value at the new solution at both ends of every rate row that
//! binds there (rate within 1 % of its bound: the binding rows were that little stricter than
//! the bound; no extra solve is needed to see that the linearisation settled, and a row that
//! does not bind neither moves the solution nor tightens with a new tangent), and each
//! rate bound is met on the dense grid: at most `1 + rate_tolerance` (1 %) times the limit and,
//! unless the program was given the limit itself, at least `1 - rate_tolerance`
//! times it. After `max_iterations` the last solution is returned with `converged = false` and
//! the figures reached, or an error if its elastic slack is still above 1e-3 (the rate bound
//! cannot be met). With `warm_start` (default) one solve on a quarter of the knots (2
//! collocation points per span, linearised about `beta = 1`) gives the full problem its first
//! linearisation point (carried over to the full knots by quasi-interpolation) and its rate
//! bounds; one coarse solve is enough, since iterating further on the coarse problem saves no
//! solve on the full one.
//!
//! # Solves
//!
//! Each solve starts from a linearisation point (after the first). Rows far from binding there
//! are left out of the program ([`DROP_MARGIN`]: a torque row of the sign opposite to the
//! torque's, a speed row below half the maximum squared speed, a rate row below half its
//! bound), the solution is checked against every row left out, and violated rows are added and
//! the program solved again, so that every solve returns the solution of the whole program (to
//! `VIOLATION_TOLERANCE` of a row's scale, far below the solver's tolerances). Each is counted
//! in `iterations`.
//!
//! The program is the same for both solvers. [`super::ipm`] takes it in the coefficients,
//! `lambda` and `e` only: the cycle time `sum_j w_j beta_j^(-1/2) <= 1` and the RMS sums
//! `sum_j w_j (tau_mj / tau_rms)^2 beta_j^(-1/2) <= 1` stay convex functions, so that each
//! Newton step is a banded system in the coefficients (about 1,000 unknowns at 1,000 knots);
//! the conic form below needs two cones and two variables per collocation point for them
//! (5,004 variables and 21,000-39,000 constraint rows at 1,000 knots; 14 times slower through
//! cvxpy and clarabel in the same run, `tests/bench_smooth_vs_cvxpy.py`). A conic solve
//! whose constraint matrix has the pattern of the previous one (rows kept from the previous
//! solve of the same rows stay in) reuses its solver through clarabel's data updates.
//! With `refine = false` no refinement point is added: the program keeps its collocation rows,
//! and without friction or rate bounds it is one solve of one fixed finite program (the one
//! `tests/test_smooth_cvxpy.py` formulates independently with cvxpy).
//!
//! What is exact: the cycle time (to 1e-9 and better). What holds to discretisation error: the
//! torque bound between collocation points (reported as `bound`, measured on the dense grid;
//! `grid_bound` is the program's `lambda`), the rate bounds (mean rate over each dense interval,
//! within the tolerance), and the speed limit between collocation points (reported). The path
//! coefficients between the trajectory's samples are interpolated (see above).
//!
//! # Rest points
//!
//! Where the original motion is at rest (`qp = 0`, on the Adept cycle at `s = 0` and `s =
//! 0.5`) `a = 0` and the torque does not depend on `u`; `beta` needs no special treatment there
//! (it is a smooth spline bounded below), and the motion stays at rest there (`Psi_dot = qp
//! sqrt(beta) = 0`) with the acceleration `qpp beta`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{Joints, Motor};

use super::{ipm, Evaluated, ScheduleError};

/// Weight of the elastic slack of the rate rows in the objective (-): large against any
/// torque-bound sensitivity, so that the slack is zero whenever the linearised rate bound can
/// be met.
pub const ELASTIC_WEIGHT: f64 = 1.0e3;

/// The friction linearisation has settled when its error at the new solution is at most this
/// fraction of the bound (-).
pub const FRICTION_TOLERANCE: f64 = 1e-4;

/// With rate bounds, the iterations have settled when the tangent of `beta^(-1/2)` in the rate
/// rows is at most this fraction below its value at the new solution (-): the rows were then
/// that little stricter than the rate bound, and a solve about the new solution would change
/// them by no more. The rate bound itself is checked on the dense grid regardless. At 5 % one
/// solve fewer is needed on the default robot's 1 Hz cycle (1,000 knots, 20 N m/s), for a peak
/// bound 8e-5 above the converged one (0.048166 against 0.048162 at 1e-3; `cargo run --release
/// -p pmc-ctrl --example smooth_speed`).
pub const TANGENT_TOLERANCE: f64 = 5e-2;

/// A dense point whose torque ratio exceeds the program's bound by more than this fraction is
/// added as a torque collocation point and the program solved again (-).
pub const REFINE_TOLERANCE: f64 = 1e-3;

/// Most refinement points added in all (a multiple of nothing: a cap on the program's growth).
pub const MAX_REFINEMENT_POINTS: usize = 20_000;

/// With `rms_torque_limit`, the dense grid's RMS torque is at most `1 + RMS_TOLERANCE` times the
/// rated torque (and, unless the program was given the rated torque itself, at least `1 -
/// RMS_TOLERANCE` times it) when the iterations stop (-).
pub const RMS_TOLERANCE: f64 = 1e-3;

/// The path dynamics on a grid of the path parameter `s` in `[0, 1]` (see the module
/// documentation for the formulas).
#[derive(Clone, Debug, PartialEq)]
pub struct PathCoefficients {
    /// Grid of `s` (-), strictly increasing from 0 to 1.
    pub s: Vec<f64>,
    /// `a = I qp / T` (N m): coefficient of `u = d2s/dsigma2` in the torque.
    pub a: Vec<Joints>,
    /// `b = I qpp + C(q, qp) qp` (N m): coefficient of `beta = (ds/dsigma)^2` in the torque.
    pub b: Vec<Joints>,
    /// Gravity and external-wrench torque (N m), independent of the timing.
    pub c: Vec<Joints>,
    /// Original motor speeds `qp` (rad/s): `Psi_dot = qp sqrt(beta)`.
    pub qp: Vec<Joints>,
    /// Original motor accelerations `qpp` (rad/s^2): `Psi_ddot = qpp beta + qp u / T`.
    pub qpp: Vec<Joints>,
    /// Cycle time `T` (s).
    pub period: f64,
    /// Viscous damping at each motor `D` (N m s/rad): friction `D Psi_dot`.
    pub damping: f64,
    /// Coulomb friction torque `tau_c` (N m), 0 if off: friction `tau_c tanh(Psi_dot / w_c)`.
    pub coulomb: f64,
    /// Coulomb smoothing speed `w_c` (rad/s), positive if `coulomb` is not 0.
    pub coulomb_smoothing: f64,
}

impl PathCoefficients {
    /// The path dynamics of an evaluated trajectory: one configuration per sample, `a`, `b`, `c`
    /// as for the optimal re-timing (`super::torque_coefficients`), friction from the dynamics'
    /// options. The trajectory must start at `t = 0`.
    pub fn from_evaluated(dynamics: &Dynamics, before: &Evaluated) -> Result<Self, ScheduleError> {
        let j = &before.joint;
        let period = before.cartesian.duration();
        let n = j.len();
        if !(period > 0.0) || !period.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "trajectory duration",
                value: period,
                reason: "must be positive and finite",
            });
        }
        let t0 = j.t()[0];
        if t0 != 0.0 {
            return Err(ScheduleError::Invalid {
                key: "trajectory start time",
                value: t0,
                reason: "must be 0",
            });
        }
        let mut p = PathCoefficients {
            s: Vec::with_capacity(n),
            a: Vec::with_capacity(n),
            b: Vec::with_capacity(n),
            c: Vec::with_capacity(n),
            qp: Vec::with_capacity(n),
            qpp: Vec::with_capacity(n),
            period,
            damping: dynamics.damping,
            coulomb: if dynamics.options.coulomb {
                dynamics.coulomb_friction
            } else {
                0.0
            },
            coulomb_smoothing: dynamics.options.coulomb_smoothing,
        };
        for k in 0..n {
            let cfg = dynamics
                .configuration(&j.psi()[k])
                .map_err(pmc_dyn::DynError::from)?;
            let qp = j.psi_d()[k];
            let qpp = j.psi_dd()[k];
            let (a, b, c) = super::torque_coefficients(dynamics, &cfg, &qp, &qpp, period);
            p.s.push(j.t()[k] / period);
            p.a.push(a);
            p.b.push(b);
            p.c.push(c);
            p.qp.push(qp);
            p.qpp.push(qpp);
        }
        if let Some(last) = p.s.last_mut() {
            *last = 1.0;
        }
        Ok(p)
    }

    /// Friction torque the motors supply at motor speed `w` (rad/s), N m.
    pub fn friction(&self, w: &Joints) -> Joints {
        let mut f = w * self.damping;
        if self.coulomb != 0.0 {
            f += w.map(|x| self.coulomb * (x / self.coulomb_smoothing).tanh());
        }
        f
    }

    /// Friction and its derivative with respect to `beta` at `beta` (> 0), per motor.
    fn friction_tangent(&self, qp: &Joints, beta: f64) -> (Joints, Joints) {
        let r = beta.sqrt();
        let w = qp * r;
        let f = self.friction(&w);
        let mut df = Joints::zeros();
        for m in 0..4 {
            let mut dw = self.damping;
            if self.coulomb != 0.0 {
                let th = (w[m] / self.coulomb_smoothing).tanh();
                dw += self.coulomb / self.coulomb_smoothing * (1.0 - th * th);
            }
            df[m] = dw * qp[m] / (2.0 * r);
        }
        (f, df)
    }

    /// Checks lengths, the grid, the period, friction and finiteness.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let n = self.s.len();
        if n < 3 {
            return Err(ScheduleError::Invalid {
                key: "path samples",
                value: n as f64,
                reason: "must be at least 3",
            });
        }
        for (key, v) in [
            ("path a", &self.a),
            ("path b", &self.b),
            ("path c", &self.c),
            ("path qp", &self.qp),
            ("path qpp", &self.qpp),
        ] {
            if v.len() != n {
                return Err(ScheduleError::Invalid {
                    key,
                    value: v.len() as f64,
                    reason: "length differs from the grid's",
                });
            }
            if v.iter().any(|x| x.iter().any(|y| !y.is_finite())) {
                return Err(ScheduleError::Invalid {
                    key,
                    value: f64::NAN,
                    reason: "has a non-finite entry",
                });
            }
        }
        if self.s[0] != 0.0 || self.s[n - 1] != 1.0 {
            return Err(ScheduleError::Invalid {
                key: "path s",
                value: if self.s[0] != 0.0 {
                    self.s[0]
                } else {
                    self.s[n - 1]
                },
                reason: "must run from 0 to 1",
            });
        }
        for w in self.s.windows(2) {
            if !(w[1] > w[0]) {
                return Err(ScheduleError::Invalid {
                    key: "path s",
                    value: w[1],
                    reason: "must be strictly increasing",
                });
            }
        }
        if !(self.period > 0.0) || !self.period.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path period",
                value: self.period,
                reason: "must be positive and finite",
            });
        }
        if !(self.damping >= 0.0) || !self.damping.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path damping",
                value: self.damping,
                reason: "must be non-negative and finite",
            });
        }
        if !self.coulomb.is_finite() {
            return Err(ScheduleError::Invalid {
                key: "path coulomb",
                value: self.coulomb,
                reason: "must be finite",
            });
        }
        if self.coulomb != 0.0
            && (!(self.coulomb_smoothing > 0.0) || !self.coulomb_smoothing.is_finite())
        {
            return Err(ScheduleError::Invalid {
                key: "path coulomb_smoothing",
                value: self.coulomb_smoothing,
                reason: "must be positive and finite with Coulomb friction",
            });
        }
        Ok(())
    }
}

/// The path coefficients at one `s`.
#[derive(Clone, Copy, Debug)]
struct Coef {
    a: Joints,
    b: Joints,
    c: Joints,
    qp: Joints,
    qpp: Joints,
}

impl PathCoefficients {
    /// The path coefficients at the points `s` (in `[0, 1]`), interpolated between the samples
    /// exactly as the solver and the dense check do (cubic Hermite, finite-difference slopes);
    /// `period` and friction are copied. At the collocation points
    /// ([`SmoothSettings::collocation_points`]) these are the coefficients of the program's
    /// rows, for an independent formulation of the same program.
    pub fn interpolated(&self, s: &[f64]) -> Result<PathCoefficients, ScheduleError> {
        self.validate()?;
        if let Some(&x) = s.iter().find(|x| !(0.0..=1.0).contains(*x)) {
            return Err(ScheduleError::Invalid {
                key: "interpolation point",
                value: x,
                reason: "must be in [0, 1]",
            });
        }
        let interp = Interp::new(self);
        let coef: Vec<Coef> = s.iter().map(|&x| interp.at(x)).collect();
        Ok(PathCoefficients {
            s: s.to_vec(),
            a: coef.iter().map(|k| k.a).collect(),
            b: coef.iter().map(|k| k.b).collect(),
            c: coef.iter().map(|k| k.c).collect(),
            qp: coef.iter().map(|k| k.qp).collect(),
            qpp: coef.iter().map(|k| k.qpp).collect(),
            period: self.period,
            damping: self.damping,
            coulomb: self.coulomb,
            coulomb_smoothing: self.coulomb_smoothing,
        })
    }
}

/// Cubic Hermite interpolation of the path coefficients with finite-difference slopes.
struct Interp<'a> {
    p: &'a PathCoefficients,
    /// `d/ds` of a, b, c, qp, qpp at the grid points.
    d: [Vec<Joints>; 5],
}

/// Second-order finite-difference slopes on a non-uniform grid (one-sided at the ends).
fn slopes(s: &[f64], y: &[Joints]) -> Vec<Joints> {
    let n = s.len();
    let mut d = Vec::with_capacity(n);
    for k in 0..n {
        let (i0, i1, i2) = if k == 0 {
            (0, 1, 2)
        } else if k == n - 1 {
            (n - 3, n - 2, n - 1)
        } else {
            (k - 1, k, k + 1)
        };
        // Derivative at s[k] of the parabola through the three points (Lagrange form).
        let (x0, x1, x2, x) = (s[i0], s[i1], s[i2], s[k]);
        let l0 = ((x - x1) + (x - x2)) / ((x0 - x1) * (x0 - x2));
        let l1 = ((x - x0) + (x - x2)) / ((x1 - x0) * (x1 - x2));
        let l2 = ((x - x0) + (x - x1)) / ((x2 - x0) * (x2 - x1));
        d.push(y[i0] * l0 + y[i1] * l1 + y[i2] * l2);
    }
    d
}

impl<'a> Interp<'a> {
    fn new(p: &'a PathCoefficients) -> Self {
        Interp {
            p,
            d: [
                slopes(&p.s, &p.a),
                slopes(&p.s, &p.b),
                slopes(&p.s, &p.c),
                slopes(&p.s, &p.qp),
                slopes(&p.s, &p.qpp),
            ],
        }
    }

    fn at(&self, x: f64) -> Coef {
        let s = &self.p.s;
        let x = x.clamp(0.0, 1.0);
        let k = s.partition_point(|&v| v <= x).clamp(1, s.len() - 1) - 1;
        self.on(k, x)
    }

    /// At increasing points `x`: the sample interval found by walking on from the last one's
    /// instead of by bisection.
    fn along(&self, x: impl Iterator<Item = f64>) -> Vec<Coef> {
        let s = &self.p.s;
        let last = s.len() - 2;
        let mut k = 0;
        x.map(|x| {
            let x = x.clamp(0.0, 1.0);
            // The last sample interval whose start is at most x (the first if none is).
            while k < last && s[k + 1] <= x {
                k += 1;
            }
            self.on(k, x)
        })
        .collect()
    }

    /// At `x` in sample interval `k` (or beyond its ends, at the path's).
    fn on(&self, k: usize, x: f64) -> Coef {
        let s = &self.p.s;
        let h = s[k + 1] - s[k];
        let t = (x - s[k]) / h;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = (t3 - 2.0 * t2 + t) * h;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = (t3 - t2) * h;
        let f =
            |y: &[Joints], d: &[Joints]| y[k] * h00 + d[k] * h10 + y[k + 1] * h01 + d[k + 1] * h11;
        Coef {
            a: f(&self.p.a, &self.d[0]),
            b: f(&self.p.b, &self.d[1]),
            c: f(&self.p.c, &self.d[2]),
            qp: f(&self.p.qp, &self.d[3]),
            qpp: f(&self.p.qpp, &self.d[4]),
        }
    }
}

/// A dense uniform grid of `s` with the path coefficients at its points, interpolated once:
/// the dense check of every solve and the refinement points read them.
struct DenseGrid {
    /// Number of intervals.
    intervals: usize,
    /// The path coefficients at the `intervals + 1` points.
    coef: Vec<Coef>,
}

impl DenseGrid {
    fn new(interp: &Interp<'_>, intervals: usize) -> Self {
        let mut grid = DenseGrid {
            intervals,
            coef: Vec::new(),
        };
        grid.coef = interp.along((0..=intervals).map(|i| grid.s(i)));
        grid
    }

    /// The `i`-th point (-).
    fn s(&self, i: usize) -> f64 {
        if i >= self.intervals {
            1.0
        } else {
            i as f64 * (1.0 / self.intervals as f64)
        }
    }
}

/// `beta` and `beta'` of a spline from its knot spans' cubics ([`PeriodicBSpline::span_cubic`]),
/// keeping the last span's: the dense check evaluates the spline 4 times per dense interval,
/// twenty intervals to a span.
struct SpanCubics<'a> {
    spline: &'a PeriodicBSpline,
    span: usize,
    cubic: [f64; 4],
}

impl<'a> SpanCubics<'a> {
    fn new(spline: &'a PeriodicBSpline) -> Self {
        SpanCubics {
            spline,
            span: usize::MAX,
            cubic: [0.0; 4],
        }
    }

    /// `(beta, beta')` at `s` (taken modulo 1), the derivative in `s`.
    fn at(&mut self, s: f64) -> (f64, f64) {
        let k = self.spline.knots();
        let (span, u) = span_of(k, s);
        if span != self.span {
            self.span = span;
            self.cubic = self.spline.span_cubic(span);
        }
        let c = &self.cubic;
        let beta = c[0] + u * (c[1] + u * (c[2] + u * c[3]));
        let d1 = (c[1] + u * (2.0 * c[2] + 3.0 * u * c[3])) * k as f64;
        (beta, d1)
    }

    /// `int_{s0}^{s1} beta^(-1/2) ds` by 3-point Gauss-Legendre quadrature.
    fn gauss3(&mut self, s0: f64, s1: f64) -> f64 {
        let h = s1 - s0;
        GL3.iter()
            .map(|&(x, w)| w / self.at(s0 + x * h).0.sqrt())
            .sum::<f64>()
            * h
    }
}

/// A periodic uniform cubic B-spline on `[0, 1)` (C2, also across the wrap) for
/// `beta(s) = (ds/dsigma)^2` (-): `K` coefficients, knots at `i / K`; on the span
/// `[k/K, (k+1)/K)` it is `sum_{i=0..3} c_{(k+i) mod K} B_i(K s - k)` with the uniform cubic
/// B-spline basis `B_i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicBSpline {
    /// The coefficients `c_i` (-).
    pub coefficients: Vec<f64>,
}

/// Basis of one point: the first coefficient's index and the four weights of `beta`, `beta'`
/// and `beta''` (derivatives in `s`).
#[derive(Clone, Copy, Debug)]
struct Basis {
    first: usize,
    n0: [f64; 4],
    n1: [f64; 4],
    n2: [f64; 4],
}

impl Basis {
    fn index(&self, i: usize, k: usize) -> usize {
        ipm::cyclic(self.first + i, k)
    }
}

/// The knot span of `s` (taken modulo 1) on `k` uniform spans, and `s`'s coordinate on it in
/// `[0, 1]`.
fn span_of(k: usize, s: f64) -> (usize, f64) {
    let kf = k as f64;
    // `rem_euclid` is a call to `fmod`: only where `s` is outside [0, 1).
    let s = if (0.0..1.0).contains(&s) {
        s
    } else {
        s.rem_euclid(1.0)
    };
    let x = s * kf;
    let span = (x.floor() as usize).min(k - 1);
    (span, (x - span as f64).clamp(0.0, 1.0))
}

fn basis(k: usize, s: f64) -> Basis {
    let kf = k as f64;
    let (span, u) = span_of(k, s);
    let (u2, u3, v) = (u * u, u * u * u, 1.0 - u);
    let n0 = [
        v * v * v / 6.0,
        (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0,
        (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0,
        u3 / 6.0,
    ];
    let n1 = [
        -0.5 * v * v * kf,
        (1.5 * u2 - 2.0 * u) * kf,
        (-1.5 * u2 + u + 0.5) * kf,
        0.5 * u2 * kf,
    ];
    let k2 = kf * kf;
    let n2 = [v * k2, (3.0 * u - 2.0) * k2, (1.0 - 3.0 * u) * k2, u * k2];
    Basis {
        first: span,
        n0,
        n1,
        n2,
    }
}

/// Gauss-Legendre nodes and weights on [0, 1], 5 points.
const GL5: [(f64, f64); 5] = [
    (0.046_910_077_030_668_004, 0.118_463_442_528_094_54),
    (0.230_765_344_947_158_45, 0.239_314_335_249_683_23),
    (0.5, 0.284_444_444_444_444_45),
    (0.769_234_655_052_841_6, 0.239_314_335_249_683_23),
    (0.953_089_922_969_332, 0.118_463_442_528_094_54),
];

/// Gauss-Legendre nodes and weights on [0, 1], 3 points.
const GL3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 0.277_777_777_777_777_8),
    (0.5, 0.444_444_444_444_444_4),
    (0.887_298_334_620_741_7, 0.277_777_777_777_777_8),
];

impl PeriodicBSpline {
    /// A spline from its coefficients: at least 4, all finite and positive.
    pub fn new(coefficients: Vec<f64>) -> Result<Self, ScheduleError> {
        if coefficients.len() < 4 {
            return Err(ScheduleError::Invalid {
                key: "spline coefficients",
                value: coefficients.len() as f64,
                reason: "must be at least 4",
            });
        }
        if let Some(&c) = coefficients.iter().find(|c| !(**c > 0.0) || !c.is_finite()) {
            return Err(ScheduleError::Invalid {
                key: "spline coefficient",
                value: c,
                reason: "must be positive and finite",
            });
        }
        Ok(PeriodicBSpline { coefficients })
    }

    /// Number of coefficients (= knot spans) `K`.
    pub fn knots(&self) -> usize {
        self.coefficients.len()
    }

    /// `(beta, beta', beta'')` at `s` (taken modulo 1), derivatives in `s`.
    pub fn eval(&self, s: f64) -> (f64, f64, f64) {
        let k = self.knots();
        let bs = basis(k, s);
        let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for i in 0..4 {
            let c = self.coefficients[bs.index(i, k)];
            v += bs.n0[i] * c;
            d1 += bs.n1[i] * c;
            d2 += bs.n2[i] * c;
        }
        (v, d1, d2)
    }

    fn beta(&self, s: f64) -> f64 {
        self.eval(s).0
    }

    /// `beta` on knot span `span` as a cubic in the span's own coordinate `u = s K - span` in
    /// `[0, 1]`: `[c0, c1, c2, c3]` with `beta = c0 + u (c1 + u (c2 + u c3))` (the uniform cubic
    /// B-spline's basis in power form), so that a quadrature on the span evaluates a polynomial
    /// instead of the basis at every node.
    fn span_cubic(&self, span: usize) -> [f64; 4] {
        let k = self.knots();
        let c = |i: usize| self.coefficients[ipm::cyclic(span + i, k)];
        let (p0, p1, p2, p3) = (c(0), c(1), c(2), c(3));
        [
            (p0 + 4.0 * p1 + p2) / 6.0,
            (p2 - p0) / 2.0,
            (p0 - 2.0 * p1 + p2) / 2.0,
            (-p0 + 3.0 * p1 - 3.0 * p2 + p3) / 6.0,
        ]
    }

    /// `int_{u0}^{u1} p(u)^(-1/2) du` of one span's cubic `p` ([`Self::span_cubic`]), adaptive
    /// Gauss-Legendre: halves until two halves agree with the whole to 1e-14.
    fn piece_time(p: &[f64; 4], u0: f64, u1: f64, whole: f64, depth: u32) -> f64 {
        let mid = 0.5 * (u0 + u1);
        let left = Self::gauss5(p, u0, mid);
        let right = Self::gauss5(p, mid, u1);
        let both = left + right;
        if depth == 0 || (both - whole).abs() <= 1e-14 * both.abs() {
            both
        } else {
            Self::piece_time(p, u0, mid, left, depth - 1)
                + Self::piece_time(p, mid, u1, right, depth - 1)
        }
    }

    fn gauss5(p: &[f64; 4], u0: f64, u1: f64) -> f64 {
        let h = u1 - u0;
        GL5.iter()
            .map(|&(x, w)| {
                let u = u0 + x * h;
                w / (p[0] + u * (p[1] + u * (p[2] + u * p[3]))).sqrt()
            })
            .sum::<f64>()
            * h
    }

    /// Normalised time `int_{s0}^{s1} beta^(-1/2) ds` for `0 <= s0 <= s1 <= 1` (-), by adaptive
    /// Gauss-Legendre quadrature on each knot span (`beta` is a cubic there); multiply by `T`
    /// for seconds.
    pub fn time(&self, s0: f64, s1: f64) -> f64 {
        let k = self.knots() as f64;
        let (s0, s1) = (s0.clamp(0.0, 1.0), s1.clamp(0.0, 1.0));
        if s1 <= s0 {
            return 0.0;
        }
        // Span by span (beta is one cubic on each): span j covers [j / K, (j + 1) / K].
        let last = self.knots() - 1;
        let (first, end) = (
            ((s0 * k).floor() as usize).min(last),
            ((s1 * k).floor() as usize).min(last),
        );
        let mut total = 0.0;
        for j in first..=end {
            let (u0, u1) = (
                (s0 * k - j as f64).clamp(0.0, 1.0),
                (s1 * k - j as f64).clamp(0.0, 1.0),
            );
            if u1 > u0 {
                let p = self.span_cubic(j);
                total += Self::piece_time(&p, u0, u1, Self::gauss5(&p, u0, u1), 12);
            }
        }
        total / k
    }

    /// The cycle time `int_0^1 beta^(-1/2) ds` (-, normalised: 1 is the original cycle time).
    pub fn cycle_time(&self) -> f64 {
        self.time(0.0, 1.0)
    }

    /// Normalised times `sigma(s_k) = int_0^{s_k} beta^(-1/2) ds` at increasing `s_k` in
    /// `[0, 1]` (the new clock; multiply by `T` for seconds).
    pub fn clock(&self, s: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(s.len());
        let (mut prev, mut acc) = (0.0, 0.0);
        for &x in s {
            acc += self.time(prev, x);
            prev = x.max(prev);
            out.push(acc);
        }
        out
    }

    /// Coefficients of a spline on `k` knots close to this one (the same if `k` is this
    /// spline's), each at least `floor`: the quasi-interpolant
    /// `(8 beta(x_i) - beta(x_i - 1/k) - beta(x_i + 1/k)) / 6` at the coefficient's centre
    /// `x_i = (i - 1) / k`, exact for a cubic.
    fn on_knots(&self, k: usize, floor: f64) -> Vec<f64> {
        if k == self.knots() {
            return self.coefficients.iter().map(|&c| c.max(floor)).collect();
        }
        let h = 1.0 / k as f64;
        (0..k)
            .map(|i| {
                let x = (i as f64 - 1.0) * h;
                let v = (8.0 * self.beta(x) - self.beta(x - h) - self.beta(x + h)) / 6.0;
                v.max(floor)
            })
            .collect()
    }

    fn scale(&mut self, f: f64) {
        for c in self.coefficients.iter_mut() {
            *c *= f;
        }
    }
}

/// Default bound on the torque rate of `smooth`, relative to the unscheduled trajectory's
/// peak torque rate (-).
pub const DEFAULT_RELATIVE_TORQUE_RATE: f64 = 2.0;

/// Settings of the smooth re-timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothSettings {
    /// Number of B-spline coefficients `K` (at least 8).
    pub knots: usize,
    /// Collocation points per knot span (at least 1).
    pub collocation: usize,
    /// Bound on `|d tau_m / dt|` (N m/s), none if `None`.
    pub torque_rate_limit: Option<f64>,
    /// When neither `torque_rate_limit` nor `jerk_limit` is set: bound the torque rate at this
    /// multiple of the unscheduled trajectory's peak torque rate (as run), in
    /// [`super::schedule`]. `None` for no rate bound. The default, 2, was chosen from the
    /// trade-off measured on the default robot's Adept cycle
    /// (`cargo test --release -p pmc-ctrl --test as_run -- --ignored --nocapture smooth_rate_tradeoff`).
    pub relative_torque_rate_limit: Option<f64>,
    /// Bound on the motor jerk `|d Psi_ddot_m / dt|` (rad/s^3), none if `None`.
    pub jerk_limit: Option<f64>,
    /// Keep the motor speeds within the motor's maximum speed (at the collocation points).
    pub speed_limit: bool,
    /// Keep every motor's RMS torque over the cycle within the motor's rated (continuous)
    /// torque, `Motor::rated_torque` (exact convex rows; see the module documentation).
    pub rms_torque_limit: bool,
    /// Maximum number of convex solves.
    pub max_iterations: usize,
    /// Lower bound on the B-spline coefficients, hence on `beta` everywhere (-).
    pub min_beta: f64,
    /// Relative tolerance on the rate bounds as checked on the dense grid (-).
    pub rate_tolerance: f64,
    /// Dense check: intervals per collocation interval.
    pub dense_factor: usize,
    /// Solve on a quarter of the knots first and start from that solution (`knots >= 64`).
    pub warm_start: bool,
    /// Add torque rows at dense points where the bound is exceeded between collocation points
    /// and solve again (default). Off, the program keeps exactly the collocation rows
    /// ([`SmoothSettings::collocation_points`]): without friction and rate bounds it is then
    /// solved once on the full knots (a warm start changes nothing but the linearisation point,
    /// which such a program does not use), so that an independent formulation of the same
    /// finite program can be compared with it; the dense `bound` may then exceed `grid_bound`.
    pub refine: bool,
}

impl Default for SmoothSettings {
    fn default() -> Self {
        SmoothSettings {
            knots: 200,
            collocation: 2,
            torque_rate_limit: None,
            relative_torque_rate_limit: Some(DEFAULT_RELATIVE_TORQUE_RATE),
            jerk_limit: None,
            speed_limit: true,
            rms_torque_limit: false,
            max_iterations: 20,
            min_beta: 1e-4,
            rate_tolerance: 0.01,
            dense_factor: 10,
            warm_start: true,
            refine: true,
        }
    }
}

impl SmoothSettings {
    /// The program's `M + 1` collocation points `s_j = j / M`, `M = knots * collocation` (both
    /// ends included; the last is exactly 1), before any refinement point.
    pub fn collocation_points(&self) -> Vec<f64> {
        let m = self.knots * self.collocation;
        (0..=m)
            .map(|j| if j == m { 1.0 } else { j as f64 / m as f64 })
            .collect()
    }

    /// Checks every setting, naming the first invalid one.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        if self.knots < 8 {
            return Err(ScheduleError::Invalid {
                key: "smooth.knots",
                value: self.knots as f64,
                reason: "must be at least 8",
            });
        }
        if self.collocation < 1 {
            return Err(ScheduleError::Invalid {
                key: "smooth.collocation",
                value: self.collocation as f64,
                reason: "must be at least 1",
            });
        }
        if self.knots.saturating_mul(self.collocation) > 1_000_000 {
            return Err(ScheduleError::Invalid {
                key: "smooth.knots * smooth.collocation",
                value: self.knots as f64 * self.collocation as f64,
                reason: "must be at most 1e6",
            });
        }
        if let Some(r) = self.torque_rate_limit {
            if !(r > 0.0) || !r.is_finite() {
                return Err(ScheduleError::Invalid {
                    key: "smooth.torque_rate_limit",
                    value: r,
                    reason: "must be positive and finite (N m/s)",
                });
            }
        }
        if let Some(r) = self.relative_torque_rate_limit {
            if !(r > 0.0) || !r.is_finite() {
                return Err(ScheduleError::Invalid {
                    key: "smooth.relative_torque_rate_limit",
                    value: r,
                    reason: "must be positive and finite (a multiple of the unscheduled peak torque rate)",
                });
            }
        }
        if let Some(j) = self.jerk_limit {
            if !(j > 0.0) || !j.is_finite() {
                return Err(ScheduleError::Invalid {
                    key: "smooth.jerk_limit",
                    value: j,
                    reason: "must be positive and finite (rad/s^3)",
                });
            }
        }
        if self.max_iterations < 1 {
            return Err(ScheduleError::Invalid {
                key: "smooth.max_iterations",
                value: self.max_iterations as f64,
                reason: "must be at least 1",
            });
        }
        if !(self.min_beta > 0.0) || !(self.min_beta < 1.0) {
            return Err(ScheduleError::Invalid {
                key: "smooth.min_beta",
                value: self.min_beta,
                reason: "must be in (0, 1)",
            });
        }
        if !(self.rate_tolerance >= 0.0) || !(self.rate_tolerance < 1.0) {
            return Err(ScheduleError::Invalid {
                key: "smooth.rate_tolerance",
                value: self.rate_tolerance,
                reason: "must be in [0, 1)",
            });
        }
        if self.dense_factor < 1 || self.dense_factor > 1000 {
            return Err(ScheduleError::Invalid {
                key: "smooth.dense_factor",
                value: self.dense_factor as f64,
                reason: "must be in 1..=1000",
            });
        }
        Ok(())
    }
}

/// Figures of a re-timing measured on a dense uniform grid of `s`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DenseCheck {
    /// Number of dense intervals.
    pub intervals: usize,
    /// Peak `|tau_m|` per motor (N m), exact friction.
    pub peak_torque: [f64; 4],
    /// Largest `|tau_m| / tau_peak` over the motors (-).
    pub bound: f64,
    /// RMS torque per motor over the cycle, `(int_0^1 tau_m^2 beta^(-1/2) ds)^(1/2)` (N m; the
    /// cycle time is 1 in these units), by the trapezoid on the dense grid, exact friction.
    pub rms_torque: [f64; 4],
    /// Largest mean `|d tau_m / dt|` over a dense interval, over the motors (N m/s).
    pub torque_rate: f64,
    /// Largest mean `|d Psi_ddot_m / dt|` over a dense interval, over the motors (rad/s^3).
    pub jerk: f64,
    /// Largest `|Psi_dot_m| / omega_max` (-).
    pub speed_ratio: f64,
    /// Smallest and largest `beta` on the grid (-).
    pub beta_range: [f64; 2],
}

/// Checks a re-timing `beta(s)` of a path on `intervals` uniform intervals of `s`: torques with
/// the exact friction, mean torque rate and jerk per interval (interval time by 3-point Gauss
/// quadrature of `beta^(-1/2)`), speeds. Path coefficients are interpolated as in the solver.
pub fn check_dense(
    path: &PathCoefficients,
    motor: &Motor,
    spline: &PeriodicBSpline,
    intervals: usize,
) -> Result<DenseCheck, ScheduleError> {
    path.validate()?;
    if intervals < 1 {
        return Err(ScheduleError::Invalid {
            key: "dense intervals",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    let grid = DenseGrid::new(&Interp::new(path), intervals);
    Ok(dense(path, &grid, motor, spline, None))
}

/// What the dense check collects for the next solve: per block of `block` dense intervals
/// (one collocation interval), whether the torque ratio exceeds `torque` somewhere in it, and
/// whether the mean torque rate (jerk) over one of its dense intervals exceeds `rate` (`jerk`).
struct Refine<'a> {
    block: usize,
    torque: f64,
    rate: Option<f64>,
    jerk: Option<f64>,
    /// Blocks (collocation intervals) whose torque ratio exceeds `torque`.
    torque_blocks: &'a mut Vec<usize>,
    /// Blocks whose dense rate (jerk) exceeds `rate` (`jerk`).
    rate_blocks: &'a mut Vec<usize>,
}

fn dense(
    path: &PathCoefficients,
    grid: &DenseGrid,
    motor: &Motor,
    spline: &PeriodicBSpline,
    mut refine: Option<Refine<'_>>,
) -> DenseCheck {
    let intervals = grid.intervals;
    let mut cubics = SpanCubics::new(spline);
    let block = refine.as_ref().map_or(usize::MAX, |r| r.block.max(1));
    let (mut block_torque, mut block_rate) = (false, false);
    let period = path.period;
    let h = 1.0 / intervals as f64;
    let mut out = DenseCheck {
        intervals,
        peak_torque: [0.0; 4],
        bound: 0.0,
        rms_torque: [0.0; 4],
        torque_rate: 0.0,
        jerk: 0.0,
        speed_ratio: 0.0,
        beta_range: [f64::INFINITY, 0.0],
    };
    let mut prev: Option<(Joints, Joints)> = None;
    for i in 0..=intervals {
        let s = grid.s(i);
        let k = &grid.coef[i];
        let (beta, d1) = cubics.at(s);
        let u = 0.5 * d1;
        let w = k.qp * beta.sqrt();
        let tau = k.a * u + k.b * beta + k.c + path.friction(&w);
        let acc = k.qpp * beta + k.qp * (u / period);
        let w_rms = if i == 0 || i == intervals { 0.5 * h } else { h } / beta.sqrt();
        for m in 0..4 {
            out.peak_torque[m] = out.peak_torque[m].max(tau[m].abs());
            out.rms_torque[m] += w_rms * tau[m] * tau[m];
        }
        if let Some(r) = refine.as_ref() {
            block_torque |= tau.amax() / motor.peak_torque > r.torque;
        }
        out.speed_ratio = out.speed_ratio.max(w.amax() / motor.max_speed);
        out.beta_range[0] = out.beta_range[0].min(beta);
        out.beta_range[1] = out.beta_range[1].max(beta);
        if let Some((tp, ap)) = prev {
            let dt = period * cubics.gauss3(s - h, s);
            if let Some(r) = refine.as_ref() {
                block_rate |= r.rate.is_some_and(|l| (tau - tp).amax() / dt > l)
                    || r.jerk.is_some_and(|l| (acc - ap).amax() / dt > l);
            }
            out.torque_rate = out.torque_rate.max((tau - tp).amax() / dt);
            out.jerk = out.jerk.max((acc - ap).amax() / dt);
        }
        prev = Some((tau, acc));
        // Block b holds the dense intervals ending at b * block + 1 ..= (b + 1) * block.
        if let Some(r) = refine.as_mut() {
            if i > 0 && (i % block == 0 || i == intervals) {
                let b = (i - 1) / block;
                if block_torque {
                    r.torque_blocks.push(b);
                }
                if block_rate {
                    r.rate_blocks.push(b);
                }
                // The collocation point at the block's end belongs to the next block too.
                block_torque = tau.amax() / motor.peak_torque > r.torque;
                block_rate = false;
            }
        }
    }
    out.bound = out.peak_torque.iter().fold(0.0_f64, |m, &v| m.max(v)) / motor.peak_torque;
    for v in out.rms_torque.iter_mut() {
        *v = v.sqrt();
    }
    out
}

/// Result of the smooth re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothSolution {
    /// `beta(s) = (ds/dsigma)^2` (-), scaled to the cycle time exactly.
    pub spline: PeriodicBSpline,
    /// Largest `|tau_m| / tau_peak` over the motors on the dense grid, after the scaling (-).
    pub bound: f64,
    /// The program's `lambda` in the last solve (collocation points, linearised friction) (-).
    pub grid_bound: f64,
    /// Cycle time of the returned spline, `int_0^1 beta^(-1/2) ds` (-, 1 to 1e-9).
    pub cycle_time: f64,
    /// Number of convex solves.
    pub iterations: usize,
    /// Interior-point iterations over all solves.
    pub solver_iterations: u32,
    /// Every rate bound holds on the dense grid within the tolerance and the bound settled.
    pub converged: bool,
    /// The dense check of the returned spline.
    pub check: DenseCheck,
    /// Bound given to the program for the torque rate in the last solve (N m/s): the limit,
    /// tightened if the dense grid saw more than the collocation.
    pub effective_torque_rate_limit: Option<f64>,
    /// Bound given to the program for the jerk in the last solve (rad/s^3).
    pub effective_jerk_limit: Option<f64>,
    /// Bound given to the program for each motor's RMS torque in the last solve (N m): the
    /// rated torque, rescaled if the dense grid saw more or less than the collocation.
    pub effective_rms_torque_limit: Option<f64>,
}

/// A rate bound is met: at most `(1 + tol)` times the limit, and either at least `(1 - tol)`
/// times it or the program given the limit itself (then the bound is not what binds).
fn met(limit: Option<f64>, effective: Option<f64>, value: f64, tol: f64) -> bool {
    match (limit, effective) {
        (Some(l), Some(e)) => value <= l * (1.0 + tol) && (value >= l * (1.0 - tol) || e >= l),
        _ => true,
    }
}

/// Rescales the program's rate bound by `limit / value` when the dense value is off by more
/// than half the tolerance, at most to the limit.
fn retarget(limit: Option<f64>, effective: Option<&mut f64>, value: f64, tol: f64) {
    if let (Some(l), Some(e)) = (limit, effective) {
        if value > 0.0 && (value / l - 1.0).abs() > 0.5 * tol {
            *e = (*e * l / value).min(l);
        }
    }
}

/// `beta` of a spline at the points, at least `floor`.
fn at_points(points: &[Point], spline: &PeriodicBSpline, floor: f64) -> Vec<f64> {
    let k = spline.knots();
    points
        .iter()
        .map(|p| {
            let mut v = 0.0;
            for i in 0..4 {
                v += p.basis.n0[i] * spline.coefficients[p.basis.index(i, k)];
            }
            v.max(floor)
        })
        .collect()
}

/// Per-collocation-point data.
struct Point {
    /// `s_j` (-).
    s: f64,
    basis: Basis,
    coef: Coef,
}

/// The linearisation point and the rate bounds of one solve.
struct Linearisation<'a> {
    /// `beta` of the previous iterate at the collocation points (> 0).
    beta0: &'a [f64],
    /// The previous iterate's coefficients on the program's knots, `beta0` at the points (up
    /// to the floor), if there is one: the rows far from binding there are left out of the
    /// first solve ([`DROP_MARGIN`]).
    coefficients0: Option<&'a [f64]>,
    torque_rate: Option<f64>,
    jerk: Option<f64>,
    /// Bound on each motor's RMS torque (N m).
    rms_torque: Option<f64>,
}

/// Triplet builder of `A x + s = b`.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(j, v) in entries {
            if v != 0.0 {
                self.i.push(r);
                self.j.push(j);
                self.v.push(v);
            }
        }
        self.b.push(rhs);
    }
}

/// The rows of `A x + s = b` in the nonnegative cone that a solve may leave out while they
/// hold (torque, speed and rate rows): row `r` is `sum val x[col] <= rhs` over the entries
/// `start[r]..start[r + 1]`, `scale[r]` its size (what "violated" is relative to), `drop[r]`
/// how far below binding its residual must be at the linearisation point to be left out.
#[derive(Default)]
struct Candidates {
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    rhs: Vec<f64>,
    scale: Vec<f64>,
    drop: Vec<f64>,
    /// The two points of each rate row (`None` for the other rows).
    interval: Vec<Option<(usize, usize)>>,
}

impl Candidates {
    /// Room for `rows` rows of `entries` entries in all.
    fn with_capacity(rows: usize, entries: usize) -> Self {
        Candidates {
            start: Vec::with_capacity(rows + 1),
            col: Vec::with_capacity(entries),
            val: Vec::with_capacity(entries),
            rhs: Vec::with_capacity(rows),
            scale: Vec::with_capacity(rows),
            drop: Vec::with_capacity(rows),
            interval: Vec::with_capacity(rows),
        }
    }

    fn push(&mut self, entries: &[(usize, f64)], rhs: f64, scale: f64, drop: f64) {
        self.push_on(entries, rhs, scale, drop, None);
    }

    fn push_on(
        &mut self,
        entries: &[(usize, f64)],
        rhs: f64,
        scale: f64,
        drop: f64,
        interval: Option<(usize, usize)>,
    ) {
        if self.start.is_empty() {
            self.start.push(0);
        }
        for &(j, v) in entries {
            if v != 0.0 {
                self.col.push(j);
                self.val.push(v);
            }
        }
        self.start.push(self.col.len());
        self.rhs.push(rhs);
        self.scale.push(scale);
        self.drop.push(drop);
        self.interval.push(interval);
    }

    fn len(&self) -> usize {
        self.rhs.len()
    }

    /// `a_r x - b_r`: positive where row `r` is violated at `x`.
    fn residual(&self, r: usize, x: &[f64]) -> f64 {
        let (a, b) = (self.start[r], self.start[r + 1]);
        self.col[a..b]
            .iter()
            .zip(&self.val[a..b])
            .map(|(&j, &v)| v * x[j])
            .sum::<f64>()
            - self.rhs[r]
    }

    /// Appends the rows marked in `keep` to `rows`.
    fn append_to(&self, keep: &[bool], rows: &mut Rows) {
        for r in (0..self.len()).filter(|&r| keep[r]) {
            let row = rows.b.len();
            for e in self.start[r]..self.start[r + 1] {
                rows.i.push(row);
                rows.j.push(self.col[e]);
                rows.v.push(self.val[e]);
            }
            rows.b.push(self.rhs[r]);
        }
    }
}

/// Rows far from binding at the linearisation point are left out of a solve: a speed row whose
/// `Psi_dot^2` is below `1 - DROP_MARGIN` of `omega_max^2` there, a rate row whose rate is below
/// `1 - DROP_MARGIN` of its bound, and a torque row of the sign opposite to the torque's there
/// (`-tau_m <= lambda tau_peak` where `tau_m > 0`). The solution is then checked against every
/// row left out, the violated ones are added and the program solved again (at most
/// [`MAX_ROW_PASSES`] times, then with every row), so that what is returned solves the whole
/// program (-).
pub const DROP_MARGIN: f64 = 0.5;

/// A row left out is violated when its residual at the solution exceeds this fraction of its
/// scale (-): far below the solver's tolerances on the bound.
const VIOLATION_TOLERANCE: f64 = 1e-7;

/// Solves with rows left out before all rows are put back (a bound on the passes, each of
/// which adds at least one row).
pub const MAX_ROW_PASSES: usize = 4;

struct Outcome {
    coefficients: Vec<f64>,
    lambda: f64,
    slack: f64,
    iterations: u32,
    /// Conic solves spent (1, or more when rows left out were violated).
    solves: usize,
    /// Per point: an end of a rate row that binds at the solution (within [`BINDING`]).
    binding: Vec<bool>,
}

/// A rate row binds when its rate at the solution is within this fraction of its bound (-):
/// only the tangents of binding rows decide whether the linearisation settled (a row that does
/// not bind does not move the solution, and a new tangent only loosens it).
const BINDING: f64 = 1e-2;

/// The interior-point tolerance of the warm-up on a quarter of the knots (-): its solution is
/// only where the full solve linearises first. At 1e-4 the 1 Hz programs take 69 interior-point
/// iterations against 76 (no rate bound) and 78 (20 N m/s) at [`ipm::TOLERANCE`], with the
/// same solves and optima (`examples/smooth_speed`); 1e-3 saves 2-4 more, a tenth of the
/// margin to a start whose torque bound is only good to its third digit.
const WARM_UP_TOLERANCE: f64 = 1e-4;

/// One conic solve about a linearisation point (to `tolerance` where the interior-point method
/// solves it).
#[allow(clippy::too_many_arguments)]
fn solve_once(
    path: &PathCoefficients,
    motor: &Motor,
    settings: &SmoothSettings,
    points: &[Point],
    pairs: &[(usize, usize)],
    lin: &Linearisation<'_>,
    warm: &mut Warm,
    tolerance: f64,
) -> Result<Outcome, ScheduleError> {
    let k = settings.knots;
    // The first M + 1 points are the collocation points; any after them are refinement points
    // (torque and speed rows only).
    let np = settings.knots * settings.collocation + 1;
    let m_int = np - 1;
    let h = 1.0 / m_int as f64;
    let (it, ir, il, ie) = (k, k + np, k + 2 * np, k + 2 * np + 1);
    // With an RMS bound: v_mj >= (tau_mj / tau_rms)^2 / r_j, motor m at point j, from iv.
    let iv = k + 2 * np + 2;
    let n = iv + if lin.rms_torque.is_some() { 4 * np } else { 0 };
    let peak = motor.peak_torque;
    let period = path.period;
    // Rows that may be left out while they hold (`cand`: torque, speed, rates); the others
    // are built where they are needed (`Structured` for the interior-point method,
    // `conic_rows` for the conic solver). Presized for 6 entries a row, an estimate (torque
    // rows have 5, rate rows 9): sized exactly, the larger blocks cost more page faults than
    // the regrowth does (33k against 20k for `examples/smooth_speed`'s 10 calls, no faster).
    let rows_ahead = points.len() * (8 + usize::from(settings.speed_limit))
        + 8 * (m_int + pairs.len())
            * (usize::from(lin.torque_rate.is_some()) + usize::from(lin.jerk.is_some()));
    let mut cand = Candidates::with_capacity(rows_ahead, 6 * rows_ahead);
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(16);

    // Linearised torque at each point: (coefficient weights by local index, constant), per motor.
    // tau_m = sum_i w_mi c_(first+i) + k_m.
    let mut tq: Vec<[([f64; 4], f64); 4]> = Vec::with_capacity(np);
    for (p, &b0) in points.iter().zip(lin.beta0) {
        let (f, df) = path.friction_tangent(&p.coef.qp, b0);
        let mut per = [([0.0; 4], 0.0); 4];
        for m in 0..4 {
            let bm = p.coef.b[m] + df[m];
            let cm = p.coef.c[m] + f[m] - df[m] * b0;
            for i in 0..4 {
                per[m].0[i] = 0.5 * p.coef.a[m] * p.basis.n1[i] + bm * p.basis.n0[i];
            }
            per[m].1 = cm;
        }
        tq.push(per);
    }

    // The linearisation point as a point of the program, for the rows left out: the previous
    // coefficients, lambda0 their largest linearised torque ratio, no elastic slack.
    let mut x0 = vec![0.0; n];
    let mut lambda0 = 0.0_f64;
    if let Some(c0) = lin.coefficients0 {
        x0[..k].copy_from_slice(c0);
        lambda0 = largest_torque_ratio(points, &tq, c0, peak);
        x0[il] = lambda0;
    }
    let torque_scale = if lambda0 > 0.0 { lambda0 } else { 1.0 };
    // 1. torque: +-tau_m / peak - lambda <= 0.
    for (p, per) in points.iter().zip(&tq) {
        for (w, cm) in per.iter() {
            for sign in [1.0, -1.0] {
                e.clear();
                for i in 0..4 {
                    e.push((p.basis.index(i, k), sign * w[i] / peak));
                }
                e.push((il, -1.0));
                cand.push(&e, -sign * cm / peak, torque_scale, torque_scale);
            }
        }
    }
    // 4. speed.
    if settings.speed_limit {
        for p in points {
            let q2 = p.coef.qp.iter().fold(0.0_f64, |m, &v| m.max(v * v));
            if q2 > 0.0 {
                let f = q2 / (motor.max_speed * motor.max_speed);
                e.clear();
                for i in 0..4 {
                    e.push((p.basis.index(i, k), f * p.basis.n0[i]));
                }
                cand.push(&e, 1.0, 1.0, DROP_MARGIN);
            }
        }
    }
    // 5./6. rates: |y(b) - y(a)| <= L T h_ab (tangent of g at a and b) / 2 + e L T h_ab g0avg
    // on every collocation interval (a, b) = (j, j + 1), h_ab = h, and on the refinement's
    // dense intervals.
    let mut rate_rows =
        |cand: &mut Candidates, limit: f64, value: &dyn Fn(usize, usize) -> ([f64; 4], f64)| {
            for (ja, jb) in (0..m_int).map(|j| (j, j + 1)).chain(pairs.iter().copied()) {
                let (pa, pb) = (&points[ja], &points[jb]);
                let scale = 1.0 / (limit * period * (pb.s - pa.s));
                let (ba, bb) = (lin.beta0[ja], lin.beta0[jb]);
                let (ga, gb) = (1.0 / ba.sqrt(), 1.0 / bb.sqrt());
                // g(beta) >= g0 (3/2 - beta / (2 beta0)): tangent weights on beta, halved (trapezoid).
                let (ta, tb) = (0.25 * ga / ba, 0.25 * gb / bb);
                let rhs0 = 0.75 * (ga + gb);
                for m in 0..4 {
                    let (wa, ka) = value(ja, m);
                    let (wb, kb) = value(jb, m);
                    for sign in [1.0, -1.0] {
                        e.clear();
                        for i in 0..4 {
                            e.push((
                                pb.basis.index(i, k),
                                sign * wb[i] * scale + tb * pb.basis.n0[i],
                            ));
                            e.push((
                                pa.basis.index(i, k),
                                -sign * wa[i] * scale + ta * pa.basis.n0[i],
                            ));
                        }
                        e.push((ie, -0.5 * (ga + gb)));
                        cand.push_on(
                            &e,
                            rhs0 - sign * (kb - ka) * scale,
                            0.5 * (ga + gb),
                            DROP_MARGIN * 0.5 * (ga + gb),
                            Some((ja, jb)),
                        );
                    }
                }
            }
        };
    if let Some(r) = lin.torque_rate {
        rate_rows(&mut cand, r, &|j, m| tq[j][m]);
    }
    if let Some(jl) = lin.jerk {
        let acc = |j: usize, m: usize| {
            let p = &points[j];
            let mut w = [0.0; 4];
            for i in 0..4 {
                w[i] =
                    p.coef.qpp[m] * p.basis.n0[i] + p.coef.qp[m] * p.basis.n1[i] / (2.0 * period);
            }
            (w, 0.0)
        };
        rate_rows(&mut cand, jl, &acc);
    }
    // The rows always in the conic form (cycle time, floor, slack, RMS sums) and its cones.
    let conic_rows = || {
        let (mut rows, mut cone_rows) = (Rows::default(), Rows::default());
        let mut e: Vec<(usize, f64)> = Vec::with_capacity(16);
        // 2. cycle time: sum w_j t_j <= 1.
        e.clear();
        for j in 0..np {
            let w = if j == 0 || j == m_int { 0.5 * h } else { h };
            e.push((it + j, w));
        }
        rows.push(&e, 1.0);
        // 3. floor on the coefficients.
        for i in 0..k {
            rows.push(&[(i, -1.0)], -settings.min_beta);
        }
        // e >= 0.
        rows.push(&[(ie, -1.0)], 0.0);
        // 7. RMS torque: per motor sum_j w_j v_mj <= 1 (the periodic trapezoid of
        // (tau_m / tau_rms)^2 beta^(-1/2), the mean square over the cycle in units of tau_rms^2).
        if lin.rms_torque.is_some() {
            for m in 0..4 {
                e.clear();
                for j in 0..np {
                    let w = if j == 0 || j == m_int { 0.5 * h } else { h };
                    e.push((iv + 4 * j + m, w));
                }
                rows.push(&e, 1.0);
            }
        }
        // Cones per point: (beta + 1, beta - 1, 2 r) and (t + r, t - r, 2) in SOC(3).
        for (j, p) in points[..np].iter().enumerate() {
            e.clear();
            for i in 0..4 {
                e.push((p.basis.index(i, k), -p.basis.n0[i]));
            }
            cone_rows.push(&e, 1.0);
            cone_rows.push(&e, -1.0);
            cone_rows.push(&[(ir + j, -2.0)], 0.0);
            cone_rows.push(&[(it + j, -1.0), (ir + j, -1.0)], 0.0);
            cone_rows.push(&[(it + j, -1.0), (ir + j, 1.0)], 0.0);
            cone_rows.push(&[], 2.0);
        }
        // RMS cones per point and motor: (v + r, v - r, 2 tau / tau_rms) in SOC(3), i.e.
        // v r >= (tau / tau_rms)^2 with r <= beta^(1/2) from the cones above.
        if let Some(rms) = lin.rms_torque {
            for (j, per) in tq[..np].iter().enumerate() {
                for (m, (w, cm)) in per.iter().enumerate() {
                    let v = iv + 4 * j + m;
                    cone_rows.push(&[(v, -1.0), (ir + j, -1.0)], 0.0);
                    cone_rows.push(&[(v, -1.0), (ir + j, 1.0)], 0.0);
                    e.clear();
                    for i in 0..4 {
                        e.push((points[j].basis.index(i, k), -2.0 * w[i] / rms));
                    }
                    cone_rows.push(&e, 2.0 * cm / rms);
                }
            }
        }
        (rows, cone_rows)
    };
    let p_mat = CscMatrix::<f64>::zeros((n, n));
    let mut q = vec![0.0; n];
    q[il] = 1.0;
    q[ie] = ELASTIC_WEIGHT;
    let n_cones = if lin.rms_torque.is_some() {
        6 * np
    } else {
        2 * np
    };
    // Without a linearisation point every row is in; with one, the rows far from binding there
    // are left out until the solution violates them.
    // The rows kept in the previous solve of the same rows stay (so that a solve that adds
    // nothing keeps the pattern, and the solver its ordering and factorisation structure).
    let same_rows = warm.shape == (points.len(), pairs.len(), cand.len());
    let mut keep: Vec<bool> = (0..cand.len())
        .map(|r| {
            lin.coefficients0.is_none()
                || (same_rows && warm.keep[r])
                || cand.residual(r, &x0) >= -cand.drop[r]
        })
        .collect();
    let structure = Structured::new(
        k,
        il,
        ie,
        np,
        h,
        points,
        &tq,
        lin.rms_torque,
        settings.min_beta,
    );
    let x_start = structure.start(lin.coefficients0, &tq, points, peak, settings.min_beta, n);
    let (mut iterations, mut solves) = (0, 0);
    loop {
        let x = match structured_solve(&structure, &cand, &keep, &x_start, tolerance) {
            Ok((x, it)) => {
                iterations += it;
                x
            }
            Err(ipm::IpmError::Interrupted) => return Err(ScheduleError::Interrupted),
            Err(err) => {
                if std::env::var_os("PMC_SMOOTH_VERBOSE").is_some() {
                    eprintln!("structured solve: {err}; solving the conic program");
                }
                // The conic form: the rows always in, the candidates kept, the cones.
                let (mut all, cone_rows) = conic_rows();
                cand.append_to(&keep, &mut all);
                let n_lin = all.b.len();
                all.i.extend(cone_rows.i.iter().map(|&r| r + n_lin));
                all.j.extend_from_slice(&cone_rows.j);
                all.v.extend_from_slice(&cone_rows.v);
                all.b.extend_from_slice(&cone_rows.b);
                let m_rows = all.b.len();
                let a = CscMatrix::new_from_triplets(m_rows, n, all.i, all.j, all.v);
                let mut cones = Vec::with_capacity(1 + n_cones);
                cones.push(SupportedConeT::NonnegativeConeT(n_lin));
                cones.extend((0..n_cones).map(|_| SupportedConeT::SecondOrderConeT(3)));
                conic_solve(
                    &p_mat,
                    &q,
                    &a,
                    &all.b,
                    &cones,
                    settings,
                    lin,
                    &mut warm.solver,
                    &mut iterations,
                )?
            }
        };
        solves += 1;
        let violated: Vec<usize> = (0..cand.len())
            .filter(|&r| !keep[r] && cand.residual(r, &x) > VIOLATION_TOLERANCE * cand.scale[r])
            .collect();
        if violated.is_empty() {
            let mut binding = vec![false; points.len()];
            for r in 0..cand.len() {
                if let Some((ja, jb)) = cand.interval[r] {
                    if cand.residual(r, &x) >= -BINDING * cand.scale[r] {
                        binding[ja] = true;
                        binding[jb] = true;
                    }
                }
            }
            warm.shape = (points.len(), pairs.len(), cand.len());
            warm.keep = keep;
            return Ok(Outcome {
                binding,
                coefficients: x[..k].iter().map(|&c| c.max(settings.min_beta)).collect(),
                lambda: x[il],
                slack: x[ie].max(0.0),
                iterations,
                solves,
            });
        }
        if solves >= MAX_ROW_PASSES {
            keep.iter_mut().for_each(|v| *v = true);
        } else {
            for r in violated {
                keep[r] = true;
            }
        }
    }
}

/// The program in the variables of [`ipm`]: the coefficients, then `lambda` and the elastic
/// slack; the cycle time and the RMS torques as convex sums instead of cones. Holds the rows
/// that are always in (floor, slack), the candidates are added per solve.
struct Structured {
    base: ipm::Program,
    /// `lambda`'s and the slack's indices in the conic program's variables.
    il: usize,
    ie: usize,
}

impl Structured {
    #[allow(clippy::too_many_arguments)]
    fn new(
        k: usize,
        il: usize,
        ie: usize,
        np: usize,
        h: f64,
        points: &[Point],
        tq: &[[([f64; 4], f64); 4]],
        rms: Option<f64>,
        min_beta: f64,
    ) -> Self {
        let mut rows = ipm::LinearRows::default();
        for i in 0..k {
            rows.push(&[(i, -1.0)], -min_beta);
        }
        rows.push(&[(k + 1, -1.0)], 0.0);
        let weight = |j: usize| if j == 0 || j == np - 1 { 0.5 * h } else { h };
        let term = |j: usize, tau: [f64; 4], tau0: f64| {
            let p = &points[j];
            ipm::Term {
                idx: std::array::from_fn(|i| p.basis.index(i, k)),
                beta: p.basis.n0,
                tau,
                tau0,
                w: weight(j),
            }
        };
        let mut sums = vec![ipm::Sum {
            kind: ipm::Kind::InvSqrt,
            terms: (0..np).map(|j| term(j, [0.0; 4], 0.0)).collect(),
            bound: 1.0,
        }];
        if let Some(r) = rms {
            for m in 0..4 {
                sums.push(ipm::Sum {
                    kind: ipm::Kind::SquareOverSqrt,
                    terms: (0..np)
                        .map(|j| {
                            let (w, c) = tq[j][m];
                            term(j, w.map(|v| v / r), c / r)
                        })
                        .collect(),
                    bound: 1.0,
                });
            }
        }
        let mut q = vec![0.0; k + 2];
        q[k] = 1.0;
        q[k + 1] = ELASTIC_WEIGHT;
        Structured {
            base: ipm::Program { k, q, rows, sums },
            il,
            ie,
        }
    }

    /// The start, in the conic program's layout (length `n`): the linearisation point's
    /// coefficients (1 without one) off the floor, `lambda` above their largest torque ratio,
    /// a unit slack.
    fn start(
        &self,
        coefficients0: Option<&[f64]>,
        tq: &[[([f64; 4], f64); 4]],
        points: &[Point],
        peak: f64,
        min_beta: f64,
        n: usize,
    ) -> Vec<f64> {
        let k = self.base.k;
        let mut x = vec![0.0; n];
        for (i, xi) in x[..k].iter_mut().enumerate() {
            *xi = coefficients0.map_or(1.0, |c| c[i]).max(1.5 * min_beta);
        }
        let lambda = largest_torque_ratio(points, tq, &x[..k], peak);
        x[self.il] = 1.1 * lambda + 1e-3;
        x[self.ie] = 1.0;
        x
    }
}

/// The largest linearised torque ratio `|tau_m| / tau_peak` over the points and motors, for the
/// coefficients `c`.
fn largest_torque_ratio(
    points: &[Point],
    tq: &[[([f64; 4], f64); 4]],
    c: &[f64],
    peak: f64,
) -> f64 {
    let k = c.len();
    let mut lambda = 0.0_f64;
    for (p, per) in points.iter().zip(tq) {
        for (w, cm) in per {
            let tau = (0..4).map(|i| w[i] * c[p.basis.index(i, k)]).sum::<f64>() + cm;
            lambda = lambda.max(tau.abs() / peak);
        }
    }
    lambda
}

/// One solve by [`ipm`] of the rows in and the candidates kept; the solution in the conic
/// program's layout, and the iterations.
fn structured_solve(
    st: &Structured,
    cand: &Candidates,
    keep: &[bool],
    x_start: &[f64],
    tolerance: f64,
) -> Result<(Vec<f64>, u32), ipm::IpmError> {
    let k = st.base.k;
    let to = |j: usize| {
        if j < k {
            j
        } else if j == st.il {
            k
        } else {
            k + 1
        }
    };
    let mut prog = st.base.clone();
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(16);
    for r in (0..cand.len()).filter(|&r| keep[r]) {
        e.clear();
        for i in cand.start[r]..cand.start[r + 1] {
            e.push((to(cand.col[i]), cand.val[i]));
        }
        prog.rows.push(&e, cand.rhs[r]);
    }
    let mut x0 = x_start[..k].to_vec();
    x0.push(x_start[st.il]);
    x0.push(x_start[st.ie]);
    let sol = ipm::solve(&prog, &x0, tolerance)?;
    let mut x = x_start.to_vec();
    x[..k].copy_from_slice(&sol.x[..k]);
    x[st.il] = sol.x[k];
    x[st.ie] = sol.x[k + 1];
    Ok((x, sol.iterations))
}

/// What one solve leaves for the next of the same run: the rows kept and the solver.
#[derive(Default)]
pub(crate) struct Warm {
    /// Points, rate pairs and candidate rows of the last solve.
    shape: (usize, usize, usize),
    /// The candidate rows it kept.
    keep: Vec<bool>,
    /// Its solver, with the pattern of its constraint matrix.
    solver: Option<CachedSolver>,
}

/// A conic solver set up for one pattern of `A` (and cones): a program with the same pattern
/// is solved by updating its data (`update_q`, `update_A`, `update_b`), without the symbolic
/// analysis (ordering) of its KKT system. Equilibration stays that of the first program.
pub(crate) struct CachedSolver {
    solver: DefaultSolver<f64>,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    cones: Vec<SupportedConeT<f64>>,
}

/// One run of the conic solver; the solution `x`, its iterations added to `iterations`. The
/// solver in `cache` is reused when `A`'s pattern and the cones are its own.
#[allow(clippy::too_many_arguments)]
fn conic_solve(
    p_mat: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    settings: &SmoothSettings,
    lin: &Linearisation<'_>,
    cache: &mut Option<CachedSolver>,
    iterations: &mut u32,
) -> Result<Vec<f64>, ScheduleError> {
    let solver_settings = DefaultSettings::<f64> {
        verbose: std::env::var_os("PMC_SMOOTH_VERBOSE").is_some(),
        max_iter: 200,
        // Iterative refinement of each KKT solve to 1e-9 (clarabel's default, 1e-13, spends a
        // third of the time refining solves far below the 1e-8 termination tolerances; the
        // cvxpy cross-check still agrees to 3e-8). Not looser: without refinement, or to 1e-8,
        // the solver reports `Solved` 1e-4 above the optimum at 1,000 knots (against cvxpy:
        // `tests/bench_smooth_vs_cvxpy.py`).
        iterative_refinement_reltol: 1e-9,
        iterative_refinement_abstol: 1e-10,
        // Data updates (a reused solver) are refused after a presolve.
        presolve_enable: false,
        ..DefaultSettings::default()
    };
    let reusable = cache.as_ref().is_some_and(|c| {
        c.colptr == a.colptr && c.rowval == a.rowval && c.cones.as_slice() == cones
    });
    let updated = reusable
        && cache.as_mut().is_some_and(|c| {
            c.solver.update_q(&q.to_vec()).is_ok()
                && c.solver.update_A(a).is_ok()
                && c.solver.update_b(&b.to_vec()).is_ok()
        });
    if !updated {
        let mut solver =
            DefaultSolver::new(p_mat, q, a, b, cones, solver_settings).map_err(|e| {
                ScheduleError::Optimiser(format!("smooth re-timing: solver setup: {e}"))
            })?;
        // Ctrl-C: asked between the solver's iterations.
        solver.set_termination_callback(|_| pmc_kin::interrupt::requested());
        *cache = Some(CachedSolver {
            solver,
            colptr: a.colptr.clone(),
            rowval: a.rowval.clone(),
            cones: cones.to_vec(),
        });
    }
    let Some(cached) = cache.as_mut() else {
        return Err(ScheduleError::Optimiser(
            "smooth re-timing: no conic solver".into(),
        ));
    };
    let solver = &mut cached.solver;
    solver.solve();
    let sol = &solver.solution;
    *iterations += sol.iterations;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::CallbackTerminated => return Err(ScheduleError::Interrupted),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(ScheduleError::Optimiser(format!(
                "smooth re-timing: infeasible: no re-timing within the cycle time keeps {}{}beta >= \
                 min_beta = {}",
                if settings.speed_limit {
                    "the motor speeds within their maximum and "
                } else {
                    ""
                },
                match lin.rms_torque {
                    Some(r) => format!("every motor's RMS torque within {r} N m and "),
                    None => String::new(),
                },
                settings.min_beta
            )))
        }
        other => {
            return Err(ScheduleError::Optimiser(format!(
                "smooth re-timing: the conic solver stopped with status {other:?} after {} \
                 iterations",
                sol.iterations
            )))
        }
    }
    let x = &sol.x;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(ScheduleError::Optimiser(
            "smooth re-timing: the conic solver returned a non-finite solution".into(),
        ));
    }
    Ok(x.clone())
}

/// The smooth re-timing of a path (see the module documentation): the periodic cubic B-spline
/// `beta(s)` with the lowest peak-torque ratio at the cycle time, within the rate bounds.
pub fn smooth_retiming(
    path: &PathCoefficients,
    motor: &Motor,
    settings: &SmoothSettings,
) -> Result<SmoothSolution, ScheduleError> {
    settings.validate()?;
    path.validate()?;
    if !(motor.peak_torque > 0.0) || !motor.peak_torque.is_finite() {
        return Err(ScheduleError::Invalid {
            key: "motor.peak_torque",
            value: motor.peak_torque,
            reason: "must be positive and finite",
        });
    }
    if settings.speed_limit && (!(motor.max_speed > 0.0) || !motor.max_speed.is_finite()) {
        return Err(ScheduleError::Invalid {
            key: "motor.max_speed",
            value: motor.max_speed,
            reason: "must be positive and finite",
        });
    }
    if settings.rms_torque_limit && (!(motor.rated_torque > 0.0) || !motor.rated_torque.is_finite())
    {
        return Err(ScheduleError::Invalid {
            key: "motor.rated_torque",
            value: motor.rated_torque,
            reason: "must be positive and finite with smooth.rms_torque_limit",
        });
    }
    let interp = Interp::new(path);
    // Warm start: the same problem on a quarter of the knots gives the linearisation point
    // (friction, rates) and the tightened rate bounds, so that the full problem usually needs
    // a single solve, two with rate bounds.
    let mut start = Start {
        spline: None,
        torque_rate: settings.torque_rate_limit,
        jerk: settings.jerk_limit,
        rms_torque: settings.rms_torque_limit.then_some(motor.rated_torque),
        solves: 0,
        solver_iterations: 0,
    };
    if settings.warm_start && settings.knots >= 64 {
        let coarse = SmoothSettings {
            knots: settings.knots / 4,
            collocation: 2,
            warm_start: false,
            max_iterations: 1,
            ..settings.clone()
        };
        if let Ok(c) = run(path, &interp, motor, &coarse, start.clone(), true) {
            start = Start {
                spline: Some(c.spline),
                torque_rate: c.effective_torque_rate_limit,
                jerk: c.effective_jerk_limit,
                rms_torque: c.effective_rms_torque_limit,
                solves: c.iterations,
                solver_iterations: c.solver_iterations,
            };
        }
    }
    run(path, &interp, motor, settings, start, false)
}

/// Where the iterations start.
#[derive(Clone)]
struct Start {
    /// Linearise about this `beta` first (about `beta = 1` if none).
    spline: Option<PeriodicBSpline>,
    torque_rate: Option<f64>,
    jerk: Option<f64>,
    rms_torque: Option<f64>,
    /// Solves and interior-point iterations spent before.
    solves: usize,
    solver_iterations: u32,
}

fn run(
    path: &PathCoefficients,
    interp: &Interp<'_>,
    motor: &Motor,
    settings: &SmoothSettings,
    start: Start,
    warm_up: bool,
) -> Result<SmoothSolution, ScheduleError> {
    let k = settings.knots;
    let m_int = k * settings.collocation;
    let mut points: Vec<Point> = (0..=m_int)
        .map(|j| {
            let s = if j == m_int {
                1.0
            } else {
                j as f64 / m_int as f64
            };
            Point {
                s,
                basis: basis(k, s),
                coef: interp.at(s),
            }
        })
        .collect();
    let block = settings.dense_factor;
    let intervals = m_int * block;
    let grid = DenseGrid::new(interp, intervals);
    // Point index of each dense point in the program (collocation point j is dense point
    // j * block), rate intervals added by refinement (pairs of point indices), and the
    // collocation intervals already refined for the torque and for the rates.
    let mut at_dense: std::collections::BTreeMap<usize, usize> =
        (0..=m_int).map(|j| (j * block, j)).collect();
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut done_torque = std::collections::BTreeSet::new();
    let mut done_rate = std::collections::BTreeSet::new();
    let mut refinements = 0;
    let tol = settings.rate_tolerance;
    let rated = settings.torque_rate_limit.is_some() || settings.jerk_limit.is_some();
    let mut beta0 = match &start.spline {
        Some(sp) => points
            .iter()
            .map(|p| sp.beta(p.s).max(settings.min_beta))
            .collect(),
        None => vec![1.0; points.len()],
    };
    // The linearisation point's coefficients on these knots (the start's, carried over to
    // them), for the rows left out of a solve.
    let mut coefficients0: Option<Vec<f64>> = start
        .spline
        .as_ref()
        .map(|sp| sp.on_knots(k, settings.min_beta));
    let mut solves = start.solves;
    let mut warm = Warm::default();
    let mut eff_rate = start.torque_rate;
    let mut eff_jerk = start.jerk;
    let mut eff_rms = start.rms_torque;
    let rms_limit = settings.rms_torque_limit.then_some(motor.rated_torque);
    let mut solver_iterations = start.solver_iterations;
    let mut last: Option<(PeriodicBSpline, f64, DenseCheck, f64, usize)> = None;
    let mut converged = false;
    for iteration in 1..=settings.max_iterations {
        super::check_interrupt()?;
        let lin = Linearisation {
            beta0: &beta0,
            coefficients0: coefficients0.as_deref(),
            torque_rate: eff_rate,
            jerk: eff_jerk,
            rms_torque: eff_rms,
        };
        let tolerance = if warm_up {
            WARM_UP_TOLERANCE
        } else {
            ipm::TOLERANCE
        };
        let out = solve_once(
            path, motor, settings, &points, &pairs, &lin, &mut warm, tolerance,
        )?;
        solver_iterations += out.iterations;
        solves += out.solves;
        let mut spline = PeriodicBSpline {
            coefficients: out.coefficients,
        };
        // Linearisation errors at the new solution: friction (fraction of the peak torque) and
        // the tangent of g(beta) = beta^(-1/2) in the rate rows (relative; the tangent lies
        // below g, so this is how much stricter than the rate bound the rows were).
        let beta1 = at_points(&points, &spline, settings.min_beta);
        let mut friction_error = 0.0_f64;
        let mut tangent_error = 0.0_f64;
        for (((p, &b0), &b1), &binds) in points.iter().zip(&beta0).zip(&beta1).zip(&out.binding) {
            let (f0, df) = path.friction_tangent(&p.coef.qp, b0);
            let exact = path.friction(&(p.coef.qp * b1.sqrt()));
            let lin = f0 + df * (b1 - b0);
            friction_error = friction_error.max((exact - lin).amax() / motor.peak_torque);
            let g = 1.0 / b1.sqrt();
            if binds {
                tangent_error = tangent_error.max((g - (1.5 - b1 / (2.0 * b0)) / b0.sqrt()) / g);
            }
        }
        let time = spline.cycle_time();
        if !(time > 0.0) || !time.is_finite() {
            return Err(ScheduleError::Optimiser(format!(
                "smooth re-timing: the solution's cycle time is {time}"
            )));
        }
        spline.scale(time * time);
        let (mut torque_blocks, mut rate_blocks) = (Vec::new(), Vec::new());
        let check = dense(
            path,
            &grid,
            motor,
            &spline,
            Some(Refine {
                block,
                torque: out.lambda * (1.0 + REFINE_TOLERANCE),
                rate: settings.torque_rate_limit.map(|l| l * (1.0 + 0.5 * tol)),
                jerk: settings.jerk_limit.map(|l| l * (1.0 + 0.5 * tol)),
                torque_blocks: &mut torque_blocks,
                rate_blocks: &mut rate_blocks,
            }),
        );
        // Refinement, for the next solve: torque rows at every dense point of a collocation
        // interval where the bound is exceeded between its collocation points (adding only the
        // largest lets the bulge move to the next dense point, a solve per move), rate rows on
        // every dense interval of a collocation interval where a dense rate exceeds its limit.
        // While the friction linearisation is still far off, the dense excess says as much
        // about it as about the spline between the collocation points: solve again first.
        let may_refine = settings.refine
            && friction_error <= REFINE_TOLERANCE * out.lambda
            && refinements < MAX_REFINEMENT_POINTS;
        let (before_points, before_pairs) = (points.len(), pairs.len());
        if may_refine {
            let mut add = |d: usize, points: &mut Vec<Point>| -> usize {
                *at_dense.entry(d).or_insert_with(|| {
                    let s = grid.s(d);
                    points.push(Point {
                        s,
                        basis: basis(k, s),
                        coef: grid.coef[d.min(intervals)],
                    });
                    refinements += 1;
                    points.len() - 1
                })
            };
            for b in torque_blocks {
                if done_torque.insert(b) {
                    for d in b * block + 1..(b + 1) * block {
                        add(d, &mut points);
                    }
                }
            }
            for b in rate_blocks {
                if done_rate.insert(b) {
                    for d in b * block..(b + 1) * block {
                        let (pa, pb) = (add(d, &mut points), add(d + 1, &mut points));
                        pairs.push((pa, pb));
                    }
                }
            }
        }
        let rate_ok = met(settings.torque_rate_limit, eff_rate, check.torque_rate, tol);
        let jerk_ok = met(settings.jerk_limit, eff_jerk, check.jerk, tol);
        let rate_refined = pairs.len() > before_pairs;
        let refined = rate_refined || points.len() > before_points;
        let settled = !refined
            && friction_error <= FRICTION_TOLERANCE * out.lambda
            && (!rated || tangent_error <= TANGENT_TOLERANCE);
        let slack = out.slack;
        // The program met its bound but the dense grid sees another rate (between collocation
        // points where refinement cannot add rows, or a linearisation still moving): rescale
        // the bound given to the program, never above the limit.
        if slack <= 1e-6 && !rate_refined && friction_error <= REFINE_TOLERANCE * out.lambda {
            retarget(
                settings.torque_rate_limit,
                eff_rate.as_mut(),
                check.torque_rate,
                tol,
            );
            retarget(settings.jerk_limit, eff_jerk.as_mut(), check.jerk, tol);
        }
        // The RMS rows are the trapezoid on the collocation points of the linearised torque:
        // the dense grid, exact friction, may see a little more or less; rescale likewise.
        let rms = check.rms_torque.iter().fold(0.0_f64, |m, &v| m.max(v));
        if slack <= 1e-6 && friction_error <= REFINE_TOLERANCE * out.lambda {
            retarget(rms_limit, eff_rms.as_mut(), rms, RMS_TOLERANCE);
        }
        let rms_ok = met(rms_limit, eff_rms, rms, RMS_TOLERANCE);
        if std::env::var_os("PMC_SMOOTH_VERBOSE").is_some() {
            eprintln!(
                "smooth solve {iteration} (knots {k}): {} interior-point iterations in {} passes, lambda {:.6} dense {:.6}, points +{}, pairs +{}, friction {:.1e}, tangent {:.1e}, rate {:.3} (program's {:?}), rate_ok {rate_ok}, settled {settled}",
                out.iterations, out.solves, out.lambda, check.bound, points.len() - before_points, pairs.len() - before_pairs,
                friction_error / out.lambda, tangent_error, check.torque_rate, eff_rate
            );
        }
        beta0 = at_points(&points, &spline, settings.min_beta);
        coefficients0 = Some(spline.coefficients.clone());
        last = Some((spline, out.lambda, check, slack, iteration));
        if rate_ok && jerk_ok && rms_ok && settled {
            converged = true;
            break;
        }
    }
    let (spline, grid_bound, check, slack, iterations) =
        last.expect("max_iterations >= 1 was checked");
    let cycle_time = spline.cycle_time();
    if !((cycle_time - 1.0).abs() <= 1e-9) {
        return Err(ScheduleError::Optimiser(format!(
            "smooth re-timing: the scaled spline's cycle time is {cycle_time}, not 1"
        )));
    }
    if !converged && slack > 1e-3 && !warm_up {
        let what = match (settings.torque_rate_limit, settings.jerk_limit) {
            (Some(r), _) if check.torque_rate > r * (1.0 + tol) => format!(
                "the torque-rate limit {r} N m/s (best reached {:.4} N m/s)",
                check.torque_rate
            ),
            (_, Some(j)) => format!(
                "the jerk limit {j} rad/s^3 (best reached {:.4e} rad/s^3)",
                check.jerk
            ),
            _ => "the rate limits".to_string(),
        };
        return Err(ScheduleError::Optimiser(format!(
            "smooth re-timing: no re-timing within the cycle time meets {what} after {iterations} \
             solves"
        )));
    }
    Ok(SmoothSolution {
        spline,
        bound: check.bound,
        grid_bound,
        cycle_time,
        iterations: solves,
        solver_iterations,
        converged,
        check,
        effective_torque_rate_limit: eff_rate,
        effective_jerk_limit: eff_jerk,
        effective_rms_torque_limit: eff_rms,
    })
}
