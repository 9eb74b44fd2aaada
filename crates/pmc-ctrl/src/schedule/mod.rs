//! Velocity scheduling at fixed cycle time: keep the path and the cycle time, move time along the
//! path so that the motors' torque peaks drop (`docs/theory.md`, *Time scaling* and *Re-timing as
//! a path-parameter problem*).
//!
//! The pure time scaling (`C_t`, the new clock, the chain-rule retiming) is kinematics and lives
//! in [`pmc_kin::timescale`]; this module adds what needs the dynamics: finding the critical
//! points, tuning and optimising the Gaussian regions, and the re-timings on the path-dynamics
//! core ([`crate::path`]) that bound them all. The methods:
//! - [`Method::None`]: the trajectory as given;
//! - [`Method::Table1`]: the paper's Table 1 (`t_i/T`, `A_i`, `B_i/T`);
//! - [`Method::Auto`]: regions from the critical points, no hand tuning (rule in [`auto_regions`]);
//! - [`Method::Optimized`]: the regions' `(t_i, A_i, B_i)` optimised by Nelder-Mead (argmin) to
//!   minimise the largest peak-torque ratio `max_m max_t |tau_m| / tau_peak`, from `auto`
//!   ([`optimized`]);
//! - [`Method::Optimal`]: the lowest peak-torque ratio over all monotone re-parameterisations of
//!   the path with the same cycle time ([`optimal`]);
//! - [`Method::Smooth`]: the lowest peak over smooth re-timings, within the rate bounds
//!   ([`smooth`]).
//!
//! Its parts, one job each: `settings` (the settings, their defaults and the one validator),
//! `evaluate` (a trajectory on the PMC: motor motion, torques, effort, on its samples or as run),
//! `critical` (the critical points and the `auto` rule), the methods' modules, `rate_bounds`
//! (`smooth`'s rate bounds, met and reported as run) and `frequency` (the highest cycle frequency
//! per limit); here, the methods and [`schedule`], which plans by one of them and measures the
//! result as run.

mod critical;
mod evaluate;
mod frequency;
pub mod optimal;
pub mod optimized;
pub mod peaks;
mod rate_bounds;
pub mod retiming;
mod settings;
pub mod smooth;

use serde::{Deserialize, Serialize};

use pmc_dyn::{DynError, Dynamics};
use pmc_kin::motion::resample_with_clock;
use pmc_kin::timescale::{table1_regions, GaussianRegion, ScalingError, TimeScaling};
use pmc_kin::{CartesianTrajectory, Motor, TrajectoryError};

pub use critical::{auto_regions, critical_points, CriticalPoint, Signal, DEFAULT_MIN_PROMINENCE};
pub(crate) use evaluate::torque_coefficients;
pub use evaluate::{evaluate, evaluate_as_run, Effort, Evaluated};
pub use frequency::{frequency_limits, max_frequency, MAX_FREQUENCY_SAMPLES};
pub use rate_bounds::{RateBound, RateBoundCheck, MIN_RELATIVE_RATE_BOUND};
pub use retiming::{Retiming, ScheduledMotion, SplineClock};
pub use settings::{
    ScheduleSettings, DEFAULT_SAMPLE_RATE, MAX_AUTO_GAIN, MAX_AUTO_WIDTH, MAX_OPTIMIZER_ITERATIONS,
};

use critical::curves;
use rate_bounds::{check_rate_bounds, derived_torque_rate, smooth_as_run};
use settings::table1_scaling;

use crate::path::PathError;

/// A scheduling computation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ScheduleError {
    /// The scaling function is invalid.
    #[error(transparent)]
    Scaling(#[from] ScalingError),
    /// The `table1` override's rows `[t_i/T, A_i, B_i/T]` give an invalid scaling function.
    #[error("schedule.table1: {0}")]
    Table1(ScalingError),
    /// The dynamics failed (an unreachable pose, ...).
    #[error(transparent)]
    Dynamics(#[from] DynError),
    /// The trajectory is malformed.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A setting is invalid.
    #[error("schedule: {key} = {} {reason}", pmc_kin::error::short(*value))]
    Invalid {
        /// Which setting.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// The path-dynamics core failed: infeasible limits (where), a solver (which, status), bad
    /// path data (which sample).
    #[error("schedule: {0}")]
    Path(PathError),
    /// The optimiser failed.
    #[error("schedule: optimiser failed: {0}")]
    Optimiser(String),
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("schedule: interrupted")]
    Interrupted,
    /// A setting that the chosen method does not use ([`ScheduleSettings::check_used`]).
    #[error("schedule: {key} = {value} is a setting of {used_by}, not of method {method}: leave it out, or choose {used_by}")]
    Unused {
        /// The key (`smooth.torque_rate_limit`).
        key: &'static str,
        /// Its value as written.
        value: String,
        /// The method chosen.
        method: Method,
        /// The method(s) that use it (`method smooth`).
        used_by: &'static str,
    },
    /// A bound derived from a default that cannot be met or used (a zero torque-rate bound on a
    /// path at rest); the message says what it was derived from and what to set instead.
    #[error("schedule: {0}")]
    Derived(String),
    /// Bounds that no re-timing within the cycle time can keep, in the user's terms.
    #[error("schedule: infeasible: {0}")]
    Infeasible(String),
}

impl From<PathError> for ScheduleError {
    fn from(e: PathError) -> Self {
        match e {
            PathError::Interrupted => ScheduleError::Interrupted,
            e => ScheduleError::Path(e),
        }
    }
}

/// `Err(Interrupted)` once a stop has been asked for ([`pmc_kin::interrupt::request`]): polled
/// by every long loop of the scheduler.
pub(crate) fn check_interrupt() -> Result<(), ScheduleError> {
    if pmc_kin::interrupt::requested() {
        Err(ScheduleError::Interrupted)
    } else {
        Ok(())
    }
}

/// Which scheduling method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// No scheduling (the trajectory as given).
    None,
    /// The paper's Table 1.
    Table1,
    /// From the critical points.
    Auto,
    /// Gaussian regions optimised from `auto`.
    Optimized,
    /// The optimal re-timing.
    Optimal,
    /// The smooth re-timing: the lowest peak torque over smooth re-timings (a B-spline of
    /// `s_dot^2`), optionally within a torque-rate or jerk bound ([`smooth`]).
    Smooth,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Method::None),
            "table1" => Ok(Method::Table1),
            "auto" => Ok(Method::Auto),
            "optimized" => Ok(Method::Optimized),
            "optimal" => Ok(Method::Optimal),
            "smooth" => Ok(Method::Smooth),
            _ => Err(format!(
                "unknown schedule method `{s}` (expected none, table1, auto, optimized, optimal or smooth)"
            )),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            Method::None => "none",
            Method::Table1 => "table1",
            Method::Auto => "auto",
            Method::Optimized => "optimized",
            Method::Optimal => "optimal",
            Method::Smooth => "smooth",
        };
        f.write_str(s)
    }
}

/// Result of scheduling a trajectory. `before` and `after` are both evaluated as run: uniform in
/// time at `settings.sample_rate` (the controller's rate), the motion exact at every sample (no
/// interpolation of the scheduler's own samples), and at the same instants, so that they compare
/// sample by sample in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// The method used.
    pub method: Method,
    /// The trajectory that was scheduled (its path and original timing).
    pub path: CartesianTrajectory,
    /// The re-timing, exact in continuous time.
    pub retiming: Retiming,
    /// The Gaussian regions (empty for `none` and `optimal`).
    pub regions: Vec<GaussianRegion>,
    /// The critical points found on the original trajectory.
    pub critical_points: Vec<CriticalPoint>,
    /// Original time `tau` (s) of every sample of `after`.
    pub t_original: Vec<f64>,
    /// `C_t = dt/dtau` (-) at every sample of `after`: above 1 where the motion is slowed.
    pub c_t: Vec<f64>,
    /// The original trajectory, as run (uniform at the sample rate).
    pub before: Evaluated,
    /// The retimed trajectory, as run (uniform at the sample rate).
    pub after: Evaluated,
    /// For `optimal`: the optimal torque bound on its grid, as a fraction of the motors' peak
    /// torque (a grid figure: `after.effort.peak_torque_ratio` is what the motors see).
    pub optimal_bound: Option<f64>,
    /// For `smooth`: each rate bound (torque rate, jerk) against the motion's rate as run
    /// (`met` is false where the re-timing could not keep it, e.g. on a coarse path); empty
    /// for the other methods and without a bound.
    pub rate_bounds: Vec<RateBoundCheck>,
}

impl Schedule {
    /// The scheduled motion in continuous time: what a controller at any rate should sample.
    pub fn motion(&self) -> ScheduledMotion<'_> {
        ScheduledMotion {
            path: &self.path,
            retiming: &self.retiming,
        }
    }
    /// The cycle time before (s).
    pub fn cycle_time(&self) -> f64 {
        self.before.cartesian.duration()
    }
    /// The cycle time after (s).
    pub fn scheduled_cycle_time(&self) -> f64 {
        self.after.cartesian.duration()
    }
    /// Relative cut of the worst motor's peak torque, `1 - max_m after / max_m before` (-);
    /// `None` for a motionless cycle ([`relative_cut`]).
    pub fn peak_torque_reduction(&self) -> Option<f64> {
        relative_cut(
            &self.before.effort.peak_torque,
            &self.after.effort.peak_torque,
        )
    }
    /// Relative cut of the worst motor's peak acceleration (-); `None` for a motionless
    /// cycle.
    pub fn peak_acceleration_reduction(&self) -> Option<f64> {
        relative_cut(
            &self.before.effort.peak_acceleration,
            &self.after.effort.peak_acceleration,
        )
    }
}

/// The relative cut `1 - max_m after / max_m before` of the worst motor's peak (-): `None`
/// when the peak before is zero (a motionless cycle's accelerations: zero over zero, nothing
/// to cut), never NaN. The one definition the schedule, the summary and Python use.
pub fn relative_cut(before: &[f64; 4], after: &[f64; 4]) -> Option<f64> {
    let (b, a) = (max4(before), max4(after));
    (b > 0.0).then(|| 1.0 - a / b)
}

/// Why a relative cut ([`relative_cut`]) is `None`: the reason field that goes with it in the
/// summary's JSON and in Python, so that a missing cut says what it means.
pub const NOTHING_TO_CUT: &str =
    "nothing to cut: the worst motor's peak before is zero (the motion does not move it)";

/// The reason a cut is `None` ([`NOTHING_TO_CUT`]), or `None` where there is a cut.
pub fn cut_note(before: &[f64; 4], after: &[f64; 4]) -> Option<&'static str> {
    relative_cut(before, after)
        .is_none()
        .then_some(NOTHING_TO_CUT)
}

pub(super) fn max4(v: &[f64; 4]) -> f64 {
    v.iter().fold(0.0_f64, |m, &x| m.max(x))
}

/// Schedule a trajectory spanning `[0, T]` by `settings.method`.
pub fn schedule(
    dynamics: &Dynamics,
    motor: &Motor,
    traj: &CartesianTrajectory,
    settings: &ScheduleSettings,
) -> Result<Schedule, ScheduleError> {
    settings.validate()?;
    check_interrupt()?;
    check_span(traj)?;
    // The algorithms work on the trajectory's own samples; every reported figure is measured
    // on the motion as run.
    let input = evaluate(dynamics, motor, traj.clone())?;
    let points = critical_points(
        traj.t(),
        &curves(&input, settings.signal),
        settings.critical_fraction,
        settings.min_prominence,
    );
    let plan = Plan {
        dynamics,
        motor,
        traj,
        settings,
        input: &input,
        points: &points,
    };
    let before = || evaluate_as_run(dynamics, motor, traj, settings.sample_rate);
    // `smooth` derives its rate bound from the motion as given, as run; the other methods do
    // not need it, and it is evaluated beside their planning.
    let (planned, before) = match settings.method {
        Method::Smooth => {
            let before = before()?;
            (plan.smooth(&before)?, before)
        }
        _ => {
            let (planned, before) = rayon::join(|| plan.retiming(), before);
            (planned?, before?)
        }
    };
    plan.run(planned, before)
}

/// A trajectory a schedule can re-time: it starts at `t = 0`, and it is a cycle (it closes) or a
/// move at rest at both ends.
fn check_span(traj: &CartesianTrajectory) -> Result<(), ScheduleError> {
    if traj.t()[0] != 0.0 {
        return Err(ScalingError::Span {
            start: traj.t()[0],
            end: traj.t()[traj.len() - 1],
            period: traj.duration(),
        }
        .into());
    }
    match traj.moving_open_end() {
        Some((index, speed)) => Err(ScheduleError::Invalid {
            key: if index == 0 {
                "the trajectory's largest rate at t = 0 (m/s, rad/s)"
            } else {
                "the trajectory's largest rate at its end (m/s, rad/s)"
            },
            value: speed,
            reason: "is not zero and the trajectory does not close: a schedule re-times a cycle \
                     (the last sample's pose, rate and acceleration those of the first) or a \
                     move at rest at both ends",
        }),
        None => Ok(()),
    }
}

/// One `schedule` call's data: the trajectory, its evaluation on its own samples and its
/// critical points.
struct Plan<'a> {
    dynamics: &'a Dynamics,
    motor: &'a Motor,
    traj: &'a CartesianTrajectory,
    settings: &'a ScheduleSettings,
    input: &'a Evaluated,
    points: &'a [CriticalPoint],
}

/// What a method planned: the re-timing, `optimal`'s bound and the rate bounds it was given.
struct Planned {
    retiming: Retiming,
    optimal_bound: Option<f64>,
    rate_limits: Vec<(RateBound, f64)>,
}

impl Plan<'_> {
    fn scaling(&self, regions: Vec<GaussianRegion>) -> Result<Retiming, ScheduleError> {
        let (period, periodic) = (self.traj.duration(), self.settings.periodic);
        Ok(Retiming::Gaussian(TimeScaling::new(
            period, regions, periodic,
        )?))
    }

    /// The re-timing of the settings' method. For `smooth` the motion as given is evaluated as
    /// run here, for its rate bound; [`schedule`] calls [`Plan::smooth`] directly with the
    /// evaluation it makes anyway.
    fn retiming(&self) -> Result<Planned, ScheduleError> {
        let (settings, period) = (self.settings, self.traj.duration());
        let auto = || auto_regions(self.points, settings.auto_gain, settings.auto_width);
        let plain = |retiming| Planned {
            retiming,
            optimal_bound: None,
            rate_limits: Vec::new(),
        };
        Ok(match settings.method {
            Method::None => plain(self.scaling(Vec::new())?),
            Method::Table1 => plain(match &settings.table1 {
                Some(rows) => Retiming::Gaussian(table1_scaling(rows, period, settings.periodic)?),
                None => self.scaling(table1_regions(period))?,
            }),
            Method::Auto => plain(self.scaling(auto())?),
            Method::Optimized => plain(self.optimized(auto())?),
            Method::Optimal => {
                let result = optimal::optimal_retiming(
                    self.dynamics,
                    self.motor,
                    self.traj,
                    settings.bisection_iterations,
                    settings.max_speedup,
                )?;
                Planned {
                    retiming: Retiming::Profile(result.profile),
                    optimal_bound: Some(result.bound),
                    rate_limits: Vec::new(),
                }
            }
            Method::Smooth => {
                let rate = settings.sample_rate;
                self.smooth(&evaluate_as_run(
                    self.dynamics,
                    self.motor,
                    self.traj,
                    rate,
                )?)?
            }
        })
    }

    /// `optimized`: the regions optimised from `auto`'s (`start`). The search's cost is the peak
    /// on the trajectory's own samples; the choice between its result and its start is made on
    /// the motion as run, so that `optimized` is never worse than `auto` as the motors see it.
    fn optimized(&self, start: Vec<GaussianRegion>) -> Result<Retiming, ScheduleError> {
        let path = smooth::PathCoefficients::from_evaluated(self.dynamics, self.input)?;
        let found = optimized::optimize_regions(&path, self.motor, &start, self.settings)?;
        check_interrupt()?;
        let (found, start) = (self.scaling(found)?, self.scaling(start)?);
        let peak = |r: &Retiming| -> Result<f64, ScheduleError> {
            let motion = ScheduledMotion {
                path: self.traj,
                retiming: r,
            };
            let rate = self.settings.sample_rate;
            Ok(evaluate_as_run(self.dynamics, self.motor, &motion, rate)?
                .effort
                .peak_torque_ratio)
        };
        Ok(if peak(&found)? <= peak(&start)? {
            found
        } else {
            start
        })
    }

    /// `smooth`, its rate bounds derived from (or checked against) the unscheduled motion's
    /// as run (`before`).
    fn smooth(&self, before: &Evaluated) -> Result<Planned, ScheduleError> {
        let mut smooth = self.settings.smooth.clone();
        let peak_rate = max4(&before.effort.peak_torque_rate);
        if smooth.torque_rate_limit.is_none() && smooth.jerk_limit.is_none() {
            smooth.torque_rate_limit = match smooth.relative_torque_rate_limit {
                Some(k) => Some(derived_torque_rate(k, peak_rate, self.traj.len())?),
                None => None,
            };
        } else {
            check_rate_bounds(&smooth, peak_rate, max4(&before.effort.peak_jerk))?;
        }
        let mut rate_limits = Vec::new();
        rate_limits.extend(smooth.torque_rate_limit.map(|r| (RateBound::TorqueRate, r)));
        rate_limits.extend(smooth.jerk_limit.map(|j| (RateBound::Jerk, j)));
        let path = smooth::PathCoefficients::from_evaluated(self.dynamics, self.input)?;
        let rate = self.settings.sample_rate;
        let retiming = smooth_as_run(self.dynamics, self.motor, self.traj, &path, smooth, rate)?;
        Ok(Planned {
            retiming,
            optimal_bound: None,
            rate_limits,
        })
    }

    /// The schedule: the planned motion resampled at the sample rate, evaluated as run, its
    /// rate bounds checked there.
    fn run(self, planned: Planned, before: Evaluated) -> Result<Schedule, ScheduleError> {
        let (traj, settings) = (self.traj, self.settings);
        // The clock at every sample as the resampling found it (inverted once).
        let motion = ScheduledMotion {
            path: traj,
            retiming: &planned.retiming,
        };
        let (after, clock) = resample_with_clock(&motion, settings.sample_rate)?;
        let after = evaluate(self.dynamics, self.motor, after)?;
        let (t_original, c_t) = clock.iter().map(|c| (c.tau, 1.0 / c.rate)).unzip();
        let rate_bounds = planned
            .rate_limits
            .into_iter()
            .map(|(bound, limit)| {
                let as_run = match bound {
                    RateBound::TorqueRate => max4(&after.effort.peak_torque_rate),
                    RateBound::Jerk => max4(&after.effort.peak_jerk),
                };
                RateBoundCheck::new(bound, limit, as_run, settings.smooth.rate_tolerance)
            })
            .collect();
        Ok(Schedule {
            method: settings.method,
            regions: match &planned.retiming {
                Retiming::Gaussian(sc) => sc.regions().to_vec(),
                Retiming::Profile(_) | Retiming::Spline(_) => Vec::new(),
            },
            path: traj.clone(),
            retiming: planned.retiming,
            critical_points: self.points.to_vec(),
            t_original,
            c_t,
            before,
            after,
            optimal_bound: planned.optimal_bound,
            rate_bounds,
        })
    }
}
