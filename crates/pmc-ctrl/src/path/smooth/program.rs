//! The rows of `smooth`'s program, one function per kind of constraint, in the variables of
//! [`crate::path::solver::Program`]: the `K` coefficients `c` of `beta`, then `lambda` (index
//! `K`) and the elastic slack `e` of the rate rows (index `K + 1`). Per joint `m` at a point
//! with basis weights `N0` (of `beta`) and `N1` (of `beta'`) on four coefficients:
//! - torque (linearised friction about `beta0`): `tau_m = sum_i w_mi c_i + k_m`, with
//!   `w_mi = a_m N1_i / 2 + (b_m + f_m') N0_i` and `k_m = c_m + f_m - f_m' beta0`
//!   ([`torque_tangents`]); rows `+-tau_m / tau_peak,m - lambda <= 0` ([`torque_rows`]);
//! - speed: `max_m (qp_m / qdot_max,m)^2 beta <= 1` ([`speed_rows`]);
//! - acceleration: `+-qddot_m / qddot_max,m <= 1`, `qddot_m = qpp_m beta + qp_m u / T`
//!   ([`acceleration_rows`]);
//! - torque rate and jerk on an interval `(a, b)`: `|y_m(b) - y_m(a)| <= L_m T (s_b - s_a)
//!   (g~(beta_a) + g~(beta_b)) / 2 + e L_m T (s_b - s_a) (g0_a + g0_b) / 2`, `g~` the tangent of
//!   `g = beta^(-1/2)` at `beta0` ([`rate_rows`]; `y` the torque, or the joint acceleration
//!   `qddot_m = qpp_m beta + qp_m u / T`, [`jerk_weights`]);
//! - the rows always in, the floor `c_i >= min_beta` and `e >= 0`, and the convex sums: the
//!   cycle time `sum_j w_j beta_j^(-1/2) <= 1` and per joint the mean square torque
//!   `sum_j w_j (tau_mj / tau_rms,m)^2 beta_j^(-1/2) <= 1` ([`base_program`]).
//!
//! The torque, speed and rate rows are [`Candidates`]: a solve may leave out those far from
//! binding at the linearisation point (see [`super::solve`]).

use super::spline::{basis, Basis, PeriodicBSpline};
use crate::path::solver::{Kind, LinearRows, Program, Sum, Term};
use crate::path::source::FIELDS;
use crate::path::Friction;

/// Weight of the elastic slack of the rate rows in the objective (-): large against any
/// torque-bound sensitivity, so that the slack is zero whenever the linearised rate bound can
/// be met.
pub const ELASTIC_WEIGHT: f64 = 1.0e3;

/// Rows far from binding at the linearisation point are left out of a solve: a speed row whose
/// `qdot^2` is below `1 - DROP_MARGIN` of `qdot_max^2` there, a rate row whose rate is below
/// `1 - DROP_MARGIN` of its bound, and a torque row of the sign opposite to the torque's there
/// (`-tau_m <= lambda tau_peak,m` where `tau_m > 0`) or, where the linearisation point is a
/// solution on the same knots (every solve of a run after its first, whose point comes from
/// the warm-up's knots), whose `|tau_m| / tau_peak,m` is below `1 - DROP_MARGIN` of `lambda`
/// there (on the PMC's 1 Hz programs at 1,000 knots, a fifth to a quarter of the rows fewer in
/// those solves and 3.2 % fewer instructions a call, the same solves: `examples/smooth_speed`
/// under callgrind). The solution is then checked against every row left out, the violated
/// ones are added and the program solved again (at most [`super::MAX_ROW_PASSES`] times, then
/// with every row), so that what is returned solves the whole program (-).
pub const DROP_MARGIN: f64 = 0.5;

/// The program's points: the collocation points first, then any refinement points; per point
/// `s`, the spline basis and the path coefficients `[a | b | c | qp | qpp]` (`FIELDS * dof`).
pub(super) struct Collocation {
    pub(super) s: Vec<f64>,
    pub(super) basis: Vec<Basis>,
    coef: Vec<f64>,
    dof: usize,
    /// The knots `K` of the bases.
    pub(super) k: usize,
}

impl Collocation {
    /// The `m_int + 1` collocation points `j / m_int` on `k` knots, coefficients from `at`.
    pub(super) fn new(
        k: usize,
        m_int: usize,
        dof: usize,
        mut at: impl FnMut(f64, &mut [f64]),
    ) -> Self {
        let mut c = Collocation {
            s: Vec::with_capacity(m_int + 1),
            basis: Vec::with_capacity(m_int + 1),
            coef: vec![0.0; (m_int + 1) * FIELDS * dof],
            dof,
            k,
        };
        let w = FIELDS * dof;
        for j in 0..=m_int {
            let s = if j == m_int {
                1.0
            } else {
                j as f64 / m_int as f64
            };
            c.s.push(s);
            c.basis.push(basis(k, s));
            at(s, &mut c.coef[j * w..(j + 1) * w]);
        }
        c
    }

    /// Adds a point at `s` with coefficients `row`; its index.
    pub(super) fn push(&mut self, s: f64, row: &[f64]) -> usize {
        self.s.push(s);
        self.basis.push(basis(self.k, s));
        self.coef.extend_from_slice(row);
        self.s.len() - 1
    }

    pub(super) fn len(&self) -> usize {
        self.s.len()
    }

    #[inline]
    fn field(&self, j: usize, f: usize) -> &[f64] {
        let w = FIELDS * self.dof;
        &self.coef[j * w + f * self.dof..j * w + (f + 1) * self.dof]
    }

    pub(super) fn qp(&self, j: usize) -> &[f64] {
        self.field(j, 3)
    }

    /// `beta` of a spline at the points, at least `floor`.
    pub(super) fn beta_of(&self, spline: &PeriodicBSpline, floor: f64) -> Vec<f64> {
        let k = spline.knots();
        self.basis
            .iter()
            .map(|b| {
                let mut v = 0.0;
                for i in 0..4 {
                    v += b.n0[i] * spline.coefficients[b.index(i, k)];
                }
                v.max(floor)
            })
            .collect()
    }
}

/// Friction and its derivative with respect to `beta` at `beta` (> 0), of joint `m` with
/// original speed `qp` (rad/s): `f(qp beta^(1/2))` and `f'(w) qp / (2 beta^(1/2))` (N m).
#[inline]
pub(super) fn friction_tangent(f: &Friction, m: usize, qp: f64, beta: f64) -> (f64, f64) {
    let r = beta.sqrt();
    let w = qp * r;
    (f.torque(m, w), f.slope(m, w) * qp / (2.0 * r))
}

/// One joint's torque at one point, linear in the coefficients: `sum_i w_i c_(first+i) + k`.
pub(super) type Linear = ([f64; 4], f64);

/// The linearised torque of every joint at every point (`points.len() * dof`, joint-minor),
/// friction's tangent at `beta0`.
pub(super) fn torque_tangents(
    pts: &Collocation,
    friction: &Friction,
    beta0: &[f64],
) -> Vec<Linear> {
    let dof = pts.dof;
    let mut tq = Vec::with_capacity(pts.len() * dof);
    for (j, &b0) in beta0.iter().enumerate().take(pts.len()) {
        let (a, b, c, qp) = (pts.field(j, 0), pts.field(j, 1), pts.field(j, 2), pts.qp(j));
        let bs = &pts.basis[j];
        for m in 0..dof {
            let (f, df) = friction_tangent(friction, m, qp[m], b0);
            let bm = b[m] + df;
            let cm = c[m] + f - df * b0;
            let mut w = [0.0; 4];
            for i in 0..4 {
                w[i] = 0.5 * a[m] * bs.n1[i] + bm * bs.n0[i];
            }
            tq.push((w, cm));
        }
    }
    tq
}

/// The joint acceleration `qddot_m` of joint `m` at point `j`, linear in the coefficients.
pub(super) fn jerk_weights(pts: &Collocation, period: f64, j: usize, m: usize) -> Linear {
    let (qp, qpp) = (pts.qp(j), pts.field(j, 4));
    let b = &pts.basis[j];
    let mut w = [0.0; 4];
    for i in 0..4 {
        w[i] = qpp[m] * b.n0[i] + qp[m] * b.n1[i] / (2.0 * period);
    }
    (w, 0.0)
}

/// The largest linearised torque ratio `|tau_m| / tau_peak,m` over the points and joints, for
/// the coefficients `c`.
pub(super) fn largest_torque_ratio(
    pts: &Collocation,
    tq: &[Linear],
    c: &[f64],
    peak: &[f64],
) -> f64 {
    let (k, dof) = (c.len(), peak.len());
    let mut lambda = 0.0_f64;
    for (b, per) in pts.basis.iter().zip(tq.chunks_exact(dof)) {
        for ((w, cm), &p) in per.iter().zip(peak) {
            let tau = (0..4).map(|i| w[i] * c[b.index(i, k)]).sum::<f64>() + cm;
            lambda = lambda.max(tau.abs() / p);
        }
    }
    lambda
}

/// Rows `sum val x[col] <= rhs` that a solve may leave out while they hold: row `r` over the
/// entries `start[r]..start[r + 1]`, `scale[r]` its size (what "violated" is relative to),
/// `drop[r]` how far below binding its residual must be at the linearisation point to be left
/// out (`near[r]` where that point is a solution on the same knots), `interval[r]` the two
/// points of a rate row.
#[derive(Default)]
pub(super) struct Candidates {
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    rhs: Vec<f64>,
    pub(super) scale: Vec<f64>,
    pub(super) drop: Vec<f64>,
    pub(super) near: Vec<f64>,
    pub(super) interval: Vec<Option<(usize, usize)>>,
}

impl Candidates {
    /// Empty, with room for `rows` rows of `entries` entries in all (the storage kept).
    pub(super) fn clear(&mut self, rows: usize, entries: usize) {
        self.start.clear();
        self.col.clear();
        self.val.clear();
        self.rhs.clear();
        self.scale.clear();
        self.drop.clear();
        self.near.clear();
        self.interval.clear();
        self.start.reserve(rows + 1);
        self.col.reserve(entries);
        self.val.reserve(entries);
        self.rhs.reserve(rows);
        self.scale.reserve(rows);
        self.drop.reserve(rows);
        self.near.reserve(rows);
        self.interval.reserve(rows);
    }

    #[inline]
    fn push(
        &mut self,
        entries: &[(usize, f64)],
        (rhs, scale, (drop, near)): (f64, f64, (f64, f64)),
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
        self.near.push(near);
        self.interval.push(interval);
    }

    pub(super) fn len(&self) -> usize {
        self.rhs.len()
    }

    /// `a_r x - b_r`: positive where row `r` is violated at `x`.
    #[inline]
    pub(super) fn residual(&self, r: usize, x: &[f64]) -> f64 {
        let (a, b) = (self.start[r], self.start[r + 1]);
        self.col[a..b]
            .iter()
            .zip(&self.val[a..b])
            .map(|(&j, &v)| v * x[j])
            .sum::<f64>()
            - self.rhs[r]
    }

    /// Appends the rows marked in `keep` to `rows`.
    pub(super) fn append_to(&self, keep: &[bool], rows: &mut LinearRows) {
        let mut e: Vec<(usize, f64)> = Vec::with_capacity(16);
        for r in (0..self.len()).filter(|&r| keep[r]) {
            e.clear();
            for i in self.start[r]..self.start[r + 1] {
                e.push((self.col[i], self.val[i]));
            }
            rows.push(&e, self.rhs[r]);
        }
    }
}

/// The right-hand side of the torque rows `+-tau_m / tau_peak,m <= level`.
#[derive(Clone, Copy, Debug)]
pub(super) enum TorqueLevel {
    /// The variable `lambda` (index `K`), the peak objective; the rows' size, the
    /// linearisation point's `lambda`.
    Lambda(f64),
    /// A fixed level (-), the peak limit under the RMS objective (a little below 1), with the
    /// elastic slack `e` (index `K + 1`) added to it, so that the program stays solvable where
    /// the limit cannot be met (then `e > 0` says by how much).
    Fixed(f64),
}

/// 1. torque: `+-tau_m / tau_peak,m <= level` at every point and joint (`level` the variable
///    `lambda`, or a fixed bound plus the elastic slack: [`TorqueLevel`]).
pub(super) fn torque_rows(
    cand: &mut Candidates,
    pts: &Collocation,
    tq: &[Linear],
    peak: &[f64],
    level: TorqueLevel,
) {
    let (knots, dof) = (pts.k, peak.len());
    let (scale, fixed) = match level {
        TorqueLevel::Lambda(scale) => (scale, None),
        TorqueLevel::Fixed(l) => (l, Some(l)),
    };
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(8);
    for (b, per) in pts.basis.iter().zip(tq.chunks_exact(dof)) {
        for ((w, cm), &p) in per.iter().zip(peak) {
            for sign in [1.0, -1.0] {
                e.clear();
                for i in 0..4 {
                    e.push((b.index(i, knots), sign * w[i] / p));
                }
                e.push((if fixed.is_none() { knots } else { knots + 1 }, -1.0));
                let rhs = fixed.unwrap_or(0.0) - sign * cm / p;
                cand.push(&e, (rhs, scale, (scale, DROP_MARGIN * scale)), None);
            }
        }
    }
}

/// 4. speed: `max_m (qp_m / qdot_max,m)^2 beta <= 1` at every point where the path moves.
pub(super) fn speed_rows(cand: &mut Candidates, pts: &Collocation, speed: &[f64]) {
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(4);
    for (j, b) in pts.basis.iter().enumerate() {
        let f = pts
            .qp(j)
            .iter()
            .zip(speed)
            .fold(0.0_f64, |a, (&v, &w)| a.max(v * v / (w * w)));
        if f > 0.0 {
            e.clear();
            for i in 0..4 {
                e.push((b.index(i, pts.k), f * b.n0[i]));
            }
            cand.push(&e, (1.0, 1.0, (DROP_MARGIN, DROP_MARGIN)), None);
        }
    }
}

/// 4b. acceleration: `+-qddot_m / qddot_max,m <= 1` at every point and joint
///    (`qddot` from [`jerk_weights`]).
pub(super) fn acceleration_rows(
    cand: &mut Candidates,
    pts: &Collocation,
    period: f64,
    limit: &[f64],
) {
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(4);
    for (j, b) in pts.basis.iter().enumerate() {
        for (m, &l) in limit.iter().enumerate() {
            let (w, _) = jerk_weights(pts, period, j, m);
            for sign in [1.0, -1.0] {
                e.clear();
                for i in 0..4 {
                    e.push((b.index(i, pts.k), sign * w[i] / l));
                }
                cand.push(&e, (1.0, 1.0, (DROP_MARGIN, DROP_MARGIN)), None);
            }
        }
    }
}

/// The rate rows' data: the program's duration `T` (s), the linearisation point's `beta` at
/// the points, and the bound of each joint (N m/s or rad/s^3).
pub(super) struct RateBound<'a> {
    pub(super) period: f64,
    pub(super) beta0: &'a [f64],
    pub(super) limit: &'a [f64],
}

/// 5./6. rates: `|y_m(b) - y_m(a)| <= L_m T (s_b - s_a) (g~_a + g~_b) / 2 + e L_m T (s_b -
/// s_a) (g0_a + g0_b) / 2` on every interval `(a, b)` (the `m_int` collocation intervals, then
/// `pairs`), divided by `L_m T (s_b - s_a)`; `value(j, m)` is `y_m` at point `j`, linear in the
/// coefficients.
pub(super) fn rate_rows(
    cand: &mut Candidates,
    pts: &Collocation,
    intervals: impl Iterator<Item = (usize, usize)>,
    bound: &RateBound<'_>,
    value: &dyn Fn(usize, usize) -> Linear,
) {
    let (k, ie) = (pts.k, pts.k + 1);
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(9);
    for (ja, jb) in intervals {
        let (ba, bb) = (bound.beta0[ja], bound.beta0[jb]);
        let (ga, gb) = (1.0 / ba.sqrt(), 1.0 / bb.sqrt());
        // g(beta) >= g0 (3/2 - beta / (2 beta0)): tangent weights on beta, halved (trapezoid).
        let (ta, tb) = (0.25 * ga / ba, 0.25 * gb / bb);
        let rhs0 = 0.75 * (ga + gb);
        let (na, nb) = (&pts.basis[ja], &pts.basis[jb]);
        for (m, &limit) in bound.limit.iter().enumerate() {
            let scale = 1.0 / (limit * bound.period * (pts.s[jb] - pts.s[ja]));
            let (wa, ka) = value(ja, m);
            let (wb, kb) = value(jb, m);
            for sign in [1.0, -1.0] {
                e.clear();
                for i in 0..4 {
                    e.push((nb.index(i, k), sign * wb[i] * scale + tb * nb.n0[i]));
                    e.push((na.index(i, k), -sign * wa[i] * scale + ta * na.n0[i]));
                }
                e.push((ie, -0.5 * (ga + gb)));
                let size = 0.5 * (ga + gb);
                let rhs = rhs0 - sign * (kb - ka) * scale;
                let drop = DROP_MARGIN * size;
                cand.push(&e, (rhs, size, (drop, drop)), Some((ja, jb)));
            }
        }
    }
}

/// The rows always in (the floor `c_i >= min_beta`, `e >= 0`, the objective's variable `>= 0`),
/// the cycle time and, with
/// `rms` (N m per joint), the RMS sums over the first `np` points (the collocation points,
/// periodic trapezoid weights `1/M`, halved at both ends): each `<= 1`, or with
/// `rms_objective` `<= rho` (the variable at index `K`). Objective `lambda + rho_e e` (or
/// `rho + rho_e e`), `rho_e` = [`ELASTIC_WEIGHT`].
pub(super) fn base_program(
    pts: &Collocation,
    np: usize,
    tq: &[Linear],
    rms: Option<&[f64]>,
    rms_objective: bool,
    min_beta: f64,
) -> Program {
    let k = pts.k;
    let term = |j: usize, tau: [f64; 4], tau0: f64| sum_term(pts, np, j, tau, tau0);
    let mut sums = vec![Sum {
        kind: Kind::InvSqrt,
        terms: (0..np).map(|j| term(j, [0.0; 4], 0.0)).collect(),
        linear: Vec::new(),
        bound: 1.0,
    }];
    let (linear, bound) = if rms_objective {
        (vec![(k, -1.0)], 0.0)
    } else {
        (Vec::new(), 1.0)
    };
    if let Some(rms) = rms {
        let dof = rms.len();
        for (m, &r) in rms.iter().enumerate() {
            sums.push(Sum {
                kind: Kind::SquareOverSqrt,
                terms: (0..np)
                    .map(|j| {
                        let (w, c) = tq[j * dof + m];
                        term(j, w.map(|v| v / r), c / r)
                    })
                    .collect(),
                linear: linear.clone(),
                bound,
            });
        }
    }
    let mut q = vec![0.0; k + 2];
    q[k] = 1.0;
    q[k + 1] = ELASTIC_WEIGHT;
    Program {
        k,
        q,
        rows: floor_rows(k, min_beta),
        sums,
    }
}

/// The rows of every solve: the floor `c_i >= min_beta` of the `k` coefficients, the elastic
/// slack `e >= 0` and the objective's variable `>= 0`.
fn floor_rows(k: usize, min_beta: f64) -> LinearRows {
    let mut rows = LinearRows::default();
    for i in 0..k {
        rows.push(&[(i, -1.0)], -min_beta);
    }
    rows.push(&[(k + 1, -1.0)], 0.0);
    // The objective's variable is never negative (`|tau| <= lambda tau_peak` at any point, the
    // RMS sums are squares): implied by the whole program, but not by the rows kept in a solve.
    // Where a path's torque is near zero at many points (a pendulum turning freely, at the
    // energy whose turn takes the duration), the rows of one sign left out there would
    // otherwise let `lambda` fall without end, a program without a solution.
    rows.push(&[(k, -1.0)], 0.0);
    rows
}

/// The term of collocation point `j` (of the first `np`) in a sum over the cycle: its `beta`
/// in the point's basis, the torque `tau . c + tau0` (zero for the cycle time), the periodic
/// trapezoid weight (`1 / (np - 1)`, halved at both ends).
fn sum_term(pts: &Collocation, np: usize, j: usize, tau: [f64; 4], tau0: f64) -> Term {
    let h = 1.0 / (np - 1) as f64;
    let b = &pts.basis[j];
    Term {
        idx: std::array::from_fn(|i| b.index(i, pts.k)),
        beta: b.n0,
        tau,
        tau0,
        w: if j == 0 || j == np - 1 { 0.5 * h } else { h },
    }
}

/// The factor on the start's coefficients (-): the linearisation point (the original timing, or
/// a solution scaled to the duration) meets the cycle time with equality, and a start on a
/// constraint's boundary gets a unit slack there, a primal residual as large as the bound, which
/// the interior point's first steps then spend on. Times `1.01`, the start's cycle time is
/// `1.01^(-1/2)` (0.5 % inside). On the PMC's Adept cycle (1 to 4 Hz; 200 and 1,000 knots; with
/// and without a rate bound) this saves 4 % of the interior-point iterations (1,045 against
/// 1,092) with the same solves (`examples/smooth_sweep`).
const START_SCALE: f64 = 1.01;

/// The start of a solve: the linearisation point's coefficients (1 without one) times
/// [`START_SCALE`], off the floor, the objective's variable above its value there (`lambda`
/// above their largest torque ratio; with the RMS objective `rho` above the largest of `prog`'s
/// RMS sums), a unit slack.
pub(super) fn start(
    pts: &Collocation,
    coefficients0: Option<&[f64]>,
    tq: &[Linear],
    peak: &[f64],
    min_beta: f64,
    rms_objective: Option<&Program>,
) -> Vec<f64> {
    let k = pts.k;
    let mut x = vec![0.0; k + 2];
    for (i, xi) in x[..k].iter_mut().enumerate() {
        *xi = (START_SCALE * coefficients0.map_or(1.0, |c| c[i])).max(1.5 * min_beta);
    }
    let value = match rms_objective {
        Some(prog) => prog.sums[1..]
            .iter()
            .filter_map(|s| s.terms_value(&x))
            .fold(0.0_f64, f64::max),
        None => largest_torque_ratio(pts, tq, &x[..k], peak),
    };
    x[k] = 1.1 * value + 1e-3;
    x[k + 1] = 1.0;
    x
}
