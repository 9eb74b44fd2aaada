//! `smooth`'s rate bounds (torque rate, jerk): derived or checked against the unscheduled
//! motion, met as run on the controller's grid, and reported against the motion as run.

use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{CartesianTrajectory, Motor};

use super::{evaluate_as_run, max4, smooth, Retiming, ScheduleError, ScheduledMotion, SplineClock};

/// The rate that `smooth` bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateBound {
    /// The motors' torque rate `|d tau_m / dt|` (N m/s).
    TorqueRate,
    /// The motors' jerk `|d Psi_ddot_m / dt|` (rad/s^3).
    Jerk,
}

impl RateBound {
    /// Its name in messages: `torque rate` or `jerk`.
    pub fn name(self) -> &'static str {
        match self {
            RateBound::TorqueRate => "torque rate",
            RateBound::Jerk => "jerk",
        }
    }

    /// Unit of the limit and the value: `N m/s` or `rad/s^3`.
    pub fn unit(self) -> &'static str {
        match self {
            RateBound::TorqueRate => "N m/s",
            RateBound::Jerk => "rad/s^3",
        }
    }
}

/// A rate bound of `smooth` against the scheduled motion's peak rate as run (worst motor, per
/// sample period at the sample rate).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RateBoundCheck {
    /// The rate bounded.
    pub bound: RateBound,
    /// The bound (N m/s or rad/s^3): the one set, or the default relative one in N m/s.
    pub limit: f64,
    /// The peak rate as run (N m/s or rad/s^3).
    pub as_run: f64,
    /// `as_run / limit` (-).
    pub ratio: f64,
    /// The relative tolerance within which the bound counts as met: the smooth settings'
    /// `rate_tolerance` (-).
    pub tolerance: f64,
    /// `ratio <= 1 + tolerance`: the one rule for "met", in the JSON, the text and `--strict`.
    pub met: bool,
}

impl RateBoundCheck {
    /// The check of `as_run` against `limit` within `tolerance` (relative).
    pub fn new(bound: RateBound, limit: f64, as_run: f64, tolerance: f64) -> Self {
        let ratio = as_run / limit;
        RateBoundCheck {
            bound,
            limit,
            as_run,
            ratio,
            tolerance,
            met: ratio <= 1.0 + tolerance,
        }
    }
}

impl std::fmt::Display for RateBoundCheck {
    /// E.g. `torque rate 1299.8 N m/s as run, 100.3 % of its bound 1295.4 N m/s: met (within
    /// 1 %)` or `... 4653.2 % of its bound 23.3 N m/s: NOT MET (tolerance 1 %)`; a jerk in
    /// `{:.3e}`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = self.bound.unit();
        let value = |v: f64| match self.bound {
            RateBound::TorqueRate => format!("{v:.1}"),
            RateBound::Jerk => format!("{v:.3e}"),
        };
        let tolerance = 100.0 * self.tolerance;
        write!(
            f,
            "{} {} {unit} as run, {:.1} % of its bound {} {unit}: {}",
            self.bound.name(),
            value(self.as_run),
            100.0 * self.ratio,
            value(self.limit),
            if self.met {
                format!("met (within {tolerance} %)")
            } else {
                format!("NOT MET (tolerance {tolerance} %)")
            }
        )
    }
}

/// Explicit rate bounds below this fraction of the unscheduled motion's own peak rate are
/// refused as infeasible before any solve: a re-timing within the same cycle time cannot slow
/// the motion's rates by a factor of 1e9 (the solver would otherwise end on a numerical status).
pub const MIN_RELATIVE_RATE_BOUND: f64 = 1e-9;

/// A figure for a message: four significant digits, plain between 1e-3 and 1e6, else in
/// exponent form (`10.18`, `1.018e-8`, `0`).
fn figure(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        x.to_string()
    } else if (1e-3..1e6).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `smooth`'s default torque-rate bound, `k` times the unscheduled peak torque rate `peak`: a
/// zero or subnormal result (a path at rest, 2 samples) is an error saying what it was derived
/// from and what to set instead.
pub(super) fn derived_torque_rate(k: f64, peak: f64, samples: usize) -> Result<f64, ScheduleError> {
    let r = k * peak;
    if r.is_normal() && r > 0.0 {
        return Ok(r);
    }
    Err(ScheduleError::Derived(format!(
        "smooth: the default torque-rate bound derives to {} N m/s: \
         smooth.relative_torque_rate_limit = {k} times the unscheduled motion's peak torque \
         rate, which is {} N m/s on this trajectory ({samples} samples; a path at rest or \
         of 2 samples has none). Set smooth.torque_rate_limit (N m/s) or smooth.jerk_limit \
         (rad/s^3) explicitly, or smooth.relative_torque_rate_limit to none for no rate bound",
        figure(r),
        figure(peak)
    )))
}

/// Explicit rate bounds against the unscheduled motion's own peak rates: a bound that is
/// subnormal, or below [`MIN_RELATIVE_RATE_BOUND`] of a positive peak rate, is
/// [`ScheduleError::Infeasible`], in the user's terms.
pub(super) fn check_rate_bounds(
    smooth: &smooth::SmoothSettings,
    peak_rate: f64,
    peak_jerk: f64,
) -> Result<(), ScheduleError> {
    let bounds = [
        (
            "smooth.torque_rate_limit",
            "torque rate",
            "N m/s",
            smooth.torque_rate_limit,
            peak_rate,
        ),
        (
            "smooth.jerk_limit",
            "jerk",
            "rad/s^3",
            smooth.jerk_limit,
            peak_jerk,
        ),
    ];
    for (key, what, unit, bound, peak) in bounds {
        let Some(b) = bound else { continue };
        if !b.is_normal() || (peak > 0.0 && b < MIN_RELATIVE_RATE_BOUND * peak) {
            return Err(ScheduleError::Infeasible(format!(
                "{key} = {b:e} {unit}: no re-timing within the cycle time keeps every motor's \
                 {what} that low (the unscheduled motion's peak is {} {unit}; a bound below {} \
                 {unit} is refused). Raise {key}",
                figure(peak),
                figure(MIN_RELATIVE_RATE_BOUND * peak)
            )));
        }
    }
    Ok(())
}

/// Most extra solves of `smooth` that [`smooth_as_run`] spends to meet a rate bound as run.
const AS_RUN_RATE_PASSES: usize = 3;

/// `smooth`, with its rate bounds met as run. The solver checks them on a grid uniform in `s`,
/// whose intervals are long in time where the motion is slow (next to the rest points); on the
/// controller's grid, uniform in time at `rate` Hz, the peak torque rate (or jerk) can exceed
/// that check's. While it exceeds the limit by more than `rate_tolerance`, the bound given to
/// the solver is scaled by `limit / as-run peak` and the program solved again, at most
/// [`AS_RUN_RATE_PASSES`] times. The last solution is kept when the passes run out or a
/// tighter bound cannot be met at this cycle time (the summary reports the rate as run).
pub(super) fn smooth_as_run(
    dynamics: &Dynamics,
    motor: &Motor,
    traj: &CartesianTrajectory,
    path: &smooth::PathCoefficients,
    mut smooth: smooth::SmoothSettings,
    rate: f64,
) -> Result<Retiming, ScheduleError> {
    let period = traj.duration();
    let solve = |s: &smooth::SmoothSettings| -> Result<Retiming, ScheduleError> {
        let solution = smooth::smooth_retiming(path, motor, s)?;
        Ok(Retiming::Spline(SplineClock::new(solution.spline, period)))
    };
    let (torque_limit, jerk_limit) = (smooth.torque_rate_limit, smooth.jerk_limit);
    let mut retiming = solve(&smooth)?;
    if torque_limit.is_none() && jerk_limit.is_none() {
        return Ok(retiming);
    }
    for _ in 0..AS_RUN_RATE_PASSES {
        let motion = ScheduledMotion {
            path: traj,
            retiming: &retiming,
        };
        let effort = evaluate_as_run(dynamics, motor, &motion, rate)?.effort;
        let excess = |limit: Option<f64>, peak: f64| limit.map_or(1.0, |l| peak / l);
        let torque = excess(torque_limit, max4(&effort.peak_torque_rate));
        let jerk = excess(jerk_limit, max4(&effort.peak_jerk));
        if torque.max(jerk) <= 1.0 + smooth.rate_tolerance {
            break;
        }
        if torque > 1.0 {
            smooth.torque_rate_limit = smooth.torque_rate_limit.map(|b| b / torque);
        }
        if jerk > 1.0 {
            smooth.jerk_limit = smooth.jerk_limit.map(|b| b / jerk);
        }
        // A tighter bound the cycle time cannot meet keeps the last solution.
        match solve(&smooth) {
            Ok(r) => retiming = r,
            Err(_) if pmc_kin::interrupt::requested() => return Err(ScheduleError::Interrupted),
            Err(_) => break,
        }
    }
    Ok(retiming)
}
