//! The dense check of a re-timing `beta(s)`: on a uniform grid of `s` much finer than the
//! collocation, per joint `m`, the torque `tau_m = a_m u + b_m beta + c_m + f_m(qdot_m)` with
//! the exact (not linearised) friction (N m), the RMS torque
//! `(int_0^1 tau_m^2 beta^(-1/2) ds)^(1/2)` by the trapezoid (N m; the cycle is 1 in normalised
//! time), the mean torque rate and jerk over each dense interval (its time `T int beta^(-1/2)
//! ds` by 3-point Gauss-Legendre quadrature; N m/s, rad/s^3) and the joint speed
//! `qdot_m = qp_m beta^(1/2)` (rad/s) and acceleration `qddot_m = qpp_m beta + qp_m u / T`
//! (rad/s^2). The path's coefficients are interpolated as in the
//! program ([`PathProblem::on`]).
//!
//! The same pass collects what refinement needs: the collocation intervals where the torque
//! ratio (or, with an acceleration limit, the acceleration ratio) exceeds the program's bound
//! between collocation points, and those where a dense rate exceeds its limit.

use serde::Serialize;

use super::spline::{PeriodicBSpline, SpanCubics};
use crate::path::source::{Points, FIELDS};
use crate::path::{PathError, PathProblem, PathSource};

/// A dense uniform grid of `s` with the path coefficients at its points, interpolated once:
/// the dense check of every solve and the refinement points read them.
pub(super) struct DenseGrid {
    /// Number of intervals.
    pub(super) intervals: usize,
    /// The path coefficients at the `intervals + 1` points.
    pub(super) coef: Points,
}

impl DenseGrid {
    pub(super) fn new(problem: &PathProblem, intervals: usize) -> Self {
        let dof = problem.values().dof();
        let w = FIELDS * dof;
        let mut data = vec![0.0; (intervals + 1) * w];
        let (s, last) = (problem.grid(), problem.grid().len() - 2);
        let mut k = 0;
        for (i, row) in data.chunks_exact_mut(w).enumerate() {
            let x = grid_s(intervals, i);
            // The last sample interval whose start is at most x (the points increase: walked
            // on from the previous one's, as `PathProblem::interval` finds it by bisection).
            while k < last && s[k + 1] <= x {
                k += 1;
            }
            problem.on(k, x, row);
        }
        DenseGrid {
            intervals,
            coef: Points::from_data(dof, data),
        }
    }

    /// The `i`-th point (-).
    #[inline]
    pub(super) fn s(&self, i: usize) -> f64 {
        grid_s(self.intervals, i)
    }
}

fn grid_s(intervals: usize, i: usize) -> f64 {
    if i >= intervals {
        1.0
    } else {
        i as f64 * (1.0 / intervals as f64)
    }
}

/// Figures of a re-timing measured on a dense uniform grid of `s`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DenseCheck {
    /// Number of dense intervals.
    pub intervals: usize,
    /// Peak `|tau_m|` per joint (N m), exact friction.
    pub peak_torque: Vec<f64>,
    /// Largest `|tau_m| / tau_peak,m` over the joints (-).
    pub bound: f64,
    /// RMS torque per joint over the cycle (N m), exact friction.
    pub rms_torque: Vec<f64>,
    /// Largest mean `|d tau_m / dt|` over a dense interval, per joint (N m/s).
    pub torque_rate: Vec<f64>,
    /// Largest mean `|d qddot_m / dt|` over a dense interval, per joint (rad/s^3).
    pub jerk: Vec<f64>,
    /// Peak `|qdot_m|` per joint (rad/s).
    pub peak_speed: Vec<f64>,
    /// Largest `|qdot_m| / qdot_max,m` (-), 0 without a speed limit.
    pub speed_ratio: f64,
    /// Peak `|qddot_m|` per joint (rad/s^2).
    pub peak_acceleration: Vec<f64>,
    /// Largest `|qddot_m| / qddot_max,m` (-), 0 without an acceleration limit.
    pub acceleration_ratio: f64,
    /// Smallest and largest `beta` on the grid (-).
    pub beta_range: [f64; 2],
}

/// The joints' peak torque (N m) and speed limit (rad/s, if bounded) the check divides by.
#[derive(Clone, Copy)]
pub(super) struct Scale<'a> {
    pub(super) torque: &'a [f64],
    pub(super) speed: Option<&'a [f64]>,
    /// The acceleration limit (rad/s^2), if bounded.
    pub(super) acceleration: Option<&'a [f64]>,
}

/// What the dense check looks for, for the next solve ([`Found`]): per block of `block` dense
/// intervals (one collocation interval), whether the torque ratio exceeds `torque` somewhere
/// in it, and whether the mean torque rate (jerk) of a joint over one of its dense intervals
/// exceeds `rate * weight_m` (`jerk`).
pub(super) struct Refine<'a> {
    pub(super) block: usize,
    pub(super) torque: f64,
    pub(super) rate: Option<(f64, &'a [f64])>,
    pub(super) jerk: Option<(f64, &'a [f64])>,
}

/// Checks a re-timing `beta(s)` of a path on `intervals` uniform intervals of `s` (see the
/// module documentation), against the joints' peak `torque` (N m) and `speed` limits (rad/s).
pub fn check_dense(
    problem: &PathProblem,
    torque: &[f64],
    speed: Option<&[f64]>,
    spline: &PeriodicBSpline,
    intervals: usize,
) -> Result<DenseCheck, PathError> {
    let dof = problem.values().dof();
    let limits = crate::path::Limits {
        torque: torque.to_vec(),
        speed: speed.map(<[f64]>::to_vec),
        acceleration: None,
    };
    limits.validate(dof)?;
    if !(1..=100_000_000).contains(&intervals) {
        return Err(PathError::Invalid {
            key: "dense intervals".into(),
            value: intervals as f64,
            reason: "must be in 1..=1e8",
        });
    }
    let grid = DenseGrid::new(problem, intervals);
    let scale = Scale {
        torque,
        speed,
        acceleration: None,
    };
    Ok(dense(problem, &grid, scale, spline, None).0)
}

/// The buffers of one dense pass: this point's torque and acceleration, the previous point's.
struct Rows {
    tau: Vec<f64>,
    acc: Vec<f64>,
    tau_prev: Vec<f64>,
    acc_prev: Vec<f64>,
    speed: Vec<f64>,
    /// The joints' viscous damping and Coulomb torque (0 where none), and the Coulomb
    /// smoothing speed ([`crate::path::Friction`]).
    viscous: Vec<f64>,
    coulomb: Vec<f64>,
    smoothing: f64,
    /// The peak torque (speed limit) of every joint, where they are all the same.
    uniform_torque: Option<f64>,
    uniform_speed: Option<f64>,
    /// Whether the refinement's rate (jerk) weights are all 1 (then `rate / w = rate`).
    unit_rate: bool,
    unit_jerk: bool,
}

impl Rows {
    fn new(
        dof: usize,
        friction: &crate::path::Friction,
        scale: Scale<'_>,
        refine: Option<&Refine<'_>>,
    ) -> Self {
        let unit = |w: Option<(f64, &[f64])>| w.is_some_and(|(_, w)| w.iter().all(|&x| x == 1.0));
        let per_joint = |v: &[f64]| (0..dof).map(|m| v.get(m).copied().unwrap_or(0.0)).collect();
        Rows {
            tau: vec![0.0; dof],
            acc: vec![0.0; dof],
            tau_prev: vec![0.0; dof],
            acc_prev: vec![0.0; dof],
            speed: vec![0.0; dof],
            viscous: per_joint(&friction.viscous),
            coulomb: per_joint(&friction.coulomb),
            smoothing: friction.coulomb_smoothing,
            uniform_torque: common(scale.torque),
            uniform_speed: scale.speed.and_then(common),
            unit_rate: unit(refine.and_then(|r| r.rate)),
            unit_jerk: unit(refine.and_then(|r| r.jerk)),
        }
    }
}

impl Rows {
    /// This point's torque and acceleration become the previous point's.
    fn advance(&mut self) {
        std::mem::swap(&mut self.tau, &mut self.tau_prev);
        std::mem::swap(&mut self.acc, &mut self.acc_prev);
    }
}

impl DenseCheck {
    /// Nothing measured yet, on `intervals` intervals, `dof` joints.
    fn zeros(intervals: usize, dof: usize) -> Self {
        DenseCheck {
            intervals,
            peak_torque: vec![0.0; dof],
            bound: 0.0,
            rms_torque: vec![0.0; dof],
            torque_rate: vec![0.0; dof],
            jerk: vec![0.0; dof],
            peak_speed: vec![0.0; dof],
            speed_ratio: 0.0,
            peak_acceleration: vec![0.0; dof],
            acceleration_ratio: 0.0,
            beta_range: [f64::INFINITY, 0.0],
        }
    }
}

/// `tau`, `qddot` and `qdot` of point `i` of the grid at `(beta, beta')` into `r`; the
/// largest torque ratio.
fn point(
    problem: &PathProblem,
    grid: &DenseGrid,
    scale: Scale<'_>,
    i: usize,
    (beta, d1): (f64, f64),
    r: &mut Rows,
) -> f64 {
    let dof = r.tau.len();
    let (a, b, c) = (grid.coef.a(i), grid.coef.b(i), grid.coef.c(i));
    let (qp, qpp) = (grid.coef.qp(i), grid.coef.qpp(i));
    let (a, b, c, qp, qpp) = (&a[..dof], &b[..dof], &c[..dof], &qp[..dof], &qpp[..dof]);
    let (speed, tau, acc) = (&mut r.speed[..dof], &mut r.tau[..dof], &mut r.acc[..dof]);
    let peak = &scale.torque[..dof];
    let (viscous, coulomb, wc) = (&r.viscous[..dof], &r.coulomb[..dof], r.smoothing);
    let period = PathSource::duration(problem);
    let u = 0.5 * d1;
    let rb = beta.sqrt();
    let mut ratio = 0.0_f64;
    for m in 0..dof {
        let w = qp[m] * rb;
        speed[m] = w;
        // The friction torque of `Friction::torque`, its per-joint values read once.
        let mut f = w * viscous[m];
        if coulomb[m] != 0.0 {
            f += coulomb[m] * (w / wc).tanh();
        }
        tau[m] = a[m] * u + b[m] * beta + c[m] + f;
        acc[m] = qpp[m] * beta + qp[m] * (u / period);
        // With one peak torque for every joint, the largest |tau| over it: one division, the
        // same value (division by a positive number keeps the order).
        ratio = match r.uniform_torque {
            Some(_) => ratio.max(tau[m].abs()),
            None => ratio.max(tau[m].abs() / peak[m]),
        };
    }
    r.uniform_torque.map_or(ratio, |l| ratio / l)
}

/// The common value of `v`, if every entry is the same.
fn common(v: &[f64]) -> Option<f64> {
    let first = *v.first()?;
    v.iter().all(|&x| x == first).then_some(first)
}

/// Dense intervals above which the check runs in two halves on two threads: at 1,000 knots
/// (20,000 intervals) the three checks of a `smooth` call take 11 % of its instructions, a
/// half-check hundreds of microseconds, well above what handing it to a sleeping worker costs
/// (a split of the interior point's passes, tens of microseconds each, gained nothing on two
/// cores: `examples/smooth_speed`).
const SHARED_INTERVALS: usize = 4096;

/// What the dense pass (or a stretch of it) found for refinement ([`Refine`]).
#[derive(Default)]
pub(super) struct Found {
    /// Blocks (collocation intervals) whose torque ratio exceeds `torque`, in order.
    pub(super) torque_blocks: Vec<usize>,
    /// Blocks whose dense rate (jerk) exceeds `rate` (`jerk`), in order.
    pub(super) rate_blocks: Vec<usize>,
    /// The first dense interval (its end point) whose rate or jerk exceeds its threshold.
    pub(super) first_rate: Option<usize>,
}

/// The dense check on `grid`, and what it found against `refine`'s thresholds if given (nothing
/// without them). On a long grid the two halves (split at a block's end) are checked on two
/// threads and their figures merged: the peaks and the blocks as one pass finds them, the RMS
/// sums as the sum of the halves' sums; the same values whatever the number of threads.
pub(super) fn dense(
    problem: &PathProblem,
    grid: &DenseGrid,
    scale: Scale<'_>,
    spline: &PeriodicBSpline,
    refine: Option<&Refine<'_>>,
) -> (DenseCheck, Found) {
    let intervals = grid.intervals;
    let block = refine.map_or(usize::MAX, |r| r.block.max(1));
    let split = if intervals < SHARED_INTERVALS {
        0
    } else if block == usize::MAX {
        intervals / 2
    } else {
        intervals.div_ceil(block) / 2 * block
    };
    let pass = |range: (usize, usize)| stretch(problem, grid, scale, spline, refine, range);
    let (mut out, found) = if split == 0 || split >= intervals {
        pass((0, intervals))
    } else {
        let ((mut a, mut fa), (b, fb)) =
            rayon::join(|| pass((0, split)), || pass((split, intervals)));
        merge(&mut a, &b);
        fa.torque_blocks.extend(fb.torque_blocks);
        fa.rate_blocks.extend(fb.rate_blocks);
        fa.first_rate = fa.first_rate.or(fb.first_rate);
        (a, fa)
    };
    finish(&mut out, scale);
    (out, found)
}

/// The dense pass over the points `range.0 ..= range.1` (a stretch after the first starts at a
/// block's end, whose point the stretch before it measures: it is only the previous point of
/// the first interval here, and the first point of its block).
fn stretch(
    problem: &PathProblem,
    grid: &DenseGrid,
    scale: Scale<'_>,
    spline: &PeriodicBSpline,
    refine: Option<&Refine<'_>>,
    (first, last): (usize, usize),
) -> (DenseCheck, Found) {
    let dof = problem.values().dof();
    let intervals = grid.intervals;
    let mut cubics = SpanCubics::new(spline);
    let block = refine.map_or(usize::MAX, |r| r.block.max(1));
    let over_torque = |ratio: f64, acc_ratio: f64| {
        refine.is_some_and(|rf| ratio > rf.torque || acc_ratio > 1.0 + super::REFINE_TOLERANCE)
    };
    let (mut block_torque, mut block_rate) = (false, false);
    let period = PathSource::duration(problem);
    let h = 1.0 / intervals as f64;
    let mut out = DenseCheck::zeros(intervals, dof);
    let mut found = Found::default();
    let mut r = Rows::new(dof, problem.friction(), scale, refine);
    if first > 0 {
        // The previous point of the first interval (measured by the stretch before).
        let (beta, d1) = cubics.at(grid.s(first));
        let ratio = point(problem, grid, scale, first, (beta, d1), &mut r);
        let acc_ratio = acceleration_ratio(&mut DenseCheck::zeros(intervals, dof), &r, scale);
        block_torque = over_torque(ratio, acc_ratio);
        r.advance();
    }
    let start = if first > 0 { first + 1 } else { 0 };
    for i in start..=last {
        let s = grid.s(i);
        let (beta, d1) = cubics.at(s);
        let ratio = point(problem, grid, scale, i, (beta, d1), &mut r);
        accumulate(&mut out, &r, scale, beta, h, i);
        let acc_ratio = acceleration_ratio(&mut out, &r, scale);
        block_torque |= over_torque(ratio, acc_ratio);
        if i > 0 {
            let dt = period * cubics.gauss3(s - h, s);
            let over = rates(&mut out, &r, dt, refine);
            block_rate |= over;
            if over && refine.is_some() && found.first_rate.is_none() {
                found.first_rate = Some(i);
            }
        }
        r.advance();
        // Block b holds the dense intervals ending at b * block + 1 ..= (b + 1) * block.
        if refine.is_some() && i > 0 && (i % block == 0 || i == intervals) {
            found.end_block((i - 1) / block, (block_torque, block_rate));
            // The collocation point at the block's end belongs to the next block too.
            block_torque = over_torque(ratio, acc_ratio);
            block_rate = false;
        }
    }
    (out, found)
}

impl Found {
    /// Block `b` ends: refined for the torque and for the rates, as `over` says.
    fn end_block(&mut self, b: usize, over: (bool, bool)) {
        if over.0 {
            self.torque_blocks.push(b);
        }
        if over.1 {
            self.rate_blocks.push(b);
        }
    }
}

/// `a` and `b`'s figures as one pass over both (the RMS sums added, before [`finish`]).
fn merge(a: &mut DenseCheck, b: &DenseCheck) {
    let max = |x: &mut [f64], y: &[f64]| x.iter_mut().zip(y).for_each(|(x, &y)| *x = x.max(y));
    max(&mut a.peak_torque, &b.peak_torque);
    max(&mut a.torque_rate, &b.torque_rate);
    max(&mut a.jerk, &b.jerk);
    max(&mut a.peak_speed, &b.peak_speed);
    max(&mut a.peak_acceleration, &b.peak_acceleration);
    for (x, &y) in a.rms_torque.iter_mut().zip(&b.rms_torque) {
        *x += y;
    }
    a.speed_ratio = a.speed_ratio.max(b.speed_ratio);
    a.acceleration_ratio = a.acceleration_ratio.max(b.acceleration_ratio);
    a.beta_range[0] = a.beta_range[0].min(b.beta_range[0]);
    a.beta_range[1] = a.beta_range[1].max(b.beta_range[1]);
}

/// Peaks, the RMS sums, speeds and `beta`'s range at one point.
fn accumulate(out: &mut DenseCheck, r: &Rows, scale: Scale<'_>, beta: f64, h: f64, i: usize) {
    let last = out.intervals;
    let w_rms = if i == 0 || i == last { 0.5 * h } else { h } / beta.sqrt();
    let dof = r.tau.len();
    let (tau, speed) = (&r.tau[..dof], &r.speed[..dof]);
    let (peak, rms) = (&mut out.peak_torque[..dof], &mut out.rms_torque[..dof]);
    let peak_speed = &mut out.peak_speed[..dof];
    for m in 0..dof {
        peak[m] = peak[m].max(tau[m].abs());
        rms[m] += w_rms * tau[m] * tau[m];
        peak_speed[m] = peak_speed[m].max(speed[m].abs());
    }
    match (scale.speed, r.uniform_speed) {
        (Some(_), Some(l)) => {
            let w = speed.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
            out.speed_ratio = out.speed_ratio.max(w / l);
        }
        (Some(limit), None) => {
            for (w, l) in speed.iter().zip(limit) {
                out.speed_ratio = out.speed_ratio.max(w.abs() / l);
            }
        }
        (None, _) => {}
    }
    out.beta_range[0] = out.beta_range[0].min(beta);
    out.beta_range[1] = out.beta_range[1].max(beta);
}

/// The peak accelerations at one point; its largest acceleration ratio (0 without a limit).
fn acceleration_ratio(out: &mut DenseCheck, r: &Rows, scale: Scale<'_>) -> f64 {
    let dof = r.acc.len();
    let (acc, peak) = (&r.acc[..dof], &mut out.peak_acceleration[..dof]);
    for m in 0..dof {
        peak[m] = peak[m].max(acc[m].abs());
    }
    let Some(limit) = scale.acceleration else {
        return 0.0;
    };
    let ratio = acc
        .iter()
        .zip(limit)
        .fold(0.0_f64, |x, (a, l)| x.max(a.abs() / l));
    out.acceleration_ratio = out.acceleration_ratio.max(ratio);
    ratio
}

/// The mean rates over the interval ending at this point (time `dt`, s); whether one exceeds
/// its refinement threshold.
fn rates(out: &mut DenseCheck, r: &Rows, dt: f64, refine: Option<&Refine<'_>>) -> bool {
    let mut over = false;
    let dof = r.tau.len();
    let (tau, tau_prev) = (&r.tau[..dof], &r.tau_prev[..dof]);
    let (acc, acc_prev) = (&r.acc[..dof], &r.acc_prev[..dof]);
    let (out_rate, out_jerk) = (&mut out.torque_rate[..dof], &mut out.jerk[..dof]);
    for m in 0..dof {
        let rate = (tau[m] - tau_prev[m]).abs() / dt;
        let jerk = (acc[m] - acc_prev[m]).abs() / dt;
        out_rate[m] = out_rate[m].max(rate);
        out_jerk[m] = out_jerk[m].max(jerk);
        if let Some(rf) = refine {
            let (rw, jw) = (r.unit_rate, r.unit_jerk);
            over |= rf
                .rate
                .is_some_and(|(l, w)| if rw { rate > l } else { rate / w[m] > l })
                || rf
                    .jerk
                    .is_some_and(|(l, w)| if jw { jerk > l } else { jerk / w[m] > l });
        }
    }
    over
}

/// The bound over the joints and the RMS torques' square roots.
fn finish(out: &mut DenseCheck, scale: Scale<'_>) {
    out.bound = out
        .peak_torque
        .iter()
        .zip(scale.torque)
        .fold(0.0_f64, |b, (&p, &l)| b.max(p / l));
    for v in out.rms_torque.iter_mut() {
        *v = v.sqrt();
    }
}
